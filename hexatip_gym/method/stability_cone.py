"""Stability-cone constraint of the foot-force QP — Zhang et al. 2024 §4.3, eqs. (19)–(24), Fig. 4.

The paper keeps the FASM net force (eq. 7) of every support-polygon edge inside a "stability constraint
cone" with its apex at the CoG and a circle around the support-polygon centroid as its base, and
linearises the cone by an inscribed pyramid so that it becomes rows ``G x ≤ h`` of the foot-force QP
(:class:`hexatip_gym.method.force_qp.ForceQP`, ``x = [f_1; …; f_k]``, the ground reaction forces ON the feet,
body frame, N). This module builds those rows in a physically consistent form. Every vector is in the
body frame; ``points`` (k, 3) are the stance feet P_j, ``cog`` (3,) is P_G, r_j = P_j − P_G.

1. FASM net force as a linear map of x (eqs. 19–20, ERRATA E5)
-------------------------------------------------------------
For edge i (V_i → V_{i+1}, counterclockwise, of the convex support polygon of the feet projected along
body z, :func:`hexatip_gym.method.fasm.support_polygon`), with â_i, l_i, b̂_i = â_i × l̂_i exactly as in
:mod:`hexatip_gym.method.fasm` (3-D feet, no projection), eq. (7) with f_r = −Σ f_j and n_r = −Σ r_j × f_j is

    f*_i = −V_i x,   V_i = (E − â_i â_iᵀ)[E … E] + (1/‖l_i‖) [l̂_i]× (â_i â_iᵀ) [T_1 … T_k],
    T_j = skew(P_j − P_G)                                                           (ERRATA E5)

(the printed eq. 19 lacks the ``[l̂]×`` of the equivalent couple of eq. 6 and has x_G for z_G in T).
Every stance foot contributes, polygon vertex or not. f*_i ⟂ â_i always (both terms of eq. 7 are).
Since [l̂]× â = −b̂, f*_i depends on x only through the contact wrench (F, M) = A x of eq. (17)
(F = Σ f_j, M = Σ r_j × f_j): f*_i = −(E − ââᵀ) F + b̂ (â·M)/‖l‖, so V_i = [E − ââᵀ | −b̂âᵀ/‖l‖] A
(:func:`fasm_net_force_matrix`), and every row below is (a row on the 6-D wrench) × A — one matmul.

2. The cone (eqs. 21–22)
------------------------
* Support plane ("ground"): the least-squares plane z = a x + b y + c through the feet (the paper's
  fitted terrain, §4.2), or the plane through the feet's mean with a given ``plane_normal``; the normal n
  is oriented with n·z > 0. The polygon vertices are projected onto it ALONG BODY z (P'_i), which keeps
  the polygon convex and counterclockwise.
* G_s: area centroid of the projected polygon (triangle fan). d_min: the smallest distance from G_s to
  the polygon's edge lines, in the plane (eq. 21, whose printed form is garbled: it is the norm of
  (E − êêᵀ)(P'_i − G_s) per edge). Radius ρ = λ d_min, λ > 0 (finite; ValueError otherwise).
* ĝx, ĝy: body x and y projected on the plane and normalised. LABELLING: T1 = G_s + ρĝx (front),
  T2 = G_s + ρĝy (left), T3 = G_s − ρĝx (rear), T4 = G_s − ρĝy (right) — counterclockwise seen from
  above. α_j = ∠(G_s − P_G, T_j − P_G), eq. (22). ĉ = unit(G_s − P_G) is the cone axis.
  (The paper intersects the circle with the planes through P_G G_s that contain body x, resp. y; here
  the circle is cut by the lines through G_s along ĝx, ĝy. For a CoG right above G_s on level ground
  both readings coincide.)
* Requires a polygon with area (≥ 3 non-collinear vertices) and the CoG strictly above the support
  plane, off every edge line; otherwise :class:`DegenerateConeError` (a ValueError; see
  :func:`solve_with_cone` for the per-tick handling). Misuse (λ ≤ 0 or non-finite, bad shapes or
  ``form``) raises a plain ValueError.

3. Sign convention (eq. 24)
--------------------------
The destabilising net force f_r = −Σ f_sup (gravity + inertia + external) points DOWN from the CoG into
the support area; so does f*_i. The cone is the set of directions from P_G into the base disk, i.e.
around ĉ. The constraint is therefore "w in the pyramid around ĉ" with w = f*_i = −V_i x (or w = f_r).
In the paper's primed cone frame (z' = −ĉ, i.e. up; "f*' ≤ 0" and eq. 23) the S_M columns
s_j = (±1, 0, tan α_j/√2), (0, ±1, tan α_j/√2) give exactly the inscribed square pyramid as
``s_jᵀ f*' ≤ 0``, i.e. ``S_Mᵀ R (−V_i x) ≤ 0`` ⇔ ``S_Mᵀ R V_i x ≥ 0`` (R: body → cone frame). The printed
``S_Mᵀ V_i x ≤ 0`` flips the sign (it drops the minus of eq. 20) and omits R: it puts V_i x = −f*_i in
the downward pyramid, i.e. f*_i in the mirror-image pyramid pointing UP, away from the ground. The ideal
force along the axis (standing still over G_s) violates every printed row, and under gravity only
x ≈ 0 satisfies them (tests/test_stability_cone.py::test_printed_eq24_sign_rejects_the_axis).

4. Linearisation: the inscribed pyramid
---------------------------------------
A pyramid is given by 4 generators g_q (cyclic); its facet q is the plane through the apex spanned by
g_q, g_{q+1}, with unit normal N_q = ±unit(g_q × g_{q+1}) oriented so that N_q·ĉ < 0. The rows are
N_q·w ≤ 0 (h = 0; the value of a row is the force, in N, by which w lies outside the facet), and the
feasible set is exactly cone(g_1..g_4) (the generators lie in an open half-space, so it is pointed and
w·ĉ ≥ 0 is implied). Two choices of generators (``form``):

* ``"facet"`` (default, INSCRIBED for every geometry): g_j = T_j − P_G, the paper's own four points
  T1..T4, which lie on the cone. The base disk is convex, so every positive combination of the g_j
  stays inside the (in general oblique) circular cone. For a right cone (P_G above G_s, level ground)
  the rows read |w·ê_x| + |w·ê_y| ≤ tan α·(w·ĉ): a diamond with its corners at T1..T4.
* ``"square"``: the paper's S_M pyramid, sign-corrected: in the cone frame ĉ, ê_x = ĝx made ⟂ ĉ,
  ê_y = ĝy made ⟂ ĉ and ê_x (Gram-Schmidt; so +ê_x is T1's side, +ê_y T2's), the corners
  ĉ + (±tan α_{1|3}/√2) ê_x + (±tan α_{2|4}/√2) ê_y, i.e. the 4 rows
  ±w·ê_x ≤ tan α_{1|3}/√2·(w·ĉ), ±w·ê_y ≤ tan α_{2|4}/√2·(w·ĉ). Inscribed for a right circular cone
  (all α_j equal, corners at radius tan α); for an oblique cone the corners need not lie inside (not
  guaranteed — a test shows a counterexample).

Both have the same area in the right-cone case (2 tan²α); the 4 rows are the paper's count.

5. Rows (:func:`cone_rows`)
--------------------------
* ``per_edge=True`` (the paper's eq. 24): 4 rows per polygon edge on f*_i = −V_i x, rows
  −N_qᵀ V_i (edge-major, edges in polygon order; facets T1T2, T2T3, T3T4, T4T1 for "facet").
* ``per_edge=False`` (simpler): 4 rows on the total resultant f_r = −Σ_j f_j, rows −[N_qᵀ … N_qᵀ].

CAVEAT of the per-edge form: f*_i ⟂ â_i, so it can only lie in the section of the pyramid by the plane
w·â_i = 0. If the CoG is offset from G_s along an edge by more than (roughly) the cone's width there,
that section is {0} and the rows PIN f*_i = 0 (``ConeGeometry.degenerate_edges``). On the hexapod's
tripod (legs 1, 3, 5: CoG 0.63 m off the triangle's centroid) two edges are degenerate for λ ≲ 0.5.
CAVEAT of both forms: the rows are homogeneous (h = 0), so x = 0 always satisfies them; with
``fz_min_frac = 0`` (the controller's setting) an unsatisfiable cone gives a "solved" QP that unloads
the feet rather than an infeasibility — :func:`solve_with_cone` checks the carried load for that.

6. What the constraint buys: the implied FASM margin (:func:`implied_margin_deg`)
--------------------------------------------------------------------------------
FASM's edge angle (eq. 8, ERRATA E1) of a vector w is θ_i(w) = atan2(w·b̂_i, w·l̂_i) — the angle, about the
edge direction â_i, of w's projection on the plane ⟂ â_i, measured from l̂_i (CoG → edge, θ = 0 is
critical) toward b̂_i (back under the body). The projection of the pyramid cone(g_q) on that plane is the
2-D cone of the projected generators; provided it does not wrap past ±180° (always so when the g_q
point into the polygon, e.g. λ < 1), θ_i over the pyramid takes exactly the values between the smallest
and the largest θ_i(g_q). Hence

* ``per_edge=False``: f_r in the pyramid ⇒ θ_i(f_r) ≥ β_i = min_q θ_i(g_q): the FASM angle the robot
  would have WITHOUT its net moment (fasm with n_r = 0) is ≥ min_i β_i. The moment is not constrained
  (it is only tracked in the objective), so the full FASM has no guarantee from this form.
* ``per_edge=True``: f*_i in the pyramid and f*_i ⟂ â_i ⇒ f*_i in the section, whose extreme rays are
  the points where the plane w·â_i = 0 cuts the facets: β_i = min over those rays of θ_i (≥ the bound
  above). Then S_FASM = min_i θ_i(f*_i) ≥ min_i β_i. A degenerate section gives β_i = −180° (f*_i is
  pinned to 0 and its direction is rounding noise; FASM itself calls ‖f*‖ ≈ 0 critical, 0°).
* ``shape="cone"``: the same bound for the circular cone itself (min over its generators, in closed
  form: the tangent planes through the edge direction; force-only meaning), ≤ the pyramid's bound since
  the pyramid is inside.

If a bound wraps (projected generators spanning > 180°), β_i = −180° (no information).

Timing (``cone_rows``). Form "facet" runs the compiled port of this module's geometry
(hexatip_gym.kernel.stance_cone: the same float arithmetic in the same order, W A summed sequentially):
4–7 µs per call for k = 3..6, either form of rows, against 54–74 µs for the Python geometry below (and
16–20 µs for fasm() in the same run; 2-core VM shared with other jobs, load ≈ 2.5, numerics 2). The
Python geometry (plane fit, centroid, d_min, T_j, facets, edge data: ≤ 6 edges and 4 facets: plain
float arithmetic, as in fasm.py; the rows one (4m × 6) @ (6 × 3k) matmul) remains for
:func:`cone_geometry`, form "square" and the cases the kernel leaves to it (see :func:`cone_rows`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexatip_gym.kernel import stance_cone as _kernel
from hexatip_gym.method.fasm import _Z_UP as _FASM_UP, _support_polygon

__all__ = [
    "ConeGeometry",
    "DegenerateConeError",
    "CONE_STATUSES",
    "cone_geometry",
    "cone_rows",
    "fasm_net_force_matrix",
    "implied_margin_deg",
    "solve_with_cone",
]


class DegenerateConeError(ValueError):
    """The stability cone is undefined for this stance (no polygon area, CoG not above the support
    plane or on an edge line, non-finite geometry). A ValueError; :func:`solve_with_cone` catches it."""


#: cone_status values of :func:`solve_with_cone`.
CONE_STATUSES = ("active", "infeasible-dropped", "collapsed-dropped", "degenerate-dropped")

_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_sqrt = math.sqrt
_ndarray = np.ndarray


@dataclass(frozen=True)
class ConeGeometry:
    """Everything :func:`cone_rows` builds (body frame, m / rad). Edge arrays are in polygon order.

    order:     (m,) polygon vertex indices into ``points`` (CCW seen from +z, fasm.support_polygon).
    normal:    (3,) unit support-plane normal (n·z > 0).
    projected: (m, 3) polygon vertices projected on the plane along body z (P'_i).
    centroid:  (3,) G_s, area centroid of the projected polygon.
    d_min:     distance from G_s to the nearest polygon edge line (eq. 21), m.
    radius:    λ d_min, m.
    axis:      (3,) ĉ = unit(G_s − P_G).
    gx, gy:    (3,) body x, y projected on the plane, normalised.
    T:         (4, 3) T1..T4 = G_s + ρ(ĝx, ĝy, −ĝx, −ĝy) (front, left, rear, right).
    alpha:     (4,) α_j = ∠(G_s − P_G, T_j − P_G), rad (eq. 22).
    generators:(4, 3) the pyramid's generators (form "facet": T_j − P_G; "square": the S_M corners).
    facets:    (4, 3) unit facet normals N_q (N_q·ĉ < 0); the pyramid is {w : N w ≤ 0}.
    a_hat, l, l_norm, b_hat: (m, 3), (m, 3), (m,), (m, 3): FASM edge data of the 3-D feet (fasm.py).
    r:         (k, 3) P_j − P_G of all feet.
    cog:       (3,) P_G, the apex.
    form:      "facet" | "square".
    """

    order: np.ndarray
    normal: np.ndarray
    projected: np.ndarray
    centroid: np.ndarray
    d_min: float
    radius: float
    axis: np.ndarray
    gx: np.ndarray
    gy: np.ndarray
    T: np.ndarray
    alpha: np.ndarray
    generators: np.ndarray
    facets: np.ndarray
    a_hat: np.ndarray
    l: np.ndarray
    l_norm: np.ndarray
    b_hat: np.ndarray
    r: np.ndarray
    cog: np.ndarray
    form: str

    @property
    def degenerate_edges(self) -> np.ndarray:
        """Edge indices (polygon order) whose section {w in pyramid, w·â_i = 0} is only {0}: the
        per-edge rows pin f*_i = 0 there (see the module docstring, section 5)."""
        return np.flatnonzero(~_section(self)[1].any(axis=1))


def _check_lam(lam) -> float:
    if isinstance(lam, bool):
        raise ValueError(f"lam must be a positive finite number, got {lam!r}")
    try:
        lam = float(lam)
    except (TypeError, ValueError):
        raise ValueError(f"lam must be a positive finite number, got {lam!r}") from None
    if not 0.0 < lam < math.inf:
        raise ValueError(f"lam must be a positive finite number (λ > 0), got {lam!r}")
    return lam


def _unit3(x: float, y: float, z: float) -> tuple[float, float, float]:
    s = _sqrt(x * x + y * y + z * z)
    return x / s, y / s, z / s


def _plane(pts: list, plane_normal) -> tuple[tuple, tuple]:
    """(point on the plane, unit normal with n_z > 0) as float triples."""
    ox = oy = oz = 0.0
    for x, y, z in pts:
        ox += x
        oy += y
        oz += z
    k = len(pts)
    ox /= k
    oy /= k
    oz /= k
    if plane_normal is None:
        # least squares z = a x + b y + c through the feet (the paper's fitted terrain, §4.2)
        sxx = sxy = syy = sxz = syz = 0.0
        for x, y, z in pts:
            dx, dy, dz = x - ox, y - oy, z - oz
            sxx += dx * dx
            sxy += dx * dy
            syy += dy * dy
            sxz += dx * dz
            syz += dy * dz
        det = sxx * syy - sxy * sxy
        if not det > 1e-12 * (sxx + syy) ** 2:
            raise DegenerateConeError("support plane: the feet are collinear (seen along body z)")
        a = (syy * sxz - sxy * syz) / det
        b = (sxx * syz - sxy * sxz) / det
        return (ox, oy, oz), _unit3(-a, -b, 1.0)
    n = np.asarray(plane_normal, dtype=float).reshape(3).tolist()
    nn = _sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    if not 0.0 < nn < math.inf:
        raise ValueError(f"plane_normal must be a finite nonzero vector, got {plane_normal!r}")
    sg = 1.0 / nn if n[2] >= 0.0 else -1.0 / nn
    n = (n[0] * sg, n[1] * sg, n[2] * sg)
    if n[2] < 1e-6:
        raise ValueError("plane_normal must not lie in the body x-y plane (n·z ≈ 0)")
    return (ox, oy, oz), n


def _core(points, cog, lam, plane_normal, form, need_alpha=True):
    """The geometry of cone_geometry as Python floats (the hot path of cone_rows).

    Plain float arithmetic over the ≤ 6 polygon vertices / edges and the 4 generators: at this size one
    numpy call (0.5–20 µs, np.cross ≈ 20 µs) costs more than the arithmetic it would vectorise (the
    reason fasm.py does the same). The rows themselves are built vectorised (see cone_rows).
    """
    lam = _check_lam(lam)
    if form not in ("facet", "square"):
        raise ValueError(f"form must be 'facet' or 'square', got {form!r}")
    pts, g, order = _support(points, cog)
    V = [pts[i] for i in order]
    n, Q, Gs, d_min = _base_disk(pts, V, plane_normal)
    rho = lam * d_min
    ch, ugx, ugy, T, alpha, gens = _generators(Gs, g, n, rho, form, need_alpha)
    N = _facet_normals(gens, ch)
    A, L, LN, B = _edge_data(V, g)
    return (order, n, Q, Gs, d_min, rho, ch, ugx, ugy, T, alpha, gens, N, A, L, LN, B, pts, g, form)


def _support(points, cog) -> tuple[list, list, list]:
    """(feet, CoG, support-polygon order) as Python floats / ints; DegenerateConeError without area."""
    P = points if type(points) is _ndarray and points.dtype.char == "d" else np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 1:
        raise ValueError(f"points must be (k, 3) with k >= 1, got shape {P.shape}")
    if P.shape[0] < 3:
        raise DegenerateConeError(f"{P.shape[0]} stance feet: no support area, the cone is undefined")
    pts = P.tolist()
    g = np.asarray(cog, dtype=float).reshape(3).tolist()
    tot = g[0] + g[1] + g[2]
    for p in pts:
        tot += p[0] + p[1] + p[2]
    if not math.isfinite(tot) and not (all(map(math.isfinite, g))
                                       and all(math.isfinite(c) for p in pts for c in p)):
        raise DegenerateConeError("points and cog must be finite")
    try:
        order = _support_polygon(pts, _FASM_UP, True)   # fasm.support_polygon(P).tolist(), on pts above
    except ValueError as e:  # fewer than two distinct feet seen along z
        raise DegenerateConeError(str(e)) from None
    if len(order) < 3:
        raise DegenerateConeError("support polygon has no area (collinear feet): the cone is undefined")
    return pts, g, order


def _base_disk(pts: list, V: list, plane_normal) -> tuple:
    """Eq. (21): support-plane normal n, polygon V projected on the plane along body z (P'_i), its
    area centroid G_s and the distance d_min from G_s to the nearest edge line."""
    (ox, oy, oz), (nx, ny, nz) = _plane(pts, plane_normal)
    m = len(V)
    # vertices projected on the plane along body z: (V + t z − o)·n = 0
    Q = [(x, y, z - ((x - ox) * nx + (y - oy) * ny + (z - oz) * nz) / nz) for x, y, z in V]
    # area centroid G_s: triangle fan from Q0, signed areas along n
    q0x, q0y, q0z = Q[0]
    atot = cx = cy = cz = 0.0
    for i in range(1, m - 1):
        ax, ay, az = Q[i][0] - q0x, Q[i][1] - q0y, Q[i][2] - q0z
        bx, by, bz = Q[i + 1][0] - q0x, Q[i + 1][1] - q0y, Q[i + 1][2] - q0z
        ar = (ay * bz - az * by) * nx + (az * bx - ax * bz) * ny + (ax * by - ay * bx) * nz
        atot += ar
        cx += ar * (ax + bx)
        cy += ar * (ay + by)
        cz += ar * (az + bz)
    scale2 = max((q[0] - q0x) ** 2 + (q[1] - q0y) ** 2 + (q[2] - q0z) ** 2 for q in Q)
    if not atot > 1e-12 * scale2:
        raise DegenerateConeError("support polygon has no area: the stability cone is undefined")
    Gs = (q0x + cx / (3.0 * atot), q0y + cy / (3.0 * atot), q0z + cz / (3.0 * atot))
    # d_min (eq. 21): distance from G_s to each edge line, in the plane
    d_min = math.inf
    for i in range(m):
        (px, py, pz), (qx, qy, qz) = Q[i], Q[i + 1 if i + 1 < m else 0]
        ex, ey, ez = qx - px, qy - py, qz - pz
        wx, wy, wz = Gs[0] - px, Gs[1] - py, Gs[2] - pz
        d = abs((ey * wz - ez * wy) * nx + (ez * wx - ex * wz) * ny + (ex * wy - ey * wx) * nz)
        d /= _sqrt(ex * ex + ey * ey + ez * ez)
        if d < d_min:
            d_min = d
    return (nx, ny, nz), Q, Gs, d_min


def _generators(Gs, g, n, rho, form, need_alpha) -> tuple:
    """Cone axis ĉ, ĝx, ĝy, T1..T4 and α_j (eq. 22), and the pyramid's 4 generators (``form``)."""
    gx_, gy_, gz_ = g
    nx, ny, nz = n
    c0 = (Gs[0] - gx_, Gs[1] - gy_, Gs[2] - gz_)
    c0n = _sqrt(c0[0] ** 2 + c0[1] ** 2 + c0[2] ** 2)
    if not -(c0[0] * nx + c0[1] * ny + c0[2] * nz) > 1e-9 * max(1.0, c0n):
        raise DegenerateConeError("the CoG must lie strictly above the support plane")
    ch = (c0[0] / c0n, c0[1] / c0n, c0[2] / c0n)
    ugx = _unit3(1.0 - nx * nx, -nx * ny, -nx * nz)  # body x projected on the plane
    ugy = _unit3(-ny * nx, 1.0 - ny * ny, -ny * nz)  # body y projected on the plane
    dirs = (ugx, ugy, (-ugx[0], -ugx[1], -ugx[2]), (-ugy[0], -ugy[1], -ugy[2]))
    T = [(Gs[0] + rho * u[0], Gs[1] + rho * u[1], Gs[2] + rho * u[2]) for u in dirs]  # T1..T4
    t = [(x - gx_, y - gy_, z - gz_) for x, y, z in T]
    alpha = []
    for x, y, z in (t if need_alpha or form != "facet" else ()):
        cr = _sqrt((ch[1] * z - ch[2] * y) ** 2 + (ch[2] * x - ch[0] * z) ** 2 + (ch[0] * y - ch[1] * x) ** 2)
        alpha.append(math.atan2(cr, ch[0] * x + ch[1] * y + ch[2] * z))
    if form == "facet":
        return ch, ugx, ugy, T, alpha, t
    # the paper's S_M square in the cone frame (ĉ, ê_x, ê_y)
    d = ugx[0] * ch[0] + ugx[1] * ch[1] + ugx[2] * ch[2]
    ex = _unit3(ugx[0] - d * ch[0], ugx[1] - d * ch[1], ugx[2] - d * ch[2])
    d1 = ugy[0] * ch[0] + ugy[1] * ch[1] + ugy[2] * ch[2]
    d2 = ugy[0] * ex[0] + ugy[1] * ex[1] + ugy[2] * ex[2]
    ey = _unit3(ugy[0] - d1 * ch[0] - d2 * ex[0], ugy[1] - d1 * ch[1] - d2 * ex[1],
                ugy[2] - d1 * ch[2] - d2 * ex[2])  # Gram-Schmidt: ê_y ≈ +ĝy (left), T2's side
    ta = [math.tan(a) * _INV_SQRT2 for a in alpha]
    gens = []
    for sx, sy in ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)):
        u = sx * (ta[0] if sx > 0 else ta[2])
        v = sy * (ta[1] if sy > 0 else ta[3])
        gens.append((ch[0] + u * ex[0] + v * ey[0], ch[1] + u * ex[1] + v * ey[1],
                     ch[2] + u * ex[2] + v * ey[2]))
    return ch, ugx, ugy, T, alpha, gens


def _facet_normals(gens, ch) -> list:
    """Unit facet normals N_q ∝ g_q × g_{q+1}, oriented so that N_q·ĉ < 0 (the pyramid is N w ≤ 0)."""
    N = []
    for q in range(4):
        (ax, ay, az), (bx, by, bz) = gens[q], gens[(q + 1) % 4]
        fx, fy, fz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        s = _sqrt(fx * fx + fy * fy + fz * fz)
        if fx * ch[0] + fy * ch[1] + fz * ch[2] > 0.0:
            s = -s
        N.append((fx / s, fy / s, fz / s))
    return N


def _edge_data(V, g) -> tuple[list, list, list, list]:
    """FASM edge data of the 3-D feet (fasm.py, eqs. 5–6) per polygon edge: â, l, ‖l‖, b̂ = â × l̂."""
    gx_, gy_, gz_ = g
    m = len(V)
    A, L, LN, B = [], [], [], []
    for i in range(m):
        (px, py, pz), (qx, qy, qz) = V[i], V[i + 1 if i + 1 < m else 0]
        ax, ay, az = _unit3(qx - px, qy - py, qz - pz)
        qx, qy, qz = qx - gx_, qy - gy_, qz - gz_
        s = qx * ax + qy * ay + qz * az
        lx, ly, lz = qx - s * ax, qy - s * ay, qz - s * az
        ln = _sqrt(lx * lx + ly * ly + lz * lz)
        if not ln > 1e-9 * _sqrt(qx * qx + qy * qy + qz * qz):
            raise DegenerateConeError("the CoG lies on a support-polygon edge line (‖l_i‖ = 0)")
        ux, uy, uz = lx / ln, ly / ln, lz / ln
        A.append((ax, ay, az))
        L.append((lx, ly, lz))
        LN.append(ln)
        B.append((ay * uz - az * uy, az * ux - ax * uz, ax * uy - ay * ux))
    return A, L, LN, B


def cone_geometry(points, cog, lam, plane_normal=None, form: str = "facet") -> ConeGeometry:
    """The stability cone of eqs. (21)–(22) and its inscribed pyramid (module docstring, 2–4).

    Raises ValueError for λ ≤ 0 or non-finite, non-finite input, a support polygon without area
    (fewer than 3 non-collinear feet seen along body z), a CoG not strictly above the support plane,
    or the CoG on an edge line (‖l_i‖ = 0).
    """
    (order, n, Q, Gs, d_min, rho, ch, ugx, ugy, T, alpha, gens, N, A, L, LN, B, pts, g,
     form) = _core(points, cog, lam, plane_normal, form)
    arr = np.array
    G = arr(g)
    return ConeGeometry(arr(order, dtype=np.intp), arr(n), arr(Q), arr(Gs), d_min, rho, arr(ch),
                        arr(ugx), arr(ugy), arr(T), arr(alpha), arr(gens), arr(N), arr(A), arr(L),
                        arr(LN), arr(B), arr(pts) - G, G, form)


def _wrench_matrix(pts: list, g: list) -> np.ndarray:
    """eq. (17)'s A (6, 3k) = [[E … E], [[r_1]× … [r_k]×]], r_j = P_j − P_G (ERRATA E5): A x = (F, M),
    the contact force Σ f_j and moment Σ r_j × f_j about the CoG."""
    gx, gy, gz = g
    r0, r1, r2, r3, r4, r5 = [], [], [], [], [], []
    for x, y, z in pts:
        rx, ry, rz = x - gx, y - gy, z - gz
        r0 += (1.0, 0.0, 0.0)
        r1 += (0.0, 1.0, 0.0)
        r2 += (0.0, 0.0, 1.0)
        r3 += (0.0, -rz, ry)
        r4 += (rz, 0.0, -rx)
        r5 += (-ry, rx, 0.0)
    return np.array((r0, r1, r2, r3, r4, r5))


def fasm_net_force_matrix(geom: ConeGeometry) -> np.ndarray:
    """V (m, 3, 3k): f*_i = −V[i] @ x for every polygon edge i (eqs. 19–20 with ERRATA E5).

    V_i = [(E − â âᵀ) | −b̂ âᵀ/‖l‖] A with A of eq. (17) (= (E−ââᵀ)[E…E] + (1/‖l‖)[l̂]×(ââᵀ)[T_1…T_k]).
    """
    a, b, ln = geom.a_hat, geom.b_hat, geom.l_norm
    m = a.shape[0]
    W = np.empty((m, 3, 6))
    W[:, :, :3] = np.eye(3)[None] - a[:, :, None] * a[:, None, :]
    W[:, :, 3:] = -(b / ln[:, None])[:, :, None] * a[:, None, :]
    A = _wrench_matrix((geom.r + geom.cog).tolist(), geom.cog.tolist())
    return W @ A


def cone_rows(points_body, cog, lam, per_edge: bool = True, plane_normal=None,
              form: str = "facet") -> tuple[np.ndarray, np.ndarray]:
    """Rows ``G x ≤ h`` for :meth:`ForceQP.solve` (x = [f_1; …; f_k], ground-on-foot forces, N).

    per_edge=True: 4 rows per support-polygon edge i, N_q·f*_i ≤ 0 with f*_i = −V_i x (eq. 24,
    sign-corrected; rows edge-major in polygon order, facets q = 0..3 within an edge).
    per_edge=False: 4 rows N_q·f_r ≤ 0 on the total resultant f_r = −Σ f_j.
    h = 0; N_q are unit facet normals, so a row's value is the force (N) by which w lies outside
    facet q. Columns follow the order of ``points_body`` (= ForceQP's feet). See the module docstring
    for the conventions and the timing.

    Per edge the row is a row on the contact wrench (F, M) = A x of eq. (17):
    N_q·f*_i = −N_q·(E − ââᵀ)F + (N_q·b̂/‖l‖)(â·M), so G = W A with W (4m, 6) — one matmul, no loop
    over the 3k columns.

    Form "facet" is computed by the compiled port of this geometry (hexatip_gym.kernel.stance_cone);
    the cases it leaves to Python (a degenerate cone, whose error names its reason; coincident feet
    on the hull or a line support; misuse) and form "square" run the code below.
    """
    if form == "facet":
        rows = _kernel_rows(points_body, cog, lam, per_edge, plane_normal)
        if rows is not None:
            return rows
    (order, n, Q, Gs, d_min, rho, ch, ugx, ugy, T, alpha, gens, N, A, L, LN, B, pts, g,
     form) = _core(points_body, cog, lam, plane_normal, form, need_alpha=False)
    k = len(pts)
    if not per_edge:
        rows = [[-c for c in nq] * k for nq in N]
        return np.array(rows), np.zeros(4)
    W = []
    for (ax, ay, az), (bx, by, bz), ln in zip(A, B, LN):
        for nx_, ny_, nz_ in N:
            s = nx_ * ax + ny_ * ay + nz_ * az
            c = (nx_ * bx + ny_ * by + nz_ * bz) / ln
            W.append((s * ax - nx_, s * ay - ny_, s * az - nz_, c * ax, c * ay, c * az))
    return np.array(W) @ _wrench_matrix(pts, g), np.zeros(4 * len(A))


def _kernel_rows(points_body, cog, lam, per_edge, plane_normal):
    """(G, h) from the kernel, or None where the Python geometry must decide (see cone_rows)."""
    P = np.ascontiguousarray(points_body, dtype=float)
    g = np.ascontiguousarray(cog, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3 or g.shape != (3,) or isinstance(lam, bool):
        return None
    try:
        lam = float(lam)
    except (TypeError, ValueError):
        return None
    pn = _NO_NORMAL if plane_normal is None else np.asarray(plane_normal, dtype=float)
    if pn.shape != (3,):
        return None
    pn = np.ascontiguousarray(pn)
    k = P.shape[0]
    G = np.empty((max(24, 4 * k), 3 * k))
    m = _kernel.cone_rows(P, np.arange(k), g, lam, bool(per_edge), plane_normal is not None, pn, G)
    return (G[:m], np.zeros(m)) if m > 0 else None


_NO_NORMAL = np.zeros(3)


def _bound_from_angles(th: np.ndarray, ok: np.ndarray | None = None) -> np.ndarray:
    """Per edge: the smallest angle of a pointed 2-D cone given by ray angles th (m, n) (rad); −π where
    the rays span more than π (the cone wraps past ±180°) or no ray is valid."""
    if ok is None:
        ok = np.ones(th.shape, dtype=bool)
    lo = np.where(ok, th, np.inf).min(axis=1)
    hi = np.where(ok, th, -np.inf).max(axis=1)
    good = ok.any(axis=1) & (hi - lo < math.pi)
    return np.where(good, lo, -math.pi)


def _section(geom: ConeGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Extreme rays of {w in pyramid, w·â_i = 0} per edge: rays (m, 4, 3) and valid (m, 4).
    Ray (i, q) is where the plane cuts facet q (between generators q and q+1), or generator q itself when
    it lies in the plane."""
    g = geom.generators
    gn = g / np.sqrt(np.sum(g * g, axis=1))[:, None]
    s = geom.a_hat @ gn.T  # (m, 4)
    s1 = np.roll(s, -1, axis=1)
    tol = 1e-12
    on = np.abs(s) <= tol
    cut = (s * s1 < 0.0) & ~on & ~(np.abs(s1) <= tol)
    rays = np.abs(s1)[:, :, None] * gn[None] + np.abs(s)[:, :, None] * np.roll(gn, -1, axis=0)[None]
    rays = np.where(on[:, :, None], gn[None], rays)
    valid = cut | on
    return rays, valid


def implied_margin_deg(points, cog, lam, per_edge: bool = True, shape: str = "pyramid",
                       plane_normal=None, form: str = "facet", per_edge_bounds: bool = False):
    """Lower bound (degrees) on the FASM margin that the cone rows imply (module docstring, section 6).

    per_edge=True (rows on f*_i): S_FASM(x) ≥ bound for every x satisfying the rows.
    per_edge=False (rows on f_r): the FORCE-ONLY margin fasm(points, cog, f_r, n_r=0) ≥ bound.
    shape="pyramid": the bound of the rows actually built (``form``); shape="cone": the bound of the
    circular cone itself (force-only, i.e. as per_edge=False; ≤ the pyramid's).
    Returns the margin bound (float), or with ``per_edge_bounds=True`` the (m,) per-edge bounds in
    polygon order (edge i runs order[i] → order[i+1]).
    """
    geom = cone_geometry(points, cog, lam, plane_normal, form)
    if shape == "pyramid":
        if per_edge:
            rays, valid = _section(geom)
            m = rays.shape[0]
            th = np.arctan2(np.einsum("mc,mqc->mq", geom.b_hat, rays),
                            np.einsum("mc,mqc->mq", geom.l / geom.l_norm[:, None], rays))
            beta = _bound_from_angles(th, valid)
            assert beta.shape == (m,)
        else:
            g = geom.generators
            lh = geom.l / geom.l_norm[:, None]
            pb, pl = geom.b_hat @ g.T, lh @ g.T  # (m, 4) projections on the plane ⟂ â_i
            ok = np.hypot(pb, pl) > 1e-12 * np.sqrt(np.sum(g * g, axis=1))[None, :]
            beta = _bound_from_angles(np.arctan2(pb, pl), ok)
    elif shape == "cone":
        beta = _cone_bound(geom)
    else:
        raise ValueError(f"shape must be 'pyramid' or 'cone', got {shape!r}")
    out = np.degrees(beta)
    return out if per_edge_bounds else float(out.min())


def _cone_bound(geom: ConeGeometry) -> np.ndarray:
    """min over the circular cone's generators of θ_i, per edge (rad), in closed form. Cold path.

    Projected on the plane ⟂ â_i, the generators are w(φ) = c + U cos φ + W sin φ (2-D, coordinates
    along l̂_i and b̂_i; c the axis G_s − P_G, U = ρĝx, W = ρ(n × ĝx)). θ = atan2(w_b, w_l) is stationary
    where w × w' = 0, i.e. (c×W) cos φ − (c×U) sin φ = −(U×W): the two tangents from the apex. If the
    apex's projection is inside the ellipse (|U×W| ≥ |(c×W, c×U)|) or the angular range wraps past ±180°,
    the bound is −π (no information).
    """
    lh = geom.l / geom.l_norm[:, None]
    u = geom.radius * geom.gx
    w = geom.radius * np.cross(geom.normal, geom.gx)
    c0 = geom.centroid - geom.cog
    cl, cb = lh @ c0, geom.b_hat @ c0
    ul, ub = lh @ u, geom.b_hat @ u
    wl, wb = lh @ w, geom.b_hat @ w
    A = cl * wb - cb * wl  # c × W
    B = -(cl * ub - cb * ul)  # −(c × U)
    C = ul * wb - ub * wl  # U × W
    R = np.hypot(A, B)
    ok = R > np.abs(C) * (1.0 + 1e-12)
    base = np.arctan2(B, A)
    dlt = np.arccos(np.clip(-C / np.where(ok, R, 1.0), -1.0, 1.0))
    thc = np.arctan2(cb, cl)  # the axis' angle, inside the range
    out = np.full(cl.shape, -math.pi)
    dev = []
    for phi in (base + dlt, base - dlt):
        tl = cl + ul * np.cos(phi) + wl * np.sin(phi)
        tb = cb + ub * np.cos(phi) + wb * np.sin(phi)
        dev.append((np.arctan2(tb, tl) - thc + math.pi) % (2.0 * math.pi) - math.pi)
    lo = thc + np.minimum(dev[0], dev[1])
    hi = thc + np.maximum(dev[0], dev[1])
    good = ok & (lo > -math.pi) & (hi < math.pi)
    out[good] = lo[good]
    return out


def solve_with_cone(qp, feet, r, b, normal, points, cog, lam, tangent=None, per_edge: bool = True,
                    plane_normal=None, form: str = "facet", mu=None, min_load_frac: float = 0.5):
    """ForceQP with the stability-cone rows; if that is not "solved", re-solve WITHOUT them.

    ``points`` (k, 3) are the feet in the same order as ``feet``/``r`` (r = points − cog; not checked).
    Returns (QPResult, cone_status):

    * "active"             — solved with the cone rows (they hold at the solution);
    * "infeasible-dropped" — the QP with the rows did not solve (ForceQP status "fallback": infeasible,
      iteration limit, ...); the result is the QP without them;
    * "collapsed-dropped"  — solved with the rows, but by unloading the feet: the rows are homogeneous
      (h = 0), so x = 0 always satisfies them, and with ``fz_min_frac = 0`` an unsatisfiable cone gives
      a "solved" x ≈ 0 instead of an infeasibility. If the normal load carried, Σ f_j·n̄ (n̄ the mean
      ground normal), is below ``min_load_frac`` × the demanded b_F·n̄ (> 0), the result is the QP
      without the rows. ``min_load_frac = 0`` switches this check off (the literal rule above);
    * "degenerate-dropped" — the cone is undefined for this stance (:class:`DegenerateConeError`: fewer
      than 3 feet, no polygon area, CoG not above the support plane, ...); solved without rows.

    Misuse raises ValueError before anything is solved: λ ≤ 0 / non-finite, a bad ``form``, ``points``
    not (k, 3); so do ForceQP's own checks (e.g. more rows than its ``n_extra_max``: per_edge=True needs
    4 × polygon edges, ≤ 24 for k ≤ 6).
    """
    mlf = float(min_load_frac)
    if not 0.0 <= mlf <= 1.0:
        raise ValueError(f"min_load_frac must be in [0, 1], got {min_load_frac!r}")
    try:
        G, h = cone_rows(points, cog, lam, per_edge=per_edge, plane_normal=plane_normal, form=form)
    except DegenerateConeError:
        return qp.solve(feet, r, b, normal, mu=mu, tangent=tangent), "degenerate-dropped"
    res = qp.solve(feet, r, b, normal, mu=mu, G=G, h=h, tangent=tangent)
    if res.status != "solved":
        return qp.solve(feet, r, b, normal, mu=mu, tangent=tangent), "infeasible-dropped"
    if mlf > 0.0:
        nb = np.asarray(normal, dtype=float)
        if nb.ndim != 1 or not nb.flags.c_contiguous:   # per-foot normals: their mean (a shared one is its own mean)
            nb = nb.reshape(-1, 3)
            # .mean(axis=0) and .sum(axis=0) are add.reduce (÷ count): called directly, without their wrappers
            nb = np.add.reduce(nb, axis=0) / nb.shape[0]
        nn = math.sqrt(float(nb @ nb))
        if nn > 0.0:
            nb = nb / nn
            demand = float(np.asarray(b, dtype=float)[:3] @ nb)
            if demand > 0.0 and float(np.add.reduce(res.forces, axis=0) @ nb) < mlf * demand:
                return qp.solve(feet, r, b, normal, mu=mu, tangent=tangent), "collapsed-dropped"
    return res, "active"
