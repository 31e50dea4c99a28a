"""Force-Angle Stability Measure (FASM) — Zhang et al. 2024, §3, eqs. (4)–(9).

FASM is from Papadopoulos & Rey (1996). It runs twice every 0.02 s control tick (once on the estimated
state, once on ground truth) on k = 2..6 contacts. The arithmetic is compiled (numerics v2, issue #24):
:mod:`hexatip_gym.kernel.fasm` holds the kernels, the same operations in the same order as the
pure-Python floats of numerics 1 (tests/reference_fasm.py keeps those); the functions here check and
convert their arguments, make one kernel call and wrap its output (see Timing at the end).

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
q_i = V_i - G and a_i = q_{i+1} - q_i, â × (V_{i+1} - G) = â × l, so f_r·(a_i × q_{i+1}) = ‖a_i‖ ‖l_i‖ f_r·b̂_i
= q_i·(f_r × q_{i+1}): per edge a handful of scalar dot products, one atan2 and one hypot.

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
* Coincident contacts: points closer than 1e-9 of the support's extent (projected along u) are one
  contact — the hull keeps the lexicographically first — so no polygon edge is (nearly) zero-length:
  such an edge has no direction â (one 1e-44 m long vanishes in the subtraction of G: NaN margin).
  A line support runs between its two farthest points.
* Zero-length edge (only possible when calling :func:`edge_angles` with repeated vertices): NaN.
  :func:`support_polygon` never produces one.
* Fewer than two distinct contact points (projected along u), or non-finite points: ValueError.

Tipping axis: the minimum-angle edge (eq. 9), returned as the pair of input indices (i, j) in CCW
order. Table II's a_ij labels mix orientations (ERRATA E8), so compare it as an unordered pair.

Timing (``python benchmarks/bench_fasm.py --baseline tests/reference_fasm.py``: µs per call, best of 7
runs, k = 3, 4, 6, on the shared 2-vCPU dev container, whose speed varies about 2× with its host's
load; numerics 1's pure-Python floats of the same run in brackets):
    fasm(), up = +z:                       5.4–8.6 [14–17]     tilted ``up`` new every call: 5.9–6.3 [16–22]
    net_wrench_from_contacts():            2.8–6.0 [4.1–7.4]   support_polygon(): 3.4–3.7 [4.9–12]
What remains per call is Python: the argument checks and conversions, the kernel's dispatch (≈ 1 µs)
and the result's small read-only arrays. The env's per-tick measurement does not go through these
wrappers: :mod:`hexatip_gym.envs.measure` makes one kernel call per evaluation site (the ground truth
with the static margin, ≈ 13 µs a call with its simulator reads [110]; the estimate, ≈ 2 µs [24–34]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexatip_gym.kernel import fasm as _k
from hexatip_gym.params import G as _G

__all__ = [
    "FasmResult",
    "edge_angles",
    "effective_support_legs",
    "fasm",
    "net_wrench_from_contacts",
    "static_margin",
    "support_polygon",
]


_Z_UP = np.array([0.0, 0.0, 1.0])
_Z_UP.setflags(write=False)  # the default `up`, recognised by identity: no projection at all
_INF = math.inf
_sqrt = math.sqrt
_ndarray = np.ndarray
_F64 = np.dtype(np.float64)  # the (cached) native float64 dtype: `a.dtype is _F64` is a cheap test
_ERRORS = {
    _k.ERR_DISTINCT: "support polygon needs two distinct, finite contact points (projected along up)",
    _k.ERR_FINITE: "support polygon needs finite contact points",
}


def _vec3(x) -> list:
    """``np.asarray(x, dtype=float).reshape(3).tolist()``, with a fast path for float64 (3,) arrays."""
    if type(x) is _ndarray and x.dtype is _F64 and x.ndim == 1:
        v = x.tolist()
        if len(v) == 3:
            return v
    return np.asarray(x, dtype=float).reshape(3).tolist()


def _array(x) -> np.ndarray:
    """``np.asarray(x, dtype=float)``, skipping the call for a float64 array."""
    if type(x) is _ndarray and x.dtype is _F64:
        return x
    return np.asarray(x, dtype=float)


def _points(x, what: str = "points", k_min: int = 2) -> np.ndarray:
    """(k, 3) float64, k >= k_min, C-contiguous and writable — the one array type the kernels are
    compiled for (a copy only when ``x`` is not one already)."""
    if not (type(x) is _ndarray and x.dtype is _F64 and x.flags.c_contiguous and x.flags.writeable):
        x = np.array(x, dtype=float)
    sh = x.shape
    if len(sh) != 2 or sh[1] != 3 or sh[0] < k_min:
        raise ValueError(f"{what} must be (k, 3) with k >= {k_min}, got shape {sh}")
    return x


def _up(up) -> list:
    """u as three floats (``_Z_UP``, the default, without a conversion; the kernel projects nothing
    for u = (0, 0, 1), as numerics 1 did for ``_Z_UP``)."""
    return _Z_UP_LIST if up is _Z_UP else _vec3(up)


_Z_UP_LIST = [0.0, 0.0, 1.0]


def _raise_status(st: int, up=None, mass=None, g=None) -> None:
    """The ValueError of a kernel's status (hexatip_gym.kernel.fasm.ERR_*); ``up`` for ERR_UP."""
    if st == _k.ERR_UP:
        raise ValueError(f"up must be a finite nonzero vector, got {tuple(_vec3(up))}")
    if st == _k.ERR_LOAD:
        raise ValueError(f"total_mass and g must be finite and > 0, got {mass!r}, {g!r}")
    raise ValueError(_ERRORS[st])


# --------------------------------------------------------------------------------------------------
# Support polygon (eq. 9, ERRATA E2)
# --------------------------------------------------------------------------------------------------


def support_polygon(points: np.ndarray, up=_Z_UP, hull: bool = True) -> np.ndarray:
    """Indices into ``points`` of the support polygon's vertices, counterclockwise seen from +``up``.

    ``hull=True`` (default, ERRATA E2): convex hull of the points projected on the plane ⟂ up; interior
    and collinear points are dropped. ``hull=False``: the paper's literal eq. (9) polygon — every
    (distinct) point, ordered by angle around the centroid; inner feet then give reflex vertices.
    If all points are collinear (always for k == 2) both modes return the two extreme points (2 edges).
    Raises ValueError for fewer than two distinct points.
    """
    P = _points(points)
    order = np.empty(2 * P.shape[0], np.intp)
    m = _order(P, up, hull, order)
    return order[:m].copy()


def _support_polygon(pts: list, up, hull: bool) -> list[int]:
    """:func:`support_polygon` of a list of [x, y, z] (k >= 1), as a list of ints."""
    P = np.array(pts, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"points must be (k, 3), got shape {P.shape}")
    order = np.empty(2 * P.shape[0] + 2, np.intp)
    return order[:_order(P, up, hull, order)].tolist()


def _order(P: np.ndarray, up, hull: bool, order: np.ndarray) -> int:
    """The support polygon of P into ``order[:m]``; returns m."""
    ux, uy, uz = _up(up)
    # the hull of the FASM kernel (its edge angles, for no load, are dropped)
    st, m, _ = _k.fasm_points(P, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ux, uy, uz, order,
                              np.empty(P.shape[0]))
    if st:
        _raise_status(st, up)
    if not hull and m >= 3:
        lit = _literal_polygon(P, ux, uy, uz)
        m = len(lit)
        order[:m] = lit
    return m


def _literal_polygon(P: np.ndarray, ux: float, uy: float, uz: float) -> np.ndarray:
    """The paper's literal eq. (9) polygon: all distinct points sorted by angle about their centroid.

    Cold path (a comparison option), in numpy; the projection as one matmul, as in numerics 1 (the sort
    by arctan2 can depend on the sign of a zero coordinate)."""
    _, ident, *b = _k.plane_basis(ux, uy, uz)
    xy = (P @ (np.eye(3) if ident else np.array(b).reshape(3, 3)))[:, :2]
    scale = float(np.ptp(xy, axis=0).max())
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
    dup = np.triu(d2 <= (1e-9 * scale) ** 2, k=1).any(axis=0)  # j duplicates some i < j
    keep = np.flatnonzero(~dup)
    c = xy[keep].mean(axis=0)
    ang = np.arctan2(xy[keep, 1] - c[1], xy[keep, 0] - c[0])
    return keep[np.argsort(ang, kind="stable")]


# --------------------------------------------------------------------------------------------------
# Edge angles (eqs. 5–8, ERRATA E1)
# --------------------------------------------------------------------------------------------------


def edge_angles(vertices: np.ndarray, cog, net_force, net_moment) -> np.ndarray:
    """FASM angle (degrees) of each edge V_i → V_{i+1} (cyclic) of an already ordered polygon.

    ``vertices`` must be counterclockwise seen from "up" (e.g. ``points[support_polygon(points)]``);
    a clockwise polygon flips every sign (ERRATA E1). ``net_force``/``net_moment`` are f_r, n_r of
    eq. (4) (moment about ``cog``). Positive = stable, 0 = critical, negative = tipping.
    A zero-length edge gives NaN.
    """
    V = _points(vertices, "vertices")
    out = np.empty(V.shape[0])
    _k.edge_angles(V, *_vec3(cog), *_vec3(net_force), *_vec3(net_moment), out)
    return out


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


_new_result = object.__new__


def fasm(points, cog, net_force, net_moment, up=_Z_UP, hull: bool = True) -> FasmResult:
    """Force-Angle Stability Measure, eqs. (4)–(9) with ERRATA E1 (sign, normalised f*) and E2 (hull).

    points (k×3, k ≥ 2), cog (3), net_force f_r and net_moment n_r (about cog) per eq. (4)
    (see :func:`net_wrench_from_contacts`), up (3) for polygon ordering only. ``hull=False`` uses the
    paper's literal all-feet polygon (every foot a vertex).
    """
    P = _points(points)
    k = P.shape[0]
    gx, gy, gz = _vec3(cog)
    fx, fy, fz = _vec3(net_force)
    nx, ny, nz = _vec3(net_moment)
    order = np.empty(2 * k, np.intp)
    edges = np.empty(k)
    if hull is True:
        ux, uy, uz = _up(up)
        st, m, e = _k.fasm_points(P, gx, gy, gz, fx, fy, fz, nx, ny, nz, ux, uy, uz, order, edges)
        if st:
            _raise_status(st, up)
    else:
        m = _order(P, up, hull, order)
        e = _k.edge_loop(P, order, m, gx, gy, gz, fx, fy, fz, nx, ny, nz, edges)
    key = tuple(order.tolist()[:m])
    order_arr = _ORDERS.get(key)
    if order_arr is None:
        order_arr = _order_array(key)
    if m < k:
        edges = edges[:m]
    edges.flags.writeable = False
    # FasmResult(...) without the frozen dataclass's per-field object.__setattr__ calls (same object)
    res = _new_result(FasmResult)
    d = res.__dict__
    d["margin_deg"] = float(edges[e])
    d["edges_deg"] = edges
    d["order"] = order_arr
    d["min_edge"] = (key[e], key[e + 1] if e + 1 < m else key[0])
    return res


def static_margin(support_points, cog, total_mass: float, g: float = _G, up=_Z_UP, down=(0.0, 0.0, -1.0),
                  hull: bool = True) -> FasmResult:
    """Static margin: eqs. (3)–(9) with the load of a robot at rest, f_r = m g along ``down`` and n_r = 0.

    Beside the contact FASM (:func:`fasm` on the measured contact wrench, which cannot go negative
    while the feet push on coplanar ground: the contact forces' resultant always passes through their
    own polygon), this one asks where the true CoG is over the true support: > 0 the weight's line of
    action lies inside the support polygon (the angle by which gravity could tilt before it reaches
    each edge), 0 on an edge, < 0 beyond it — past the static tipping limit.  It equals the contact
    FASM whenever the net contact wrench is the weight alone (at rest).

    support_points (k×3, k ≥ 2): the contact points (their convex hull along ``up`` is the polygon,
    ERRATA E2; ``hull=False``: every point a vertex); cog (3): the true centre of gravity of the whole
    robot (legs and payload included); total_mass (kg, payload included) and g (m/s²) set the load's
    size only — FASM does not depend on it; ``down`` (3): gravity's direction in the frame of the
    points (world: −z); ``up`` orders the polygon only (the ground normal is the better choice on a
    steep plate).  Returns the :class:`FasmResult` (``margin_deg``, per-edge angles, tipping axis).
    """
    m, gg = float(total_mass), float(g)
    if not (0.0 < m < _INF and 0.0 < gg < _INF):
        _raise_status(_k.ERR_LOAD, mass=total_mass, g=g)
    dx, dy, dz = _vec3(down)
    nd = _sqrt(dx * dx + dy * dy + dz * dz)
    if not 0.0 < nd < _INF:
        raise ValueError(f"down must be a finite nonzero vector, got {down!r}")
    w = m * gg / nd
    return fasm(support_points, cog, (w * dx, w * dy, w * dz), (0.0, 0.0, 0.0), up=up, hull=hull)


_ORDERS: dict[tuple, np.ndarray] = {}  # read-only order arrays, shared between results (few distinct)


def _order_array(key: tuple) -> np.ndarray:
    """A read-only intp array of ``key``, cached. It is a view of a read-only base, so that its
    ``writeable`` flag cannot be set back to True (which would let one caller change another's result).
    """
    if len(_ORDERS) >= 4096:
        _ORDERS.clear()
    base = np.array(key, dtype=np.intp)
    base.setflags(write=False)
    arr = _ORDERS[key] = base.view()
    return arr


# --------------------------------------------------------------------------------------------------
# Helpers: eq. (4) and effective support legs (§2.2)
# --------------------------------------------------------------------------------------------------


def net_wrench_from_contacts(points, forces, cog) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (4): f_r = -Σ f_sup,i and n_r = -Σ (P_i - G) × f_sup,i (about the CoG).

    ``forces`` (k×3) are the ground reaction forces acting on the robot at ``points`` (k×3).
    For a body in (quasi-)static or D'Alembert equilibrium (eq. 3) this equals the gravity + external +
    inertial wrench, i.e. the load the contacts must resist. Returns two views of one new (6,) array.
    """
    P = _array(points)
    F = _array(forces)
    if P.shape != F.shape or P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"points and forces must both be (k, 3), got {P.shape} and {F.shape}")
    P = _points(P, k_min=0)
    F = _points(F, k_min=0)
    out = np.empty(6)
    _k.net_wrench(P, F, *_vec3(cog), out)
    return out[:3], out[3:]


def effective_support_legs(forces, up, labels) -> tuple:
    """§2.2: the two "effective support legs" — the contacts with the largest normal force f_sup·û.

    Returns their two labels, largest first (ties keep input order, NaN last). ``forces`` (k×3, k ≥ 2)
    are the ground reaction forces on the feet, ``labels`` one per row.
    """
    F = _array(forces)
    labels = list(labels)
    if F.ndim != 2 or F.shape[1] != 3 or F.shape[0] < 2 or len(labels) != F.shape[0]:
        raise ValueError(f"need (k, 3) forces with k >= 2 and k labels, got {F.shape} and {len(labels)}")
    F = _points(F)
    ux, uy, uz = _vec3(up)
    nu = _sqrt(ux * ux + uy * uy + uz * uz)
    if nu == 0.0:  # what numpy's u / |u| gives (0/0 = NaN, ±x/0 = ±inf), without its warning
        ux, uy, uz = (math.copysign(_INF, c) if c else math.nan for c in (ux, uy, uz))
    else:
        ux, uy, uz = ux / nu, uy / nu, uz / nu
    b, s = _k.top_two(F, ux, uy, uz)
    return labels[b], labels[s]
