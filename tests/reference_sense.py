"""The numpy (numerics 1) implementations that kernel/sense.py and kernel/sense_gait.py replaced, kept as
the reference their tests compare with (not shipped).  Each is the old code with ``self`` spelled out."""
from __future__ import annotations

import math

import mujoco
import numpy as np

from hexatip_gym.envs.gait_driver import SEARCH, SWING
from hexatip_gym.params import G
from hexatip_gym.sim.sensors import quat_mul


# ------------------------------------------------------------------------------------ sensors (sim/sensors.py)
def foot_and_jacobian_from_q(q, l1, l2, c, s):
    """kinematics.foot_and_jacobian_from_q: eq. (1) and the Jacobian, vectorised over the legs."""
    r = q[:, 2] + l2
    y = l1 * c + r * s
    n = q.shape[0]
    out = np.empty((n, 3))
    out[:, 0] = q[:, 1]
    out[:, 1] = y
    out[:, 2] = l1 * s - r * c
    jac = np.zeros((n, 3, 3))
    jac[:, 1, 0] = -l1 * s + r * c
    jac[:, 2, 0] = y
    jac[:, 0, 1] = 1.0
    jac[:, 1, 2] = s
    jac[:, 2, 2] = -c
    return out, jac


def cog_body(suite, q, c=None, s=None):
    """SensorSuite.cog_body: the nominal mass model's CoG (body frame) at joints q."""
    robot = suite.robot
    m_th, m_ca, m_sh = suite.m_links
    l1, l2 = suite.l1, suite.l2
    my = (m_th * 0.5 + m_ca + m_sh) * l1
    mz_const = np.full(6, m_th * robot.thigh_com_z + m_ca * (-robot.carriage_com_frac * l2) + m_sh * (-l2 + robot.shank_com_up))
    coxa_m = suite.m_body * suite.body_com + suite.coxa.sum(0) * suite.m_links.sum()
    qx, qz = q[:, 1], q[:, 2]
    if c is None:
        c, s = np.cos(q[:, 0]), np.sin(q[:, 0])
    mz = mz_const + m_sh * (-qz)
    mx = (m_ca + m_sh) * qx
    y_r = my * c - mz * s
    z_r = my * s + mz * c
    tot = [np.add.reduce(mx) + coxa_m[0], np.add.reduce(y_r) + coxa_m[1], np.add.reduce(z_r) + coxa_m[2]]
    return np.array(tot) / suite.m_total


def read(suite, sim, rng):
    """SensorSuite.read on ``suite``'s state (noise, biases, delay buffer, held forces), which it updates
    as the old code did; ``sim``: the simulator's sensordata, foot-force block and torso attitude."""
    sd = sim.data.sensordata.copy()
    quat, gyro, acc = sd[sim.s_quat], sd[sim.s_gyro], sd[sim.s_acc]
    q = sd[sim.s_q].reshape(6, 3)
    qd = sd[sim.s_qd].reshape(6, 3)
    f_world = sim.data.sensordata[sim.s_grf].reshape(6, 7)[:, 1:4]
    rot = sim.data.xmat[sim.torso_id].reshape(3, 3)
    force = f_world @ rot
    nz = suite.noise
    realism = nz.force_delay_ticks > 0 or nz.force_dropout > 0
    if realism and nz.force_delay_ticks > 0:
        suite.force_hist = (suite.force_hist + (force,))[-(nz.force_delay_ticks + 1):]
        force = suite.force_hist[0].copy()
    if suite.gyro_bias is not None:
        gyro += suite.gyro_bias
    if suite.att_bias is not None:
        quat = quat_mul(quat, suite.att_bias)
        quat /= np.linalg.norm(quat)
    if any(v > 0 for v in vars(nz).values()):
        if nz.attitude_deg > 0:
            dv = rng.normal(0.0, np.radians(nz.attitude_deg), 3)
            w1, v1 = quat[0], quat[1:]
            v2 = 0.5 * dv
            a0, a1, a2 = v1.tolist()
            b0, b1, b2 = v2.tolist()
            w = float(w1)
            quat = np.array([w * 1.0 - v1 @ v2, w * b0 + 1.0 * a0 + (a1 * b2 - a2 * b1),
                             w * b1 + 1.0 * a1 + (a2 * b0 - a0 * b2), w * b2 + 1.0 * a2 + (a0 * b1 - a1 * b0)])
            quat /= math.sqrt(quat.dot(quat))
        if nz.gyro > 0:
            gyro += rng.normal(0.0, nz.gyro, 3)
        if nz.accel > 0:
            acc += rng.normal(0.0, nz.accel, 3)
        if nz.joint > 0:
            q += rng.normal(0.0, nz.joint, (6, 3))
        if nz.force_frac > 0:
            force = force + rng.normal(0.0, nz.force_frac * suite.m_total * G / 6.0, (6, 3))
    if realism and nz.force_dropout > 0:
        if suite.force_held is not None:
            lost = rng.random(6) < nz.force_dropout
            if lost.any():
                force = np.where(lost[:, None], suite.force_held, force)
        suite.force_held = force
    c, s = np.cos(q[:, 0]), np.sin(q[:, 0])
    foot, jac = foot_and_jacobian_from_q(q, suite.l1, suite.l2, c, s)
    return dict(quat=quat, gyro=gyro, acc=acc, q=q, qd=qd, force=force, feet=suite.coxa + foot,
                cog=cog_body(suite, q, c, s), jac=jac)


# ------------------------------------------------------------------------------------ simulator (sim/simulator.py)
def set_platform(qpos, qvel, qadr, vadr, rot, omega_world):
    """HexapodSim.set_platform: MuJoCo's own matrix → quaternion, and Rᵀ ω."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).ravel())
    qpos[qadr:qadr + 4] = quat
    qvel[vadr:vadr + 3] = rot.T @ omega_world


def loaded_after_check(sd, s_grf, thr2, stance):
    """HexapodSim.check's swing load: feet whose true force² exceeds thr², outside the stance set."""
    s = sd[s_grf].reshape(6, 7)
    found, f = s[:, 0] > 0, s[:, 1:4]
    return found & (np.einsum("ij,ij->i", f, f) > thr2) & ~stance


# ------------------------------------------------------------------------------------ observation (envs/base.py)
def obs(layout, rd, weight, est, stance, swinging_legs, swing_leg, privileged, truth):
    """HexapodEnv._obs (``swing_leg``: the recovery leg in the air, or None)."""
    L = layout.slices()
    o = np.empty(len(layout))
    o[L["imu_quat"]], o[L["gyro"]], o[L["acc"]] = rd.quat, rd.gyro, rd.acc
    o[L["q"]] = rd.q.ravel()
    o[L["qd"]] = rd.qd.ravel()
    o[L["force"]] = rd.force.ravel()
    o[L["force"]] *= 1.0 / weight
    o[L["contact"]] = est["contact"]
    o[L["stance"]] = stance
    swinging = o[L["swinging"]]
    swinging[:] = swinging_legs
    if swing_leg is not None:
        swinging[swing_leg] = 1.0
    o[L["fasm_est"]] = est["margin"]
    axis = o[L["tip_axis"]]
    axis[:] = 0.0
    if est["axis"] is not None:
        axis[est["axis"][0] - 1] = axis[est["axis"][1] - 1] = 1.0
    if privileged:
        o[L["fasm_true"]] = truth["margin"]
        o[L["cog"]] = truth["cog"]
        o[L["platform_tilt"]] = truth["tilt"]
        o[L["true_contact"]] = truth["contact"]
    return o.astype(np.float32)


# ------------------------------------------------------------------------------------ gait (control/gait.py, envs/gait_driver.py)
def _bump(sig):
    s1 = 1.0 - sig
    return 64.0 * sig**3 * s1**3, 64.0 * 3.0 * sig**2 * s1**2 * (s1 - sig)


def _blend(sig):
    return sig**3 * (10 - 15 * sig + 6 * sig * sig), 30 * sig * sig * (1 - sig) ** 2


def _hermite5(p0, v0, p1, v1, T, t):
    d = p1 - p0
    c3 = (20 * d - (8 * v1 + 12 * v0) * T) / (2 * T**3)
    c4 = (-30 * d + (14 * v1 + 16 * v0) * T) / (2 * T**4)
    c5 = (12 * d - 6 * (v1 + v0) * T) / (2 * T**5)
    return p0 + t * (v0 + t * t * (c3 + t * (c4 + t * c5))), v0 + t * t * (3 * c3 + t * (4 * c4 + t * 5 * c5))


def foot_reference(g, t, nominal, lo_feet=None):
    """TripodGait.foot_reference on Python floats."""
    T, Tsw, v, eps = g.cycle_s, g.swing_s, g.speed, 1e-12
    half, t_move, hl = 0.5 * g.stroke, g.move_start_s, g.lift_height
    ex, ey = g._e
    vb = v if t >= t_move - eps else 0.0
    nom = nominal.tolist()
    los = None if lo_feet is None else lo_feet.tolist()
    pos, vel = [], []
    for i, t0 in enumerate(g._first_lo_list):
        nx, ny, nz = nom[i]
        k = math.floor((t - t0) / T + eps) if t >= t0 else -1
        lo = t0 + k * T
        if k < 0 or t >= lo + Tsw - eps:
            td0 = t0 + Tsw
            if t >= td0 - eps:
                s = half - v * (t - (td0 + math.floor((t - td0) / T + eps) * T))
            else:
                s = -v * max(0.0, t - t_move)
            pos.append((nx + s * ex, ny + s * ey, nz))
            vel.append((-vb * ex, -vb * ey, 0.0))
            continue
        tl = lo - 1e-9
        v0 = v if tl >= t_move - eps else 0.0
        v1 = v if lo + Tsw >= t_move - eps else 0.0
        if los is None:
            s_lo = -v * max(0.0, tl - t_move) if k == 0 else half - v * (T - Tsw - 1e-9)
            bx, by, z0 = nx, ny, nz
        else:
            px, py, z0 = los[i]
            s_lo = (px - nx) * ex + (py - ny) * ey
            bx, by = px - s_lo * ex, py - s_lo * ey
        tau = t - lo
        ss, ds = _hermite5(s_lo, -v0, half, -v1, Tsw, tau)
        sig = tau / Tsw
        b, db = _bump(sig)
        bl, dbl = _blend(sig)
        lx, ly = bx - nx, by - ny
        pos.append((bx + ss * ex - lx * bl, by + ss * ey - ly * bl, z0 + (nz - z0) * bl + hl * b))
        vel.append((ds * ex - lx * dbl / Tsw, ds * ey - ly * dbl / Tsw, (nz - z0) * dbl / Tsw + hl * db / Tsw))
    return np.array(pos), np.array(vel)


def legs_with_work(g, t, mode, liftoff_t, search_t0, fz, threshold, search_s, recovery):
    """Which legs GaitRunner._gait_update's old per-leg loop would change at t (its conditions)."""
    out = np.zeros(6, dtype=bool)
    for i in range(6):
        m = mode[i]
        if m == recovery:
            continue
        iv = g.swing_interval(i + 1, t)
        if iv is not None and iv[0] != liftoff_t[i]:
            out[i] = True
        elif m == SWING and iv is None:
            out[i] = True
        elif m == SEARCH and (fz[i] > threshold or t - search_t0[i] > search_s):
            out[i] = True
    return out


def damping_feedforward(jac, stance, vref, kv_stance, force_limit, motor):
    """GaitRunner._damping_feedforward on ``motor`` (in place)."""
    idx = np.flatnonzero(stance)
    if not len(idx) or vref is None:
        return
    try:
        qd_ref = np.linalg.solve(jac[idx], vref[idx][..., None])[..., 0]
    except np.linalg.LinAlgError:
        return
    motor[idx] += kv_stance * qd_ref
    np.clip(motor, -force_limit, force_limit, out=motor)


def gait_servo(g, legs, control, lead, t, mode, liftoff_feet, search_t0, dz, servo):
    """GaitRunner._gait_servo on ``servo`` (in place)."""
    moving = np.flatnonzero((mode == SWING) | (mode == SEARCH))
    if not len(moving):
        return
    pos, vel = foot_reference(g, t, legs.nominal_feet, liftoff_feet)
    for i in moving:
        p, v = pos[i].copy(), vel[i].copy()
        if mode[i] == SEARCH:
            lower = control.press_speed * (t - search_t0[i])
            p[2] = legs.nominal_feet[i, 2] + dz[i] - min(lower, control.press_depth)
            v[2] = -control.press_speed if lower < control.press_depth else 0.0
        try:
            q = legs.joints_for(i, p)
        except ValueError:
            continue
        c, sn = math.cos(q[0]), math.sin(q[0])
        r = q[2] + legs.l2
        a, b = -legs.l1[i] * sn + r * c, legs.l1[i] * c + r * sn
        det = -a * c - sn * b
        if abs(det) > 1e-9:
            qd = np.array([(-c * v[1] - sn * v[2]) / det, v[0], (a * v[2] - b * v[1]) / det])
            q = q + lead * qd
        servo[i] = legs.clip(q)
