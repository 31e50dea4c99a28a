"""Compiled per-leg loops of the §5.1 tripod gait (numerics v2, issue #24).

* :func:`foot_reference`: :meth:`TripodGait.foot_reference`, the planned feet and their velocities.
* :func:`gait_update`: the part of :meth:`GaitRunner._gait_update` that runs every tick — which legs have
  something to do now (a planned lift-off, a planned touchdown, a touchdown search that found ground
  or ran out) and the moving stance references; the legs it flags are then handled in Python (events,
  terrain, step measurement), rarely.
* :func:`gait_after`: :meth:`GaitRunner.after_control` while the gait runs — the stance legs' damping
  feed-forward and the swing and searching legs' servo targets (inverse of eq. (1), velocity lead).

Few, medium-size functions (each compiled function costs compile time), and no literal flags between them
(a literal argument is a compilation of its own at each call site).

The schedule is ``TripodGait``'s: ``first_lo`` (6,) the legs' first lift-off times, ``gp`` its constants
(:data:`GP_FIELDS`).  Arithmetic is the Python code's, operation for operation (powers by ``math.pow``,
as Python's ``**`` on floats).
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym.kernel._jit import njit

STANCE, SWING, SEARCH, HOLD, RECOVERY = range(5)     # a leg's gait mode (envs/gait_driver.py)
GP_FIELDS = ("cycle_s", "swing_s", "speed", "half_stroke", "move_start_s", "lift_height", "ex", "ey")
# gait_after's leg constants (leg_constants): coxa (6,3), signed L1 (6,), L2, the servo lead kv/kp (3,), the
# joint range (3,) × 2, the stance damping kv (3,), the touchdown search's press speed and depth
LC_COXA, LC_L1, LC_L2, LC_LEAD, LC_QLO, LC_QHI, LC_KV, LC_PRESS, LC_LEN = 0, 18, 24, 25, 28, 31, 34, 37, 39
EPS = 1e-12


def leg_constants(coxa, l1, l2, lead, q_lo, q_hi, kv_stance, press_speed, press_depth) -> np.ndarray:
    """gait_after's ``lc`` (LC_*), float64."""
    parts = [np.ravel(coxa), l1, [l2], lead, q_lo, q_hi, kv_stance, [press_speed, press_depth]]
    return np.concatenate([np.asarray(p, dtype=np.float64) for p in parts])


@njit
def _hermite5(p0, v0, p1, v1, T, t):
    """Scalar quintic with p, v given and zero acceleration at both ends: (p(t), v(t)) (control/gait.py)."""
    d = p1 - p0
    c3 = (20 * d - (8 * v1 + 12 * v0) * T) / (2 * math.pow(T, 3.0))
    c4 = (-30 * d + (14 * v1 + 16 * v0) * T) / (2 * math.pow(T, 4.0))
    c5 = (12 * d - 6 * (v1 + v0) * T) / (2 * math.pow(T, 5.0))
    p = p0 + t * (v0 + t * t * (c3 + t * (c4 + t * c5)))
    v = v0 + t * t * (3 * c3 + t * (4 * c4 + t * 5 * c5))
    return p, v


@njit
def _foot_reference_into(t, first_lo, gp, nominal, lo_feet, pos, vel):
    """Planned feet (6,3) and velocities at time t into ``pos``, ``vel``; ``lo_feet`` (6,3): swings start
    from these feet (the feet at their latest lift-off) and blend to the plan; (0,3): from the plan's own
    lift-off points (control/gait.py).  (A flag argument would be a literal at each compiled call site, and
    each literal a compilation of its own.)"""
    use_lo = lo_feet.shape[0] == 6
    T, Tsw, v, half, t_move, hl, ex, ey = gp[0], gp[1], gp[2], gp[3], gp[4], gp[5], gp[6], gp[7]
    vb = v if t >= t_move - EPS else 0.0
    for i in range(6):
        t0 = first_lo[i]
        nx, ny, nz = nominal[i, 0], nominal[i, 1], nominal[i, 2]
        k = math.floor((t - t0) / T + EPS) if t >= t0 else -1
        lo = t0 + k * T
        if k < 0 or t >= lo + Tsw - EPS:              # stance
            td0 = t0 + Tsw
            if t >= td0 - EPS:
                s = half - v * (t - (td0 + math.floor((t - td0) / T + EPS) * T))
            else:
                dt = t - t_move
                s = -v * (dt if dt > 0.0 else 0.0)
            pos[i, 0], pos[i, 1], pos[i, 2] = nx + s * ex, ny + s * ey, nz
            vel[i, 0], vel[i, 1], vel[i, 2] = -vb * ex, -vb * ey, 0.0
            continue
        tl = lo - 1e-9
        v0 = v if tl >= t_move - EPS else 0.0
        v1 = v if lo + Tsw >= t_move - EPS else 0.0
        if not use_lo:
            dl = tl - t_move
            s_lo = -v * (dl if dl > 0.0 else 0.0) if k == 0 else half - v * (T - Tsw - 1e-9)
            bx, by, z0 = nx, ny, nz
        else:
            px, py, z0 = lo_feet[i, 0], lo_feet[i, 1], lo_feet[i, 2]
            s_lo = (px - nx) * ex + (py - ny) * ey
            bx, by = px - s_lo * ex, py - s_lo * ey
        tau = t - lo
        ss, ds = _hermite5(s_lo, -v0, half, -v1, Tsw, tau)
        sig = tau / Tsw
        s1 = 1.0 - sig            # the lift bump 64 σ³ (1 − σ)³ and the quintic smoothstep (gait.py)
        b = 64.0 * math.pow(sig, 3.0) * math.pow(s1, 3.0)
        db = 64.0 * 3.0 * math.pow(sig, 2.0) * math.pow(s1, 2.0) * (s1 - sig)
        bl = math.pow(sig, 3.0) * (10 - 15 * sig + 6 * sig * sig)
        dbl = 30 * sig * sig * math.pow(1 - sig, 2.0)
        lx, ly = bx - nx, by - ny                 # across-e error of the lift-off point, closed by the blend
        pos[i, 0] = bx + ss * ex - lx * bl
        pos[i, 1] = by + ss * ey - ly * bl
        pos[i, 2] = z0 + (nz - z0) * bl + hl * b
        vel[i, 0] = ds * ex - lx * dbl / Tsw
        vel[i, 1] = ds * ey - ly * dbl / Tsw
        vel[i, 2] = (nz - z0) * dbl / Tsw + hl * db / Tsw


@njit
def foot_reference(t, first_lo, gp, nominal, lo_feet):
    """(pos, vel) (6,3) of :meth:`TripodGait.foot_reference` at time t (``lo_feet``: (6,3) or (0,3))."""
    pos = np.empty((6, 3))
    vel = np.empty((6, 3))
    _foot_reference_into(t, first_lo, gp, nominal, lo_feet, pos, vel)
    return pos, vel


@njit
def stance_references(t, first_lo, gp, nominal, dz, ref_offset, has_offset):
    """The stance controller's moving references: the plan, each foot raised by its ground step ``dz``
    and (after a resume, ``has_offset``) shifted by ``ref_offset`` (6,3)."""
    pos = np.empty((6, 3))
    vel = np.empty((6, 3))
    _foot_reference_into(t, first_lo, gp, nominal, np.empty((0, 3)), pos, vel)
    for i in range(6):
        pos[i, 2] += dz[i]
        if has_offset:
            for j in range(3):
                pos[i, j] += ref_offset[i, j]
    return pos, vel


@njit
def gait_update(t, first_lo, gp, nominal, mode, liftoff_t, search_t0, force, threshold, search_s, dz,
                ref_offset, has_offset):
    """(n, flags (6,) bool, pos, vel): the legs with something to do at t — not in recovery, and a planned
    swing begins (its lift-off time is not the leg's last), or a swing's planned touchdown has come, or
    a searching foot's normal force exceeds ``threshold`` or its search has lasted over ``search_s`` —
    their number n, and :func:`stance_references` (before those legs are handled)."""
    T, Tsw = gp[0], gp[1]
    flags = np.zeros(6, dtype=np.bool_)
    n = 0
    for i in range(6):
        m = mode[i]
        if m == RECOVERY:
            continue
        t0 = first_lo[i]                # TripodGait.swing_interval of leg i + 1 at t
        swinging, lo = False, 0.0
        if t >= t0:
            k = math.floor((t - t0) / T + EPS)
            lo = t0 + k * T
            swinging = t < lo + Tsw - EPS
        if swinging and lo != liftoff_t[i]:
            act = True
        elif m == SWING and not swinging:
            act = True
        else:
            act = m == SEARCH and (force[i, 2] > threshold or t - search_t0[i] > search_s)
        if act:
            flags[i] = True
            n += 1
    pos, vel = stance_references(t, first_lo, gp, nominal, dz, ref_offset, has_offset)
    return n, flags, pos, vel


@njit
def _clip(v, lo, hi):
    """np.clip of one value (NaN stays NaN)."""
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


@njit
def gait_after(t, first_lo, gp, nominal, lo_feet, mode, search_t0, dz, lc, servo, stance, jac, vref, has_vref,
               force_limit, motor):
    """After the stance forces (GaitRunner.after_control), with the legs' constants ``lc`` (LC_*):

    * ``has_vref`` (the stance references move): the damping feed-forward, motor += kv q̇ at the stance
      legs' reference joint velocities q̇ = J⁻¹ v_ref (each 3×3 system by Cramer's rule; nothing at all
      when a Jacobian is singular, as np.linalg.solve refuses), then every joint force of ``motor``
      clipped to ±``force_limit``;
    * the servo targets for time t (the tick's end) of the swinging and searching legs into ``servo``:
      the planned foot (a searching foot keeps moving back with the stance reference and is lowered at
      the press speed down to the press depth), its joints by the exact inverse of eq. (1) (a foot out
      of reach keeps its target), led by the servo lag · q̇ (q̇ = J⁻¹ v in closed form), clipped to the
      joint range."""
    if has_vref:
        qd = np.empty((6, 3))
        ok, any_stance = True, False
        for i in range(6):
            if not stance[i]:
                continue
            any_stance = True
            a = jac[i]
            c0 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]        # cofactors of the first row
            c1 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
            c2 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
            det = a[0, 0] * c0 + a[0, 1] * c1 + a[0, 2] * c2
            if det == 0.0:
                ok = False
                break
            b0, b1, b2 = vref[i, 0], vref[i, 1], vref[i, 2]
            qd[i, 0] = (b0 * c0 + b1 * (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2])
                        + b2 * (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1])) / det
            qd[i, 1] = (b0 * c1 + b1 * (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0])
                        + b2 * (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2])) / det
            qd[i, 2] = (b0 * c2 + b1 * (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1])
                        + b2 * (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0])) / det
        if ok and any_stance:
            for i in range(6):
                for j in range(3):
                    if stance[i]:
                        motor[i, j] += lc[LC_KV + j] * qd[i, j]
                    motor[i, j] = _clip(motor[i, j], -force_limit[j], force_limit[j])
    any_moving = False
    for i in range(6):
        any_moving = any_moving or mode[i] == SWING or mode[i] == SEARCH
    if not any_moving:
        return
    pos = np.empty((6, 3))
    vel = np.empty((6, 3))
    _foot_reference_into(t, first_lo, gp, nominal, lo_feet, pos, vel)
    l2, press_speed, press_depth = lc[LC_L2], lc[LC_PRESS], lc[LC_PRESS + 1]
    for i in range(6):
        if mode[i] != SWING and mode[i] != SEARCH:
            continue
        pz, vz = pos[i, 2], vel[i, 2]
        if mode[i] == SEARCH:
            lower = press_speed * (t - search_t0[i])
            pz = nominal[i, 2] + dz[i] - (press_depth if press_depth < lower else lower)
            vz = -press_speed if lower < press_depth else 0.0
        # joints for the foot (kinematics.inverse_kinematics, foot-space units)
        px, py, pz = pos[i, 0] - lc[LC_COXA + 3 * i], pos[i, 1] - lc[LC_COXA + 3 * i + 1], pz - lc[LC_COXA + 3 * i + 2]
        li = lc[LC_L1 + i]
        rho2 = py * py + pz * pz - li * li
        if not rho2 >= 0.0:
            continue
        rr = math.sqrt(rho2)
        th = math.atan2(pz * li + py * rr, py * li - pz * rr)
        q = (th, px / 1.0, (rr - l2) / 1.0)
        # q̇ = J⁻¹ v: x row (0, 1, 0); y, z rows (a, 0, s), (b, 0, −c) (kinematics.jacobian_from_q)
        c, sn = math.cos(q[0]), math.sin(q[0])
        r = q[2] + l2
        a, b = -li * sn + r * c, li * c + r * sn
        det = -a * c - sn * b
        if abs(det) > 1e-9:
            v0, v1, v2 = vel[i, 0], vel[i, 1], vz
            q = (q[0] + lc[LC_LEAD] * ((-c * v1 - sn * v2) / det), q[1] + lc[LC_LEAD + 1] * v0,
                 q[2] + lc[LC_LEAD + 2] * ((a * v2 - b * v1) / det))
        for j in range(3):
            servo[i, j] = _clip(q[j], lc[LC_QLO + j], lc[LC_QHI + j])
