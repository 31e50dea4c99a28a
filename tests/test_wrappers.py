"""BoxAction: a documented Box encoding of the recovery command, round trip and an SB3 PPO learn."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import parse_action
from hexatip_gym.wrappers import BoxAction

QUICK = {"stance": "135", "tilt_azimuth_deg": 90.0, "tilt_peak_deg": -35.0, "tilt_rate_deg_s": 6.0,
         "tilt_start_s": 0.5, "tilt_ramp_s": 0.3, "hold_s": 0.5}


@pytest.mark.parametrize("leg", range(6))
def test_encode_decode_round_trip(leg):
    env = BoxAction(gym.make("hexatip_gym/HexapodTip-v0", scenario=QUICK))
    cmd = {"recover": 1, "leg": leg, "foothold": np.array([0.25, -0.5], np.float32), "swing_time": np.array([1.3], np.float32)}
    back = env.action(BoxAction.encode(cmd))
    assert back["recover"] == 1 and back["leg"] == leg
    assert np.allclose(back["foothold"], cmd["foothold"]) and np.isclose(back["swing_time"][0], 1.3, atol=1e-6)
    assert parse_action(back) is not None


def test_every_box_action_is_a_valid_command():
    env = BoxAction(gym.make("hexatip_gym/HexapodTip-v0", scenario=QUICK))
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1.5, 1.5, (200, 5)):
        env.action_space.contains(np.clip(a, -1, 1).astype(np.float32))
        parse_action(env.action(a))          # never raises for a finite action
    with pytest.raises(ValueError, match="NaN"):
        env.action(np.array([0.0, 0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.action(np.zeros(4))


def test_sb3_ppo_learns_on_the_main_env():
    """PPO("MlpPolicy", BoxAction(gym.make("hexatip_gym/HexapodTip-v0"))) runs a (short) learn."""
    sb3 = pytest.importorskip("stable_baselines3")
    env = BoxAction(gym.make("hexatip_gym/HexapodTip-v0", scenario=QUICK, counterfactual=False))
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps >= 128
    a, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert env.action_space.contains(a.astype(np.float32))
