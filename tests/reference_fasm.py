"""Reference (numerics 1) for the compiled FASM of hexatip_gym.kernel.fasm — not shipped.

This is hexatip_gym/method/fasm.py as it was before the kernel (main 5fa2b6a): pure-Python float
arithmetic over the contacts, same maths (Zhang et al. 2024 §3, eqs. 4–9, ERRATA E1/E2; the package
module's docstring derives it), plus the env's per-tick measurement of hexatip_gym/envs/measure.py
(``ground_truth``/``estimate``) written on it. tests/test_kernel_fasm.py checks the kernels against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
_Z_UP.setflags(write=False)  # the default `up`, recognised by identity in _project
_REL_TOL = 1e-9  # relative tolerance for "‖f*‖ ≈ 0"; see the module docstring (Guards)
_DEG = 180.0 / math.pi  # the factor of np.degrees / math.degrees
_NAN = float("nan")
_INF = math.inf
_sqrt = math.sqrt
_atan2 = math.atan2
_hypot = math.hypot
_isfinite = math.isfinite
_ndarray = np.ndarray
_F64 = np.dtype(np.float64)  # the (cached) native float64 dtype: `a.dtype is _F64` is a cheap test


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


def _points(P: np.ndarray, what: str = "points") -> list:
    """(k, 3) float array, k >= 2, as a list of [x, y, z] Python-float lists."""
    sh = P.shape
    if len(sh) != 2 or sh[1] != 3 or sh[0] < 2:
        raise ValueError(f"{what} must be (k, 3) with k >= 2, got shape {sh}")
    return P.tolist()


# --------------------------------------------------------------------------------------------------
# Support polygon (eq. 9, ERRATA E2)
# --------------------------------------------------------------------------------------------------


def _plane_basis(ux: float, uy: float, uz: float) -> tuple | None:
    """The right-handed rotation [e1 e2 û] (columns), so that CCW in (e1, e2) is CCW seen from +u, as
    9 floats row by row; ``None`` when u is +z, where it is exactly the identity (no projection needed).

    Pure-Python arithmetic (≈ 1 µs), no cache: the ground-truth ``up`` changes on every call.
    """
    nu = _sqrt(ux * ux + uy * uy + uz * uz)
    if not 0.0 < nu < _INF:  # also catches NaN
        raise ValueError(f"up must be a finite nonzero vector, got {(ux, uy, uz)}")
    if ux == 0.0 and uy == 0.0 and uz > 0.0:
        return None  # u = (0, 0, 1), e1 = (1, 0, 0), e2 = u × e1 = (0, 1, 0) exactly
    ux, uy, uz = ux / nu, uy / nu, uz / nu
    # e1: x axis (or y axis when u is near x) with its u component removed
    if abs(ux) < 0.9:
        e1x, e1y, e1z = 1.0 - ux * ux, -ux * uy, -ux * uz
    else:
        e1x, e1y, e1z = -uy * ux, 1.0 - uy * uy, -uy * uz
    ne = _sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x, e1y, e1z = e1x / ne, e1y / ne, e1z / ne
    # e2 = u × e1, so that e1 × e2 = u
    e2x, e2y, e2z = uy * e1z - uz * e1y, uz * e1x - ux * e1z, ux * e1y - uy * e1x
    return (e1x, e2x, ux, e1y, e2y, uy, e1z, e2z, uz)


def _project(pts: list, up) -> list:
    """pts (a list of [x, y, z]) in the basis of :func:`_plane_basis`: a list of [e1·p, e2·p, û·p].
    (Python dot products: cheaper than building the basis as an array and one matmul for k <= ~8.)"""
    if up is _Z_UP:
        return pts
    b = _plane_basis(*_vec3(up))
    if b is None:
        return pts
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    return [
        [x * b00 + y * b10 + z * b20, x * b01 + y * b11 + z * b21, x * b02 + y * b12 + z * b22]
        for x, y, z in pts
    ]


def _hull_2d(pts: list) -> list[int]:
    """Convex hull (input indices, CCW) of ``pts``, a list of k [e1, e2, h] lists, with coincident
    points merged: no edge is shorter than 1e-9 of the support's extent (module docstring, Guards).

    The check costs one pass over the hull's edges; only a hull with a (nearly) zero-length edge, or
    a line support of k >= 3 points, takes :func:`_degenerate_hull`.
    """
    h = _chains(pts)
    m = len(h)
    if m > 2:
        p = pts[h[-1]]
        px = p[0]
        py = p[1]
        lo = _INF  # shortest and longest edge², in the plane
        hi = 0.0
        for i in h:
            p = pts[i]
            x = p[0]
            y = p[1]
            d = (x - px) * (x - px) + (y - py) * (y - py)
            if d < lo:
                lo = d
            if d > hi:
                hi = d
            px = x
            py = y
        # extent² <= (m/2)² hi (perimeter >= 2 × extent): this test sees every edge <= 1e-9 extent
        if lo > 0.25e-18 * m * m * hi:
            return h
    elif len(pts) == 2:
        return h
    return _degenerate_hull(pts, h)


def _degenerate_hull(pts: list, h: list[int]) -> list[int]:
    """``h`` corrected for coincident points and line supports. Cold path.

    Points closer than 1e-9 of the extent (max coordinate range in the plane, as the literal polygon's
    de-duplication) are merged if they made an edge of ``h``, keeping the lexicographically first of
    each group (so the result does not depend on the input order). A line support (2 vertices) is
    then checked to span the farthest pair: the chains take the lexicographic extremes, which for a
    nearly vertical line of nearly collinear points need not be its ends.
    """
    xs = [p[0] for p in pts]
    ys = [p[1] for p in pts]
    tol2 = (1e-9 * max(max(xs) - min(xs), max(ys) - min(ys))) ** 2
    d2 = lambda i, j: (pts[i][0] - pts[j][0]) ** 2 + (pts[i][1] - pts[j][1]) ** 2  # noqa: E731
    idx = sorted(range(len(pts)), key=pts.__getitem__)
    if any(d2(i, j) <= tol2 for i, j in zip(h, h[1:] + h[:1])):
        keep: list[int] = []
        for i in idx:
            if all(d2(i, j) > tol2 for j in keep):
                keep.append(i)
        h = [keep[i] for i in _chains([pts[i] for i in keep])]
        idx = keep
    if len(h) == 2:
        far = max(((d2(i, j), i, j) for a, i in enumerate(idx) for j in idx[a + 1:]), key=lambda t: t[0])
        if far[0] > d2(h[0], h[1]) + tol2:
            h = [far[1], far[2]]
    return h


def _chains(pts: list) -> list[int]:
    """Andrew's monotone chain, CCW, interior-collinear and duplicate points dropped.

    ``pts`` is a list of k [e1, e2, h] lists: the two in-plane coordinates and the height along up. The
    height only breaks ties between points with the same projection, so which copy survives depends on
    the coordinates, not on the input order (permutation invariance). Returns input indices. For
    all-collinear input it returns the two extreme points. Plain Python floats: at k <= ~10 this beats
    any numpy formulation (this is a loop over contacts, not over edges).
    """
    k = len(pts)
    idx = sorted(range(k), key=pts.__getitem__)
    i0, i1 = idx[0], idx[-1]
    x0, y0, _ = pts[i0]
    x1, y1, _ = pts[i1]
    scale2 = (x1 - x0) ** 2 + (y1 - y0) ** 2  # lexicographic extremes: 0 iff all points coincide
    if not 0.0 < scale2 < _INF:  # also catches NaN
        raise ValueError("support polygon needs two distinct, finite contact points (projected along up)")
    tot = 0.0  # a NaN or inf elsewhere would silently break the sort
    for x, y, z in pts:
        tot += x
        tot += y
        tot += z
    if not _isfinite(tot):  # an overflowing sum of finite values is no error: then check each
        for p in pts:
            if not (_isfinite(p[0]) and _isfinite(p[1]) and _isfinite(p[2])):
                raise ValueError("support polygon needs finite contact points")
    eps = 1e-10 * scale2  # cross-product (area) tolerance for "collinear"
    if k == 3:  # what the two chains below give for a triangle, with one orientation test
        im = idx[1]
        xm, ym, _ = pts[im]
        c = (xm - x0) * (y1 - y0) - (ym - y0) * (x1 - x0)  # > 0: i0 → im → i1 turns left
        return [i0, im, i1] if c > eps else [i0, i1, im] if c < -eps else [i0, i1]
    if k == 2:
        return [i0, i1]
    if k == 4:  # the two chains below, unrolled (same tests in the same order, same expressions)
        pa, pb, pc, pd = [pts[i] for i in idx]
        lower = [idx[j] for j in _chain4(pa, pb, pc, pd, eps)]
        return lower + [idx[3 - j] for j in _chain4(pd, pc, pb, pa, eps)]

    # Lower chain: left to right; upper chain: right to left. Each pops its top vertex while the turn
    # top-2 → top → next is not a left turn by more than eps (right turn, collinear or duplicate: not a
    # CCW hull vertex). The top two stack points are kept in locals (ox, oy), (ax, ay).
    hull: list[int] = []
    for seq in (idx, idx[::-1]):
        cnt = 0  # points of this chain on the stack
        ox = oy = ax = ay = 0.0
        for i in seq:
            p = pts[i]
            px = p[0]
            py = p[1]
            while cnt >= 2:
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > eps:
                    break
                hull.pop()
                cnt -= 1
                ax = ox
                ay = oy
                if cnt >= 2:
                    q = pts[hull[-2]]
                    ox = q[0]
                    oy = q[1]
            hull.append(i)
            cnt += 1
            ox = ax
            oy = ay
            ax = px
            ay = py
        hull.pop()  # each chain's last point is the other chain's first
    return hull


def _chain4(p0: list, p1: list, p2: list, p3: list, eps: float) -> tuple[int, ...]:
    """One monotone chain of :func:`_chains` over four points in chain order, unrolled: the positions
    (0..3) of the chain's vertices, without its last point (always p3). ``turn(o, a, p) > eps`` is
    the left-turn test of the generic loop, with the same operands."""
    x0, y0 = p0[0], p0[1]
    x1, y1 = p1[0], p1[1]
    x2, y2 = p2[0], p2[1]
    x3, y3 = p3[0], p3[1]
    if (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0) > eps:  # turn(p0, p1, p2): keep p1
        if (x2 - x1) * (y3 - y1) - (y2 - y1) * (x3 - x1) > eps:  # turn(p1, p2, p3): keep p2
            return (0, 1, 2)
        if (x1 - x0) * (y3 - y0) - (y1 - y0) * (x3 - x0) > eps:  # p2 popped; turn(p0, p1, p3)
            return (0, 1)
        return (0,)
    if (x2 - x0) * (y3 - y0) - (y2 - y0) * (x3 - x0) > eps:  # p1 popped; turn(p0, p2, p3)
        return (0, 2)
    return (0,)


def support_polygon(points: np.ndarray, up=_Z_UP, hull: bool = True) -> np.ndarray:
    """Indices into ``points`` of the support polygon's vertices, counterclockwise seen from +``up``.

    ``hull=True`` (default, ERRATA E2): convex hull of the points projected on the plane ⟂ up; interior
    and collinear points are dropped. ``hull=False``: the paper's literal eq. (9) polygon — every
    (distinct) point, ordered by angle around the centroid; inner feet then give reflex vertices.
    If all points are collinear (always for k == 2) both modes return the two extreme points (2 edges).
    Raises ValueError for fewer than two distinct points.
    """
    return np.array(_support_polygon(_points(_array(points)), up, hull), dtype=np.intp)


def _support_polygon(pts: list, up, hull: bool) -> list[int]:
    xyh = _project(pts, up)  # (in-plane e1, in-plane e2, height along up)
    h = _hull_2d(xyh)
    if hull or len(h) < 3:
        return h
    # Literal polygon (paper eq. 9): all distinct points sorted by angle about their centroid.
    # Cold path (a comparison option), left in numpy; the projection as one matmul, as before (the sort
    # by arctan2 can depend on the sign of a zero coordinate).
    b = _plane_basis(*_vec3(up))
    xy = (np.array(pts) @ (np.eye(3) if b is None else np.array(b).reshape(3, 3)))[:, :2]
    k = xy.shape[0]
    scale = float(np.ptp(xy, axis=0).max())
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
    dup = np.triu(d2 <= (1e-9 * scale) ** 2, k=1).any(axis=0)  # j duplicates some i < j
    keep = np.flatnonzero(~dup)
    c = xy[keep].mean(axis=0)
    ang = np.arctan2(xy[keep, 1] - c[1], xy[keep, 0] - c[0])
    order = keep[np.argsort(ang, kind="stable")]
    assert order.size <= k
    return order.tolist()


# --------------------------------------------------------------------------------------------------
# Edge angles (eqs. 5–8, ERRATA E1)
# --------------------------------------------------------------------------------------------------


def _edge_angles_deg(pts: list, order: list, G: list, f: list, n: list) -> tuple[list[float], int]:
    """Hot path: the polygon pts[order[0]] → pts[order[1]] → … (cyclic), m = len(order) >= 2 vertices;
    pts a list of [x, y, z], G, f, n three floats each. Degrees.

    Returns (θ per edge, index of the first minimum — of the first NaN if there is one, like
    np.argmin). A zero-length edge gives NaN. The module docstring derives the dot products from
    eqs. (5)–(8); per edge a_i = q_{i+1} - q_i, l_i = q_{i+1} - a_i t_i and
        x = |l| f*·l̂ = f·l = q_{i+1}·f - (a·f) t         (eq. 7: f_ni ⟂ l̂ and (E-ââᵀ)f·l̂ = f·l̂)
        y = |l| f*·b̂ = |l| f·b̂ - â·n, with |a||l| f·b̂ = q_i·(f × q_{i+1})
            (eqs. 5–6: f_ni·b̂ = (l̂ × (ââᵀ)n)·(â × l̂)/|l| = -(â·n)/|l|)
    both scaled by |l| > 0, which leaves θ = atan2(y, x) unchanged (eq. 8 + ERRATA E1).
    """
    gx, gy, gz = G
    f0, f1, f2 = f
    n0, n1, n2 = n
    vx, vy, vz = pts[order[0]]
    qx = vx - gx  # q_0 = V_0 - G
    qy = vy - gy
    qz = vz - gz
    qf = qx * f0 + qy * f1 + qz * f2
    # Guard |f*| ≈ 0 → θ = 0 (critical); |l||f*| = hypot(x, y). Without it a cancelled tipping force
    # (f_ri + f_ni = rounding noise) would give an arbitrary angle, and signed zeros could give ±180°.
    # "≈ 0" is relative to the load, with the CoG-to-first-vertex distance R as the lever-arm scale.
    R = _sqrt(qx * qx + qy * qy + qz * qz)
    thr = _REL_TOL * (_sqrt(f0 * f0 + f1 * f1 + f2 * f2) * R + _sqrt(n0 * n0 + n1 * n1 + n2 * n2))
    nthr = -thr
    out: list[float] = []
    nxt = order[1:]
    nxt.append(order[0])
    for j in nxt:
        vx, vy, vz = pts[j]
        px = vx - gx  # q_{i+1}
        py = vy - gy
        pz = vz - gz
        ax = px - qx  # a_i = V_{i+1} - V_i (eq. 5: â_i = a_i/|a_i|)
        ay = py - qy
        az = pz - qz
        pf = px * f0 + py * f1 + pz * f2
        aa = ax * ax + ay * ay + az * az
        if aa > 0.0:
            # x = q_{i+1}·f - (a·f) t with t = a·q_{i+1}/|a|² (eq. 6: l_i = q_{i+1} - a_i t_i)
            x = pf - (pf - qf) * ((ax * px + ay * py + az * pz) / aa)
            y = (
                qx * (f1 * pz - f2 * py) + qy * (f2 * px - f0 * pz) + qz * (f0 * py - f1 * px)
                - (ax * n0 + ay * n1 + az * n2)
            ) / _sqrt(aa)
            th = _atan2(y, x)  # eq. 8 + ERRATA E1: sign of (l̂ × f̂*)·â = sign of f*·b̂ = sign of y
            # guard |l||f*| = hypot(x, y) > thr; hypot >= max(|x|, |y|), so the comparisons before it
            # only save the call in the usual case
            if not (x > thr or x < nthr or y > thr or y < nthr or _hypot(x, y) > thr):
                th *= 0.0  # critical (a NaN stays NaN)
            out.append(th * _DEG)
        else:
            out.append(_NAN)  # zero-length edge (aa may also underflow to 0 for a < 1e-154 m edge)
        qx = px
        qy = py
        qz = pz
        qf = pf
    # np.argmin: the first minimum, or the first NaN if there is one (|θ| <= 180, so a NaN sum means a NaN)
    tot = sum(out)
    if tot == tot:
        return out, out.index(min(out))
    return out, next(i for i, th in enumerate(out) if th != th)


def edge_angles(vertices: np.ndarray, cog, net_force, net_moment) -> np.ndarray:
    """FASM angle (degrees) of each edge V_i → V_{i+1} (cyclic) of an already ordered polygon.

    ``vertices`` must be counterclockwise seen from "up" (e.g. ``points[support_polygon(points)]``);
    a clockwise polygon flips every sign (ERRATA E1). ``net_force``/``net_moment`` are f_r, n_r of
    eq. (4) (moment about ``cog``). Positive = stable, 0 = critical, negative = tipping.
    A zero-length edge gives NaN.
    """
    V = _points(_array(vertices), "vertices")
    G = _vec3(cog)
    f = _vec3(net_force)
    n = _vec3(net_moment)
    m = len(V)
    ok = []
    for i in range(m):
        (x0, y0, z0), (x1, y1, z1) = V[i], V[(i + 1) % m]
        ok.append((x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2 > 0.0)
    if all(ok):
        return np.array(_edge_angles_deg(V, list(range(m)), G, f, n)[0])
    # Zero-length edges (repeated vertices): NaN for those, the others evaluated as 2-vertex polygons
    # (edge V_i → V_{i+1} is edge 0 of [V_i, V_{i+1}], so its guard scale R is |V_i - G|). Cold path,
    # never reached from fasm().
    out = np.full(m, np.nan)
    for i in range(m):
        if ok[i]:
            out[i] = _edge_angles_deg(V, [i, (i + 1) % m], G, f, n)[0][0]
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
    if not (type(points) is _ndarray and points.dtype is _F64):
        points = np.asarray(points, dtype=float)
    sh = points.shape
    if len(sh) != 2 or sh[1] != 3 or sh[0] < 2:
        raise ValueError(f"points must be (k, 3) with k >= 2, got shape {sh}")
    pts = points.tolist()
    order = _support_polygon(pts, up, hull) if hull is not True else _hull_2d(_project(pts, up))
    theta, e = _edge_angles_deg(pts, order, _vec3(cog), _vec3(net_force), _vec3(net_moment))
    edges = np.array(theta)
    edges.setflags(write=False)
    key = tuple(order)
    order_arr = _ORDERS.get(key)
    if order_arr is None:
        order_arr = _order_array(key)
    # FasmResult(...) without the frozen dataclass's per-field object.__setattr__ calls (same object)
    res = _new_result(FasmResult)
    d = res.__dict__
    d["margin_deg"] = theta[e]
    d["edges_deg"] = edges
    d["order"] = order_arr
    d["min_edge"] = (order[e], order[e + 1] if e + 1 < len(order) else order[0])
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
        raise ValueError(f"total_mass and g must be finite and > 0, got {total_mass!r}, {g!r}")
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
    inertial wrench, i.e. the load the contacts must resist.
    """
    P = _array(points)
    F = _array(forces)
    gx, gy, gz = _vec3(cog)
    if P.shape != F.shape or P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"points and forces must both be (k, 3), got {P.shape} and {F.shape}")
    sx = sy = sz = mx = my = mz = 0.0
    for (px, py, pz), (fx, fy, fz) in zip(P.tolist(), F.tolist()):
        dx, dy, dz = px - gx, py - gy, pz - gz
        sx += fx
        sy += fy
        sz += fz
        mx += dy * fz - dz * fy
        my += dz * fx - dx * fz
        mz += dx * fy - dy * fx
    return np.array([-sx, -sy, -sz]), np.array([-mx, -my, -mz])


def effective_support_legs(forces, up, labels) -> tuple:
    """§2.2: the two "effective support legs" — the contacts with the largest normal force f_sup·û.

    Returns their two labels, largest first (ties keep input order). ``forces`` (k×3, k ≥ 2) are the
    ground reaction forces on the feet, ``labels`` one per row.
    """
    F = _array(forces)
    labels = list(labels)
    if F.ndim != 2 or F.shape[1] != 3 or F.shape[0] < 2 or len(labels) != F.shape[0]:
        raise ValueError(f"need (k, 3) forces with k >= 2 and k labels, got {F.shape} and {len(labels)}")
    ux, uy, uz = _vec3(up)
    nu = _sqrt(ux * ux + uy * uy + uz * uz)
    if nu == 0.0:  # what numpy's u / |u| gives (0/0 = NaN, ±x/0 = ±inf), without its warning
        ux, uy, uz = (math.copysign(_INF, c) if c else _NAN for c in (ux, uy, uz))
    else:
        ux, uy, uz = ux / nu, uy / nu, uz / nu
    # np.argsort(-normal, kind="stable"): ties keep input order (sorted() is stable), NaN last
    key = [-(fx * ux + fy * uy + fz * uz) for fx, fy, fz in F.tolist()]
    tot = sum(key)
    if tot == tot:  # no NaN
        top = sorted(range(len(key)), key=key.__getitem__)
    else:
        top = sorted(range(len(key)), key=lambda i: (key[i] != key[i], key[i]))
    return labels[top[0]], labels[top[1]]


# --------------------------------------------------------------------------------------------------
# hexatip_gym/envs/measure.py before the kernel (its SlipTracker.update as slip_update)
# --------------------------------------------------------------------------------------------------

NO_SUPPORT_DEG = -90.0


def slip_update(slip, local: np.ndarray, on: np.ndarray, idx: np.ndarray) -> float:
    """SlipTracker.update: largest drift (m) of the feet ``idx`` now in contact."""
    new = on & ~slip.on
    if np.logical_or.reduce(new):
        slip.ref[new] = local[new]
    slip.on = on
    if not len(idx):
        return 0.0
    dxy = local[idx, :2] - slip.ref[idx, :2]
    return math.sqrt(float(np.maximum.reduce(np.einsum("ij,ij->i", dxy, dxy))))


def _acos_deg(c: float) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def ground_truth(sim, control, slip, static: bool = True,
                 margin: bool = True) -> dict:
    """True FASM, support polygon, CoG, net contact wrench, fall check, tilt and slip (world, SI, deg).

    ``margin=False`` (a tick whose true FASM nobody reads, :meth:`HexapodEnv.step_unobserved`'s
    ``scored``): the FASM (eqs. 4–9) is not computed; ``margin`` is NaN, ``edges`` empty, ``support``
    and ``support_legs`` the contacts in leg order, ``axis`` None, ``net_force``/``net_moment`` None.
    Everything else is the same computation."""
    found, f, pos = sim.grf()
    fn2 = np.einsum("ij,ij->i", f, f)
    on = found & (fn2 > control.contact_threshold ** 2)
    idx = on.nonzero()[0]
    cog = sim.cog().copy()
    up = sim.torso_rot()[:, 2].copy()
    pts = pos[idx]          # the contact points, shared by eq. (4), the FASM and the static margin
    if not margin:
        fr = nr = None
        order, margin, edges, axis = idx, math.nan, np.zeros(0), None
    elif len(idx) >= 2:
        fr, nr = net_wrench_from_contacts(pts, f[idx], cog)
        res = fasm(pts, cog, fr, nr, up=up)
        order = idx[res.order]
        margin, edges = res.margin_deg, res.edges_deg
        axis = (int(idx[res.min_edge[0]]) + 1, int(idx[res.min_edge[1]]) + 1)
    else:
        fr, nr = net_wrench_from_contacts(pts, f[idx], cog)
        order, margin, edges, axis = idx, NO_SUPPORT_DEG, np.zeros(0), None
    prot = sim.platform_rot()
    pz = prot[:, 2]
    # the static margin (weight at the true CoG over the true support): < 0 past the static tipping limit,
    # where the contact margin above cannot go (its resultant passes through its own polygon)
    # (``static=False``: a counterfactual rollout, which reads only the margin and the fall, skips it)
    static_deg = (static_margin(pts, cog, sim.total_mass(), up=pz).margin_deg
                  if static and len(idx) >= 2 else NO_SUPPORT_DEG)
    rel = _acos_deg(float(up @ pz))
    torso_hit = bool(sim.body_platform_contact())
    fallen = rel > control.fall_tilt_deg or torso_hit
    local = (pos - sim.data.xpos[sim.platform_id]) @ prot
    return {"margin": float(margin), "static": float(static_deg), "torso_hit": torso_hit, "edges": edges, "support": pos[order], "support_legs": order + 1,
            "cog": cog, "net_force": fr, "net_moment": nr, "axis": axis, "fallen": bool(fallen),
            "tilt": _acos_deg(float(pz[2])), "body_rel_tilt": rel, "forces": f.copy(), "contact": on,
            "peak_force": math.sqrt(float(np.maximum.reduce(fn2))), "slip": slip_update(slip, local, on, idx)}


def estimate(rd, control, effective: bool = True) -> dict:
    """The robot's own FASM, tipping axis and effective support legs (§2.2) from one sensor reading.

    ``effective=False`` (a lean info, where nothing reads them): the effective support legs are None."""
    on = rd.force[:, 2] > control.contact_threshold
    idx = on.nonzero()[0]
    if len(idx) >= 2:
        feet, fb = rd.feet[idx], rd.force[idx]
        fr, nr = net_wrench_from_contacts(feet, fb, rd.cog)
        res = fasm(feet, rd.cog, fr, nr)
        axis = (int(idx[res.min_edge[0]]) + 1, int(idx[res.min_edge[1]]) + 1)
        margin = res.margin_deg
        eff = (effective_support_legs(fb, _Z_UP, tuple(int(i) + 1 for i in idx))   # §2.2
               if effective else None)
    else:
        margin, axis, eff = NO_SUPPORT_DEG, None, None
    return {"margin": float(margin), "axis": axis, "contact": on, "effective_support_legs": eff}
