"""The vector env's post-physics numerics of all its robots in one call each (issue #24).

After the threaded physics, every robot of a vector env checks its tick, reads its sensors, measures
its ground truth and estimate and builds its observation.  Made robot by robot, that is six compiled
calls and their argument unboxing per robot; here it is three calls for the block:

* :func:`check_all`: :func:`~hexatip_gym.kernel.sense.post_step` for every robot that ran its physics.
  It comes first, alone, because a robot whose check fails draws no sensor noise (the single env's
  ``sensors.read`` is not reached), and the draws are made in Python between the two calls.
* :func:`sense_all`: :func:`~hexatip_gym.kernel.sense.sensor_read_into`,
  :func:`~hexatip_gym.kernel.fasm.ground_truth` and :func:`~hexatip_gym.kernel.fasm.estimate` for every
  robot whose check passed.
* :func:`obs_all`: :func:`~hexatip_gym.kernel.sense.build_obs` for every robot whose episode goes on,
  into the vector's observation array (after the robots' Python bookkeeping: a touchdown changes the
  stance flags that the observation shows).

Both loop the very kernels that the single env calls (numba compiles the callee into the loop, with
the same IEEE operations in the same order: no fastmath), so robot k's bits are the single env's.
Each robot's MuJoCo buffers (which live in its own MjData and cannot be stacked) and its state arrays
written in place come in numba typed lists, one per element type (robot r's arrays at r * stride +
slot); everything else as (N, …) stacked arrays, row r being robot r's.
"""
from __future__ import annotations

from numba.typed import List

from hexatip_gym.kernel import fasm as _kf
from hexatip_gym.kernel._jit import njit
from hexatip_gym.kernel.sense import (
    R_ACC,
    R_COG,
    R_FEET,
    R_FORCE,
    R_GYRO,
    R_JAC,
    R_Q,
    R_QD,
    R_QUAT,
    build_obs,
    post_step,
    sensor_read_into,
)


# the typed lists are made and changed in compiled (cached) code: numba.typed.List's own methods, called
# from Python, compile on first use in every process (about a second: every worker's first step)
@njit
def new_list(a):
    """A typed list holding ``a``."""
    out = List()
    out.append(a)
    return out


@njit
def list_put(lst, i, a):
    """``lst[i] = a``, or append ``a`` when ``i == len(lst)``."""
    if i == len(lst):
        lst.append(a)
    else:
        lst[i] = a


# the typed lists' slots: robot r's arrays at r * stride + slot (envs/vector_batch.py fills them)
F1_QPOS, F1_QVEL, F1_SD, F1_SMASS, F1_LEN = 0, 1, 2, 3, 4     # float64 1-D
F2_XMAT, F2_XPOS, F2_COM, F2_REF, F2_LEN = 0, 1, 2, 3, 4        # float64 2-D
B1_STANCE, B1_LOADED, B1_LEN = 0, 1, 2                                     # bool 1-D
# (and i1: MjData.warning.number, one per robot)

# columns of the per-robot index table ``ids`` and threshold table ``thr``
I_TORSO, I_PLATFORM, I_GRF, I_TORSO_HIT, I_LEN = 0, 1, 2, 3, 4
T_LOAD2, T_CONTACT2, T_CONTACT, T_MAX_QVEL, T_LEN = 0, 1, 2, 3, 4


@njit
def check_all(ran, warn, f1, b1, reset_ids, ids, thr, use_load, codes):
    """``codes[r]`` = post_step's code of robot r (for the robots that ``ran``; its ``loaded`` flags
    rewritten as post_step does)."""
    for r in range(ran.shape[0]):
        if ran[r]:
            a, b = r * F1_LEN, r * B1_LEN
            codes[r] = post_step(warn[r], reset_ids, f1[a + F1_QPOS], f1[a + F1_QVEL], thr[r, T_MAX_QVEL],
                                 f1[a + F1_SD], ids[r, I_GRF], thr[r, T_LOAD2], b1[b + B1_STANCE],
                                 b1[b + B1_LOADED], use_load[r])


@njit
def sense_all(ok, f1, f2, ids, thr, adr, geom, g, no_support,
              flags, gyro_bias, att_bias, dv, n_gyro, n_acc, n_q, n_force, u, p_drop, held, delayed,
              was_on, rbuf, on, fb, eb, ib, hit, gt_i, gt_f, est_on, est_i, est_f):
    """For every robot r with ``ok[r]``: its sensor reading into ``rbuf[r]``, its ground truth
    (``measure.ground_truth``'s kernel call: contacts ``on[r]``, buffers ``fb[r], eb[r], ib[r]``, the
    slip state ``ref[r]`` updated in place, the returned values in ``gt_i[r]`` = status, k, m, a0, a1
    and ``gt_f[r]`` = margin, static, body tilt, plate tilt, peak force, slip; ``hit[r]`` the torso's
    contact with the plate) and its estimate from that reading (``est_on[r]``; ``est_i[r]`` = status,
    k, a0, a1, e0, e1; ``est_f[r]`` = margin).  ``f1, f2``: the typed lists (sensordata, body_subtreemass;
    xmat, xpos, subtree_com, the slip reference); the draws and the noise state (``flags`` …
    ``delayed``) are :meth:`SensorSuite.draw`'s, row r robot r's."""
    for r in range(ok.shape[0]):
        if not ok[r]:
            continue
        a, b = r * F1_LEN, r * F2_LEN
        s, xm, xp, com = f1[a + F1_SD], f2[b + F2_XMAT], f2[b + F2_XPOS], f2[b + F2_COM]
        torso, plate, grf = ids[r, I_TORSO], ids[r, I_PLATFORM], ids[r, I_GRF]
        buf = rbuf[r]
        sensor_read_into(buf, s, adr[r], xm[torso], flags[r], gyro_bias[r], att_bias[r], dv[r], n_gyro[r],
                         n_acc[r], n_q[r], n_force[r], u[r], p_drop[r], held[r], delayed[r], geom[r])
        grf_rows = s[grf:grf + 42].reshape(6, 7)       # HexapodSim.grf: 6 × (found, force 3, pos 3)
        st, k, m, a0, a1, mg, sm, rel, tilt, peak, sl = _kf.ground_truth(
            grf_rows[:, 0] > 0, grf_rows[:, 1:4], grf_rows[:, 4:7], thr[r, T_CONTACT2], com[torso],
            xm[torso].reshape(3, 3), xm[plate].reshape(3, 3), xp[plate], f1[a + F1_SMASS][torso], g, True, True,
            no_support, f2[b + F2_REF], was_on[r], on[r], fb[r], eb[r], ib[r])
        gt_i[r, 0], gt_i[r, 1], gt_i[r, 2], gt_i[r, 3], gt_i[r, 4] = st, k, m, a0, a1
        gt_f[r, 0], gt_f[r, 1], gt_f[r, 2], gt_f[r, 3], gt_f[r, 4], gt_f[r, 5] = mg, sm, rel, tilt, peak, sl
        hit[r] = s[ids[r, I_TORSO_HIT]] > 0
        st, k, mg, a0, a1, e0, e1 = _kf.estimate(buf[R_FORCE:R_FEET].reshape(6, 3), buf[R_FEET:R_JAC].reshape(6, 3),
                                                 buf[R_COG:R_COG + 3], thr[r, T_CONTACT], no_support, est_on[r])
        est_i[r, 0], est_i[r, 1], est_i[r, 2], est_i[r, 3], est_i[r, 4], est_i[r, 5] = st, k, a0, a1, e0, e1
        est_f[r] = mg


@njit
def obs_all(ok, out, starts, rbuf, inv_weight, contact, stance, swinging, swing_leg, margin, axis, privileged,
            fasm_true, cog, tilt, true_contact):
    """``out[r]`` = build_obs of robot r (float32) for every r with ``ok[r]``: its reading ``rbuf[r]``,
    estimated contacts ``contact[r]``, FASM ``margin[r]`` and tipping axis legs ``axis[r]`` (0: none),
    its stance and swinging flags and recovery leg in the air (``swing_leg[r]``, -1: none) and, when
    ``privileged``, its ground truth."""
    n = out.shape[1]
    for r in range(ok.shape[0]):
        if not ok[r]:
            continue
        b = rbuf[r]
        out[r, :] = build_obs(n, starts, b[R_QUAT:R_GYRO], b[R_GYRO:R_ACC], b[R_ACC:R_Q], b[R_Q:R_QD].reshape(6, 3),
                              b[R_QD:R_FORCE].reshape(6, 3), b[R_FORCE:R_FEET].reshape(6, 3), inv_weight[r],
                              contact[r], stance[r], swinging[r], swing_leg[r], margin[r], axis[r, 0], axis[r, 1],
                              privileged, fasm_true[r], cog[r], tilt[r], true_contact[r])
