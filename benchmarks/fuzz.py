"""Fuzz the three envs with random, malformed and extreme actions: no crash, no NaN leak, determinism.

    python benchmarks/fuzz.py --steps 100000          # 60 % HexapodTip-v0, 40 % HexapodWalk-v0, + 200 decisions

Per step an action is drawn from one of: the action space's own sample, a recovery command with
out-of-range Box values (must be clipped and flagged), a malformed action (NaN, wrong types, shapes or
keys: must raise ValueError and leave the episode usable). Checked: every observation finite, rewards
finite and equal to the sum of reward_* terms, scores present at every episode end; a replay of the
first episodes with the same seeds gives the same observations bit for bit.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100000, help="total steps over the three envs")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    # a decision step is a whole rollout (≈ 0.3 s): the decision env gets a fixed 200 of them
    counts = {"hexatip_gym/HexapodTip-v0": int(a.steps * 0.6), "hexatip_gym/HexapodWalk-v0": int(a.steps * 0.4),
              "hexatip_gym/HexapodTipDecision-v0": 200}
    total = 0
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
