"""Compiled sensor reading, simulator glue and observation of one control tick (numerics v2, issue #24).

* :func:`sensor_read`: the whole of :meth:`SensorSuite.read` after the random draws — the sensor block's
  copy, the foot forces world → body, the IMU biases, the white noise, the force delay's and dropout's
  choice, and the robot's kinematic estimate (feet by eq. (1), leg Jacobians, CoG of the nominal mass
  model) — into one new buffer whose slices are the reading's arrays (:data:`R_QUAT` …).  The draws
  stay numpy ``Generator`` draws in Python (same seed → same draws, in the same order every tick);
  the kernel takes the drawn arrays.
* :func:`cog_from_q`: the estimate's CoG alone (SensorSuite.cog_body's kernel).
* :func:`apply_controls`, :func:`post_step`, :func:`set_platform_state`: the simulator's per-tick
  glue around ``mj_step`` on MjData's own arrays (numpy views of MuJoCo's buffers, written in place).
* :func:`build_obs`: the policy's observation vector.

Sums run left to right, as numpy's reductions of ≤ 8 elements do; a (6,3)·(3,3) product is written
out (numpy hands it to BLAS, whose order differs in the last bit).
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym.kernel._jit import njit

# ---- a reading's buffer: one allocation per reading, the Reading's arrays are its slices
R_QUAT, R_GYRO, R_ACC, R_Q, R_QD, R_FORCE, R_FEET, R_JAC, R_COG, R_FMEAS, R_LEN = (
    0, 4, 7, 10, 28, 46, 64, 82, 136, 139, 157)

# ---- sensor_read's flags: which optional parts of the tick apply
F_GYRO_BIAS, F_ATT_BIAS, F_DELAY, F_ATT_NOISE, F_GYRO_NOISE = 1, 2, 4, 8, 16
F_ACC_NOISE, F_JOINT_NOISE, F_FORCE_NOISE, F_DROPOUT = 32, 64, 128, 256

# ---- the estimate's constants (SensorSuite.geom): coxa (6,3), signed L1 (6,), L2, the mass model
G_COXA, G_L1, G_L2, G_MCA, G_MSH, G_MY, G_MZ, G_COXAM, G_MTOT, G_LEN = 0, 18, 24, 25, 26, 27, 33, 39, 42, 43


@njit
def _foot_jac_into(q, c, s, geom, feet, jac, with_coxa):
    """Eq. (1) per leg in foot-space units (kinematics.py): foot = (q_x, L1 c + R s, L1 s − R c),
    R = q_z + L2, plus ``coxa`` when ``with_coxa``; Jacobian columns (θ, q_x, q_z), rows x, y, z."""
    l2 = geom[G_L2]
    for i in range(6):
        l1 = geom[G_L1 + i]
        r = q[i, 2] + l2
        y = l1 * c[i] + r * s[i]
        z = l1 * s[i] - r * c[i]
        if with_coxa:
            feet[i, 0] = geom[G_COXA + 3 * i] + q[i, 1]
            feet[i, 1] = geom[G_COXA + 3 * i + 1] + y
            feet[i, 2] = geom[G_COXA + 3 * i + 2] + z
        else:
            feet[i, 0] = q[i, 1]
            feet[i, 1] = y
            feet[i, 2] = z
        for a in range(3):
            for b in range(3):
                jac[i, a, b] = 0.0
        jac[i, 1, 0] = -l1 * s[i] + r * c[i]
        jac[i, 2, 0] = y
        jac[i, 0, 1] = 1.0
        jac[i, 1, 2] = s[i]
        jac[i, 2, 2] = -c[i]


@njit
def _cog_into(q, c, s, geom, out):
    """Whole-robot CoG (body frame) of the nominal mass model (SensorSuite.cog_body): the links'
    mass-weighted positions in each unrotated thigh frame, rotated by θ, plus the constant part."""
    m_ca, m_sh = geom[G_MCA], geom[G_MSH]
    mxy = m_ca + m_sh
    tx = ty = tz = 0.0
    for i in range(6):
        mz = geom[G_MZ + i] + m_sh * (-q[i, 2])
        tx += mxy * q[i, 1]
        my = geom[G_MY + i]
        ty += my * c[i] - mz * s[i]
        tz += my * s[i] + mz * c[i]
    m = geom[G_MTOT]
    out[0] = (tx + geom[G_COXAM]) / m
    out[1] = (ty + geom[G_COXAM + 1]) / m
    out[2] = (tz + geom[G_COXAM + 2]) / m


@njit
def cog_from_q(q, c, s, have_cs, geom):
    """(3,) CoG from (6,3) joints ``q``; ``c, s`` = cos θ, sin θ when ``have_cs`` (else computed here)."""
    if not have_cs:
        c = np.empty(6)
        s = np.empty(6)
        for i in range(6):
            c[i] = math.cos(q[i, 0])
            s[i] = math.sin(q[i, 0])
    out = np.empty(3)
    _cog_into(q, c, s, geom, out)
    return out


@njit
def _normalize4(v, k):
    n = math.sqrt(v[k] * v[k] + v[k + 1] * v[k + 1] + v[k + 2] * v[k + 2] + v[k + 3] * v[k + 3])
    for j in range(4):
        v[k + j] = v[k + j] / n


@njit
def sensor_read(sd, adr, rot, flags, gyro_bias, att_bias, dv, n_gyro, n_acc, n_q, n_force, u, p_drop,
                held, delayed, geom):
    """One sensor reading (:func:`sensor_read_into`) into a new (R_LEN,) buffer, returned."""
    buf = np.empty(R_LEN)
    sensor_read_into(buf, sd, adr, rot, flags, gyro_bias, att_bias, dv, n_gyro, n_acc, n_q, n_force, u, p_drop,
                     held, delayed, geom)
    return buf


@njit
def sensor_read_into(buf, sd, adr, rot, flags, gyro_bias, att_bias, dv, n_gyro, n_acc, n_q, n_force, u, p_drop,
                     held, delayed, geom):
    """One sensor reading into ``buf`` (R_LEN,) (the single env's new buffer, or the vector env's row of
    this tick's block: kernel/batch.py).

    ``sd``: MjData.sensordata; ``adr``: its offsets of quat, gyro, acc, q (18), qd (18) and the foot
    force block (6 × (found, f, pos)); ``rot``: the torso's xmat row (9,); ``flags``: F_* bits;
    ``gyro_bias`` (3,), ``att_bias`` (4,): the episode's biases; ``dv, n_gyro, n_acc`` (3,),
    ``n_q, n_force`` (6,3), ``u`` (6,): this tick's draws (attitude rotation vector, gyro, accel, joint
    and force noise, dropout uniforms); ``held``: the last reported forces (dropout); ``delayed``: the
    force to report instead of this tick's measurement (delay).  Arrays whose flag is off are not read.
    Order as on the robot: delay → white noise → dropout.  The measured (pre-delay) force is kept at
    R_FMEAS for the delay buffer."""
    a = adr[0]
    for k in range(4):
        buf[R_QUAT + k] = sd[a + k]
    for k in range(3):
        buf[R_GYRO + k] = sd[adr[1] + k]
        buf[R_ACC + k] = sd[adr[2] + k]
    for k in range(18):
        buf[R_Q + k] = sd[adr[3] + k]
        buf[R_QD + k] = sd[adr[4] + k]
    for i in range(6):                          # rows: Rᵀ f (world → body)
        g = adr[5] + 7 * i + 1
        f0, f1, f2 = sd[g], sd[g + 1], sd[g + 2]
        for j in range(3):
            buf[R_FMEAS + 3 * i + j] = f0 * rot[j] + f1 * rot[3 + j] + f2 * rot[6 + j]
    for k in range(18):
        buf[R_FORCE + k] = delayed.flat[k] if flags & F_DELAY else buf[R_FMEAS + k]
    if flags & F_GYRO_BIAS:
        for k in range(3):
            buf[R_GYRO + k] += gyro_bias[k]
    if flags & F_ATT_BIAS:                      # quat ⊗ bias, renormalised
        w1, a0, a1, a2 = buf[R_QUAT], buf[R_QUAT + 1], buf[R_QUAT + 2], buf[R_QUAT + 3]
        w2, b0, b1, b2 = att_bias[0], att_bias[1], att_bias[2], att_bias[3]
        buf[R_QUAT] = w1 * w2 - (a0 * b0 + a1 * b1 + a2 * b2)
        buf[R_QUAT + 1] = w1 * b0 + w2 * a0 + (a1 * b2 - a2 * b1)
        buf[R_QUAT + 2] = w1 * b1 + w2 * a1 + (a2 * b0 - a0 * b2)
        buf[R_QUAT + 3] = w1 * b2 + w2 * a2 + (a0 * b1 - a1 * b0)
        _normalize4(buf, R_QUAT)
    if flags & F_ATT_NOISE:                     # quat ⊗ (1, dv/2), renormalised
        w, a0, a1, a2 = buf[R_QUAT], buf[R_QUAT + 1], buf[R_QUAT + 2], buf[R_QUAT + 3]
        b0, b1, b2 = 0.5 * dv[0], 0.5 * dv[1], 0.5 * dv[2]
        buf[R_QUAT] = w * 1.0 - (a0 * b0 + a1 * b1 + a2 * b2)
        buf[R_QUAT + 1] = w * b0 + 1.0 * a0 + (a1 * b2 - a2 * b1)
        buf[R_QUAT + 2] = w * b1 + 1.0 * a1 + (a2 * b0 - a0 * b2)
        buf[R_QUAT + 3] = w * b2 + 1.0 * a2 + (a0 * b1 - a1 * b0)
        _normalize4(buf, R_QUAT)
    if flags & F_GYRO_NOISE:
        for k in range(3):
            buf[R_GYRO + k] += n_gyro[k]
    if flags & F_ACC_NOISE:
        for k in range(3):
            buf[R_ACC + k] += n_acc[k]
    if flags & F_JOINT_NOISE:
        for k in range(18):
            buf[R_Q + k] += n_q.flat[k]
    if flags & F_FORCE_NOISE:
        for k in range(18):
            buf[R_FORCE + k] += n_force.flat[k]
    if flags & F_DROPOUT:                       # a lost reading holds the foot's last reported value
        for i in range(6):
            if u[i] < p_drop:
                for j in range(3):
                    buf[R_FORCE + 3 * i + j] = held[i, j]
    q = buf[R_Q:R_Q + 18].reshape(6, 3)
    c = np.empty(6)
    s = np.empty(6)
    for i in range(6):
        c[i] = math.cos(q[i, 0])
        s[i] = math.sin(q[i, 0])
    _foot_jac_into(q, c, s, geom, buf[R_FEET:R_FEET + 18].reshape(6, 3),
                   buf[R_JAC:R_JAC + 54].reshape(6, 3, 3), True)
    _cog_into(q, c, s, geom, buf[R_COG:R_COG + 3])


# ------------------------------------------------------------------------------------ simulator glue
@njit
def apply_controls(motor, servo, motor_state, servo_state, ctrl, motor_ids, servo_ids):
    """HexapodSim.apply: False (and nothing written) when a command is not finite; else the (6,3)
    commands copied into the simulator's state and into MjData.ctrl at the actuators' ids."""
    for k in range(18):
        if not (math.isfinite(motor.flat[k]) and math.isfinite(servo.flat[k])):
            return False
    for k in range(18):
        m, v = motor.flat[k], servo.flat[k]
        motor_state.flat[k] = m
        servo_state.flat[k] = v
        ctrl[motor_ids[k]] = m
        ctrl[servo_ids[k]] = v
    return True


@njit
def post_step(counts, reset_ids, qpos, qvel, max_qvel, sd, grf_adr, thr2, stance, loaded, use_load):
    """HexapodSim.check after a tick: ``-1 - w`` for the first of MuJoCo's self-resetting warnings ``w``
    (``reset_ids``) whose counter (``counts``) is set; -1000 for a non-finite qpos or |qvel| ≥
    ``max_qvel`` (NaN included); else 1 when ``use_load`` and the loaded swing legs (true foot force²
    > ``thr2``, not in ``stance``) changed — ``loaded`` is rewritten then — and 0 otherwise."""
    for w in reset_ids:
        if counts[w] > 0:
            return -1 - w
    for k in range(qpos.size):
        if not math.isfinite(qpos[k]):
            return -1000
    for k in range(qvel.size):
        if not abs(qvel[k]) < max_qvel:
            return -1000
    if not use_load:
        return 0
    new = np.empty(6, dtype=np.bool_)
    changed = False
    for i in range(6):
        g = grf_adr + 7 * i
        f0, f1, f2 = sd[g + 1], sd[g + 2], sd[g + 3]
        new[i] = sd[g] > 0 and f0 * f0 + f1 * f1 + f2 * f2 > thr2 and not stance[i]
        changed = changed or new[i] != loaded[i]
    if not changed:
        return 0
    for i in range(6):
        loaded[i] = new[i]
    return 1


@njit
def set_platform_state(qpos, qvel, qadr, vadr, rot, omega):
    """The plate's ball joint: its quaternion from the rotation matrix ``rot`` (3,3) — the largest of
    w, x, y, z found from the trace and the diagonal, the others from the off-diagonal sums and
    differences (the conversion mju_mat2Quat makes) — and its local angular velocity Rᵀ ω."""
    m00, m01, m02 = rot[0, 0], rot[0, 1], rot[0, 2]
    m10, m11, m12 = rot[1, 0], rot[1, 1], rot[1, 2]
    m20, m21, m22 = rot[2, 0], rot[2, 1], rot[2, 2]
    if m00 + m11 + m22 > 0:
        w = 0.5 * math.sqrt(1 + m00 + m11 + m22)
        x, y, z = 0.25 * (m21 - m12) / w, 0.25 * (m02 - m20) / w, 0.25 * (m10 - m01) / w
    elif m00 > m11 and m00 > m22:
        x = 0.5 * math.sqrt(1 + m00 - m11 - m22)
        w, y, z = 0.25 * (m21 - m12) / x, 0.25 * (m01 + m10) / x, 0.25 * (m02 + m20) / x
    elif m11 > m22:
        y = 0.5 * math.sqrt(1 - m00 + m11 - m22)
        w, x, z = 0.25 * (m02 - m20) / y, 0.25 * (m01 + m10) / y, 0.25 * (m12 + m21) / y
    else:
        z = 0.5 * math.sqrt(1 - m00 - m11 + m22)
        w, x, y = 0.25 * (m10 - m01) / z, 0.25 * (m02 + m20) / z, 0.25 * (m12 + m21) / z
    # normalised as mju_normalize4 does: left as it is within 1e-15 (mjMINVAL) of unit length, else
    # scaled by the reciprocal of its norm (the identity for a vanishing one)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n < 1e-15:
        w, x, y, z = 1.0, 0.0, 0.0, 0.0
    elif abs(n - 1.0) > 1e-15:
        inv = 1.0 / n
        w, x, y, z = w * inv, x * inv, y * inv, z * inv
    qpos[qadr] = w
    qpos[qadr + 1] = x
    qpos[qadr + 2] = y
    qpos[qadr + 3] = z
    for j in range(3):
        qvel[vadr + j] = rot[0, j] * omega[0] + rot[1, j] * omega[1] + rot[2, j] * omega[2]


# ------------------------------------------------------------------------------------ observation
@njit
def build_obs(n, starts, quat, gyro, acc, q, qd, force, inv_weight, contact, stance, swinging, swing_leg,
              margin, axis_a, axis_b, privileged, fasm_true, cog, tilt, true_contact):
    """HexapodEnv._obs as float32 (n,): blocks at ``starts`` = the layout's imu_quat, gyro, acc, q, qd,
    force, contact, stance, swinging, fasm_est, tip_axis [, fasm_true, cog, platform_tilt,
    true_contact]; forces in units of the robot's weight; ``swing_leg`` ≥ 0: the recovery leg in the
    air (flagged swinging); ``axis_a, axis_b``: the estimated tipping axis' legs 1..6 (0: none)."""
    o = np.empty(n)
    for k in range(4):
        o[starts[0] + k] = quat[k]
    for k in range(3):
        o[starts[1] + k] = gyro[k]
        o[starts[2] + k] = acc[k]
    for i in range(6):
        for j in range(3):
            o[starts[3] + 3 * i + j] = q[i, j]
            o[starts[4] + 3 * i + j] = qd[i, j]
            o[starts[5] + 3 * i + j] = force[i, j] * inv_weight
        o[starts[6] + i] = 1.0 if contact[i] else 0.0
        o[starts[7] + i] = 1.0 if stance[i] else 0.0
        o[starts[8] + i] = 1.0 if swinging[i] or i == swing_leg else 0.0
        o[starts[10] + i] = 1.0 if i + 1 == axis_a or i + 1 == axis_b else 0.0
    o[starts[9]] = margin
    if privileged:
        o[starts[11]] = fasm_true
        for k in range(3):
            o[starts[12] + k] = cog[k]
        o[starts[13]] = tilt
        for i in range(6):
            o[starts[14] + i] = 1.0 if true_contact[i] else 0.0
    return o.astype(np.float32)
