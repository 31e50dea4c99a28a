"""Compiled kernels of the stance force control (§4.3): the posture fit and eq. (16)'s wrench, the
least-squares ground (§4.2), the foot-force QP's matrices (eqs. 17–18) and the stability-cone rows
(eqs. 19–24), and the joint forces after the solve.

A control tick is ``stance_pre`` (everything up to the QP's matrices, written into the ForceQP's
per-k workspace ``ws``), optionally ``stance_cone.cone_rows`` and ``put_rows`` (the cone's rows into it), the
DAQP call on views of ``ws``, then ``stance_post`` (forces, −Jᵀf, clipping, the numbers the cone's
dropping rules need). :class:`~hexatip_gym.method.force_qp.ForceQP` builds through ``qp_build`` /
``qp_post`` too, so the controller's path and ``ForceQP.solve`` give the same bits.

Each function is a line-by-line port of the Python/numpy code it replaced (tests/reference_stance.py
keeps that code; tests/test_kernel_stance.py compares): the same IEEE operations in the same order
where the old code was plain float arithmetic (tangent frames, widening, cone geometry, hull), and
sequential sums where it was a BLAS product (posture fit, H = A″ᵀA″, the wrench rows of the cone),
which may differ from numpy's in the last bits (numerics version 2).

Return codes: 0 done; ``PLANE`` the ground needs numpy's general fit (collinear feet) or the feet are
not finite (fit_plane raises); ``GENERAL`` a case ForceQP.solve handles in Python (non-finite data:
its flagged fallback). The cone kernels return the row count, ``DEGENERATE`` (the cone is undefined:
DegenerateConeError) or ``GENERAL`` (a case the Python geometry handles: a hull with coincident
points or a line support, or misuse that raises ValueError there).
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym.kernel._jit import njit

PLANE, GENERAL, DEGENERATE = 1, -2, -1
_INV_SQRT2 = 1.0 / math.sqrt(2.0)
RELAX_MARGIN = 0.02        # force_qp.RELAX_MARGIN (kept equal there; test_kernel_stance checks)

# the controller's constants ``par`` (StanceController._par)
P_KP, P_KD, P_M, P_I, P_G, P_MU, P_FS, P_MG, P_COEF, P_LEN = 0, 1, 2, 3, 6, 7, 8, 9, 10, 22
# the tick's numbers ``out``: wrench, posture displacement, raw ground normal (the caller's), unit
# normal of the QP rows, pyramid μ, orientation d and its flag, then stance_post's: violation (N),
# objective (N²), Σ f, force-tracking error (m g), carried and demanded normal load (N), and r = P − P_G
(O_WRENCH, O_DISP, O_NORMAL, O_NS, O_MU, O_D, O_HASD, O_VIOL, O_OBJ, O_FSUM, O_FTRACK, O_LOAD, O_DEMAND,
 O_R, O_LEN) = 0, 6, 12, 15, 18, 19, 22, 23, 24, 25, 28, 29, 30, 31, 49


@njit
def layout(k, ne):
    """Offsets in the workspace of k feet and ne extra rows: A″ (6+3k, 3k), H (3k, 3k), f (3k),
    nsb (6+3k), B (k+5k+ne, 3k), bb (k+5k+ne), bl (5k+ne), and the size (see force_qp._KData)."""
    n, nf = 3 * k, 5 * k
    nr = k + nf + ne
    o_h = (6 + n) * n
    o_f = o_h + n * n
    o_nsb = o_f + n
    o_b = o_nsb + 6 + n
    o_bb = o_b + nr * n
    o_bl = o_bb + nr
    return o_h, o_f, o_nsb, o_b, o_bb, o_bl, o_bl + nf + ne


# ---------------------------------------------------------------------------------------- QP rows
@njit
def frames(ns, dx, dy, dz, has_d, out):
    """Tangent bases (t1, t2) per unit normal of ns (nn, 3) into out (nn, 6): force_qp.tangent_basis."""
    nn = ns.shape[0]
    turned = has_d
    if has_d:
        for i in range(nn):
            nx, ny, nz = ns[i, 0], ns[i, 1], ns[i, 2]
            p = nx * dx + ny * dy + nz * dz
            ex, ey, ez = dx - p * nx, dy - p * ny, dz - p * nz
            nd = math.sqrt(ex * ex + ey * ey + ez * ez)
            if not nd > 1e-9:
                turned = False                         # one degenerate foot: default basis for all
                break
            ex, ey, ez = ex / nd, ey / nd, ez / nd
            # t1 = (ê − n × ê)/√2: ê on the bisector of t1 and t2 = n × t1, i.e. on a pyramid edge
            ax = (ex - (ny * ez - nz * ey)) * _INV_SQRT2
            ay = (ey - (nz * ex - nx * ez)) * _INV_SQRT2
            az = (ez - (nx * ey - ny * ex)) * _INV_SQRT2
            out[i, 0], out[i, 1], out[i, 2] = ax, ay, az
            out[i, 3], out[i, 4], out[i, 5] = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax
    if turned:
        return
    for i in range(nn):
        nx, ny, nz = ns[i, 0], ns[i, 1], ns[i, 2]
        if abs(nx) > 0.9:                              # body y projected on the ground plane
            ax, ay, az = -(ny * nx), 1.0 - ny * ny, -(ny * nz)
        else:                                          # body x projected on the ground plane
            ax, ay, az = 1.0 - nx * nx, -(nx * ny), -(nx * nz)
        t = math.sqrt(ax * ax + ay * ay + az * az)
        if t == 0.0:
            t = math.nan
        ax, ay, az = ax / t, ay / t, az / t
        out[i, 0], out[i, 1], out[i, 2] = ax, ay, az
        out[i, 3], out[i, 4], out[i, 5] = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax


@njit
def widened(ns, b, mu, fs, dx, dy, dz, has_d):
    """(μ, has_d, d) of the pyramid for the demand b[:3] (issue #11, ForceQP._widened): μ, or widened
    to min(ρ (1 + RELAX_MARGIN), μ / fs) and turned toward the demand when its own ratio ρ needs it."""
    nx = ny = nz = 0.0
    for i in range(ns.shape[0]):
        nx, ny, nz = nx + ns[i, 0], ny + ns[i, 1], nz + ns[i, 2]
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    fx, fy, fz = b[0], b[1], b[2]
    fn = (fx * nx + fy * ny + fz * nz) / nn if nn > 0.0 else 0.0
    if not fn > 0.0:
        return mu, has_d, dx, dy, dz                  # the ground is not pressed: nothing to widen
    s = fn / nn
    tx, ty, tz = fx - s * nx, fy - s * ny, fz - s * nz
    want = math.sqrt(tx * tx + ty * ty + tz * tz) / fn * (1.0 + RELAX_MARGIN)
    if not want > mu:
        return mu, has_d, dx, dy, dz
    cap = mu / fs
    if cap < want:
        want = cap
    if has_d:
        return want, True, dx, dy, dz
    return want, True, fx, fy, fz


@njit
def qp_build(ws, k, ne, r, b, ns, mu, dx, dy, dz, has_d, qc):
    """Fill the workspace with the scaled problem (eq. 18; force_qp._KData): the lever arms in A″,
    H = A″ᵀA″, f = A″ᵀ nsb and the foot rows with the pyramid at μ (oriented by d); extra rows:
    :func:`put_rows`. ``qc``: √(2 S_T) with the signs of [r]× per entry of A″'s rows 3..5 (6), then
    −√(2S)/(m g) (6), the scale of b in nsb."""
    o_h, o_f, o_nsb, o_b, o_bb, o_bl, _ = layout(k, ne)
    n, nf = 3 * k, 5 * k
    for i in range(k):
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        c = 3 * i
        # rows 3..5 of A″: √(2 S_T) [r_i]×, [r]× = [[0, −r_z, r_y], [r_z, 0, −r_x], [−r_y, r_x, 0]]
        ws[3 * n + c + 1] = rz * qc[0]
        ws[3 * n + c + 2] = ry * qc[1]
        ws[4 * n + c + 0] = rz * qc[2]
        ws[4 * n + c + 2] = rx * qc[3]
        ws[5 * n + c + 0] = ry * qc[4]
        ws[5 * n + c + 1] = rx * qc[5]
    for j in range(6):
        ws[o_nsb + j] = b[j] * qc[6 + j]
    # H = A″ᵀA″ (rows 0..5 dense, the regulariser's rows 6.. diagonal), f = A″ᵀ nsb
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for q in range(6):
                s += ws[q * n + i] * ws[q * n + j]
            if i == j:
                w = ws[(6 + i) * n + i]
                s += w * w
            ws[o_h + i * n + j] = s
            ws[o_h + j * n + i] = s
        s = 0.0
        for q in range(6):
            s += ws[q * n + i] * ws[o_nsb + q]
        ws[o_f + i] = s
    # the foot rows: [n, t1 − c n, −t1 − c n, t2 − c n, −t2 − c n] in Acon, −n in row i of B
    nn = ns.shape[0]
    fr = np.empty((nn, 6))
    frames(ns, dx, dy, dz, has_d, fr)
    cm = mu * _INV_SQRT2
    for i in range(k):
        s = i if nn > 1 else 0
        nx, ny, nz = ns[s, 0], ns[s, 1], ns[s, 2]
        cx, cy, cz = cm * nx, cm * ny, cm * nz
        ax, ay, az, bx, by, bz = fr[s, 0], fr[s, 1], fr[s, 2], fr[s, 3], fr[s, 4], fr[s, 5]
        o = o_b + (k + 5 * i) * n + 3 * i
        ws[o], ws[o + 1], ws[o + 2] = nx, ny, nz
        o += n
        ws[o], ws[o + 1], ws[o + 2] = ax - cx, ay - cy, az - cz
        o += n
        ws[o], ws[o + 1], ws[o + 2] = -ax - cx, -ay - cy, -az - cz
        o += n
        ws[o], ws[o + 1], ws[o + 2] = bx - cx, by - cy, bz - cz
        o += n
        ws[o], ws[o + 1], ws[o + 2] = -bx - cx, -by - cy, -bz - cz
        o = o_b + i * n + 3 * i
        ws[o], ws[o + 1], ws[o + 2] = -nx, -ny, -nz


@njit
def put_rows(ws, k, ne, G, h, m, mg):
    """Rows 0..m−1 of G x ≤ h as the workspace's extra rows: G scaled to unit rows (a row's
    residual is then a force), h to units of m g; (near-)zero rows are left unscaled."""
    o_h, o_f, o_nsb, o_b, o_bb, o_bl, _ = layout(k, ne)
    n, nf = 3 * k, 5 * k
    for j in range(m):
        s = 0.0
        for c in range(n):
            s += G[j, c] * G[j, c]
        nrm = math.sqrt(s)
        if not nrm > 1e-12:
            nrm = 1.0
        o = o_b + (k + nf + j) * n
        for c in range(n):
            ws[o + c] = G[j, c] / nrm
        ws[o_bb + k + nf + j] = h[j] / (nrm * mg)


@njit
def _post(ws, k, ne, m, x, mg, forces):
    """(violation in N, objective of eq. 17 in N²) of the scaled solution x, forces = x m g."""
    o_h, o_f, o_nsb, o_b, o_bb, o_bl, _ = layout(k, ne)
    n, nf = 3 * k, 5 * k
    top = -math.inf                                    # max over the rows of B x − bb (all "≤ 0")
    for row in range(k + nf + m):
        o = o_b + row * n
        s = 0.0
        if row < k + nf:                               # a foot's row: its own 3 columns only
            c = 3 * (row if row < k else (row - k) // 5)
            s = ws[o + c] * x[c] + ws[o + c + 1] * x[c + 1] + ws[o + c + 2] * x[c + 2]
        else:
            for c in range(n):
                s += ws[o + c] * x[c]
        s -= ws[o_bb + row]
        if s > top:
            top = s
    viol = max(0.0, top) * mg
    ee = 0.0                                           # e = A″x + nsb: √(2S)∘(A x − b_s) and √(2κW)∘x
    for q in range(6 + n):
        if q < 6:
            s = 0.0
            for c in range(n):
                s += ws[q * n + c] * x[c]
        else:
            s = ws[q * n + q - 6] * x[q - 6]
        s += ws[o_nsb + q]
        ee += s * s
    for i in range(k):
        for c in range(3):
            forces[i, c] = x[3 * i + c] * mg
    return viol, 0.5 * ee * mg * mg


@njit
def qp_post(ws, k, ne, m, x, mg, forces):
    """:func:`_post` for ForceQP: (finite, violation N, objective N²)."""
    for c in range(x.shape[0]):
        if not math.isfinite(x[c]):
            return False, 0.0, 0.0
    viol, obj = _post(ws, k, ne, m, x, mg, forces)
    return True, viol, obj


# ---------------------------------------------------------------------------------------- ground
@njit
def plane_lsq(p, out):
    """ground.fit_plane's closed-form path (§4.2: least squares z = a x + b y + c through p (k, 3),
    k ≥ 3): unit normal into out[0:3], centroid into out[3:6]; True, or False when numpy's general
    fit must decide (non-finite points, k < 3, or an (x, y) cloud too close to collinear)."""
    k = p.shape[0]
    cx = cy = cz = 0.0
    for i in range(k):
        if not (math.isfinite(p[i, 0]) and math.isfinite(p[i, 1]) and math.isfinite(p[i, 2])):
            return False
        cx += p[i, 0]
        cy += p[i, 1]
        cz += p[i, 2]
    cx /= k
    cy /= k
    cz /= k
    out[3], out[4], out[5] = cx, cy, cz
    if k < 3:
        return False
    sxx = syy = sxy = sxz = syz = 0.0
    for i in range(k):
        dx, dy, dz = p[i, 0] - cx, p[i, 1] - cy, p[i, 2] - cz
        sxx += dx * dx
        syy += dy * dy
        sxy += dx * dy
        sxz += dx * dz
        syz += dy * dz
    det = sxx * syy - sxy * sxy
    if not det > 1e-6 * max(sxx * syy, 1e-300):
        return False
    a = (sxz * syy - syz * sxy) / det
    b = (syz * sxx - sxz * sxy) / det
    s = math.sqrt(a * a + b * b + 1.0)                 # normal (−a, −b, 1)/‖·‖, normal·z > 0
    out[0], out[1], out[2] = -a / s, -b / s, 1.0 / s
    return True


# ---------------------------------------------------------------------------------------- a tick
@njit
def stance_pre(feet, jac, qd, quat, gyro, cog, p_ref, p_vel, has_vel, idx, pinv, par, given_normal,
               ws, ne, out):
    """Posture fit → posture PD → eq. (16) wrench (ERRATA E6) → ground normal → the QP's matrices.

    Stance feet ``idx`` (k ≥ 2); ``pinv`` (6, 3k) the posture fit's pseudo-inverse (cached by the
    controller); ``given_normal``: the ground normal is out[O_NORMAL:+3] (else fitted, §4.2; +z for
    k = 2). Writes wrench, disp, normals, μ, d and r = P − P_G into ``out``, the problem into ``ws``.
    Returns 0, PLANE (fit_plane must decide; nothing built) or GENERAL (non-finite: nothing built).
    """
    k = idx.shape[0]
    n = 3 * k
    pts = np.empty((k, 3))
    ev = np.empty(n)
    fv = np.empty(n)
    for i in range(k):
        leg = idx[i]
        for a in range(3):
            pts[i, a] = feet[leg, a]
            ev[3 * i + a] = feet[leg, a] - p_ref[leg, a]
            v = jac[leg, a, 0] * qd[leg, 0] + jac[leg, a, 1] * qd[leg, 1] + jac[leg, a, 2] * qd[leg, 2]
            fv[3 * i + a] = v - p_vel[leg, a] if has_vel else v
    # a ground-fixed foot at p_ref appears at p_ref − d + p_ref × φ: least squares over the feet
    kp, kd = par[P_KP], par[P_KD]
    acc = np.empty(6)
    for q in range(6):
        s = 0.0
        t = 0.0
        for j in range(n):
            s += pinv[q, j] * ev[j]
            t += pinv[q, j] * fv[j]
        out[O_DISP + q] = s
        acc[q] = -kp * s - kd * t                      # desired (linear, angular) body acceleration
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    g = par[P_G]
    # third row of R (world←body) = body-frame components of world z; g_b = −g · that row
    gb0 = -g * (2 * (qx * qz - qy * qw))
    gb1 = -g * (2 * (qy * qz + qx * qw))
    gb2 = -g * (1 - 2 * (qx * qx + qy * qy))
    m = par[P_M]
    w0, w1, w2 = gyro[0], gyro[1], gyro[2]
    i0, i1, i2 = par[P_I], par[P_I + 1], par[P_I + 2]
    iw0, iw1, iw2 = i0 * w0, i1 * w1, i2 * w2
    b = np.empty(6)
    b[0], b[1], b[2] = m * (acc[0] - gb0), m * (acc[1] - gb1), m * (acc[2] - gb2)
    # eq. (16) with ERRATA E6: T = I ω̇ + ω × I ω
    b[3] = i0 * acc[3] + (w1 * iw2 - w2 * iw1)
    b[4] = i1 * acc[4] + (w2 * iw0 - w0 * iw2)
    b[5] = i2 * acc[5] + (w0 * iw1 - w1 * iw0)
    for j in range(6):
        out[O_WRENCH + j] = b[j]
    r = np.empty((k, 3))
    for i in range(k):
        for a in range(3):
            r[i, a] = pts[i, a] - cog[a]
            out[O_R + 3 * i + a] = r[i, a]
    if not given_normal:
        if k >= 3:
            pl = np.empty(6)
            if not plane_lsq(pts, pl):
                return PLANE
            out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = pl[0], pl[1], pl[2]
        else:
            out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = 0.0, 0.0, 1.0
    # the QP's unit normal (force_qp._unit) and the finite-input check of ForceQP.solve
    nx, ny, nz = out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2]
    nn = nx * nx + ny * ny + nz * nz
    if not (nn > 1e-18 and nn < math.inf):            # zero, NaN or huge: ForceQP.solve decides
        return GENERAL
    if nn != 1.0:
        s = math.sqrt(nn)
        nx, ny, nz = nx / s, ny / s, nz / s
    fin = math.isfinite(b[0] + b[1] + b[2] + b[3] + b[4] + b[5])
    for j in range(n):
        fin = fin and math.isfinite(out[O_R + j])
    if not fin:
        return GENERAL
    ns = np.empty((1, 3))
    ns[0, 0], ns[0, 1], ns[0, 2] = nx, ny, nz
    out[O_NS], out[O_NS + 1], out[O_NS + 2] = nx, ny, nz
    mu, has_d, dx, dy, dz = par[P_MU], fin, b[0], b[1], b[2]    # tangent = F (finite here)
    if par[P_FS] > 0.0:
        mu, has_d, dx, dy, dz = widened(ns, b, mu, par[P_FS], dx, dy, dz, has_d)
    out[O_MU], out[O_D], out[O_D + 1], out[O_D + 2] = mu, dx, dy, dz
    out[O_HASD] = 1.0 if has_d else 0.0
    qp_build(ws, k, ne, r, b, ns, mu, dx, dy, dz, has_d, par[P_COEF:P_COEF + 12].copy())
    return 0


@njit
def joint_forces(jac, idx, forces, flim, motor):
    """τ_i = −J_iᵀ f_i for the stance legs (the leg pushes on the ground with −f_i), clipped to the
    joint force limits; motor (6, 3) is left as it is for the other legs."""
    for i in range(idx.shape[0]):
        leg = idx[i]
        for a in range(3):
            s = jac[leg, 0, a] * forces[i, 0] + jac[leg, 1, a] * forces[i, 1] + jac[leg, 2, a] * forces[i, 2]
            v = -s
            lim = flim[a]
            if v > lim:
                v = lim
            if v < -lim:
                v = -lim
            motor[leg, a] = v


@njit
def stance_post(x, ws, ne, m, mg, forces, out, jac, idx, flim, motor):
    """After the solve: forces, violation and objective (as ForceQP), τ = −Jᵀf clipped, and for the
    cone's dropping rules Σ f, its tracking error |Σ f − F| / (m g), the carried and the demanded
    load along the ground normal. Returns (finite x, violation N, objective N²); nothing is written
    for a non-finite x."""
    k = idx.shape[0]
    for c in range(x.shape[0]):
        if not math.isfinite(x[c]):
            return False, 0.0, 0.0
    viol, obj = _post(ws, k, ne, m, x, mg, forces)
    out[O_VIOL], out[O_OBJ] = viol, obj
    joint_forces(jac, idx, forces, flim, motor)
    sx = sy = sz = 0.0
    for i in range(k):
        sx += forces[i, 0]
        sy += forces[i, 1]
        sz += forces[i, 2]
    out[O_FSUM], out[O_FSUM + 1], out[O_FSUM + 2] = sx, sy, sz
    ex, ey, ez = sx - out[O_WRENCH], sy - out[O_WRENCH + 1], sz - out[O_WRENCH + 2]
    out[O_FTRACK] = math.sqrt(ex * ex + ey * ey + ez * ez) / mg
    nx, ny, nz = out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2]
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nn > 0.0:
        nx, ny, nz = nx / nn, ny / nn, nz / nn
        out[O_DEMAND] = out[O_WRENCH] * nx + out[O_WRENCH + 1] * ny + out[O_WRENCH + 2] * nz
        out[O_LOAD] = sx * nx + sy * ny + sz * nz
    else:
        out[O_DEMAND] = out[O_LOAD] = 0.0
    return True, viol, obj
