"""Compiled FASM (Zhang et al. 2024 §3, eqs. 4–9, ERRATA E1/E2) and the env's per-tick measurement.

The maths and every documented choice (hull, ties, collinear and coincident contacts, the ‖f*‖ ≈ 0
guard, NaN on a zero-length edge, the sign rule of ERRATA E1) are those of
:mod:`hexatip_gym.method.fasm`, whose docstring derives them; this module is its numerics-v2 form: the
same operations in the same order on float64, one call per use, so that the env's two FASM
evaluations of a tick (:mod:`hexatip_gym.envs.measure`) are one kernel call each.

Conventions shared by the kernels:

* points are (k, 3) C-contiguous float64 arrays; vectors (CoG G, net force f_r, net moment n_r, up u)
  are passed as three floats each, so their layout never multiplies the compiled signatures;
* u = (0, 0, 1) exactly needs no projection (plane_basis says so): the body-frame estimate's case;
* counters start as ``np.int64(0)``, not ``0``: numba would otherwise also compile the callees they
  are passed to for the literal 0 it sees while typing (compile time, not results);
* a status is returned instead of raising (numba raises no ValueError with a message worth keeping):
  OK, or one of the ERR_* codes below, which the Python wrappers turn into today's ValueErrors;
* outputs go into caller-provided arrays (order: k ints, edges: k floats) and small tuples.
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym.kernel._jit import njit

OK = 0
ERR_DISTINCT = 1   # fewer than two distinct contact points (projected along up), or a non-finite extreme
ERR_FINITE = 2     # a non-finite contact point
ERR_UP = 3         # up (or the static margin's plate normal) is zero or not finite
ERR_LOAD = 4       # the static margin's mass or g is not finite and > 0

REL_TOL = 1e-9                # "‖f*‖ ≈ 0", relative to the load (fasm.py, Guards)
DEG = 180.0 / math.pi         # math.degrees' factor
_INF = math.inf
_NAN = math.nan


@njit
def plane_basis(ux, uy, uz):
    """(status, identity, b00, …, b22): the right-handed rotation [e1 e2 û] (columns) row by row, so
    that CCW in (e1, e2) is CCW seen from +u. ``identity`` when u is exactly along +z (no projection)."""
    nu = math.sqrt(ux * ux + uy * uy + uz * uz)
    if not (0.0 < nu < _INF):  # also catches NaN
        return ERR_UP, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if ux == 0.0 and uy == 0.0 and uz > 0.0:
        return OK, True, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    ux, uy, uz = ux / nu, uy / nu, uz / nu
    # e1: the x axis (the y axis when u is near x) with its u component removed
    if abs(ux) < 0.9:
        e1x, e1y, e1z = 1.0 - ux * ux, -ux * uy, -ux * uz
    else:
        e1x, e1y, e1z = -uy * ux, 1.0 - uy * uy, -uy * uz
    ne = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x, e1y, e1z = e1x / ne, e1y / ne, e1z / ne
    # e2 = u × e1, so that e1 × e2 = u
    e2x, e2y, e2z = uy * e1z - uz * e1y, uz * e1x - ux * e1z, ux * e1y - uy * e1x
    return OK, False, e1x, e2x, ux, e1y, e2y, uy, e1z, e2z, uz


@njit
def _chains(X, sel, n, out):
    """(status, m): Andrew's monotone chain over the rows ``sel[:n]`` of X, CCW, interior-collinear and
    duplicate points dropped; hull vertices (row indices) in ``out[:m]`` (``out`` holds ≥ 2n). Sorts
    ``sel[:n]`` lexicographically, stably (ties keep their given order: permutation invariance).
    All-collinear input gives the two extreme points. Left turns count only beyond 1e-10 of the
    squared extent between the lexicographic extremes."""
    for t in range(1, n):  # insertion sort: stable, and the fastest for k <= ~10
        i = sel[t]
        s = t - 1
        while s >= 0:
            j = sel[s]
            # row i before row j: Python's list comparison of [e1, e2, height] (first unequal entry)
            less = False
            for c in range(3):
                if X[i, c] != X[j, c]:
                    less = X[i, c] < X[j, c]
                    break
            if not less:
                break
            sel[s + 1] = j
            s -= 1
        sel[s + 1] = i
    i0, i1 = sel[0], sel[n - 1]
    x0, y0 = X[i0, 0], X[i0, 1]
    x1, y1 = X[i1, 0], X[i1, 1]
    scale2 = (x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0)  # 0 iff all points coincide
    if not (0.0 < scale2 < _INF):  # also catches NaN
        return ERR_DISTINCT, 0
    for t in range(n):  # a NaN or inf elsewhere would silently break the sort
        i = sel[t]
        if not (math.isfinite(X[i, 0]) and math.isfinite(X[i, 1]) and math.isfinite(X[i, 2])):
            return ERR_FINITE, 0
    eps = 1e-10 * scale2  # cross-product (area) tolerance for "collinear"
    if n == 2:
        out[0], out[1] = i0, i1
        return OK, 2
    if n == 3:  # a triangle from one orientation test, as numerics 1 (the chains test it twice, which
        # can disagree with this one within rounding of the eps threshold)
        im = sel[1]
        xm, ym = X[im, 0], X[im, 1]
        c = (xm - x0) * (y1 - y0) - (ym - y0) * (x1 - x0)  # > 0: i0 → im → i1 turns left
        out[0], out[1] = i0, i1
        if c > eps:
            out[1], out[2] = im, i1
            return OK, 3
        if c < -eps:
            out[2] = im
            return OK, 3
        return OK, 2
    # lower chain left to right, upper chain right to left; each pops its top while top-2 → top → next
    # is not a left turn by more than eps. (ox, oy), (ax, ay): the chain's top two points.
    h = 0
    for chain in range(2):
        cnt = 0
        ox = oy = ax = ay = 0.0
        for t in range(n):
            i = sel[t] if chain == 0 else sel[n - 1 - t]
            px, py = X[i, 0], X[i, 1]
            while cnt >= 2:
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > eps:
                    break
                h -= 1
                cnt -= 1
                ax, ay = ox, oy
                if cnt >= 2:
                    q = out[h - 2]
                    ox, oy = X[q, 0], X[q, 1]
            out[h] = i
            h += 1
            cnt += 1
            ox, oy = ax, ay
            ax, ay = px, py
        h -= 1  # each chain's last point is the other chain's first
    return OK, h


@njit
def _d2(X, i, j):
    dx = X[i, 0] - X[j, 0]
    dy = X[i, 1] - X[j, 1]
    return dx * dx + dy * dy


@njit
def _degenerate_hull(X, idx, m, out):
    """(status, m): the hull ``out[:m]`` corrected for coincident points and line supports (cold path).

    Points closer than 1e-9 of the extent (the larger coordinate range in the plane) are one contact
    if they made an edge, keeping the lexicographically first of each group (``idx``: all rows in
    lexicographic order); a line support (2 vertices) is then made to span the farthest pair, which
    for a nearly vertical line of nearly collinear points need not be the lexicographic extremes."""
    n = idx.shape[0]
    xlo = xhi = X[0, 0]
    ylo = yhi = X[0, 1]
    for i in range(1, n):
        xlo, xhi = min(xlo, X[i, 0]), max(xhi, X[i, 0])
        ylo, yhi = min(ylo, X[i, 1]), max(yhi, X[i, 1])
    ext = xhi - xlo
    if yhi - ylo > ext:
        ext = yhi - ylo
    tol2 = (1e-9 * ext) * (1e-9 * ext)
    short = False
    for t in range(m):
        if _d2(X, out[t], out[(t + 1) % m]) <= tol2:
            short = True
    if short:
        keep = np.empty(n, np.int64)
        nk = np.int64(0)
        for t in range(n):
            i = idx[t]
            new = True
            for s in range(nk):
                if not _d2(X, i, keep[s]) > tol2:
                    new = False
                    break
            if new:
                keep[nk] = i
                nk += 1
        st, m = _chains(X, keep, nk, out)  # keep is sorted already: the sort leaves it
        if st != OK:
            return st, 0
        for t in range(nk):  # (a loop: numba's slice assignment costs seconds of compile time)
            idx[t] = keep[t]
        n = nk
    if m == 2:
        far, fi, fj = _d2(X, idx[0], idx[1]), idx[0], idx[1]
        for a in range(n):
            for b in range(a + 1, n):
                d = _d2(X, idx[a], idx[b])
                if d > far:  # the first farthest pair
                    far, fi, fj = d, idx[a], idx[b]
        if far > _d2(X, out[0], out[1]) + tol2:
            out[0], out[1] = fi, fj
    return OK, m


@njit
def hull(X, out):
    """(status, m): the support polygon of eq. (9) with ERRATA E2 — the convex hull of the projected
    rows X (``[e1, e2, height]``), CCW, coincident points merged so that no edge is shorter than 1e-9
    of the support's extent — as row indices in ``out[:m]`` (``out``: ≥ 2k ints). Callable from other
    kernels (e.g. ``hull(P, out)`` for points seen along +z)."""
    k = X.shape[0]
    if k < 2:
        return ERR_DISTINCT, 0
    sel = np.empty(k, np.int64)
    for i in range(k):
        sel[i] = i
    st, m = _chains(X, sel, k, out)
    if st != OK:
        return st, 0
    if m > 2:
        p = out[m - 1]
        px, py = X[p, 0], X[p, 1]
        lo, hi = _INF, 0.0  # shortest and longest edge², in the plane
        for t in range(m):
            p = out[t]
            x, y = X[p, 0], X[p, 1]
            d = (x - px) * (x - px) + (y - py) * (y - py)
            lo = min(lo, d)
            hi = max(hi, d)
            px, py = x, y
        # extent² <= (m/2)² hi (perimeter >= 2 × extent): this test sees every edge <= 1e-9 extent
        if lo > 0.25e-18 * m * m * hi:
            return OK, m
    elif k == 2:
        return OK, m
    return _degenerate_hull(X, sel, m, out)


@njit
def edge_loop(P, order, m, gx, gy, gz, f0, f1, f2, n0, n1, n2, out):
    """Eqs. (5)–(8) with ERRATA E1, degrees, for the polygon P[order[0]] → … → P[order[m-1]] → P[order[0]]
    (m >= 2) into ``out[:m]``; returns the index of the first minimum, or of the first NaN (np.argmin).

    Per edge (fasm.py derives it): a = q_{i+1} - q_i with q = V - G, x = |l| f*·l̂ = q_{i+1}·f - (a·f) t
    with t = a·q_{i+1}/|a|², y = |l| f*·b̂ = q_i·(f × q_{i+1})/|a| - â·n; θ = atan2(y, x), set to 0
    (critical) when |l||f*| = hypot(x, y) <= 1e-9 (|f| R + |n|), R = |V_0 - G|. A zero-length edge: NaN."""
    v = order[0]
    qx, qy, qz = P[v, 0] - gx, P[v, 1] - gy, P[v, 2] - gz
    qf = qx * f0 + qy * f1 + qz * f2
    R = math.sqrt(qx * qx + qy * qy + qz * qz)
    thr = REL_TOL * (math.sqrt(f0 * f0 + f1 * f1 + f2 * f2) * R + math.sqrt(n0 * n0 + n1 * n1 + n2 * n2))
    nthr = -thr
    for t in range(m):
        j = order[t + 1] if t + 1 < m else order[0]
        px, py, pz = P[j, 0] - gx, P[j, 1] - gy, P[j, 2] - gz  # q_{i+1}
        ax, ay, az = px - qx, py - qy, pz - qz  # a_i = V_{i+1} - V_i (eq. 5: â = a/|a|)
        pf = px * f0 + py * f1 + pz * f2
        aa = ax * ax + ay * ay + az * az
        if aa > 0.0:
            x = pf - (pf - qf) * ((ax * px + ay * py + az * pz) / aa)  # eq. 6: l = q_{i+1} - a t
            y = (qx * (f1 * pz - f2 * py) + qy * (f2 * px - f0 * pz) + qz * (f0 * py - f1 * px)
                 - (ax * n0 + ay * n1 + az * n2)) / math.sqrt(aa)
            th = math.atan2(y, x)  # eq. 8 + ERRATA E1: the sign of (l̂ × f̂*)·â is the sign of y
            if not (x > thr or x < nthr or y > thr or y < nthr or math.hypot(x, y) > thr):
                th *= 0.0  # critical (a NaN stays NaN)
            out[t] = th * DEG
        else:
            out[t] = _NAN  # zero-length edge (aa may also underflow to 0 for a < 1e-154 m edge)
        qx, qy, qz, qf = px, py, pz, pf
    for t in range(m):
        if out[t] != out[t]:
            return t
    e = 0
    for t in range(1, m):
        if out[t] < out[e]:
            e = t
    return e


@njit
def fasm_points(P, gx, gy, gz, fx, fy, fz, nx, ny, nz, ux, uy, uz, order, edges):
    """(status, m, e): FASM of the contacts P (k×3) — hull along u into ``order[:m]`` (≥ 2k ints of
    room), edge angles (degrees) into ``edges[:m]``, e the minimum edge (order[e] → order[e+1]).
    The support polygon alone (``support_polygon``) is this with any load: its edges cost ≈ nothing."""
    st, ident, b00, b01, b02, b10, b11, b12, b20, b21, b22 = plane_basis(ux, uy, uz)
    if st != OK:
        return st, 0, 0
    X = P
    if not ident:  # the points in that basis, rows [e1·p, e2·p, û·p]: the in-plane pair orders the
        k = P.shape[0]  # hull, the height only breaks ties
        X = np.empty((k, 3))
        for i in range(k):
            x, y, z = P[i, 0], P[i, 1], P[i, 2]
            X[i, 0] = x * b00 + y * b10 + z * b20
            X[i, 1] = x * b01 + y * b11 + z * b21
            X[i, 2] = x * b02 + y * b12 + z * b22
    st, m = hull(X, order)
    if st != OK:
        return st, 0, 0
    e = edge_loop(P, order, m, gx, gy, gz, fx, fy, fz, nx, ny, nz, edges)
    return OK, m, e


@njit
def edge_angles(V, gx, gy, gz, fx, fy, fz, nx, ny, nz, out):
    """``fasm.edge_angles``: the angles of the already ordered polygon V (m×3) into ``out``. With a
    zero-length edge (repeated vertices): NaN there, and each other edge V_i → V_{i+1} as edge 0 of the
    2-vertex polygon [V_i, V_{i+1}] (its guard scale R is then |V_i - G|)."""
    m = V.shape[0]
    order = np.empty(m, np.int64)
    ok = True
    for i in range(m):
        order[i] = i
        j = (i + 1) % m
        d0, d1, d2 = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
        ok = ok and d0 * d0 + d1 * d1 + d2 * d2 > 0.0
    if ok:
        edge_loop(V, order, m, gx, gy, gz, fx, fy, fz, nx, ny, nz, out)
        return
    one = np.empty(2)
    pair = np.empty(2, np.int64)
    for i in range(m):
        j = (i + 1) % m
        d0, d1, d2 = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
        out[i] = _NAN
        if d0 * d0 + d1 * d1 + d2 * d2 > 0.0:
            pair[0], pair[1] = i, j
            edge_loop(V, pair, pair.shape[0], gx, gy, gz, fx, fy, fz, nx, ny, nz, one)
            out[i] = one[0]


@njit
def net_wrench(P, F, gx, gy, gz, out):
    """Eq. (4) over the contacts P, F (k×3): out[0:3] = f_r = -Σ f_i, out[3:6] = n_r = -Σ (P_i - G) × f_i."""
    sx = sy = sz = mx = my = mz = 0.0
    for r in range(P.shape[0]):
        dx, dy, dz = P[r, 0] - gx, P[r, 1] - gy, P[r, 2] - gz
        fx, fy, fz = F[r, 0], F[r, 1], F[r, 2]
        sx += fx
        sy += fy
        sz += fz
        mx += dy * fz - dz * fy
        my += dz * fx - dx * fz
        mz += dx * fy - dy * fx
    out[0], out[1], out[2] = -sx, -sy, -sz
    out[3], out[4], out[5] = -mx, -my, -mz


@njit
def top_two(F, ux, uy, uz):
    """§2.2 effective support legs: the rows of F (k×3) with the two largest normal forces f·û,
    largest first; ties keep input order and NaN goes last, as a stable sort of -f·û."""
    best = second = -1
    kb = ks = 0.0
    for t in range(F.shape[0]):
        key = -(F[t, 0] * ux + F[t, 1] * uy + F[t, 2] * uz)
        if best < 0 or (key < kb or (key == key and kb != kb)):
            best, second, kb, ks = t, best, key, kb
        elif second < 0 or (key < ks or (key == key and ks != ks)):
            second, ks = t, key
    return best, second


# --------------------------------------------------------------------------------------------------
# The env's measurement of one tick (hexatip_gym.envs.measure): one call each
# --------------------------------------------------------------------------------------------------


@njit
def _slip(pos, ppos, prot, on, rows, k, ref, was_on):
    """Foot slip: the contacts in the plate frame, (pos - plate origin) · R_plate; a foot that touched
    down since the last tick (on, not was_on) records its point in ``ref``; returns the largest
    horizontal drift since touchdown of the feet ``rows[:k]`` in contact (0 with none; a NaN stays)."""
    for i in range(pos.shape[0]):
        if on[i] and not was_on[i]:
            d0, d1, d2 = pos[i, 0] - ppos[0], pos[i, 1] - ppos[1], pos[i, 2] - ppos[2]
            for c in range(3):
                ref[i, c] = d0 * prot[0, c] + d1 * prot[1, c] + d2 * prot[2, c]
    if k == 0:
        return 0.0
    worst = 0.0
    for t in range(k):
        i = rows[t]
        d0, d1, d2 = pos[i, 0] - ppos[0], pos[i, 1] - ppos[1], pos[i, 2] - ppos[2]
        dx = d0 * prot[0, 0] + d1 * prot[1, 0] + d2 * prot[2, 0] - ref[i, 0]
        dy = d0 * prot[0, 1] + d1 * prot[1, 1] + d2 * prot[2, 1] - ref[i, 1]
        s = dx * dx + dy * dy
        if t == 0 or (worst == worst and (s > worst or s != s)):  # np.max: a NaN stays
            worst = s
    return math.sqrt(worst)


@njit
def ground_truth(found, f, pos, thr2, cog, trot, prot, ppos, mass, g, do_margin, do_static, no_support,
                 ref, was_on, on, fb, eb, ib):
    """``measure.ground_truth`` in one call (world frame, SI, degrees).

    In: the simulator's found (n,), foot forces f (n×3) and contact points pos (n×3); thr2 the squared
    contact threshold (N²); CoG; the torso and plate rotations (3×3, their z columns are u and the plate
    normal); the plate origin; the total mass and g (static margin); the slip state ``ref``/``was_on``
    (``ref`` updated in place). Out: ``on`` (n,) the contacts; ``fb`` (3 + 2n, 3): row 0 f_r, 1 n_r
    (eq. 4), 2 the CoG, 3…3+n the forces, 3+n… the support polygon's points; ``eb[:m]`` the edge
    angles; ``ib[:m]`` the support polygon's legs (1-based). Returns (status, k contacts, m, axis legs
    a0, a1 (1-based, 0 if none), margin, static margin, body-to-plate tilt, plate tilt, peak force, slip);
    a failure of the static margin's FASM reports 10 + its status.
    ``do_margin`` False: no FASM (margin NaN, the support = the contacts in leg order); fewer than two
    contacts: margin (and static) ``no_support``."""
    n = f.shape[0]
    rows = np.empty(n, np.int64)
    k = np.int64(0)
    peak = 0.0
    for i in range(n):
        a, b, c = f[i, 0], f[i, 1], f[i, 2]
        fb[3 + i, 0], fb[3 + i, 1], fb[3 + i, 2] = a, b, c
        q = a * a + b * b + c * c
        if i == 0 or (peak == peak and (q > peak or q != q)):  # np.max: a NaN stays
            peak = q
        on[i] = found[i] and q > thr2
        if on[i]:
            rows[k] = i
            k += 1
    gx, gy, gz = cog[0], cog[1], cog[2]
    fb[2, 0], fb[2, 1], fb[2, 2] = gx, gy, gz
    P = np.empty((k, 3))  # the contacts' points and forces
    F = np.empty((k, 3))
    for t in range(k):
        for c in range(3):
            P[t, c], F[t, c] = pos[rows[t], c], f[rows[t], c]
    order = np.empty(2 * k + 2, np.int64)
    for t in range(k):
        order[t] = t  # the support without a FASM: the contacts in leg order
    m, a0, a1, margin = k, 0, 0, no_support
    if do_margin:
        w = np.empty(6)
        net_wrench(P, F, gx, gy, gz, w)
        fb[0, 0], fb[0, 1], fb[0, 2], fb[1, 0], fb[1, 1], fb[1, 2] = w[0], w[1], w[2], w[3], w[4], w[5]
        if k >= 2:
            st, m, e = fasm_points(P, gx, gy, gz, w[0], w[1], w[2], w[3], w[4], w[5],
                                   trot[0, 2], trot[1, 2], trot[2, 2], order, eb)
            if st != OK:
                return st, k, 0, 0, 0, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN
            margin = eb[e]
            a0, a1 = rows[order[e]] + 1, rows[order[e + 1 if e + 1 < m else 0]] + 1
    else:
        margin = _NAN
    for t in range(m):
        r = rows[order[t]]
        ib[t] = r + 1
        fb[3 + n + t, 0], fb[3 + n + t, 1], fb[3 + n + t, 2] = pos[r, 0], pos[r, 1], pos[r, 2]
    static = no_support
    if do_static and k >= 2:
        # fasm.static_margin: f_r = m g along down = (0, 0, -1) (|down| = 1), n_r = 0; up = plate normal
        if not (0.0 < mass < _INF and 0.0 < g < _INF):  # the static margin's failures: 10 + status
            return 10 + ERR_LOAD, k, 0, 0, 0, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN
        wg = mass * g / 1.0
        se = np.empty(k)
        st, ms, e = fasm_points(P, gx, gy, gz, wg * 0.0, wg * 0.0, wg * -1.0, 0.0, 0.0, 0.0,
                                prot[0, 2], prot[1, 2], prot[2, 2], order, se)
        if st != OK:
            return 10 + st, k, 0, 0, 0, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN
        static = se[e]
    # tilts: degrees(acos(max(-1, min(1, c)))) with Python's min/max (a NaN gives 0: min(1.0, nan) is 1.0)
    c = trot[0, 2] * prot[0, 2] + trot[1, 2] * prot[1, 2] + trot[2, 2] * prot[2, 2]  # u · plate normal
    c = c if c < 1.0 else 1.0
    rel = math.acos(c if c > -1.0 else -1.0) * DEG
    c = prot[2, 2] if prot[2, 2] < 1.0 else 1.0
    tilt = math.acos(c if c > -1.0 else -1.0) * DEG
    slip = _slip(pos, ppos, prot, on, rows, k, ref, was_on)
    return OK, k, m, a0, a1, margin, static, rel, tilt, math.sqrt(peak), slip


@njit
def estimate(force, feet, cog, thr, no_support, on):
    """``measure.estimate`` in one call (body frame): the contacts ``on`` (n,) are f_z > thr; with two
    or more, eq. (4) from the measured forces, the FASM about +z (eqs. 5–9) and the §2.2 effective
    support legs. Returns (status, k contacts, margin, axis legs a0, a1, effective legs e0, e1), legs
    1-based (0 with fewer than two contacts, where the margin is ``no_support``)."""
    n = force.shape[0]
    rows = np.empty(n, np.int64)
    k = np.int64(0)
    for i in range(n):
        on[i] = force[i, 2] > thr
        if on[i]:
            rows[k] = i
            k += 1
    if k < 2:
        return OK, k, no_support, 0, 0, 0, 0
    gx, gy, gz = cog[0], cog[1], cog[2]
    P = np.empty((k, 3))  # the contacts' points and forces
    F = np.empty((k, 3))
    for t in range(k):
        for c in range(3):
            P[t, c], F[t, c] = feet[rows[t], c], force[rows[t], c]
    w = np.empty(6)
    net_wrench(P, F, gx, gy, gz, w)
    order = np.empty(2 * k, np.int64)
    edges = np.empty(k)
    st, m, e = fasm_points(P, gx, gy, gz, w[0], w[1], w[2], w[3], w[4], w[5], 0.0, 0.0, 1.0, order, edges)
    if st != OK:
        return st, k, _NAN, 0, 0, 0, 0
    b, s = top_two(F, 0.0, 0.0, 1.0)
    return (OK, k, edges[e], rows[order[e]] + 1, rows[order[e + 1 if e + 1 < m else 0]] + 1,
            rows[b] + 1, rows[s] + 1)
