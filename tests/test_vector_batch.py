"""The vector env's batched kernel calls (kernel/batch.py, envs/vector_batch.py) against single envs, through
public behaviour: every noise and sensor-realism draw, the privileged observation, episode ends and
autoresets, a robot that diverges among others, a deepcopy of the vector (its typed lists rebuilt), and the
key-by-key info batching against Gymnasium's ``VectorEnv._add_info``."""
from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym.envs.vector_entry  # noqa: F401  (registers the ids and their vector entry points)
from hexatip_gym.commands import NOOP

# every draw of SensorSuite.draw (attitude, gyro, accel, joints, forces, dropout) and every realism state
# (both IMU biases, the force delay, held values): each sets a flag and a row of the batched call
NOISY = {"name": "noisy", "stance": "135", "tilt_azimuth_deg": 60.0, "tilt_peak_deg": -9.0, "tilt_rate_deg_s": 30.0,
         "tilt_start_s": 0.1, "hold_s": 0.1, "noise_attitude_deg": 0.2, "noise_gyro": 0.01, "noise_accel": 0.05,
         "noise_joint": 1e-4, "noise_force_frac": 0.01, "noise_gyro_bias": 0.01, "noise_attitude_bias_deg": 0.3,
         "noise_force_delay_ticks": 2, "noise_force_dropout": 0.1}
STEPS = 50
KW = {"scenario": NOISY, "privileged": True, "info_level": "full"}
INFO_KEYS = ("fasm_true_deg", "fasm_est_deg", "foot_forces", "tipping_axis_est", "effective_support_legs_est",
             "stance_legs")


def _command(k: int, t: int):
    if t == 6 + 2 * k:
        return {"recover": 1, "leg": (2 * k + 1) % 6, "foothold": np.array([0.1, -0.2], np.float32),
                "swing_time": np.array([0.5], np.float32)}
    return NOOP


def _batched(acts: list) -> dict:
    return {key: np.stack([np.asarray(a[key]) for a in acts]) for key in NOOP}


def _exact(x):
    """A value as exact text: an array's dtype and bytes, a numpy scalar as its Python value (repr round-trips)."""
    if isinstance(x, np.ndarray):
        return repr((x.dtype.str, x.shape, x.tobytes()))
    return repr(x.item() if isinstance(x, np.generic) else x)


def _record(obs, r, term, trunc, info: dict) -> tuple:
    return (obs.tobytes(), _exact(r), bool(term), bool(trunc)) + tuple(_exact(info.get(key)) for key in INFO_KEYS)


def _singles(n: int, seed: int) -> list:
    """Each robot alone, with the vector's NEXT_STEP autoreset (the step after an episode ends is a reset)."""
    runs = []
    for k in range(n):
        env = gym.make("hexatip_gym/HexapodTip-v0", **KW)
        obs, _ = env.reset(seed=seed + k)
        run, ended = [obs.tobytes()], False
        for t in range(STEPS):
            if ended:
                obs, _ = env.reset()
                run.append(obs.tobytes())
                ended = False
                continue
            obs, r, term, trunc, info = env.step(_command(k, t))
            run.append(_record(obs, r, term, trunc, info))
            ended = term or trunc
        env.close()
        runs.append(run)
    return runs


def _vector_runs(v, n: int, seed: int, steps: range, runs: list | None = None) -> list:
    if runs is None:
        obs, _ = v.reset(seed=seed)
        runs = [[obs[k].tobytes()] for k in range(n)]
    ended = np.zeros(n, dtype=bool)
    for t in steps:
        obs, r, term, trunc, info = v.step(_batched([_command(k, t) for k in range(n)]))
        for k in range(n):
            if ended[k]:
                runs[k].append(obs[k].tobytes())
            else:
                runs[k].append(_record(obs[k], r[k], term[k], trunc[k],
                                       {key: info[key][k] for key in INFO_KEYS if info.get("_" + key, [0] * n)[k]}))
        ended = term | trunc
    return runs


def _vec(n: int, **kw):
    return gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        **KW, **kw)


@pytest.fixture(scope="module")
def singles():
    return _singles(4, 11)


@pytest.mark.parametrize("n, threads", [(4, 1), (4, 2), (2, 1)])
def test_every_draw_privileged_obs_and_autoreset_are_the_single_envs_bytes(singles, n, threads):
    v = _vec(n, num_threads=threads)
    runs = _vector_runs(v, n, 11, range(STEPS))
    v.close()
    assert any(isinstance(x, bytes) for x in singles[0][1:])        # an episode ended and reset on the way
    for k in range(n):
        assert runs[k] == singles[k], k


def test_a_deepcopy_of_the_vector_mid_episode_continues_in_the_same_bytes(singles):
    v = _vec(4, num_threads=1)
    runs = _vector_runs(v, 4, 11, range(10))
    twin = copy.deepcopy(v)
    v.close()                                       # the copy's lists point at its own simulators
    runs = _vector_runs(twin, 4, 11, range(10, STEPS), runs)
    twin.close()
    for k in range(4):
        assert runs[k] == singles[k], k


@pytest.mark.parametrize("n", [2, 5])            # robot by robot (below BATCH_MIN) and batched
def test_a_diverging_robot_is_flagged_and_truncated_alone(n):
    from hexatip_gym.envs.vector import BATCH_MIN
    assert (n >= BATCH_MIN) == (n == 5)
    kw = {"scenario": {**NOISY, "hold_s": 5.0}, "info_level": "lean"}
    v = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=n, vectorization_mode="vector_entry_point",
                     num_threads=1, **kw)
    singles = [gym.make("hexatip_gym/HexapodTip-v0", **kw) for _ in range(n)]
    v.reset(seed=2)
    for k, e in enumerate(singles):
        e.reset(seed=2 + k)
    act = _batched([NOOP] * n)
    others = [k for k in range(n) if k != 1]
    for t in range(4):
        if t == 2:
            v.unwrapped.envs[1].sim.data.qvel[:] = 1e9              # blow up robot 1's physics
        obs, r, term, trunc, info = v.step(act)
        for k in others:
            o, rk, *_ = singles[k].step(NOOP)
            assert obs[k].tobytes() == o.tobytes() and r[k] == rk
        if t == 2:
            assert np.flatnonzero(trunc).tolist() == [1] and not term.any()
            assert np.flatnonzero(info["_sim_error"]).tolist() == [1] and "diverged" in info["sim_error"][1]
            assert info["_scores"][1] and np.isfinite(obs[1]).all()
        if t == 3:                                                  # robot 1 starts a new episode
            assert not trunc.any() and info["_scenario"][1] and not info["_scenario"][0]
    v.close()


def test_a_nan_command_is_rejected_before_any_robot_steps():
    v = _vec(3, num_threads=1)
    v.reset(seed=0)
    t0 = [e.sim.time for e in v.unwrapped.envs]
    bad = _batched([_command(0, 6), NOOP, NOOP])
    bad["foothold"][0, 0] = np.nan
    with pytest.raises(ValueError):
        v.step(bad)
    assert [e.sim.time for e in v.unwrapped.envs] == t0
    v.close()


def test_info_batch_is_gymnasiums_add_info():
    """InfoBatch (the per-step info batching, key by key) builds exactly what Gymnasium's
    VectorEnv._add_info builds robot by robot: keys, order, dtypes, values and masks."""
    from gymnasium.vector import VectorEnv as Base

    from hexatip_gym.envs.vector_batch import InfoBatch
    three = type("Three", (), {"num_envs": 3, "_add_info": Base._add_info})()
    infos = [{"time": 0.02, "fallen": False, "n": 3, "x": np.float32(1.5), "f": np.ones((6, 3)), "name": "a",
              "axis": None, "scores": {"t": 1.0, "legs": [1, 2], "sub": {"k": np.int64(2)}}, "final_obs": np.zeros(2)},
             {"time": 0.04, "command": "accepted", "f": np.zeros((6, 3)), "axis": (1, 3), "scores": {"t": 2.0}},
             {"fallen": True, "n": 4, "name": "c", "extra": np.bool_(True), "final_obs": None, "time": 0.06,
              "f": np.full((6, 3), 2.0)}]
    for order in ((0, 1, 2), (2, 0, 1), (1, 2, 0)):
        batch, b = InfoBatch(3, {}), {}
        for k in order:
            batch.add(infos[k], k)
            b = Base._add_info(three, b, infos[k], k)
        _same(batch.build(), b)


def test_info_batch_keeps_mixed_types_as_objects():
    """None beside numbers, a float after an int or a bool, arrays of two shapes: object arrays of the
    values as given (put_info_value's rule, which Gymnasium's _add_info would crash on or truncate)."""
    from hexatip_gym.envs.vector_batch import InfoBatch
    batch = InfoBatch(3, {})
    batch.add({"m": 1, "b": True, "s": np.ones(2)}, 0)
    batch.add({"m": 2.5, "b": 0.5, "s": np.ones(3)}, 1)
    batch.add({"m": None}, 2)
    a = batch.build()
    assert a["m"].dtype == object and list(a["m"]) == [1, 2.5, None] and list(a["_m"]) == [True, True, True]
    assert a["b"].dtype == object and list(a["b"]) == [True, 0.5, False] and list(a["_b"]) == [True, True, False]
    assert a["s"].dtype == object and [x.shape for x in a["s"]] == [(2,), (3,), (2,)]
    assert list(a) == ["m", "_m", "b", "_b", "s", "_s"]


def _same(x, y):
    assert type(x) is type(y)
    if isinstance(x, dict):
        assert list(x) == list(y)
        for key in x:
            _same(x[key], y[key])
        return
    assert x.dtype == y.dtype and x.shape == y.shape
    if x.dtype == object:
        assert all((p is q) or np.array_equal(p, q) for p, q in zip(x.ravel(), y.ravel()))
    else:
        assert x.tobytes() == y.tobytes()
