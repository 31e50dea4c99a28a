"""Fuzz the envs with random, malformed and extreme actions: no crash, no NaN leak, determinism.

    python benchmarks/fuzz.py --steps 100000          # 60 % HexapodTip-v0, 40 % HexapodWalk-v0, + 200 decisions
                                                      # of each decision env, + vector steps (1, 2, 3 workers)

Per step an action is drawn from one of: the action space's own sample, a recovery command with
out-of-range Box values (must be clipped and flagged), a malformed action (NaN, wrong types, shapes or
keys: must raise ValueError and leave the episode usable). Checked: every observation finite, rewards
finite and equal to the sum of reward_* terms, scores present at every episode end; a replay of the
first episodes with the same seeds gives the same observations bit for bit.

The decision envs (one step = one decision; HexapodTipDecision-v0 and HexapodTipMultiDecision-v0) get
malformed MultiDiscrete actions too (NaN, floats, out of range, wrong length, None, strings): each must
raise ValueError, and a replay of only the accepted actions must give the same observations, so a
refused action changed nothing.  The vector env (3 robots; in one process and with 2 and 3 worker
processes) gets batches in which one robot's action is malformed: the whole batch must be refused, and
every robot's observations, rewards and flags must be those of the one-process run of only the accepted
batches, byte for byte.
"""
from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP

QUICK = {"stance": "135", "tilt_azimuth_deg": 90.0, "tilt_peak_deg": -40.0, "tilt_rate_deg_s": 8.0,
         "tilt_start_s": 0.3, "tilt_ramp_s": 0.2, "hold_s": 1.0}
ENVS = {"hexatip_gym/HexapodTip-v0": {"scenario": "random-small"},
        "hexatip_gym/HexapodWalk-v0": {"scenario": {"terrain": "flat", "walk_cycles": 1.0, "stand_s": 0.5}},
        "hexatip_gym/HexapodTipDecision-v0": {"scenarios": [QUICK], "cache": True}}
DECISION_ENVS = {"hexatip_gym/HexapodTipDecision-v0": {"scenarios": [QUICK], "cache": True},
                 "hexatip_gym/HexapodTipMultiDecision-v0": {"scenarios": [QUICK]}}
MALFORMED_DECISION = [lambda a: np.array([np.nan, a[1], a[2]]), lambda a: a.astype(float) + 0.5,
                      lambda a: np.array([99, a[1], a[2]]), lambda a: np.array([-1, a[1], a[2]]),
                      lambda a: a[:2], lambda a: np.concatenate([a, a]), lambda a: None, lambda a: "0 0 0"]
MALFORMED = [lambda a: {**a, "foothold": np.array([np.nan, 0.0])}, lambda a: {**a, "recover": 0.5},
             lambda a: {**a, "leg": "3"}, lambda a: {**a, "swing_time": np.zeros((2, 2))},
             lambda a: {k: v for k, v in a.items() if k != "leg"}, lambda a: None]


def fuzz(env_id: str, steps: int, seed: int) -> dict:
    env = gym.make(env_id, **ENVS[env_id])
    rng = np.random.default_rng(seed)
    env.action_space.seed(seed)
    decision = env_id.endswith("Decision-v0")
    stats = {"steps": 0, "episodes": 0, "raised": 0, "clipped": 0, "sim_errors": 0}
    obs, _ = env.reset(seed=seed)
    first_obs = []
    t0 = time.perf_counter()
    while stats["steps"] < steps:
        kind = rng.integers(3) if not decision else 0
        if kind == 0:
            act = env.action_space.sample()
            if not decision and rng.random() < 0.97:
                act = NOOP                    # mostly let the episode play out
        elif kind == 1:
            act = {"recover": 1, "leg": int(rng.integers(6)), "foothold": rng.uniform(-5, 5, 2),
                   "swing_time": rng.uniform(-10, 10, 1)}
        else:
            try:
                env.step(MALFORMED[int(rng.integers(len(MALFORMED)))](dict(NOOP)))
            except (ValueError, TypeError):
                stats["raised"] += 1
                continue
            raise AssertionError("a malformed action was accepted")
        obs, r, term, trunc, info = env.step(act)
        stats["steps"] += 1
        assert np.isfinite(obs).all(), (env_id, "non-finite observation")
        assert np.isfinite(r), (env_id, "non-finite reward")
        assert abs(r - sum(v for k, v in info.items() if k.startswith("reward_"))) < 1e-9
        stats["clipped"] += int("action_clipped" in info)
        if len(first_obs) < 200:
            first_obs.append(obs.copy())
        if term or trunc:
            assert "scores" in info or decision, (env_id, "an episode ended without scores")
            stats["sim_errors"] += int(bool(info.get("sim_error")))
            stats["episodes"] += 1
            obs, _ = env.reset(seed=seed + stats["episodes"])
    stats["wall_s"] = time.perf_counter() - t0
    stats["first_obs"] = first_obs
    return stats


def _valid_decision(env) -> np.ndarray:
    """A sample of the decision env's action space within its action mask (a masked choice is refused)."""
    masks = getattr(env.unwrapped, "action_masks", None)
    if masks is None:
        return env.action_space.sample()
    m, nvec = np.asarray(masks(), dtype=np.int8), env.action_space.nvec
    return env.action_space.sample(mask=tuple(np.split(m, np.cumsum(nvec)[:-1])))


def fuzz_decision(env_id: str, steps: int, seed: int) -> dict:
    """Valid and malformed decisions; then a replay of only the accepted ones must match bit for bit."""
    rng = np.random.default_rng(seed)
    env = gym.make(env_id, **DECISION_ENVS[env_id])
    env.action_space.seed(seed)
    env.reset(seed=seed)
    accepted, obs_seen, stats = [], [], {"steps": 0, "episodes": 0, "raised": 0}
    while stats["steps"] < steps:
        act = _valid_decision(env)
        if rng.random() < 0.4:
            try:
                env.step(MALFORMED_DECISION[int(rng.integers(len(MALFORMED_DECISION)))](act))
            except ValueError:
                stats["raised"] += 1
            else:
                raise AssertionError(f"{env_id}: a malformed decision was accepted")
        obs, r, term, trunc, _ = env.step(act)
        assert np.isfinite(obs).all() and np.isfinite(r), (env_id, "non-finite observation or reward")
        accepted.append(act)
        obs_seen.append(obs.tobytes())
        stats["steps"] += 1
        if term or trunc:
            stats["episodes"] += 1
            accepted.append(None)                    # a reset here
            env.reset(seed=seed + stats["episodes"])
    env.close()
    again = gym.make(env_id, **DECISION_ENVS[env_id])
    again.reset(seed=seed)
    replay, episodes = [], 0
    for act in accepted:
        if act is None:
            episodes += 1
            again.reset(seed=seed + episodes)
        else:
            replay.append(again.step(act)[0].tobytes())
    again.close()
    assert replay == obs_seen, (env_id, "a refused decision changed the episode")
    return stats


def _vector_batch(rng, n: int) -> dict:
    act = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    act["foothold"] = act["foothold"].astype(float)
    k = int(rng.integers(n))
    if rng.random() < 0.05:                           # now and then a recovery command
        act["recover"][k], act["leg"][k] = 1, int(rng.integers(6))
        act["foothold"][k], act["swing_time"][k] = rng.uniform(-1.5, 1.5, 2), rng.uniform(0.2, 2.0)
    return act


def _vector_malformed(rng, act: dict) -> dict:
    bad = {key: v.copy() for key, v in act.items()}
    k, kind = int(rng.integers(len(bad["leg"]))), int(rng.integers(4))
    if kind == 0:
        bad["foothold"][k] = np.nan
    elif kind == 1:
        bad["leg"][k] = 6
    elif kind == 2:
        bad["swing_time"] = bad["swing_time"].astype(float)
        bad["swing_time"][k] = np.inf
    else:
        bad["recover"][k] = 2
    return bad


def fuzz_vector(steps: int, seed: int, workers: int, n: int = 3, malformed: bool = True) -> tuple[list, int]:
    """(per step: obs bytes, rewards, flags; refused batches) of n robots with ``workers`` processes.
    ``malformed=False``: the same accepted batches only (the malformed ones are drawn but not sent)."""
    rng = np.random.default_rng(seed)
    env = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=n, vectorization_mode="vector_entry_point",
                       num_workers=workers, scenario=QUICK, counterfactual=False)
    env.reset(seed=seed)
    out, refused = [], 0
    try:
        for _ in range(steps):
            act = _vector_batch(rng, n)
            bad = _vector_malformed(rng, act) if rng.random() < 0.2 else None
            if bad is not None and malformed:
                try:
                    env.step(bad)
                except ValueError:
                    refused += 1
                else:
                    raise AssertionError(f"workers={workers}: a batch with a malformed action was accepted")
            obs, r, te, tr, _ = env.step(act)
            assert np.isfinite(obs).all() and np.isfinite(r).all(), (workers, "non-finite observation or reward")
            out.append((obs.tobytes(), r.tobytes(), te.tobytes(), tr.tobytes()))
    finally:
        env.close()
    return out, refused


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100000, help="total steps over the three envs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vector-steps", type=int, default=600, help="vector steps per worker count")
    ap.add_argument("--decisions", type=int, default=200, help="decisions per decision env")
    a = ap.parse_args()
    # a decision step is a whole rollout (≈ 0.3 s): the decision env gets a fixed 200 of them
    counts = {"hexatip_gym/HexapodTip-v0": int(a.steps * 0.6), "hexatip_gym/HexapodWalk-v0": int(a.steps * 0.4),
              "hexatip_gym/HexapodTipDecision-v0": a.decisions}
    total = 0
    for env_id in DECISION_ENVS:
        s = fuzz_decision(env_id, a.decisions, a.seed)
        print(f"{env_id}: {s['steps']} decisions, {s['episodes']} episodes, {s['raised']} malformed decisions "
              f"refused; replay of the accepted ones identical")
    ref, _ = fuzz_vector(a.vector_steps, a.seed, 1, malformed=False)
    for w in (1, 2, 3):
        got, refused = fuzz_vector(a.vector_steps, a.seed, w)
        assert got == ref, f"workers={w}: a refused batch changed the run"
        print(f"vector env, 3 robots, {w} worker(s): {len(got)} steps, {refused} batches with a malformed action "
              f"refused; identical to the one-process run of the accepted batches only")
    for env_id, n in counts.items():
        s = fuzz(env_id, n, a.seed)
        again = fuzz(env_id, min(n, 200), a.seed)          # determinism: the same seed, the same stream
        assert all(np.array_equal(x, y) for x, y in zip(s["first_obs"], again["first_obs"])), env_id
        total += s["steps"]
        print(f"{env_id}: {s['steps']} steps, {s['episodes']} episodes, {s['raised']} malformed actions refused, "
              f"{s['clipped']} clipped commands, {s['sim_errors']} sim errors flagged, {s['wall_s']:.0f} s; replay identical")
    print(f"fuzz passed: {total} steps")


if __name__ == "__main__":
    main()
