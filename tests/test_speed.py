"""Issue #14: the lazy counterfactual, the lean info and the native vector env."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.commands import NOOP
from hexatip_gym.scenarios import suite_scenarios, suite_seed

DATA = Path(__file__).parent / "data"


def _paper_episode(idx: int, **kw):
    sc, seed = suite_scenarios("paper6")[idx], suite_seed("paper6", idx)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, **kw)
    obs, _ = env.reset(seed=seed)
    pol = make_policy("paper", env)
    pol.reset(seed)
    u = env.unwrapped
    while True:
        a = pol.act(obs)
        obs, _, term, trunc, info = env.step(a)
        if a["recover"] == 1 and info.get("command") == "accepted":
            # lazy: the step that commands the recovery has not run the rollout
            assert u._cf_pending is not None and u.scorer.t_fall is None
        if term or trunc:
            return env, obs, info


@pytest.mark.parametrize("idx", [0, 2])
def test_lazy_counterfactual_scores_equal_the_recorded_inline_ones(idx):
    """tests/data/cf_scores_inline.json: recorded before the change, with the rollout inside step()."""
    ref = json.loads((DATA / "cf_scores_inline.json").read_text())[f"paper6-{idx}"]
    env, obs, info = _paper_episode(idx)
    s = dict(info["scores"])
    s.pop("qp_time_mean_us")
    assert s == ref["scores"]
    assert float(np.asarray(obs, dtype=np.float64).sum()) == ref["obs_sum"]


def test_episode_scores_mid_episode_resolve_and_continue_exactly():
    sc, seed = suite_scenarios("paper6")[0], suite_seed("paper6", 0)

    def run(peek: bool):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc)
        obs, _ = env.reset(seed=seed)
        pol = make_policy("paper", env)
        pol.reset(seed)
        obs_log, peeked = [], None
        while True:
            a = pol.act(obs)
            obs, _, term, trunc, info = env.step(a)
            obs_log.append(obs)
            if peek and a["recover"] == 1:
                peeked = env.unwrapped.episode_scores()     # runs the rollout now
                assert env.unwrapped._cf_pending is None
            if term or trunc:
                return np.array(obs_log), info["scores"], peeked

    o1, s1, _ = run(False)
    o2, s2, peeked = run(True)
    assert np.array_equal(o1, o2)
    for k in ("t_fall", "false_alarm", "lead_time", "would_fall", "t_onset"):
        assert s1[k] == s2[k] == peeked[k]


def test_pending_counterfactual_survives_save_load_and_deepcopy():
    sc, seed = suite_scenarios("paper6")[0], suite_seed("paper6", 0)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc)
    obs, _ = env.reset(seed=seed)
    pol = make_policy("paper", env)
    pol.reset(seed)
    while True:
        a = pol.act(obs)
        obs, *_ = env.step(a)
        if a["recover"] == 1:
            break
    u = env.unwrapped
    st = u.save_state()
    twin = copy.deepcopy(u)
    a = u.episode_scores()
    u.load_state(st)
    assert u._cf_pending is not None
    assert u.episode_scores() == a == twin.episode_scores() | {"qp_time_mean_us": a["qp_time_mean_us"]}


def test_lean_info_keeps_the_full_info_values():
    kw = dict(scenario="climb-135", counterfactual=False)
    full = gym.make("hexatip_gym/HexapodTip-v0", **kw)
    lean = gym.make("hexatip_gym/HexapodTip-v0", info_level="lean", **kw)
    o1, _ = full.reset(seed=3)
    o2, i2 = lean.reset(seed=3)
    for _ in range(30):
        o1, r1, t1, u1, i1 = full.step(NOOP)
        o2, r2, t2, u2, i2 = lean.step(NOOP)
        assert np.array_equal(o1, o2) and r1 == r2
        assert set(i2) < set(i1)
        for k, v in i2.items():
            assert np.array_equal(v, i1[k]), k
    with pytest.raises(ValueError, match="info_level"):
        gym.make("hexatip_gym/HexapodTip-v0", info_level="some")
