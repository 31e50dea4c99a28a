"""Force-Angle Stability Measure (FASM) — Zhang et al. 2024, §3, eqs. (4)–(9).

FASM is from Papadopoulos & Rey (1996). Here it is pure numpy, vectorised over the edges of the support
polygon, because it runs twice every 0.02 s control tick (once on the estimated state, once on ground
truth).

Conventions (all vectors in one frame, any frame, e.g. the body frame {C}):

* ``points``  P (k×3), k ≥ 2: the stance feet's contact points.
* ``cog``     G (3): centre of gravity.
* ``net_force`` f_r and ``net_moment`` n_r (about G) are the destabilising net wrench of **eq. (4)**:
  everything that acts on the body except the ground contacts (gravity + external + D'Alembert inertial),
  which for a body in (dynamic) equilibrium, eq. (3), equals minus the contact wrench::

      f_r = -Σ f_sup,i          n_r = -Σ (P_i - G) × f_sup,i

  :func:`net_wrench_from_contacts` builds exactly this from measured foot forces. For a body standing
  still under gravity f_r = (0, 0, -m g) and n_r = 0.
* ``up`` u (3): only orders the polygon (and defines "normal" force for the effective legs); the edge
  geometry itself uses the real 3-D points.

Support polygon (**eq. (9)**, **ERRATA E2**). The paper takes every stance foot as a polygon vertex
("k = number of stance legs"). A foot that lies inside the hull — the middle feet of the hexapod sit at
|y| = 1.894 m vs. 1.910 m for the corner feet — then creates reflex "edges" that are not real tipping
axes (the body cannot rotate about a line that has a contact outside it). Default is therefore the convex
hull of the contacts projected along u, ordered counterclockwise seen from +u; ``hull=False`` keeps the
literal all-feet polygon (every foot, sorted by angle around the centroid) for comparison with the paper.
Interior collinear points are dropped from the hull; if all points are collinear (or k == 2) the
"polygon" is the two extreme points and its two edges i→j and j→i (a line support: the angle is 0 when
the net force passes through the line, ± otherwise).

Per edge i, V_i → V_{i+1} (cyclic), counterclockwise seen from +u:

* eq. (5):  â_i = unit(V_{i+1} - V_i) (3-D);  f_ri = (E - â âᵀ) f_r;  n_ri = (â âᵀ) n_r
* eq. (6):  l_i = (E - â âᵀ)(V_{i+1} - G), the perpendicular from G to the edge line;
            f_ni = (l̂_i × n_ri) / ‖l_i‖, the force at G whose moment about the edge equals n_ri
            (the moment of f_ni about the edge is (-l_i) × f_ni = n_ri, so the sign is consistent with
            f_r and n_r both being loads *on* the body, eq. (4)).
* eq. (7):  f*_i = f_ri + f_ni
* eq. (8) as corrected by **ERRATA E1**:  θ_i = +arccos(f̂*_i · l̂_i) if (l̂_i × f̂*_i) · â_i > 0, else
  -arccos(f̂*_i · l̂_i). The printed rule "(l̂·f*)·â < 0" multiplies a scalar by a vector and does not
  normalise f*; read as (l̂ × f*)·â < 0 it is Papadopoulos & Rey's rule for *clockwise* edges, and with
  the paper's own counterclockwise edges a centred, stable stance would come out negative. With the
  correction, positive = stable, 0 = critical, negative = tipping, as the paper's text says.
* eq. (9):  S_FASM = min_i θ_i  (the margin; the minimising edge is the predicted tipping axis).

Implementation of eq. (8). f*_i and l_i are both perpendicular to â_i, so with b̂_i = â_i × l̂_i (the
in-plane direction pointing from the edge line back under the body) and the triple-product identity
(l̂ × f*)·â = f*·(â × l̂) = f*·b̂, the corrected rule is exactly::

    θ_i = atan2(f*_i · b̂_i, f*_i · l̂_i)

(same value and sign as ±arccos, but no clipping needed and full precision near 0° and ±180°). Further,
f*·l̂ = f_r·l̂ (f_ni ⟂ l̂) and f_ni · b̂ = -(â·n_r)/‖l‖, so the 3×3 projectors are never formed. With
q_i = V_i - G and a_i = q_{i+1} - q_i, â × (V_{i+1} - G) = â × l, so f_r·(a_i × q_{i+1}) = ‖a_i‖ ‖l_i‖ f_r·b̂_i,
and f_r × q_j is one matrix product for all vertices.

Guards (documented choices):
* ‖f*_i‖ ≈ 0 (no net tipping force about the edge): θ_i = 0 — critical, nothing presses the body onto
  that edge. This covers f_r = n_r = 0 (e.g. all contact forces zero) and an exact cancellation of
  f_ri by f_ni; without it atan2 of rounding noise would give any angle up to ±180°. "≈ 0" is relative
  to the load: ‖l_i‖‖f*_i‖ ≤ 1e-9 (‖f_r‖ R + ‖n_r‖), R = |V_0 - G| as the lever-arm scale. Because
  the test is relative, a tiny but nonzero load (sensor noise while airborne) is *not* treated as zero:
  FASM is invariant to scaling the load, so callers that need "no load" must threshold ‖f_r‖ in their
  own units.
* arccos's argument needs no clipping: the atan2 form above has no domain to leave.
* ‖l_i‖ = 0 (G on the edge line itself): the atan2 form gives the limit of eq. (8) as ‖l‖ → 0, i.e.
  ∓90° from the sign of â·n_r (f_ni → ∞ ⟂ l), and 0 when n_r has no component along the edge.
* Zero-length edge (only possible when calling :func:`edge_angles` with repeated vertices): NaN.
  :func:`support_polygon` never produces one.
* Fewer than two distinct contact points (projected along u), or non-finite points: ValueError.

Tipping axis: the minimum-angle edge (eq. 9), returned as the pair of input indices (i, j) in CCW
order. Table II's a_ij labels mix orientations (ERRATA E8), so compare it as an unordered pair.

Timing, measured with ``timeit`` (best of 300 × 1000 calls) on the dev container — a 2-core 2.1 GHz
Xeon VM shared with other jobs, where one (4, 3) - (4, 3) numpy subtraction takes 0.41–0.49 µs —
numpy 2.4, CPython 3.11, six points, hull=True, nonzero force and moment:
    fasm(): ≈ 33–36 µs (tripod, 3 points: about the same), of which support_polygon ≈ 8–9 µs;
    ≈ 39 µs when ``up`` changes on every call (a miss in the small cache of the plane basis);
    fasm(..., hull=False): ≈ 75 µs (the literal polygon is a comparison option, not the hot path).
Target < 40 µs. Most of it is the fixed ~0.5–2 µs cost of each of ~20 small numpy calls, so the cost
hardly grows with k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = [
    "FasmResult",
    "edge_angles",
    "effective_support_legs",
    "fasm",
    "net_wrench_from_contacts",
    "support_polygon",
]

_Z_UP = np.array([0.0, 0.0, 1.0])
_REL_TOL = 1e-9  # relative tolerance for "‖f*‖ ≈ 0"; see the module docstring (Guards)


# --------------------------------------------------------------------------------------------------
# Support polygon (eq. 9, ERRATA E2)
# --------------------------------------------------------------------------------------------------


@lru_cache(maxsize=256)
def _plane_basis(ux: float, uy: float, uz: float) -> np.ndarray:
    """3×3 rotation [e1 e2 û], right-handed, so that CCW in (e1, e2) is CCW seen from +u.

    Pure-Python arithmetic so that a cache miss (an estimated, slightly changing up vector) stays cheap.
    """
    nu = math.sqrt(ux * ux + uy * uy + uz * uz)
    if not 0.0 < nu < math.inf:  # also catches NaN
        raise ValueError(f"up must be a finite nonzero vector, got {(ux, uy, uz)}")
    ux, uy, uz = ux / nu, uy / nu, uz / nu
    # e1: x axis (or y axis when u is near x) with its u component removed
    if abs(ux) < 0.9:
        e1x, e1y, e1z = 1.0 - ux * ux, -ux * uy, -ux * uz
    else:
        e1x, e1y, e1z = -uy * ux, 1.0 - uy * uy, -uy * uz
    ne = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x, e1y, e1z = e1x / ne, e1y / ne, e1z / ne
    # e2 = u × e1, so that e1 × e2 = u
    e2x, e2y, e2z = uy * e1z - uz * e1y, uz * e1x - ux * e1z, ux * e1y - uy * e1x
    basis = np.array([[e1x, e2x, ux], [e1y, e2y, uy], [e1z, e2z, uz]])
    basis.flags.writeable = False
    return basis


def _project(points: np.ndarray, up) -> np.ndarray:
    return points @ _plane_basis(*np.asarray(up, dtype=float).reshape(3).tolist())


def _hull_2d(xy: np.ndarray) -> list[int]:
    """Andrew's monotone chain, CCW, interior-collinear and duplicate points dropped.

    ``xy`` is (k, 3): the two in-plane coordinates and the height along up. The height only breaks ties
    between points with the same projection, so which copy survives depends on the coordinates, not on
    the input order (permutation invariance). Returns input indices. For all-collinear input it returns
    the two extreme points. A Python loop over the (few) points is cheaper than any numpy formulation at
    k <= ~10 (this is a loop over contacts, not over edges).
    """
    pts = xy.tolist()
    idx = sorted(range(len(pts)), key=pts.__getitem__)
    (x0, y0, _), (x1, y1, _) = pts[idx[0]], pts[idx[-1]]
    scale2 = (x1 - x0) ** 2 + (y1 - y0) ** 2  # lexicographic extremes: 0 iff all points coincide
    if not 0.0 < scale2 < math.inf:  # also catches NaN
        raise ValueError("support polygon needs two distinct, finite contact points (projected along up)")
    eps = 1e-10 * scale2  # cross-product (area) tolerance for "collinear"

    def chain(seq) -> list[int]:
        out: list[int] = []
        for i in seq:
            px, py, _ = pts[i]
            while len(out) >= 2:
                ox, oy, _ = pts[out[-2]]
                ax, ay, _ = pts[out[-1]]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > eps:
                    break
                out.pop()  # right turn, collinear or duplicate: not a CCW hull vertex
            out.append(i)
        return out

    lower = chain(idx)
    upper = chain(reversed(idx))
    return lower[:-1] + upper[:-1]


def support_polygon(points: np.ndarray, up=_Z_UP, hull: bool = True) -> np.ndarray:
    """Indices into ``points`` of the support polygon's vertices, counterclockwise seen from +``up``.

    ``hull=True`` (default, ERRATA E2): convex hull of the points projected on the plane ⟂ up; interior
    and collinear points are dropped. ``hull=False``: the paper's literal eq. (9) polygon — every
    (distinct) point, ordered by angle around the centroid; inner feet then give reflex vertices.
    If all points are collinear (always for k == 2) both modes return the two extreme points (2 edges).
    Raises ValueError for fewer than two distinct points.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise ValueError(f"points must be (k, 3) with k >= 2, got shape {p.shape}")
    xyh = _project(p, up)  # (in-plane e1, in-plane e2, height along up)
    h = _hull_2d(xyh)
    if hull or len(h) < 3:
        return np.array(h, dtype=np.intp)
    # Literal polygon (paper eq. 9): all distinct points sorted by angle about their centroid.
    xy = xyh[:, :2]
    k = xy.shape[0]
    scale = float(np.ptp(xy, axis=0).max())
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
    dup = np.triu(d2 <= (1e-9 * scale) ** 2, k=1).any(axis=0)  # j duplicates some i < j
    keep = np.flatnonzero(~dup)
    c = xy[keep].mean(axis=0)
    ang = np.arctan2(xy[keep, 1] - c[1], xy[keep, 0] - c[0])
    order = keep[np.argsort(ang, kind="stable")]
    assert order.size <= k
    return order.astype(np.intp)


# --------------------------------------------------------------------------------------------------
# Edge angles (eqs. 5–8, ERRATA E1)
# --------------------------------------------------------------------------------------------------


_NEXT: dict[int, np.ndarray] = {}


def _next_index(m: int) -> np.ndarray:
    nxt = _NEXT.get(m)
    if nxt is None:
        nxt = np.roll(np.arange(m), -1)
        nxt.flags.writeable = False
        _NEXT[m] = nxt
    return nxt


def _edge_angles_rad(V: np.ndarray, G: np.ndarray, f: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Hot path: V (m×3) ordered vertices with no zero-length edge; G, f, n (3,) floats. Radians.

    Every line is one small numpy op over all edges at once (no Python loop over edges); the module
    docstring derives these dot products from eqs. (5)–(8).
    """
    nxt = _next_index(V.shape[0])
    Q = V - G  # q_i = V_i - G
    Qn = Q.take(nxt, axis=0)  # q_{i+1} = V_{i+1} - G
    A = Qn - Q  # a_i = V_{i+1} - V_i, the 3-D edge (eq. 5: â_i = a_i/|a_i|)
    f0, f1, f2 = f.tolist()
    n0, n1, n2 = n.tolist()
    # H = [ [f]×ᵀ | f | n ]: row q of Q @ H is (f × q, q·f, q·n).
    H = np.array([[0.0, f2, -f1, f0, n0], [-f2, 0.0, f0, f1, n1], [f1, -f0, 0.0, f2, n2]])
    B = Q @ H
    Bn = B.take(nxt, axis=0)  # (f × q_{i+1}, q_{i+1}·f, q_{i+1}·n)
    D = Bn - B  # (f × a_i, a_i·f, a_i·n)
    aa = np.vecdot(A, A)  # |a|²
    t = np.vecdot(A, Qn) / aa  # eq. 6: l_i = (E - ââᵀ)(V_{i+1} - G) = q_{i+1} - a_i t_i
    # Both atan2 arguments are scaled by |l| > 0, which leaves the angle unchanged:
    #   x = |l| f*·l̂ = f·l = q_{i+1}·f - (a·f) t         (eq. 7: f_ni ⟂ l̂ and (E-ââᵀ)f·l̂ = f·l̂)
    #   y = |l| f*·b̂ = |l| f·b̂ - â·n, where |a||l| f·b̂ = f·(a × q_{i+1}) = q_i·(f × q_{i+1})
    #       (eqs. 5–6: f_ni·b̂ = (l̂ × (ââᵀ)n)·(â × l̂)/|l| = -(â·n)/|l|)
    x = Bn[:, 3] - D[:, 3] * t
    y = (np.vecdot(Q, Bn[:, :3]) - D[:, 4]) / np.sqrt(aa)
    theta = np.arctan2(y, x)  # eq. 8 + ERRATA E1: sign of (l̂ × f̂*)·â = sign of f*·b̂ = sign of y
    # Guard |f*| ≈ 0 → θ = 0 (critical); |l||f*| = hypot(x, y). Without it a cancelled tipping force
    # (f_ri + f_ni = rounding noise) would give an arbitrary angle, and signed zeros could give ±180°.
    # "≈ 0" is relative to the load, with the CoG-to-first-vertex distance R as the lever-arm scale
    # (a scalar keeps this cheap).
    q0, q1, q2 = Q[0].tolist()
    R = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    thr = _REL_TOL * (math.sqrt(f0 * f0 + f1 * f1 + f2 * f2) * R + math.sqrt(n0 * n0 + n1 * n1 + n2 * n2))
    theta *= np.hypot(x, y) > thr
    return theta


def edge_angles(vertices: np.ndarray, cog, net_force, net_moment) -> np.ndarray:
    """FASM angle (degrees) of each edge V_i → V_{i+1} (cyclic) of an already ordered polygon.

    ``vertices`` must be counterclockwise seen from "up" (e.g. ``points[support_polygon(points)]``);
    a clockwise polygon flips every sign (ERRATA E1). ``net_force``/``net_moment`` are f_r, n_r of
    eq. (4) (moment about ``cog``). Positive = stable, 0 = critical, negative = tipping.
    A zero-length edge gives NaN.
    """
    V = np.asarray(vertices, dtype=float)
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] < 2:
        raise ValueError(f"vertices must be (m, 3) with m >= 2, got shape {V.shape}")
    G = np.asarray(cog, dtype=float).reshape(3)
    f = np.asarray(net_force, dtype=float).reshape(3)
    n = np.asarray(net_moment, dtype=float).reshape(3)
    A = V.take(_next_index(V.shape[0]), axis=0) - V
    ok = np.einsum("ij,ij->i", A, A) > 0.0
    if ok.all():
        return np.degrees(_edge_angles_rad(V, G, f, n))
    # Zero-length edges (repeated vertices): NaN for those, the others evaluated as 2-vertex polygons
    # (edge V_i → V_{i+1} is edge 0 of [V_i, V_{i+1}]). Cold path, never reached from fasm().
    out = np.full(V.shape[0], np.nan)
    for i in np.flatnonzero(ok):
        out[i] = _edge_angles_rad(V[[i, (i + 1) % V.shape[0]]], G, f, n)[0]
    return np.degrees(out)


# --------------------------------------------------------------------------------------------------
# FASM (eq. 9)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FasmResult:
    """Result of :func:`fasm`.

    margin_deg: S_FASM = min edge angle (eq. 9), degrees; > 0 stable, 0 critical, < 0 tipping.
    edges_deg:  angle of each edge, in polygon order (edge e runs order[e] → order[e+1], cyclic).
    order:      polygon vertex indices into the input points, counterclockwise seen from +up.
    min_edge:   input indices (i, j) of the minimum-angle edge, in CCW order — the predicted tipping
                axis (a_ij of Table II; treat it as an unordered pair when matching Table II, ERRATA E8).
    """

    margin_deg: float
    edges_deg: np.ndarray
    order: np.ndarray
    min_edge: tuple[int, int]


def fasm(points, cog, net_force, net_moment, up=_Z_UP, hull: bool = True) -> FasmResult:
    """Force-Angle Stability Measure, eqs. (4)–(9) with ERRATA E1 (sign, normalised f*) and E2 (hull).

    points (k×3, k ≥ 2), cog (3), net_force f_r and net_moment n_r (about cog) per eq. (4)
    (see :func:`net_wrench_from_contacts`), up (3) for polygon ordering only. ``hull=False`` uses the
    paper's literal all-feet polygon (every foot a vertex).
    """
    P = np.asarray(points, dtype=float)
    order = support_polygon(P, up, hull)
    G = np.asarray(cog, dtype=float).reshape(3)
    f = np.asarray(net_force, dtype=float).reshape(3)
    n = np.asarray(net_moment, dtype=float).reshape(3)
    theta = np.degrees(_edge_angles_rad(P.take(order, axis=0), G, f, n))
    e = int(np.argmin(theta))
    m = order.shape[0]
    theta.flags.writeable = False
    order.flags.writeable = False
    return FasmResult(
        margin_deg=float(theta[e]),
        edges_deg=theta,
        order=order,
        min_edge=(int(order[e]), int(order[(e + 1) % m])),
    )


# --------------------------------------------------------------------------------------------------
# Helpers: eq. (4) and effective support legs (§2.2)
# --------------------------------------------------------------------------------------------------


def net_wrench_from_contacts(points, forces, cog) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (4): f_r = -Σ f_sup,i and n_r = -Σ (P_i - G) × f_sup,i (about the CoG).

    ``forces`` (k×3) are the ground reaction forces acting on the robot at ``points`` (k×3).
    For a body in (quasi-)static or D'Alembert equilibrium (eq. 3) this equals the gravity + external +
    inertial wrench, i.e. the load the contacts must resist.
    """
    P = np.asarray(points, dtype=float)
    F = np.asarray(forces, dtype=float)
    G = np.asarray(cog, dtype=float).reshape(3)
    if P.shape != F.shape or P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"points and forces must both be (k, 3), got {P.shape} and {F.shape}")
    f_r = -F.sum(axis=0)
    n_r = -np.cross(P - G, F).sum(axis=0)
    return f_r, n_r


def effective_support_legs(forces, up, labels) -> tuple:
    """§2.2: the two "effective support legs" — the contacts with the largest normal force f_sup·û.

    Returns their two labels, largest first (ties keep input order). ``forces`` (k×3, k ≥ 2) are the
    ground reaction forces on the feet, ``labels`` one per row.
    """
    F = np.asarray(forces, dtype=float)
    labels = list(labels)
    if F.ndim != 2 or F.shape[1] != 3 or F.shape[0] < 2 or len(labels) != F.shape[0]:
        raise ValueError(f"need (k, 3) forces with k >= 2 and k labels, got {F.shape} and {len(labels)}")
    u = np.asarray(up, dtype=float).reshape(3)
    normal = F @ (u / np.sqrt(u @ u))
    top = np.argsort(-normal, kind="stable")[:2]
    return labels[int(top[0])], labels[int(top[1])]
