"""HexapodTipDecisionEnv (one step = one leg/foothold decision) and train.py's resume checks.

Fast: fixed fast variants of the §5.2 climb (tilt from 1 s at 3°/s) with the cheap ``window`` horizon.
Runs without torch / stable-baselines3; their checks are skipped then.
"""
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.envs.decision_env import N_CAND, HexapodTipDecisionEnv
from hexatip_gym.method import TABLE_II
from hexatip_gym.scenarios import make_scenario

FAST = dict(tilt_start_s=1.0, tilt_rate_deg_s=3.0, hold_s=1.0)


def fast_env(name="climb-135", **kw):
    return HexapodTipDecisionEnv(scenarios=[make_scenario(name, **FAST)], horizon="window", **kw)


@pytest.fixture(scope="module")
def climb():
    env = fast_env()
    obs, info = env.reset(seed=0)
    return env, obs, info


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env
    check_env(fast_env(), skip_render_check=True)


def test_sb3_check_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env
    check_env(fast_env(), warn=False)


def test_layout_and_mask(climb):
    env, obs, info = climb
    assert obs.shape == env.observation_space.shape == (len(env.obs_names),)
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
    assert len(set(env.obs_names)) == len(env.obs_names)
    assert env.action_space.nvec.tolist() == [N_CAND, 5, 5]
    assert info["candidates"] == [2, 4, 6]               # tripod 1-3-5: swing legs ascending
    m = env.action_masks()
    assert m.dtype == bool and m.shape == (N_CAND + 5 + 5,) and m.all()
    ix = {n: i for i, n in enumerate(env.obs_names)}
    # the recomputed per-edge margins agree with the inner env's estimate; the minimum edge is one-hot
    edges = [n for n in env.obs_names if n.startswith("edge_")]
    valid = [obs[ix[n]] for n in edges if obs[ix["is_" + n[:-4]]] > 0.5]
    assert len(valid) == 3 and min(valid) == pytest.approx(obs[ix["fasm_est_d45"]], abs=1e-5)
    assert sum(obs[ix[n]] for n in env.obs_names if n.startswith("tip_")) == 1
    assert obs[ix["fasm_est_d45"]] * 45 < 20.0           # decided at the paper's trigger
    assert 0.5 <= obs[ix["adjust_time_s"]] <= 2.5        # eq. (15), paper config clip


def test_same_seed_same_observation():
    a, b = HexapodTipDecisionEnv(suite="random-small"), HexapodTipDecisionEnv(suite="random-small")
    oa, ia = a.reset(seed=3)
    ob, ib = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob)
    assert ia["scenario"] == ib["scenario"] and ia["tries"] == ib["tries"]
    oc, _ = a.reset(seed=3)
    np.testing.assert_array_equal(oa, oc)


def test_paper_action_is_table_ii_on_climb(climb):
    env, _, info = climb
    d = info["paper_decision"]
    assert tuple(sorted(d["axis"])) == (3, 5)            # climbing: tips back over the rear edge a35
    k, i, j = env.paper_action()
    assert env.candidates[k] == TABLE_II[frozenset(d["axis"])] == 6
    assert env.u_grid[i] == pytest.approx(np.clip(d["uv"][0], -1, 1), abs=1.0 / (env.n_u - 1) + 1e-9)


def test_step_reward_terms_and_episode_end():
    env = fast_env(w_force=0.1, w_time=0.1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0, 0, 0]))
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(env.paper_action())
    assert term and not trunc and env.observation_space.contains(obs)
    terms = {k: v for k, v in info.items() if k.startswith("reward_")}
    assert set(terms) == {"reward_margin", "reward_fall", "reward_force", "reward_time"}
    assert r == pytest.approx(sum(terms.values()))
    assert info["leg"] == 6 and info["command"] == "accepted" and info["success"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0, 0, 0]))                   # one decision per episode


def test_invalid_leg_raises_and_a_masked_one_falls_back_flagged():
    env, twin = fast_env(), fast_env()
    env.reset(seed=0)
    for bad in ([3, 0, 0], [0, 5, 0], [0, 0, -1], [0.5, 0, 0], [0, 0]):
        with pytest.raises(ValueError):
            env.step(np.array(bad))
    env._mask[1] = False                                # as if leg 4 had no reachable ground
    assert not env.action_masks()[1]
    assert env.paper_action()[0] != 1
    first = int(np.flatnonzero(env._mask)[0])
    _, r, *_, info = env.step(np.array([1, 2, 2]))      # masked: the first valid candidate, same foothold
    assert info["action_masked"] == {"requested": [1, 2, 2], "applied": [first, 2, 2]}
    twin.reset(seed=0)
    _, r_twin, *_, info_twin = twin.step(np.array([first, 2, 2]))
    assert r == r_twin and info["leg"] == info_twin["leg"] and "action_masked" not in info_twin


def test_resume_missing_or_corrupt_checkpoint(tmp_path):
    import train
    with pytest.raises(train.CheckpointError, match="does not exist"):
        train.check_checkpoint(tmp_path / "nope.zip")
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(train.CheckpointError, match="not an SB3 checkpoint"):
        train.check_checkpoint(bad)
    with pytest.raises(train.CheckpointError, match="does not exist"):   # main() fails before SB3 or envs
        train.main(["--resume", str(tmp_path / "nope.zip"), "--out", str(tmp_path / "run")])
    assert not (tmp_path / "run").exists()


def _step_same(a, b, action):
    """Both envs take ``action``: identical observation, reward and outcome, bit for bit."""
    _, ra, _, _, ia = a.step(action)
    _, rb, _, _, ib = b.step(action)
    assert ra == rb
    assert ia["scores"] == ib["scores"] and ia["ticks"] == ib["ticks"]
    return ra


def test_cached_trigger_replays_first_visit_exactly():
    """cache=True: a revisit restores the trigger state instead of re-running to it — same episode."""
    plain, cached = fast_env(), fast_env(cache=True)
    action = np.array([1, 4, 2])
    for visit in range(3):
        op, ip = plain.reset(seed=0)
        oc, ic = cached.reset(seed=0)
        np.testing.assert_array_equal(op, oc)
        assert ic["cached"] is (visit > 0) and not ip["cached"]
        assert ip["time"] == ic["time"]
        _step_same(plain, cached, action)
    # a different action from the restored state differs (the cache does not replay a stored outcome)
    cached.reset(seed=0)
    plain.reset(seed=0)
    r_other = _step_same(plain, cached, np.array([0, 0, 0]))
    plain.reset(seed=0)
    _, r_first, *_ = plain.step(action)
    assert r_other != r_first


def test_pool_draws_a_fixed_set_of_scenarios():
    env = HexapodTipDecisionEnv(suite="random-small", pool_size=3, horizon="window")
    seen = {}
    env.reset(seed=5)
    for _ in range(8):
        obs, info = env.reset()
        e = info["pool_entry"]
        assert 0 <= e < 3
        if e in seen:                        # a revisit is the cached trigger: same observation
            assert info["cached"]
            np.testing.assert_array_equal(seen[e], obs)
        seen[e] = obs
    assert env.reset(seed=5)[1]["pool_entry"] == env.reset(seed=5)[1]["pool_entry"]   # seeded draw order
    with pytest.raises(ValueError, match="pool_size"):
        HexapodTipDecisionEnv(suite="random-small", pool_size=0)
    with pytest.raises(ValueError, match="pool_size"):
        HexapodTipDecisionEnv(scenarios="paper6", pool_size=4)


def test_ppo_policy_on_tip_env_sees_the_decision_features(tmp_path):
    """evaluate.py's ppo:PATH policy rebuilds, on HexapodTip-v0, exactly the decision env's observation
    and commands the model's action for it (same seed, no counterfactual)."""
    pytest.importorskip("sb3_contrib")
    import gymnasium as gym
    from sb3_contrib import MaskablePPO

    from hexatip_gym.baselines import make_policy
    from hexatip_gym.envs.decision_env import suite_seed

    denv = fast_env()
    model = MaskablePPO("MlpPolicy", denv, seed=0, n_steps=8, batch_size=8)
    path = tmp_path / "m.zip"
    model.save(path)
    obs_d, info_d = denv.reset(seed=0)
    want, _ = model.predict(obs_d, deterministic=True, action_masks=denv.action_masks())

    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=denv.fixed[0], counterfactual=False)
    obs, _ = env.reset(seed=suite_seed("custom", 0))
    pol = make_policy(f"ppo:{path}", env)
    pol.reset(0)
    for _ in range(2000):
        a = pol.act(obs)
        if a["recover"] == 1:
            break
        obs, *_ = env.step(a)
    assert a["recover"] == 1
    np.testing.assert_array_equal(pol.last_features, obs_d)
    assert a["leg"] + 1 == denv.candidates[int(want[0])]
    np.testing.assert_allclose(a["foothold"], [denv.u_grid[want[1]], denv.v_grid[want[2]]])
    assert a["swing_time"][0] == pytest.approx(info_d["adjust_time"])
    with pytest.raises(FileNotFoundError, match="not a saved SB3 model"):
        make_policy(f"ppo:{tmp_path / 'missing.zip'}", env)


def test_train_config_overrides():
    import train
    cfg = {"env": {"pool_size": 75, "horizon": "window"}, "seed": 0}
    train.apply_override(cfg, "env.pool_size=8")
    train.apply_override(cfg, "seed=3")
    assert cfg == {"env": {"pool_size": 8, "horizon": "window"}, "seed": 3}
    for bad in ("env.pool_sise=8", "nope.x=1", "seed"):
        with pytest.raises(SystemExit):
            train.apply_override(cfg, bad)
