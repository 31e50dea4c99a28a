"""How far does a last-bit difference in the controller's arithmetic carry over an episode?

Evidence for #14's open decision: a compiled or batched controller would round differently from numpy,
by about one unit in the last place (ulp) per operation. Is "the vector env's robot k equals the single
env to 1e-9" then a testable contract over whole episodes, and do the outcomes change?

Each episode runs twice with the same seed and policy. In the second run, every joint force the
controller commands is moved by one ulp, up or down (a fixed random pattern, not the env's RNG), before
the physics. That is a stand-in for a kernel's rounding. It reports:
- the largest difference of the observations (float32);
- when the float64 state (qpos, qvel) first differs by more than 1e-9, 1e-6 and 1e-3, and its largest
  difference;
- whether the episode ends on the same tick with the same outcome.

    python scripts/ulp_growth.py --suite paper6 --policy paper
    python scripts/ulp_growth.py --suite hard-small --policy none,paper
"""
from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.scenarios import suite_scenarios, suite_seed

LEVELS = (1e-9, 1e-6, 1e-3)


def _perturb(env, seed: int) -> None:
    sim = env.unwrapped.sim
    rng = np.random.default_rng(seed)
    apply = sim.apply

    def apply_one_ulp_off(motor, servo_target):
        up = rng.random(motor.shape) < 0.5
        return apply(np.where(up, np.nextafter(motor, np.inf), np.nextafter(motor, -np.inf)), servo_target)

    sim.apply = apply_one_ulp_off


def episode(sc, seed: int, policy: str) -> dict:
    envs = [gym.make(sc.env_id, scenario=sc) for _ in range(2)]           # HexapodTip-v0 or HexapodWalk-v0
    obs = [e.reset(seed=seed)[0] for e in envs]
    _perturb(envs[1], 12345)
    pols = [make_policy(policy, e) for e in envs]
    for p in pols:
        p.reset(seed)
    first = {lv: None for lv in LEVELS}
    worst = worst_state = 0.0
    t, done = 0, [None, None]
    while done[0] is None or done[1] is None:
        both = done[0] is None and done[1] is None     # differences are compared while both run
        for k in (0, 1):
            if done[k] is None:
                obs[k], _, term, trunc, info = envs[k].step(pols[k].act(obs[k]))
                if term or trunc:
                    done[k] = (t, bool(term), info["scores"].get("t_fall") is not None)
        t += 1
        if both:
            worst = max(worst, float(np.max(np.abs(obs[0].astype(np.float64) - obs[1]))))
            # the float64 state (the obs is float32, which hides differences below its own ulp)
            d0, d1 = (e.unwrapped.sim.data for e in envs)
            d = max(float(np.max(np.abs(d0.qpos - d1.qpos))), float(np.max(np.abs(d0.qvel - d1.qvel))))
            worst_state = max(worst_state, d)
            for lv in LEVELS:
                if first[lv] is None and d > lv:
                    first[lv] = round(t * 0.02, 2)
    return {"name": sc.name, "policy": policy, "ticks": done[0][0] + 1, "max_obs_diff": worst,
            "max_state_diff": worst_state, **{f"state_over_{lv:g}_at_s": first[lv] for lv in LEVELS},
            "same_end_tick": done[0][0] == done[1][0], "same_outcome": done[0][1:] == done[1][1:],
            "fell": done[0][2]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suite", default="paper6")
    ap.add_argument("--policy", default="paper", help="comma-separated policy names")
    ap.add_argument("--episodes", type=int, default=None, help="the first N episodes of the suite")
    args = ap.parse_args()
    scs = suite_scenarios(args.suite)[:args.episodes]
    for pol in args.policy.split(","):
        for i, sc in enumerate(scs):
            print(json.dumps(episode(sc, suite_seed(args.suite, i), pol)), flush=True)


if __name__ == "__main__":
    main()
