"""Sensor realism levels (issue #12): IMU bias per episode, foot-force delay and dropout — known answers,
validation, no draw when off, and exact snapshots."""
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP
from hexatip_gym.params import NoiseParams, RobotParams
from hexatip_gym.scenarios import SCENARIO_DIR, Scenario, make_scenario, sample_scenario, suite_scenarios
from hexatip_gym.sim.sensors import SensorSuite

REALISM = ("gyro_bias", "attitude_bias_deg", "force_delay_ticks", "force_dropout")


class FakeSim:
    """The few simulator attributes SensorSuite.read uses (the sensor block and its layout, the torso's
    attitude); the foot forces ``f`` (world frame) are set per tick, into the block's force sensors."""

    def __init__(self):
        self.s_quat, self.s_gyro, self.s_acc = slice(0, 4), slice(4, 7), slice(7, 10)
        self.s_q, self.s_qd, self.s_grf = slice(10, 28), slice(28, 46), slice(46, 88)
        self.sensor_adr = np.array([0, 4, 7, 10, 28, 46])
        self.torso_id = 0
        self.data = type("D", (), {})()
        self.data.sensordata = np.zeros(88)
        self.data.sensordata[0] = 1.0
        self.data.xmat = np.eye(3).reshape(1, 9)

    @property
    def f(self):
        return self.data.sensordata[self.s_grf].reshape(6, 7)[:, 1:4].copy()

    @f.setter
    def f(self, value):
        self.data.sensordata[self.s_grf].reshape(6, 7)[:, 1:4] = value


def suite(**noise):
    sim = FakeSim()
    s = SensorSuite(sim, RobotParams(), NoiseParams(**noise))
    return sim, s


def forces_over(sim, s, rng, n):
    out = []
    for k in range(n):
        sim.f = np.full((6, 3), float(k)) + np.arange(6)[:, None]     # tick k's true force, foot i: k + i
        out.append(s.read(rng).force)
    return np.array(out)


@pytest.mark.parametrize("k", [1, 3])
def test_delay_of_k_ticks_returns_the_reading_of_k_ticks_ago(k):
    sim, s = suite(force_delay_ticks=k)
    rng = np.random.default_rng(0)
    s.begin_episode(rng)
    f = forces_over(sim, s, rng, 10)
    for n in range(10):
        assert np.array_equal(f[n], np.full((6, 3), float(max(0, n - k))) + np.arange(6)[:, None])


def test_dropout_one_holds_the_first_value_and_zero_drops_nothing():
    sim, s = suite(force_dropout=1.0)
    rng = np.random.default_rng(0)
    s.begin_episode(rng)
    f = forces_over(sim, s, rng, 6)
    assert all(np.array_equal(x, f[0]) for x in f)
    sim, s = suite(force_dropout=1e-12)
    s.begin_episode(rng)
    f = forces_over(sim, s, rng, 6)
    assert np.array_equal(f[5], np.full((6, 3), 5.0) + np.arange(6)[:, None])


def test_dropout_rate_and_per_foot_hold():
    sim, s = suite(force_dropout=0.3)
    rng = np.random.default_rng(1)
    s.begin_episode(rng)
    f = forces_over(sim, s, rng, 2000)
    true = np.arange(2000)[:, None] + np.arange(6)[None]
    lost = f[:, :, 0] != true
    assert abs(lost[1:].mean() - 0.3) < 0.02
    # a lost foot holds its previous reported value
    i, j = np.nonzero(lost[1:])
    assert np.array_equal(f[i + 1, j, 0], f[i, j, 0])


def test_bias_shifts_the_mean_and_is_constant_over_the_episode():
    sim, s = suite(gyro_bias=0.01, attitude_bias_deg=1.0)
    rng = np.random.default_rng(2)
    biases, tilts = [], []
    for _ in range(400):
        s.begin_episode(rng)
        g = [s.read(rng).gyro for _ in range(3)]
        assert np.array_equal(g[0], g[2]) and np.any(g[0] != 0)      # constant within the episode
        biases.append(g[0])
        q = s.last.quat
        tilts.append(np.degrees(2 * np.arccos(min(1.0, abs(q[0])))))
    b = np.array(biases)
    assert np.allclose(b.std(0), 0.01, rtol=0.15) and np.all(np.abs(b.mean(0)) < 0.002)
    # |rotation| of a 3-D N(0, 1°²) vector: mean √(8/π) ≈ 1.60°
    assert abs(np.mean(tilts) - np.sqrt(8 / np.pi)) < 0.1


def test_off_by_default_draws_nothing():
    sim, s = suite()
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    s.begin_episode(rng)
    forces_over(sim, s, rng, 5)
    assert rng.bit_generator.state == state


@pytest.mark.parametrize("bad", [dict(gyro_bias=-0.1), dict(attitude_bias_deg=-1.0), dict(force_delay_ticks=-1),
                                 dict(force_dropout=-0.1), dict(force_dropout=1.5), dict(force_delay_ticks=1.5)])
def test_noise_params_validated(bad):
    with pytest.raises(ValueError, match=list(bad)[0]):
        NoiseParams(**bad)


@pytest.mark.parametrize("bad", [dict(noise_gyro_bias=-0.1), dict(noise_force_delay_ticks=-1),
                                 dict(noise_force_delay_ticks=-0.5), dict(noise_force_dropout=2.0)])
def test_scenario_fields_validated(bad):
    with pytest.raises(ValueError, match=list(bad)[0]):
        make_scenario(bad)


def test_scenario_delay_is_a_drawn_floats_floor_and_reaches_the_sensors():
    sc = make_scenario(dict(noise_force_delay_ticks=2.7, noise_force_dropout=0.02))
    assert sc.noise_force_delay_ticks == 2 and isinstance(sc.noise_force_delay_ticks, int)
    assert NoiseParams(**sc.noise_kwargs()).force_delay_ticks == 2


def test_realism_keys_are_drawn_last_so_the_other_draws_do_not_move():
    import yaml
    dist = yaml.safe_load((SCENARIO_DIR / "detect.yaml").read_text())["distribution"]
    assert {f"noise_{k}" for k in REALISM} <= set(dist)
    plain = {k: v for k, v in dist.items() if k not in {f"noise_{r}" for r in REALISM}}
    a = sample_scenario(dist, np.random.default_rng(5), "x")
    b = sample_scenario(plain, np.random.default_rng(5), "x")
    assert dataclasses.replace(a, **{f"noise_{k}": getattr(Scenario(), f"noise_{k}") for k in REALISM}) == b
    scs = suite_scenarios("detect-small")
    assert len({s.noise_force_delay_ticks for s in scs}) > 1 and all(0 <= s.noise_force_dropout <= 0.05 for s in scs)


REAL = dict(name="realism", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-30.0, tilt_rate_deg_s=4.0,
            tilt_start_s=0.5, hold_s=1.0, noise_force_frac=0.01, noise_gyro_bias=0.01, noise_attitude_bias_deg=0.5,
            noise_force_delay_ticks=2, noise_force_dropout=0.2)


def test_save_load_state_restores_the_delay_buffer_and_held_values():
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=REAL, counterfactual=False).unwrapped
    env.reset(seed=3)
    for _ in range(15):
        env.step(NOOP)
    st, rs = env.save_state(), env.np_random.bit_generator.state
    a = [env.step(NOOP)[0] for _ in range(30)]
    env.load_state(st)
    env.np_random.bit_generator.state = rs
    b = [env.step(NOOP)[0] for _ in range(30)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert len(env.sensors.force_hist) == 3 and env.sensors.force_held is not None


def test_reset_draws_a_new_bias_and_clears_the_buffers():
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=REAL, counterfactual=False).unwrapped
    env.reset(seed=3)
    b1 = env.sensors.gyro_bias.copy()
    env.reset(seed=4)
    assert not np.array_equal(b1, env.sensors.gyro_bias)
    env.reset(seed=3)
    assert np.array_equal(b1, env.sensors.gyro_bias)           # seeded: the same bias
