"""The sensor, simulator-glue, observation and gait kernels (kernel/sense.py, kernel/sense_gait.py; numerics
v2, issue #24) against the numpy code they replaced (tests/reference_sense.py) and hand-derived answers.

Tolerance: 1e-9 relative and 1e-9 absolute (``close``) on O(1)–O(1e4) quantities; flags, codes, random
draws and the float32 observation exactly."""
import math

import mujoco
import numpy as np
import pytest

import reference_sense as ref
from hexatip_gym.control.gait import TripodGait
from hexatip_gym.envs.base import OBS_BLOCKS
from hexatip_gym.envs.gait_driver import HOLD, RECOVERY, SEARCH, STANCE, SWING
from hexatip_gym.envs.legs import LegGeometry
from hexatip_gym.envs.obs import observation_layout
from hexatip_gym.kernel import sense as K
from hexatip_gym.kernel import sense_gait as KG
from hexatip_gym.params import ContactParams, ControlParams, NoiseParams, RobotParams
from hexatip_gym.sim.sensors import Reading, SensorSuite
from hexatip_gym.sim.simulator import HexapodSim, SimulationDiverged
from hexatip_gym.sim.stewart import StewartGeometry

ROBOT = RobotParams()


def close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def rand_rot(rng, angle=None):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = rng.uniform(-np.pi, np.pi) if angle is None else angle
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * k @ k


class FullFakeSim:
    """A simulator's sensor block (MuJoCo's layout: quat, gyro, acc, q, qd, 6 × (found, f, pos)) and the
    torso's attitude, filled at random per tick."""

    def __init__(self):
        self.s_quat, self.s_gyro, self.s_acc = slice(0, 4), slice(4, 7), slice(7, 10)
        self.s_q, self.s_qd, self.s_grf = slice(10, 28), slice(28, 46), slice(46, 88)
        self.sensor_adr = np.array([0, 4, 7, 10, 28, 46])
        self.torso_id = 1
        self.data = type("D", (), {})()
        self.data.sensordata = np.zeros(88)
        self.data.xmat = np.zeros((2, 9))

    def fill(self, rng, zero_forces=False):
        sd = self.data.sensordata
        q = rng.normal(size=4)
        sd[0:4] = q / np.linalg.norm(q)
        sd[4:10] = rng.normal(size=6)
        sd[10:46] = rng.uniform(-1.0, 1.0, 36)
        blk = sd[46:88].reshape(6, 7)
        blk[:, 0] = rng.random(6) < 0.7
        blk[:, 1:4] = 0.0 if zero_forces else rng.normal(0.0, 1e4, (6, 3))
        blk[:, 4:7] = rng.normal(size=(6, 3))
        self.data.xmat[1] = rand_rot(rng).ravel()


NOISES = [NoiseParams(),
          NoiseParams(attitude_deg=0.5, gyro=0.01, accel=0.1, joint=0.002, force_frac=0.03),
          NoiseParams(gyro_bias=0.02, attitude_bias_deg=1.0),
          NoiseParams(force_delay_ticks=3),
          NoiseParams(force_dropout=0.4),
          NoiseParams(attitude_deg=0.3, force_frac=0.01, gyro_bias=0.01, attitude_bias_deg=0.5,
                      force_delay_ticks=2, force_dropout=0.2)]


@pytest.mark.parametrize("noise", NOISES, ids=range(len(NOISES)))
def test_reading_matches_the_numpy_reading_and_draws_the_same_numbers(noise):
    sim = FullFakeSim()
    kern, old = SensorSuite(sim, ROBOT, noise), SensorSuite(sim, ROBOT, noise)
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    kern.begin_episode(r1)
    old.begin_episode(r2)
    data = np.random.default_rng(11)
    for tick in range(12):
        sim.fill(data, zero_forces=tick == 4)
        rd = kern.read(r1)
        want = ref.read(old, sim, r2)
        for k, v in want.items():
            close(getattr(rd, k), v)
        assert isinstance(rd, Reading) and kern.last is rd
    # the same draws, in the same order: both generators end in the same state
    assert r1.bit_generator.state == r2.bit_generator.state


def test_readings_are_their_own_arrays():
    """A reading is never changed by a later one (snapshots share readings and the delay buffer)."""
    sim = FullFakeSim()
    s = SensorSuite(sim, ROBOT, NoiseParams(joint=0.01, force_delay_ticks=1, force_dropout=0.5))
    rng = np.random.default_rng(0)
    s.begin_episode(rng)
    sim.fill(rng)
    first = s.read(rng)
    keep = {k: getattr(first, k).copy() for k in ("quat", "q", "force", "feet", "jac", "cog")}
    for _ in range(5):
        sim.fill(rng)
        s.read(rng)
    for k, v in keep.items():
        assert np.array_equal(getattr(first, k), v)


def test_eq1_and_jacobian_known_answers():
    """θ = 0: foot = coxa + (q_x, L1, −(q_z + L2)); θ = π/2: (q_x, −R, L1) turned … spelled out, and the
    Jacobian's columns ∂/∂θ = (0, −L1 s + R c, L1 c + R s), ∂/∂q_x = x̂, ∂/∂q_z = (0, s, −c)."""
    sim = FullFakeSim()
    s = SensorSuite(sim, ROBOT, NoiseParams())
    sd = sim.data.sensordata
    sd[:] = 0.0
    sd[0] = 1.0
    sim.data.xmat[1] = np.eye(3).ravel()
    q = np.zeros((6, 3))
    q[:, 1], q[:, 2] = 0.1 * np.arange(6), 0.05
    q[3:, 0] = np.pi / 2
    sd[10:28] = q.ravel()
    rd = s.read(np.random.default_rng(0))
    l1, l2, coxa = ROBOT.l1_signed(), ROBOT.l2, ROBOT.coxa_positions()
    r = 0.05 + l2
    for i in range(6):
        if i < 3:
            foot, d_th, d_z = (q[i, 1], l1[i], -r), (0.0, r, l1[i]), (0.0, 0.0, -1.0)
        else:
            foot, d_th, d_z = (q[i, 1], r, l1[i]), (0.0, -l1[i], r), (0.0, 1.0, 0.0)
        close(rd.feet[i], coxa[i] + np.array(foot))
        close(rd.jac[i][:, 0], d_th)
        close(rd.jac[i][:, 1], (1.0, 0.0, 0.0))
        close(rd.jac[i][:, 2], d_z)


def test_cog_known_answer_and_other_dtypes():
    """At θ = q_x = q_z = 0 the CoG is the mass-weighted mean of the body CoM and every link's CoM at its
    place in model.py's layout; ``cog_body`` of a float32 slice is numpy's (cos θ in float32)."""
    sim = FullFakeSim()
    s = SensorSuite(sim, ROBOT, NoiseParams())
    l1, l2, coxa = ROBOT.l1_signed(), ROBOT.l2, ROBOT.coxa_positions()
    m_th, m_ca, m_sh = (ROBOT.leg_mass * f for f in ROBOT.leg_mass_split)
    tot = ROBOT.body_mass * np.array(ROBOT.body_com_offset)
    for i in range(6):
        tot = tot + m_th * (coxa[i] + (0, 0.5 * l1[i], ROBOT.thigh_com_z)) \
            + m_ca * (coxa[i] + (0, l1[i], -ROBOT.carriage_com_frac * l2)) \
            + m_sh * (coxa[i] + (0, l1[i], -l2 + ROBOT.shank_com_up))
    close(s.cog_body(np.zeros((6, 3))), tot / (ROBOT.body_mass + 6 * ROBOT.leg_mass))
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-0.6, 0.6, (6, 3))
        close(s.cog_body(q), ref.cog_body(s, q))
        q32 = q.astype(np.float32)
        close(s.cog_body(q32), ref.cog_body(s, q32))
        c, sn = np.cos(q[:, 0]), np.sin(q[:, 0])
        close(s.cog_body(q, c, sn), ref.cog_body(s, q, c, sn))


@pytest.fixture(scope="module")
def sim():
    return HexapodSim(ROBOT, ContactParams(), ControlParams(), StewartGeometry())


def test_platform_state_matches_mujoco_in_every_branch(sim):
    rng = np.random.default_rng(2)
    d = sim.data
    rots = [rand_rot(rng, a) for a in rng.uniform(-np.pi, np.pi, 200)]
    rots += [np.diag(v) for v in ((1, -1, -1), (-1, 1, -1), (-1, -1, 1))]      # 180° about x, y, z
    rots += [rand_rot(rng, np.pi - 1e-3) for _ in range(30)] + [np.eye(3)]
    rots += [rand_rot(rng) * f for f in rng.uniform(0.5, 1.5, 20)]          # off unit length: normalised
    for rot in rots:
        omega = rng.normal(size=3)
        sim.set_platform(rot, omega)
        got_q, got_w = d.qpos[sim.pl_qadr:sim.pl_qadr + 4].copy(), d.qvel[sim.pl_vadr:sim.pl_vadr + 3].copy()
        qp, qv = d.qpos.copy(), d.qvel.copy()
        ref.set_platform(qp, qv, sim.pl_qadr, sim.pl_vadr, rot, omega)
        close(got_q, qp[sim.pl_qadr:sim.pl_qadr + 4])          # same sign too: the same branch
        close(got_w, qv[sim.pl_vadr:sim.pl_vadr + 3])


def test_apply_writes_the_controls_and_refuses_non_finite(sim):
    rng = np.random.default_rng(4)
    motor, servo = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    sim.apply(motor, servo)
    assert np.array_equal(sim.data.ctrl[sim.motor_ids], motor) and np.array_equal(sim.data.ctrl[sim.servo_ids], servo)
    assert np.array_equal(sim.motor, motor) and np.array_equal(sim.servo_target, servo)
    before = sim.data.ctrl.copy()
    for bad in (np.nan, np.inf, -np.inf):
        m = motor.copy()
        m[4, 2] = bad
        with pytest.raises(SimulationDiverged, match="non-finite joint command"):
            sim.apply(m, servo)
        with pytest.raises(SimulationDiverged, match="non-finite joint command"):
            sim.apply(motor, m)
        assert np.array_equal(sim.data.ctrl, before) and np.array_equal(sim.motor, motor)
    sim.apply(np.arange(3.0), 0.5)                 # broadcast to every leg, as the numpy assignment did
    assert np.array_equal(sim.motor, np.tile(np.arange(3.0), (6, 1))) and np.all(sim.servo_target == 0.5)


def test_check_flags_divergence_and_updates_the_swing_load():
    s = HexapodSim(ROBOT, ContactParams(), ControlParams(), StewartGeometry(), swing_loaded_gain=4.0)
    s.reset(np.zeros((6, 3)), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0, 0, 0]), np.ones(6, bool))
    d = s.data
    s.check()
    rng = np.random.default_rng(7)
    for _ in range(40):
        stance = rng.random(6) < 0.5
        s.set_stance(stance)
        blk = d.sensordata[s.s_grf].reshape(6, 7)
        blk[:, 0] = rng.random(6) < 0.7
        blk[:, 1:4] = rng.normal(0.0, 2 * ControlParams().contact_threshold, (6, 3))
        d.sensordata[s.s_grf] = blk.ravel()
        want = ref.loaded_after_check(d.sensordata, s.s_grf, s._load_thr2, s.stance)
        s.check()
        assert np.array_equal(s.loaded, want)
        kp = s.model.actuator_gainprm[s.servo_ids, 0]
        assert np.array_equal(kp[want], np.broadcast_to(s.kp_loaded, (6, 3))[want])
    d.qvel[3] = 60.0
    with pytest.raises(SimulationDiverged, match=r"max \|qvel\|=60"):
        s.check()
    d.qvel[3] = np.nan
    with pytest.raises(SimulationDiverged, match="physics diverged at"):
        s.check()
    d.qvel[3] = 0.0
    d.qpos[0] = np.inf
    with pytest.raises(SimulationDiverged, match="physics diverged at"):
        s.check()
    d.qpos[0] = 0.0
    s.check()
    d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number = 1
    with pytest.raises(SimulationDiverged, match="mjWARN_BADQACC"):
        s.check()


@pytest.mark.parametrize("privileged", [False, True])
def test_observation_matches_numpy(privileged):
    layout = observation_layout(privileged)
    starts = np.array([layout[b].start for b in OBS_BLOCKS[:15 if privileged else 11]], dtype=np.int64)
    rng = np.random.default_rng(9)
    for k in range(30):
        rd = Reading(*(rng.normal(size=sh) * 1e3 for sh in ((4,), (3,), (3,), (6, 3), (6, 3), (6, 3))))
        axis = None if k % 3 == 0 else tuple(int(x) for x in rng.choice(np.arange(1, 7), 2, replace=False))
        est = {"contact": rng.random(6) < 0.5, "margin": float(rng.normal() * 10) if k != 5 else math.nan, "axis": axis}
        truth = {"margin": float(rng.normal()), "cog": rng.normal(size=3), "tilt": float(rng.normal()),
                 "contact": rng.random(6) < 0.5}
        stance, swinging = rng.random(6) < 0.5, rng.random(6) < 0.3
        leg = None if k % 2 else int(rng.integers(6))
        want = ref.obs(layout, rd, 5e4, est, stance, swinging, leg, privileged, truth)
        a, b = (0, 0) if axis is None else axis
        pt = (True, truth["margin"], truth["cog"], truth["tilt"], truth["contact"]) if privileged else \
            (False, 0.0, np.zeros(3), 0.0, np.zeros(6, bool))
        got = K.build_obs(len(layout), starts, rd.quat, rd.gyro, rd.acc, rd.q, rd.qd, rd.force, 1.0 / 5e4,
                          est["contact"], stance, swinging, -1 if leg is None else leg, est["margin"], a, b, *pt)
        assert got.dtype == np.float32 and np.array_equal(got, want, equal_nan=True)


# ---------------------------------------------------------------------------------------------- the gait
LEGS = LegGeometry.of(ROBOT)
CTL = ControlParams()
GAITS = [TripodGait(), TripodGait(direction_deg=35.0, step_length_means="stroke", stand_s=0.0),
         TripodGait(duty_factor=0.5, cycle_s=2.0, step_length=0.0, lift_height=0.1)]


def test_foot_reference_matches_the_python_loop():
    rng = np.random.default_rng(1)
    nom = LEGS.nominal_feet
    for g in GAITS:
        ts = np.concatenate([rng.uniform(0.0, 30.0, 300), [g.first_liftoff_s(1), g.move_start_s, 0.0]])
        for t in ts:
            lo = nom + rng.normal(0.0, 0.05, (6, 3))
            for lf in (None, lo):
                p1, v1 = g.foot_reference(float(t), nom, lf)
                p2, v2 = ref.foot_reference(g, float(t), nom, lf)
                close(p1, p2)
                close(v1, v2)


def random_gait_state(rng, g, t):
    mode = rng.choice([STANCE, SWING, SEARCH, HOLD, RECOVERY], 6)
    planned = np.array([g.swing_interval(n, t) for n in range(1, 7)], dtype=object)
    lo_t = np.array([iv[0] if iv is not None and rng.random() < 0.5 else (np.nan if rng.random() < 0.5 else t - 1.0)
                     for iv in planned], dtype=float)
    s0 = t - rng.uniform(0.0, 2 * CTL.press_depth / CTL.press_speed, 6)
    fz = rng.normal(CTL.contact_threshold, CTL.contact_threshold, 6)
    return mode.astype(np.int64), lo_t, s0, fz


def test_gait_update_flags_the_legs_the_python_loop_changes():
    rng = np.random.default_rng(6)
    search_s = CTL.press_depth / CTL.press_speed
    nom = LEGS.nominal_feet
    for g in GAITS:
        for t in rng.uniform(0.0, 30.0, 400):
            mode, lo_t, s0, fz = random_gait_state(rng, g, t)
            force = np.zeros((6, 3))
            force[:, 2] = fz
            dz, off = rng.normal(0.0, 0.01, 6), rng.normal(0.0, 0.01, (6, 3))
            has = bool(rng.random() < 0.5)
            n, flags, pos, vel = KG.gait_update(t, g._first_lo, g._kparams, nom, mode, lo_t, s0, force,
                                                CTL.contact_threshold, search_s, dz, off, has)
            want = ref.legs_with_work(g, t, mode, lo_t, s0, fz, CTL.contact_threshold, search_s, RECOVERY)
            assert np.array_equal(flags, want) and n == want.sum()
            p, v = ref.foot_reference(g, t, nom)
            p[:, 2] += dz
            if has:
                p += off
            close(pos, p)
            close(vel, v)


def test_gait_after_matches_feedforward_and_servo():
    rng = np.random.default_rng(8)
    lead = np.array(CTL.swing_kv) / np.array(CTL.swing_kp)
    kv, flim = np.array(CTL.stance_kv, dtype=float), np.array(ROBOT.force_limit, dtype=float)
    for g in GAITS:
        for k, t in enumerate(rng.uniform(0.0, 30.0, 300)):
            mode = rng.choice([STANCE, SWING, SEARCH, HOLD, RECOVERY], 6).astype(np.int64)
            if k % 17 == 0:
                mode[:] = STANCE                                   # nothing moving
            stance = mode == STANCE if k % 13 else np.zeros(6, bool)
            q = LEGS.q_nominal + rng.normal(0.0, 0.2, (6, 3))
            jac = ref.foot_and_jacobian_from_q(q, LEGS.l1, LEGS.l2, np.cos(q[:, 0]), np.sin(q[:, 0]))[1]
            if k % 11 == 0:
                jac[int(rng.integers(6))] = 0.0                    # singular: no feed-forward at all
            vref = None if k % 7 == 0 else rng.normal(0.0, 0.1, (6, 3))
            lo_feet = LEGS.nominal_feet + rng.normal(0.0, 0.05, (6, 3))
            if k % 5 == 0:
                lo_feet[int(rng.integers(6))] = LEGS.coxa[0] + (0.0, 0.0, 0.0)   # out of reach: target kept
            s0 = t - rng.uniform(0.0, 2.0, 6)
            dz = rng.normal(0.0, 0.01, 6)
            motor, servo = rng.normal(0.0, 3e4, (6, 3)), rng.normal(size=(6, 3))
            m2, s2 = motor.copy(), servo.copy()
            lc = KG.leg_constants(LEGS.coxa, LEGS.l1, LEGS.l2, lead, LEGS.q_lo, LEGS.q_hi, kv, CTL.press_speed,
                                  CTL.press_depth)
            KG.gait_after(t, g._first_lo, g._kparams, LEGS.nominal_feet, lo_feet, mode, s0, dz, lc, servo, stance, jac,
                          np.zeros((6, 3)) if vref is None else vref, vref is not None, flim, motor)
            ref.damping_feedforward(jac, stance, vref, kv, flim, m2)
            ref.gait_servo(g, LEGS, CTL, lead, t, mode, lo_feet, s0, dz, s2)
            close(motor, m2)
            close(servo, s2)
