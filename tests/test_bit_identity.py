"""Numerics v2's contract (issue #24): robot k of a vector env seeded s is the single env seeded s + k,
bit for bit — equal bytes, not a tolerance — for N ∈ {1, 3, 16}, any ``num_workers`` and a ``deepcopy``
taken mid-episode, because every one of them runs the same per-robot kernels in the same order."""
from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
import hexatip_gym.envs.vector_entry  # noqa: F401
from hexatip_gym.commands import NOOP

# noisy sensors (the noise draws must follow the seed), a tilt that starts at once, and a recovery
# command per robot at its own tick
SHORT = dict(name="short", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-8.0, tilt_rate_deg_s=8.0,
             tilt_start_s=0.1, hold_s=0.4, noise_gyro=0.01, noise_force_frac=0.01, noise_joint=1e-4)
STEPS = 45


def _command(k: int, t: int):
    if t == 8 + 3 * (k % 5):
        return {"recover": 1, "leg": k % 6, "foothold": np.array([0.2, -0.3], np.float32),
                "swing_time": np.array([0.6], np.float32)}
    return NOOP


def _batched(acts: list) -> dict:
    return {key: np.stack([np.asarray(a[key]) for a in acts]) for key in NOOP}


def _single_run(seed: int, k: int) -> list:
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=SHORT, info_level="lean")
    obs, _ = env.reset(seed=seed)
    out = [obs.tobytes()]
    for t in range(STEPS):
        obs, r, term, trunc, info = env.step(_command(k, t))
        out.append((obs.tobytes(), r, term, trunc, info["fasm_true_deg"], info["foot_forces"].tobytes()))
        if term or trunc:
            break
    env.close()
    return out


@pytest.fixture(scope="module")
def singles():
    return [_single_run(5 + k, k) for k in range(16)]


def _vector_run(n: int, **kw) -> list:
    v = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=n, vectorization_mode="vector_entry_point",
                     scenario=SHORT, **kw)
    obs, _ = v.reset(seed=5)
    runs = [[obs[k].tobytes()] for k in range(n)]
    done = np.zeros(n, dtype=bool)
    for t in range(STEPS):
        obs, r, term, trunc, info = v.step(_batched([_command(k, t) for k in range(n)]))
        for k in range(n):
            if not done[k]:
                runs[k].append((obs[k].tobytes(), r[k], term[k], trunc[k], info["fasm_true_deg"][k],
                                info["foot_forces"][k].tobytes()))
        done |= term | trunc
    v.close()
    return runs


@pytest.mark.parametrize("n", [1, 3, 16])
def test_vector_robot_k_is_the_single_env_seeded_s_plus_k_in_bytes(singles, n):
    for k, run in enumerate(_vector_run(n)):
        assert run == singles[k], k


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_any_number_of_workers_gives_the_single_envs_bytes(singles, workers):
    for k, run in enumerate(_vector_run(5, num_workers=workers)):
        assert run == singles[k], (workers, k)


def test_a_deepcopy_mid_episode_continues_in_the_same_bytes(singles):
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=SHORT, info_level="lean")
    env.reset(seed=5)
    for t in range(12):                  # past robot 0's recovery command (tick 8): a swing in the air
        env.step(_command(0, t))
    twin = copy.deepcopy(env)
    for t in range(12, STEPS):
        a, b = env.step(_command(0, t)), twin.step(_command(0, t))
        assert a[0].tobytes() == b[0].tobytes() == singles[0][t + 1][0]
        if a[2] or a[3]:
            break


def test_a_walking_restore_continues_in_the_same_bytes_between_stance_changes():
    """save_state/load_state mid-stride (cliff-paper at 21.54 s: the gait moves the stance references
    and the posture fit's pseudo-inverse lags them, so the snapshot carries it): the restored run and
    the exact counterfactual rollout are the episode's own continuation, bit for bit and fall for fall."""
    from hexatip_gym.envs import counterfactual
    from hexatip_gym.scenarios import suite_scenarios, suite_seed
    sc = suite_scenarios("cliff-paper")[0]
    env = gym.make(sc.env_id, scenario=sc, counterfactual=False)
    env.reset(seed=suite_seed("cliff-paper", 0))
    u = env.unwrapped
    while u.sim.time < 21.54 - 1e-9:
        env.step(NOOP)
    st, rs = u.save_state(), u.np_random.bit_generator.state
    first, t_fall = [], None
    while True:
        obs, _, term, trunc, info = env.step(NOOP)
        first.append(obs.tobytes())
        if term or trunc:
            t_fall = u.sim.time if info["fallen"] else None
            break
    assert t_fall is not None                       # the robot steps into the void and falls
    u.load_state(st)
    u.np_random.bit_generator.state = rs
    again = [env.step(NOOP)[0].tobytes() for _ in range(len(first))]
    assert again == first
    u.load_state(st)
    rng = np.random.Generator(type(u.np_random.bit_generator)())
    rng.bit_generator.state = rs
    assert counterfactual.rollout(u, rng)[1] == t_fall
