"""Compiled stability-cone rows of the foot-force QP (§4.3, eqs. 19–24, Fig. 4): the support
polygon (fasm's convex hull), the support plane and its base disk (eq. 21), the generators T_j − P_G
(eq. 22, form "facet") and the facet rows, per edge on FASM's net force (eqs. 19–20, ERRATA E5) or
on the total resultant. A line-by-line port of hexatip_gym/method/stability_cone.py's geometry (its
plain float arithmetic in the same order; the one product W A summed sequentially), which stays the
reference and the path of the cases the kernel leaves to it (``GENERAL``).
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym.kernel._jit import njit
from hexatip_gym.kernel.stance import DEGENERATE, GENERAL


@njit
def hull(p, out):
    """Convex hull of p (k ≥ 3, finite) seen along body z, CCW, into out (≥ 2k + 2): fasm._hull_2d
    (Andrew's monotone chain, with its k = 3 shortcut; fasm's k = 4 shortcut is this loop unrolled);
    its length (≥ 3), DEGENERATE (all points at one (x, y)) or GENERAL (coincident points on the hull
    or a line support: fasm's own code decides)."""
    k = p.shape[0]
    idx = np.empty(k, np.int64)
    for i in range(k):                                 # stable insertion sort: sorted(range(k), key=…)
        j = i
        while j > 0:
            q = idx[j - 1]
            a = 0
            while a < 2 and p[i, a] == p[q, a]:        # Python's list order of [x, y, z]
                a += 1
            if not p[i, a] < p[q, a]:
                break
            idx[j] = q
            j -= 1
        idx[j] = i
    i0, i1 = idx[0], idx[k - 1]
    x0, y0, x1, y1 = p[i0, 0], p[i0, 1], p[i1, 0], p[i1, 1]
    scale2 = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (0.0 < scale2 < math.inf):
        return DEGENERATE
    eps = 1e-10 * scale2                               # cross-product (area) tolerance for "collinear"
    m = 0
    if k == 3:                                         # one orientation test (fasm's shortcut)
        xm, ym = p[idx[1], 0], p[idx[1], 1]
        c = (xm - x0) * (y1 - y0) - (ym - y0) * (x1 - x0)
        if c > eps:
            out[0], out[1], out[2], m = i0, idx[1], i1, 3
        elif c < -eps:
            out[0], out[1], out[2], m = i0, i1, idx[1], 3
    else:
        for ch in range(2):                            # lower chain left to right, upper right to left
            cnt = 0
            ox = oy = ax = ay = 0.0
            for t in range(k):
                i = idx[t] if ch == 0 else idx[k - 1 - t]
                px, py = p[i, 0], p[i, 1]
                while cnt >= 2:
                    if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > eps:
                        break
                    m -= 1
                    cnt -= 1
                    ax, ay = ox, oy
                    if cnt >= 2:
                        ox, oy = p[out[m - 2], 0], p[out[m - 2], 1]
                out[m] = i
                m += 1
                cnt += 1
                ox, oy, ax, ay = ax, ay, px, py
            m -= 1                                     # each chain's last point is the other's first
    if m < 3:
        return GENERAL
    q = out[m - 1]
    px, py = p[q, 0], p[q, 1]
    lo, hi = math.inf, 0.0                             # shortest and longest edge², in the plane
    for j in range(m):
        x, y = p[out[j], 0], p[out[j], 1]
        d = (x - px) * (x - px) + (y - py) * (y - py)
        lo = min(lo, d)
        hi = max(hi, d)
        px, py = x, y
    return m if lo > 0.25e-18 * m * m * hi else GENERAL


@njit
def _disk(P, V, m, given, pn, geo):
    """Eq. (21), stability_cone._base_disk: the support plane's unit normal (fitted, §4.2, or ``pn``),
    the polygon V (m, 3) projected on it along body z, its area centroid G_s and d_min, into geo
    (n, G_s, d_min). Returns 0, DEGENERATE or GENERAL (a plane_normal that raises ValueError)."""
    k = P.shape[0]
    ox = oy = oz = 0.0
    for i in range(k):
        ox += P[i, 0]
        oy += P[i, 1]
        oz += P[i, 2]
    ox, oy, oz = ox / k, oy / k, oz / k
    if given:
        nn = math.sqrt(pn[0] * pn[0] + pn[1] * pn[1] + pn[2] * pn[2])
        if not (0.0 < nn < math.inf):
            return GENERAL
        sg = 1.0 / nn if pn[2] >= 0.0 else -1.0 / nn
        nx, ny, nz = pn[0] * sg, pn[1] * sg, pn[2] * sg
        if nz < 1e-6:
            return GENERAL
    else:                                              # least squares z = a x + b y + c (§4.2)
        sxx = sxy = syy = sxz = syz = 0.0
        for i in range(k):
            dx, dy, dz = P[i, 0] - ox, P[i, 1] - oy, P[i, 2] - oz
            sxx += dx * dx
            sxy += dx * dy
            syy += dy * dy
            sxz += dx * dz
            syz += dy * dz
        det = sxx * syy - sxy * sxy
        if not det > 1e-12 * (sxx + syy) ** 2:
            return DEGENERATE
        nx, ny, nz = -((syy * sxz - sxy * syz) / det), -((sxx * syz - sxy * sxz) / det), 1.0
        s = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / s, ny / s, nz / s
    Q = np.empty((m, 3))
    for i in range(m):                                 # (V + t z − o)·n = 0
        x, y, z = V[i, 0], V[i, 1], V[i, 2]
        Q[i, 0], Q[i, 1], Q[i, 2] = x, y, z - ((x - ox) * nx + (y - oy) * ny + (z - oz) * nz) / nz
    q0x, q0y, q0z = Q[0, 0], Q[0, 1], Q[0, 2]
    atot = cx = cy = cz = 0.0                          # triangle fan from Q0, signed areas along n
    for i in range(1, m - 1):
        ax, ay, az = Q[i, 0] - q0x, Q[i, 1] - q0y, Q[i, 2] - q0z
        bx, by, bz = Q[i + 1, 0] - q0x, Q[i + 1, 1] - q0y, Q[i + 1, 2] - q0z
        ar = (ay * bz - az * by) * nx + (az * bx - ax * bz) * ny + (ax * by - ay * bx) * nz
        atot += ar
        cx += ar * (ax + bx)
        cy += ar * (ay + by)
        cz += ar * (az + bz)
    scale2 = 0.0
    for i in range(m):
        scale2 = max(scale2, (Q[i, 0] - q0x) ** 2 + (Q[i, 1] - q0y) ** 2 + (Q[i, 2] - q0z) ** 2)
    if not atot > 1e-12 * scale2:
        return DEGENERATE
    gx, gy, gz = q0x + cx / (3.0 * atot), q0y + cy / (3.0 * atot), q0z + cz / (3.0 * atot)
    d_min = math.inf
    for i in range(m):                                 # distance from G_s to each edge line, in the plane
        j = i + 1 if i + 1 < m else 0
        px, py, pz = Q[i, 0], Q[i, 1], Q[i, 2]
        ex, ey, ez = Q[j, 0] - px, Q[j, 1] - py, Q[j, 2] - pz
        wx, wy, wz = gx - px, gy - py, gz - pz
        d = abs((ey * wz - ez * wy) * nx + (ez * wx - ex * wz) * ny + (ex * wy - ey * wx) * nz)
        d /= math.sqrt(ex * ex + ey * ey + ez * ez)
        d_min = min(d_min, d)
    geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6] = nx, ny, nz, gx, gy, gz, d_min
    return 0


@njit
def cone_rows(feet, idx, g, lam, per_edge, given, pn, G):
    """Rows G x ≤ 0 of the stability cone (eqs. 19–24, form "facet"; stability_cone.cone_rows) for
    the feet feet[idx] (k, 3) and the CoG g into G (≥ 24, 3k): the row count, DEGENERATE or GENERAL.
    ``given``: the support plane's normal is pn (else the feet's least-squares plane)."""
    k = idx.shape[0]
    if not (0.0 < lam < math.inf):
        return GENERAL                                 # (ValueError there)
    if k < 3:
        return DEGENERATE
    P = np.empty((k, 3))
    fin = math.isfinite(g[0]) and math.isfinite(g[1]) and math.isfinite(g[2])
    for i in range(k):
        for a in range(3):
            P[i, a] = feet[idx[i], a]
            fin = fin and math.isfinite(P[i, a])
    if not fin:
        return DEGENERATE
    order = np.empty(2 * k + 2, np.int64)
    m = hull(P, order)
    if m < 0:
        return m
    V = np.empty((m, 3))
    for i in range(m):
        V[i, 0], V[i, 1], V[i, 2] = P[order[i], 0], P[order[i], 1], P[order[i], 2]
    geo = np.empty(7)
    code = _disk(P, V, m, given, pn, geo)
    if code != 0:
        return code
    nx, ny, nz, rho = geo[0], geo[1], geo[2], lam * geo[6]
    # the cone's axis ĉ and the paper's T1..T4 (eq. 22): the pyramid's generators t_j = T_j − P_G
    c0x, c0y, c0z = geo[3] - g[0], geo[4] - g[1], geo[5] - g[2]
    c0n = math.sqrt(c0x ** 2 + c0y ** 2 + c0z ** 2)
    if not -(c0x * nx + c0y * ny + c0z * nz) > 1e-9 * max(1.0, c0n):
        return DEGENERATE                              # the CoG must lie strictly above the plane
    ch = np.array([c0x / c0n, c0y / c0n, c0z / c0n])
    u = np.empty((2, 3))                               # body x, y projected on the plane, unit
    u[0, 0], u[0, 1], u[0, 2] = 1.0 - nx * nx, -nx * ny, -nx * nz
    u[1, 0], u[1, 1], u[1, 2] = -ny * nx, 1.0 - ny * ny, -ny * nz
    for j in range(2):
        s = math.sqrt(u[j, 0] * u[j, 0] + u[j, 1] * u[j, 1] + u[j, 2] * u[j, 2])
        u[j, 0], u[j, 1], u[j, 2] = u[j, 0] / s, u[j, 1] / s, u[j, 2] / s
    t = np.empty((4, 3))
    for j in range(4):                                 # T1..T4 = G_s + ρ (ĝx, ĝy, −ĝx, −ĝy)
        sg = 1.0 if j < 2 else -1.0
        for a in range(3):
            t[j, a] = (geo[3 + a] + rho * (sg * u[j % 2, a])) - g[a]
    N = np.empty((4, 3))                               # facet normals ∝ t_q × t_q+1, N·ĉ < 0
    for q in range(4):
        ax, ay, az = t[q, 0], t[q, 1], t[q, 2]
        bx, by, bz = t[(q + 1) % 4, 0], t[(q + 1) % 4, 1], t[(q + 1) % 4, 2]
        fx, fy, fz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        s = math.sqrt(fx * fx + fy * fy + fz * fz)
        if fx * ch[0] + fy * ch[1] + fz * ch[2] > 0.0:
            s = -s
        N[q, 0], N[q, 1], N[q, 2] = fx / s, fy / s, fz / s
    return _rows(P, g, V, m, N, per_edge, G)


@njit
def _rows(P, g, V, m, N, per_edge, G):
    """The rows from the facet normals N: per edge on FASM's net force f*_i = −V_i x (eqs. 19–20 with
    ERRATA E5, FASM's edge data of eqs. 5–6 as stability_cone._edge_data), or on f_r = −Σ f_j."""
    k = P.shape[0]
    E = np.empty((m, 7))                               # per edge: â, b̂ = â × l̂, ‖l‖
    for i in range(m):
        j = i + 1 if i + 1 < m else 0
        ax, ay, az = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
        s = math.sqrt(ax * ax + ay * ay + az * az)
        ax, ay, az = ax / s, ay / s, az / s
        qx, qy, qz = V[j, 0] - g[0], V[j, 1] - g[1], V[j, 2] - g[2]
        s = qx * ax + qy * ay + qz * az
        lx, ly, lz = qx - s * ax, qy - s * ay, qz - s * az
        ln = math.sqrt(lx * lx + ly * ly + lz * lz)
        if not ln > 1e-9 * math.sqrt(qx * qx + qy * qy + qz * qz):
            return DEGENERATE                          # the CoG lies on an edge line (‖l_i‖ = 0)
        ux, uy, uz = lx / ln, ly / ln, lz / ln
        E[i, 0], E[i, 1], E[i, 2] = ax, ay, az
        E[i, 3], E[i, 4], E[i, 5] = ay * uz - az * uy, az * ux - ax * uz, ax * uy - ay * ux
        E[i, 6] = ln
    if not per_edge:                                   # N_q·f_r ≤ 0 on f_r = −Σ f_j
        for q in range(4):
            for j in range(k):
                for a in range(3):
                    G[q, 3 * j + a] = -N[q, a]
        return 4
    if 4 * m > G.shape[0]:
        return GENERAL
    # per edge: N_q·f*_i = −N_q·(E − ââᵀ)F + (N_q·b̂/‖l‖)(â·M), a row W on the wrench (F, M) = A x
    A6 = np.zeros((6, 3 * k))                          # eq. (17)'s A, r_j = P_j − P_G (ERRATA E5)
    for j in range(k):
        rx, ry, rz = P[j, 0] - g[0], P[j, 1] - g[1], P[j, 2] - g[2]
        c = 3 * j
        A6[0, c], A6[1, c + 1], A6[2, c + 2] = 1.0, 1.0, 1.0
        A6[3, c + 1], A6[3, c + 2] = -rz, ry
        A6[4, c], A6[4, c + 2] = rz, -rx
        A6[5, c], A6[5, c + 1] = -ry, rx
    w = np.empty(6)
    for i in range(m):
        for q in range(4):
            s = N[q, 0] * E[i, 0] + N[q, 1] * E[i, 1] + N[q, 2] * E[i, 2]
            c = (N[q, 0] * E[i, 3] + N[q, 1] * E[i, 4] + N[q, 2] * E[i, 5]) / E[i, 6]
            for a in range(3):
                w[a] = s * E[i, a] - N[q, a]
                w[3 + a] = c * E[i, a]
            for col in range(3 * k):
                v = 0.0
                for e in range(6):
                    v += w[e] * A6[e, col]
                G[4 * i + q, col] = v
    return 4 * m
