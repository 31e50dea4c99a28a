"""Learning v2 (issue #13): the multi-step decision MDP (HexapodTipMultiDecisionEnv), its known answers
against the scripted baselines on HexapodTip-v0, determinism, and a v2 model through ``ppo:PATH``."""
import json
from pathlib import Path

import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from evaluate import _episode
from hexatip_gym.envs.multi_decision import NVEC
from hexatip_gym.envs.multi_decision_env import HexapodTipMultiDecisionEnv
from hexatip_gym.scenarios import load_suite_file, suite_scenarios, suite_seed

SUITE = "hard-small"
OBLIQUE, SIXLEG = 0, 7          # hard-small-oblique-000 (paper-repeat commands 3 legs), hard-small-sixleg-000


@pytest.fixture(scope="module")
def env():
    return HexapodTipMultiDecisionEnv(scenarios=SUITE)


def baseline(policy, index):
    """The policy on HexapodTip-v0 exactly as evaluate.py runs it (its record)."""
    sc = suite_scenarios(SUITE)[index]
    kw = {**load_suite_file(SUITE).get("env_kwargs", {}), "counterfactual": False}
    rec, _ = _episode({"policy": policy, "label": SUITE, "scenario": sc, "seed": suite_seed(SUITE, index),
                       "trace": False, "env_kwargs": kw})
    return rec


def run(env, index, choose):
    obs, info = env.reset(options={"index": index})
    assert info["key"] == index
    while True:
        obs, r, term, trunc, info = env.step(choose(obs))
        if term:
            return r, info


def test_spaces_masks_and_masked_actions(env):
    assert list(env.action_space.nvec) == NVEC
    obs, info = env.reset(options={"index": OBLIQUE})
    assert env.observation_space.contains(obs) and obs.shape == (len(env.obs_names),)
    mask = env.action_masks()
    assert mask.dtype == bool and mask.shape == (sum(NVEC),) and np.array_equal(mask, info["action_mask"])
    assert mask[0] and mask[1] and mask[2:5].all()          # stop/no leg, the paper's choice, 3 tripod swing legs
    assert mask[NVEC[0] + NVEC[1]:].all()                   # posture (the hard suite has the posture action)
    with pytest.raises(ValueError):
        env.step([9, 0, 0])
    with pytest.raises(ValueError):
        env.step([1.5, 0, 0])
    obs, r, term, trunc, info = env.step([0, 0, 0])         # stop: no command, to the scenario's end
    assert term and not trunc and info["n_commands"] == 0 and info["stopped"]
    assert r == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))
    with pytest.raises(RuntimeError):
        env.step([0, 0, 0])


def test_a_masked_part_falls_back_and_is_flagged():
    """Without the posture action, posture 1 is masked: (2, 0, 1) runs as (2, 0, 0), flagged; a twin given
    (2, 0, 0) runs the same decision to the same next state."""
    a, b = (HexapodTipMultiDecisionEnv(scenarios=SUITE, posture_action=False) for _ in range(2))
    a.reset(options={"index": OBLIQUE})
    b.reset(options={"index": OBLIQUE})
    assert not a.action_masks()[NVEC[0] + NVEC[1] + 1]
    oa, ra, ta, _, ia = a.step([2, 0, 1])
    ob, rb, tb, _, ib = b.step([2, 0, 0])
    assert ia["action_masked"] == {"requested": [2, 0, 1], "applied": [2, 0, 0]} and "action_masked" not in ib
    assert np.array_equal(oa, ob) and (ra, ta, ia["time"]) == (rb, tb, ib["time"])
    b.reset(options={"index": OBLIQUE})
    with pytest.raises(ValueError, match="out of MultiDiscrete"):       # out of the space still raises
        b.step([0, 0, 3])


def test_six_leg_stance_gets_a_posture_decision(env):
    env.reset(options={"index": SIXLEG})
    m = env.action_masks()
    assert m[0] and not m[1:NVEC[0]].any()                  # no swing leg: no leg option
    assert m[NVEC[0] + NVEC[1] + 1:].all()                  # the posture is all there is
    _, info = run_from_here(env, lambda _: [0, 0, 2])
    assert info["n_commands"] >= 1 and info["n_posture"] == info["n_decisions"] >= 1
    assert all(c["leg"] is None and c["posture"] is not None for c in info["scores"]["commands"])


def run_from_here(env, choose, obs=None):
    while True:
        obs, r, term, trunc, info = env.step(choose(obs))
        if term:
            return r, info


def test_paper_choice_at_every_decision_is_paper_repeat(env):
    """The scripted sequence (the paper's choice, no posture, stop when it has none) reproduces
    ``paper-repeat`` on HexapodTip-v0 exactly: success, commanded legs and their times, final margin."""
    r, info = run(env, OBLIQUE, lambda _: env.paper_action())
    ref = baseline("paper-repeat", OBLIQUE)
    assert info["success"] == ref["success"]
    assert [c["leg"] for c in info["scores"]["commands"]] == [c["leg"] for c in ref["commands"]]
    assert len(ref["commands"]) >= 2                        # a multi-step episode
    assert [c["t"] for c in info["scores"]["commands"]] == pytest.approx([c["t"] for c in ref["commands"]])
    assert info["final_margin"] == pytest.approx(ref["final_margin"], abs=1e-6)
    assert info["n_decisions"] == len(ref["commands"]) == info["n_paper"]


def test_same_seed_same_trajectory():
    def episode_stream(seed):
        e = HexapodTipMultiDecisionEnv(suite=SUITE, pool_draws=1)
        rng = np.random.default_rng(4)
        out = []
        obs, info = e.reset(seed=seed)
        for _ in range(6):
            m = e.action_masks()
            a = [int(rng.choice(np.flatnonzero(m[o:o + n]))) for o, n in zip(np.cumsum([0] + NVEC[:-1]), NVEC)]
            obs, r, term, _, info = e.step(a)
            out.append((obs.copy(), r, term, info.get("final_margin")))
            if term:
                break
        return info["scenario_name"], out
    (na, a), (nb, b) = episode_stream(123), episode_stream(123)
    assert na == nb and len(a) == len(b)
    for x, y in zip(a, b):
        assert np.array_equal(x[0], y[0]) and x[1:] == y[1:]


def test_cached_decision_replays_the_uncached_episode():
    """cache=True (the default): a revisit restores the first decision's state without re-running the
    reset's settle or the run-up — the same episode, step for step, as an env without the cache."""
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    cached, plain = HexapodTipMultiDecisionEnv(scenarios=SUITE), HexapodTipMultiDecisionEnv(scenarios=SUITE, cache=False)

    def episode(e, rng):
        obs, info = e.reset(options={"index": OBLIQUE})
        was_cached = info["cached"]                  # a reset's info only: the step infos leave it out
        out = [(obs.tobytes(), info["time"])]
        while True:
            m = e.action_masks()
            a = [int(rng.choice(np.flatnonzero(m[o:o + n]))) for o, n in zip(np.cumsum([0] + NVEC[:-1]), NVEC)]
            obs, r, term, _, info = e.step(a)
            out.append((obs.tobytes(), r, term, info.get("scores"), info["time"]))
            if term:
                assert "cached" not in info
                return was_cached, out
    for visit in range(2):
        cflag, a = episode(cached, rng_a)
        pflag, b = episode(plain, rng_b)
        assert cflag is (visit > 0) and not pflag
        for x, y in zip(a, b):
            x, y = list(x), list(y)
            for s in (x, y):
                if len(s) > 3 and s[3]:
                    s[3] = {k: v for k, v in s[3].items() if k != "qp_time_mean_us"}
            assert x == y
        assert len(a) == len(b)


def test_pool_never_draws_the_test_seeds():
    e = HexapodTipMultiDecisionEnv(suite=SUITE, pool_draws=2)
    e.reset(seed=300000)
    names = {s.name for s in e.pool}
    test = {s.name for s in suite_scenarios(SUITE)} | {s.name for s in suite_scenarios(SUITE, seed=1)}
    assert not names & test and all("@" in n for n in names)


def test_v2_model_round_trip_through_ppo_path(tmp_path, env):
    """An (untrained) v2 model saved as train.py saves it acts through ``ppo:PATH`` on HexapodTip-v0 at the
    same ticks with the same actions as in the decision env."""
    torch = pytest.importorskip("torch")            # the train extra; the test extra alone skips this
    torch.set_num_threads(1)
    MaskablePPO = pytest.importorskip("sb3_contrib").MaskablePPO
    model = MaskablePPO("MlpPolicy", env, seed=0, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [16]})
    path = tmp_path / "v2.zip"
    model.save(path)

    def choose(obs):
        a, _ = model.policy.predict(obs, deterministic=True, action_masks=env.action_masks())
        return a
    _, info = run(env, OBLIQUE, choose)
    rec = baseline(f"ppo:{path}", OBLIQUE)
    assert rec["error"] is None and rec["success"] == info["success"]
    assert rec["final_margin"] == pytest.approx(info["final_margin"], abs=1e-6)
    assert [c["t"] for c in rec["commands"]] == pytest.approx([c["t"] for c in info["scores"]["commands"]])
    got = [(e["move"], e["foothold"], e["posture"]) for e in rec["policy_log"]]
    assert got == [(e["move"], e["foothold"], e["posture"]) for e in info["decisions"]]
    json.dumps(rec)                                          # the record stays JSON


def test_the_v2_config_is_valid():
    from train import load_config, validate_config
    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "ppo_v2.yaml")
    validate_config(cfg)
    assert cfg["mdp"] == "multi" and cfg["env"]["suite"] == "hard"
    v3 = load_config(Path(__file__).resolve().parents[1] / "configs" / "ppo_v3.yaml")
    validate_config(v3)
    assert v3["env"].pop("walking") is True and not cfg["env"].get("walking")
    assert {k: v for k, v in v3.items() if k != "env"} == {k: v for k, v in cfg.items() if k != "env"}
    assert v3["env"] == cfg["env"]                 # v3 = v2 + the walking family, nothing else


def test_walking_entries_run_on_the_walking_env_as_evaluate_runs_them():
    """``walking=True``: a suite's walking episodes (hard's ``cliff`` family; here the cliff suite's draws
    with hard's env kwargs) get an inner HexapodWalk-v0.  At the trigger two stance legs are left: the
    paper has no leg to offer, so "the paper's choice" stops, as ``paper-repeat`` does on that env under
    evaluate.py (same success, no command); an explicit leg is commanded on the walking robot."""
    from hexatip_gym.envs.multi_decision import MOVE_NONE
    from hexatip_gym.envs.walk_env import HexapodWalkEnv
    suite = "cliff-recovery"
    env = HexapodTipMultiDecisionEnv(scenarios=suite, walking=True)
    obs, info = env.reset(options={"index": 0})
    assert isinstance(env.inner, HexapodWalkEnv) and info["scenario_name"] == "cliff-recovery-000"
    assert obs.shape == env.observation_space.shape and env.paper_action()[0] == MOVE_NONE
    obs, r, term, trunc, info = env.step(env.paper_action())
    assert term and info["stopped"] and info["scores"]["commands"] == []
    sc = suite_scenarios(suite)[0]
    kw = {**load_suite_file(suite).get("env_kwargs", {}), "counterfactual": False}
    ref, _ = _episode({"policy": "paper-repeat", "label": suite, "scenario": sc, "seed": suite_seed(suite, 0),
                       "trace": False, "env_kwargs": kw})
    assert info["success"] == ref["success"] is False and ref["commands"] == []
    env.reset(options={"index": 0})                 # the cached decision state
    mask = env.action_masks()
    leg = next(k for k in range(2, NVEC[0]) if mask[k])          # a swing leg the mask allows
    _, _, term, _, info = env.step(np.array([leg, 0, 2]))
    while not term:
        _, _, term, _, info = env.step(np.array([MOVE_NONE, 0, 0]))
    assert info["scores"]["commands"][0]["leg"] is not None
    with pytest.raises(ValueError, match="walking=True"):
        HexapodTipMultiDecisionEnv(scenarios=suite)     # without it: no plate episode to run


# ---------------------------------------------------------------------------------------------- v4: guard decisions
def _walk_decisions(guard_decisions=None, scenario="cliff-paper", ticks=1200, **env_kw):
    """The decider fed every tick of a walking episode (hard's env kwargs), acting (paper's move or no leg,
    full posture) at each decision: [(t, mask, features, pending)], the decider."""
    import gymnasium as gym

    from hexatip_gym.commands import NOOP
    from hexatip_gym.envs.multi_decision import MultiDecider
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario=scenario, counterfactual=False, max_recoveries=3,
                   posture_action=True, **env_kw)
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    d = MultiDecider(u) if guard_decisions is None else MultiDecider(u, guard_decisions=guard_decisions)
    d.reset()
    out = []
    for _ in range(ticks):
        a = NOOP
        if d.observe(obs):
            p = d.pending
            out.append((round(u.sim.time, 4), p.action_masks().astype(int).tolist(), p.features.copy(), p))
            a = d.command([1 if p.paper is not None else 0, 0, 2])
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    return out, d


def test_guard_decisions_off_leaves_a_walking_episode_unchanged():
    """Default (off): cliff-paper's decisions and features are those of the code before v4 (reference
    computed with main's MultiDecider: one decision at 21.54 s, 174 features; sha256 of the features
    rounded to 1e-4), with the physics settings of that code (numerics 1: no stance gravity compensation)."""
    import hashlib
    from hexatip_gym.envs.multi_decision import EXTRA_NAMES, GUARD_NAME
    numerics1 = {"stance_gravity_comp": False, "swing_loaded_gain": 25.0}    # (walking had the loaded servo)
    out, d = _walk_decisions(**numerics1)
    assert [(t, m) for t, m, _, _ in out] == [(21.54, [1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1])]
    f = out[0][2]
    assert f.shape == (174,) and len(d.obs_names) == 174 and d.obs_names[-len(EXTRA_NAMES):] == EXTRA_NAMES
    assert GUARD_NAME not in d.obs_names and "guard_leg" not in d.log[0]
    assert hashlib.sha256(np.round(f.astype(np.float64), 4).tobytes()).hexdigest()[:16] == "2b0f4bd58d3d53a4"
    off, _ = _walk_decisions(guard_decisions=False, **numerics1)
    assert [(t, m) for t, m, _, _ in off] == [(t, m) for t, m, _, _ in out]
    assert np.array_equal(off[0][2], f)


def test_guard_decisions_on_cliff_paper_missed_touchdown():
    """On: a decision at paper-guard's tick (21.14 s, leg 4's missed touchdown), the paper's move masked
    off, wait / the missed leg (every foothold) / both posture levels valid, the flag feature 1.0; the
    ordinary decision follows later with the flag 0.0."""
    from hexatip_gym.envs.multi_decision import GUARD_NAME, GUARD_SWING_S
    out, d = _walk_decisions(guard_decisions=True)
    t, mask, f, p = out[0]
    assert t == 21.14 and p.guard_leg == 4 and p.candidates == [4] and p.paper is None
    assert mask == [1, 0, 1, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1]
    assert f.shape == (175,) and d.obs_names[-1] == GUARD_NAME and f[-1] == 1.0
    assert p.adjust_time == GUARD_SWING_S and p.away[0] < 0 and p.away[1] > 0   # away from leg 4 (paper-guard's)
    assert d.log[0]["guard_leg"] == 4 and d.log[0]["kind"] == "posture"
    assert len(out) >= 2 and out[1][0] > 21.14 and out[1][2][-1] == 0.0 and out[1][3].guard_leg is None


def test_guard_decision_wait_and_command():
    """At the guard decision, (0, ·, 0) is wait (no command; the decider is not stopped) and (2, 0, 2) is
    paper-guard's command (leg 4 at the centre foothold, 0.8 s, full posture away from the missed foot)."""
    import gymnasium as gym

    from hexatip_gym.baselines import make_policy
    from hexatip_gym.commands import NOOP
    from hexatip_gym.envs.multi_decision import MultiDecider
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario="cliff-paper", counterfactual=False, max_recoveries=3,
                   posture_action=True)
    obs, _ = env.reset(seed=0)
    d = MultiDecider(env.unwrapped, guard_decisions=True)
    d.reset()
    guard = make_policy("paper-guard", env)
    guard.reset(0)
    for _ in range(1100):
        g = guard.act(obs)
        if d.observe(obs):
            break
        obs, *_ = env.step(NOOP)
    s = d.snapshot()
    assert d.command([0, 0, 0]) is NOOP and not d.stopped and d.log[-1]["kind"] == "wait"
    d.restore(s)
    cmd = d.command([2, 0, 2])
    assert g is not NOOP and set(cmd) == set(g)
    for k in g:
        assert np.allclose(np.asarray(cmd[k], float), np.asarray(g[k], float), atol=1e-6), k


def _first_model_decision(model: str, ticks: int):
    """A saved v2-style model acting on cliff-paper through make_ppo_policy: (policy, its log) at its
    first decision (or after ``ticks``)."""
    import gymnasium as gym
    pytest.importorskip("torch")                     # a saved model needs the train extra
    pytest.importorskip("stable_baselines3")

    from hexatip_gym.baselines.ppo import make_ppo_policy
    root = Path(__file__).resolve().parents[1]
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario="cliff-paper", counterfactual=False, max_recoveries=3,
                   posture_action=True)
    obs, _ = env.reset(seed=0)
    pol = make_ppo_policy(env, root / "models" / model)
    pol.reset(0)
    for _ in range(ticks):
        a = pol.act(obs)
        if pol.log:
            break
        obs, _, term, trunc, _ = env.step(a)
    return pol, pol.log


def test_v3_model_loads_and_acts_without_guard_decisions():
    pol, log = _first_model_decision("ppo_v3_s0.zip", 1200)
    assert not pol.decider.guard_decisions and len(pol.decider.obs_names) == 174
    assert log and log[0]["t"] == pytest.approx(21.54) and "guard_leg" not in log[0]


def test_the_v4_config_is_v3_plus_guard_decisions():
    from train import load_config, validate_config
    root = Path(__file__).resolve().parents[1]
    v3, v4 = (load_config(root / "configs" / f"ppo_v{k}.yaml") for k in (3, 4))
    validate_config(v4)
    assert v4["env"].pop("guard_decisions") is True and "guard_decisions" not in v3["env"]
    assert v4 == v3


def test_v4_model_runs_with_guard_decisions():
    """A v4 model (175 features) gets the guard decisions: its first decision on cliff-paper is the
    missed touchdown at 21.14 s (leg 4)."""
    pol, log = _first_model_decision("ppo_v4_s0.zip", 1100)
    assert pol.decider.guard_decisions and len(pol.decider.obs_names) == 175
    assert log[0]["t"] == pytest.approx(21.14) and log[0]["guard_leg"] == 4
