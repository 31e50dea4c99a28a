"""copy.deepcopy and pickle of HexapodTip-v0 / HexapodWalk-v0 continue the episode exactly."""
import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP

TIP = dict(name="copy-climb", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-35.0, tilt_rate_deg_s=4.0,
           tilt_start_s=1.0, hold_s=1.0, noise_force_frac=0.01, noise_attitude_deg=0.1)
WALK = dict(name="copy-walk", walk_cycles=1.0, stand_s=0.6, noise_force_frac=0.01)
COPIES = {"deepcopy": copy.deepcopy, "pickle": lambda env: pickle.loads(pickle.dumps(env))}
TICKS = 100


def recovery(leg: int, uv=(0.0, -1.0), swing_time: float = 0.6) -> dict:
    return {"recover": 1, "leg": leg, "foothold": np.array(uv, np.float32), "swing_time": np.array([swing_time], np.float32)}


CASES = {   # env id, scenario, ticks before the copy, {tick after the copy: action}
    "tip": ("hexatip_gym/HexapodTip-v0", TIP, 20, {10: recovery(5)}),
    # issue #12's sensor realism: the IMU bias, the force delay buffer and the dropout's held values
    "tip-realism": ("hexatip_gym/HexapodTip-v0", dict(TIP, name="copy-realism", noise_gyro_bias=0.01,
                    noise_attitude_bias_deg=0.5, noise_force_delay_ticks=2, noise_force_dropout=0.2), 20, {10: recovery(5)}),
    "walk": ("hexatip_gym/HexapodWalk-v0", WALK, 60, {40: recovery(0, (0.0, 0.0), 0.8)}),
}


def _run(env, actions: dict) -> list:
    out = []
    for k in range(TICKS):
        obs, r, term, trunc, info = env.step(actions.get(k, NOOP))
        out.append((obs, r, info["foot_forces"], info.get("command")))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize("wrapped", [False, True], ids=["unwrapped", "wrapped"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_copy_continues_bit_for_bit(case, wrapped, how):
    env_id, scenario, warmup, actions = CASES[case]
    env = gym.make(env_id, scenario=scenario)
    env = env if wrapped else env.unwrapped
    env.reset(seed=7)
    for _ in range(warmup):
        env.step(NOOP)
    twin = COPIES[how](env)
    assert twin.unwrapped.sim is not env.unwrapped.sim
    a, b = _run(env, actions), _run(twin, actions)
    assert len(a) == len(b) == TICKS
    assert "accepted" in [x[3] for x in a]          # the recovery command ran in both
    for (oa, ra, fa, ca), (ob, rb, fb, cb) in zip(a, b):
        assert np.array_equal(oa, ob) and ra == rb and np.array_equal(fa, fb) and ca == cb


def test_copy_shares_nothing_mutable_with_the_original():
    env = gym.make(CASES["tip"][0], scenario=TIP).unwrapped
    env.reset(seed=1)
    twin = copy.deepcopy(env)
    for _ in range(5):
        twin.step(NOOP)
    assert env.sim.time < twin.sim.time
    assert twin.sim.data.model is not env.sim.model            # the copy steps its own model
    obs_env = env.step(NOOP)[0]
    fresh = gym.make(CASES["tip"][0], scenario=TIP).unwrapped
    fresh.reset(seed=1)
    assert np.array_equal(obs_env, fresh.step(NOOP)[0])     # the original did not see the copy's ticks


def test_renderer_is_recreated_not_copied():
    env = gym.make(CASES["tip"][0], scenario=TIP, render_mode="rgb_array", width=64, height=48).unwrapped
    env.reset(seed=0)
    try:
        frame = env.render()
    except RuntimeError as e:                  # no OpenGL on this machine
        pytest.skip(str(e))
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        # the same scene: the software rasterizer (EGL/llvmpipe) was seen once, in a full run on loaded
        # cores, to differ in a few edge pixels, so compare pixels, not bytes (a wrong pose or a stale
        # state moves the robot by many pixels)
        other = twin.render()
        assert other.shape == frame.shape
        assert np.mean(np.any(other != frame, axis=-1)) < 0.01
        twin.close()
    env.close()


def test_osqp_env_copies_exactly_too():
    """The OSQP backend's warm start (its last solution) is part of the copy: no drift either."""
    env = gym.make(CASES["tip"][0], scenario=TIP, qp_solver="osqp").unwrapped
    env.reset(seed=0)
    for _ in range(5):
        env.step(NOOP)
    twin = copy.deepcopy(env)
    for _ in range(20):
        a, b = env.step(NOOP), twin.step(NOOP)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[4]["foot_forces"], b[4]["foot_forces"])