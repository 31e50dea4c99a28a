"""Issue #22's learned "when to act" agent: HexapodJobDecision-v0's contract, the features shared with
``job-ppo:PATH`` on the per-tick env (bytes equal), the weights-only model load, and training seeds that
never meet the evaluator's draws."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import is_known, make_policy
from hexatip_gym.envs.job_decision import (ACTIONS, FEATURES, HELD_OUT_DRAWS, HexapodJobDecisionEnv, JobFeaturizer,
                                           held_out_seeds)
from hexatip_gym.scenarios import WalkScenario, load_suite_file, suite_scenarios

SUITE = "hard-job"
TRAIN_SEED = 300000          # configs/ppo_job.yaml's train_seed_base (seed 0, rank 0)


@pytest.fixture(scope="module")
def env():
    e = HexapodJobDecisionEnv(suite=SUITE)
    yield e
    e.close()


def _inner(sc):
    kw = {**load_suite_file(SUITE)["env_kwargs"], "counterfactual": False}
    return gym.make(sc.env_id, scenario=sc, **kw)


def test_spaces_masks_and_reset_options(env):
    obs, info = env.reset(seed=TRAIN_SEED)
    assert env.action_space == gym.spaces.Discrete(4) and obs.shape == (len(FEATURES),) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    m = info["action_mask"]
    assert m.tolist() == [True, True, True, False]          # the gait runs at the first tick: no resume
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=TRAIN_SEED, options={"index": 0})
    with pytest.raises(ValueError, match="action must be in"):
        env.step(4)
    # a masked action (resume while the gait runs) is played as carry on and flagged
    _, r, term, _, info = env.step(3)
    assert info["masked"] and info["accepted"] is None and r == 0.0 and not term


def test_check_env_and_registered_id():
    from gymnasium.utils.env_checker import check_env
    e = gym.make("hexatip_gym/HexapodJobDecision-v0")
    check_env(e.unwrapped, skip_render_check=True)
    e.close()


def test_a_stop_then_resume_and_the_final_reward_is_the_score(env):
    sc = _gentle()
    env.reset(seed=TRAIN_SEED + 1, options={"scenario": sc})
    _, _, _, _, info = env.step(1)                          # stop at the first tick
    assert info["accepted"] == "accepted" and info["action_mask"].tolist() == [True, False, False, True]
    _, _, _, _, info = env.step(3)                          # resume at the next decision tick
    assert info["accepted"] == "accepted" and info["action_mask"][1]
    done = False
    while not done:
        _, r, done, _, info = env.step(0)
    assert r == info["scores"]["score"] == info["score"] and info["n_commands"] == 1 and info["n_resumes"] == 1
    assert 0.0 < info["job_progress"] < 1.0                 # the pause cost part of the job


def _gentle():
    """A gentle deck (tests/test_job.py's LEVEL): stepping in place is safe throughout."""
    from hexatip_gym.scenarios import make_scenario
    return make_scenario({"stance": "135", "job": "gait", "tilt_peak_deg": 5.0, "tilt_azimuth_deg": 0.0,
                          "tilt_rate_deg_s": 2.0, "tilt_start_s": 1.0, "hold_s": 6.0})


class _Script:
    """A stand-in model: the scripted decision sequence (masked entries carry on), as the env plays it."""

    def __init__(self, seq):
        self.seq, self.i = list(seq), 0

    def predict(self, x, deterministic=True, action_masks=None):
        a = self.seq[self.i] if self.i < len(self.seq) else 0
        self.i += 1
        return np.array(a), None


def test_features_are_the_same_bytes_in_the_env_and_the_policy(env):
    """The decision env and job-ppo on the per-tick env (as evaluate.py runs it) compute the same features at
    the same ticks through JobFeaturizer, and end with the same score."""
    seq = [0, 2, 0, 3, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    obs, info = env.reset(seed=TRAIN_SEED)
    sc, seed = env._ep["scenario"], info["seed"]
    got, k, done = [obs.tobytes()], 0, False
    while not done:
        a = seq[k] if k < len(seq) and env.action_masks()[seq[k]] else 0
        obs, r, done, _, info = env.step(a)
        k += 1
        if not done:
            got.append(obs.tobytes())
    e = _inner(sc)
    o, _ = e.reset(seed=seed)
    pol = make_policy("job-ppo:unused.zip", e, model=(_Script(seq), True))
    pol.reset(seed)
    while True:
        o, _, term, trunc, inf = e.step(pol.act(o))
        if term or trunc:
            break
    assert [f.tobytes() for f in pol.features] == got
    assert inf["scores"]["score"] == r and inf["scores"]["n_commands"] == info["n_commands"] >= 1


def test_decision_ticks_are_oracle_anys(env):
    from hexatip_gym.baselines.oracle_any import INTO_WINDOW_S, OracleAnyPolicy
    from hexatip_gym.envs import job_decision
    assert job_decision.INTO_WINDOW_S == INTO_WINDOW_S
    for sc in (suite_scenarios(SUITE, seed=101)[0], suite_scenarios(SUITE, seed=101)[-1]):   # deck, walk
        e = _inner(sc)
        e.reset(seed=1)
        u = e.unwrapped
        want = OracleAnyPolicy(u.obs_names, e)._decision_ticks()
        f = JobFeaturizer(u)
        n = int(round((u.t_end - u.sim.time) / u.dt)) + 2
        mine = [k for k in range(n) if f.is_decision_time(f.t0 + k * u.dt, first=k == 0)]
        assert mine == want and len(mine) >= 3
        e.close()


def test_job_ppo_loads_weights_only_and_plays_a_hard_job_episode(tmp_path, env):
    torch = pytest.importorskip("torch")          # the train extra
    pytest.importorskip("sb3_contrib")
    torch.set_num_threads(1)
    from sb3_contrib import MaskablePPO
    from hexatip_gym.cli.evaluate import _episode
    model = MaskablePPO("MlpPolicy", env, seed=0, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [16]})
    path = tmp_path / "job.zip"
    model.save(path)
    assert is_known(f"job-ppo:{path}")
    sc = suite_scenarios(SUITE, seed=101)[0]
    kw = {**load_suite_file(SUITE)["env_kwargs"], "counterfactual": False}
    rec, _ = _episode({"policy": f"job-ppo:{path}", "scenario": sc, "seed": 5, "env_kwargs": kw, "label": "t",
                       "trace": False})
    assert rec["error"] is None and 0.0 <= rec["score"] <= 1.0 and isinstance(rec["policy_log"], list)
    with pytest.raises(ValueError, match="job agent"):       # ppo:PATH refuses it, clearly
        make_policy(f"ppo:{path}", _inner(sc))
    # a v3 model is not a job agent
    with pytest.raises(ValueError, match="not a job agent"):
        make_policy("job-ppo:models/ppo_v3_s0.zip", _inner(sc))


def test_training_seeds_never_meet_the_held_out_draws():
    env_seeds, sc_seeds = held_out_seeds(SUITE)
    n = sum(len(suite_scenarios(SUITE, seed=s)) for s in HELD_OUT_DRAWS)
    assert len(env_seeds) == n and len(sc_seeds) == n
    train = {TRAIN_SEED + 1000 * s + r for s in (0, 1, 2) for r in range(2)}
    assert not train & env_seeds
    e = HexapodJobDecisionEnv(suite=SUITE)
    with pytest.raises(ValueError, match="held-out"):
        e.reset(seed=min(env_seeds))
    # the draws the training envs make: never a held-out scenario seed or episode seed; the families in the
    # suite's proportions (the walking family 8 of 56)
    e.np_random, _ = gym.utils.seeding.np_random(TRAIN_SEED)
    draws = [e._draw() for _ in range(300)]
    assert not {int(sc.seed) for sc, _ in draws} & sc_seeds and not {s for _, s in draws} & env_seeds
    walk = np.mean([isinstance(sc, WalkScenario) for sc, _ in draws])
    assert 0.07 < walk < 0.22
    sc = suite_scenarios(SUITE, seed=2)[3]
    with pytest.raises(ValueError, match="held-out draw"):
        e.reset(seed=TRAIN_SEED, options={"scenario": sc})
    e.close()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_committed_job_models_are_weights_only_and_small(seed):
    pytest.importorskip("torch")                  # the train extra (the weights load into torch)
    pytest.importorskip("sb3_contrib")
    import zipfile
    from hexatip_gym.baselines.ppo import load_model, read_meta
    from hexatip_gym.params import resolve_model_path
    path = f"models/job_ppo_s{seed}.zip"
    p = resolve_model_path(path)
    assert p.stat().st_size < 1_000_000
    assert "policy.optimizer.pth" not in zipfile.ZipFile(p).namelist()
    meta = read_meta(path)
    assert meta["discrete"] and meta["nvec"] == [len(ACTIONS)] and meta["obs_dim"] == len(FEATURES) and meta["maskable"]
    policy, maskable = load_model(path)
    a, _ = policy.predict(np.zeros(len(FEATURES), np.float32), deterministic=True,
                          action_masks=np.array([True, True, True, False]))
    assert int(a) in (0, 1, 2)
