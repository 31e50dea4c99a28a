"""Speed of HexapodWalk-v0 (tripod walking on flat ground, §5.1) on one core, against Gymnasium's Ant-v5
and HexapodTip-v0 measured in the same run.

    python benchmarks/bench_walk.py [--steps 1500] [--repeats 3]

The walking env is timed from t = 6 s (both tripods have started stepping) so that every tick runs the
gait (stance references, swing inverse kinematics, stance-set changes) on top of the tip env's work.
Machines here are shared and noisy: read the ratios, not the absolute numbers; each figure is the best
of ``--repeats``.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402

import hexatip_gym  # noqa: E402,F401
from bench_env import bench_ant  # noqa: E402  (the Ant-v5 reference, seconds per step)
from hexatip_gym.commands import NOOP

TIP_SCEN = dict(name="bench", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-12.0, tilt_rate_deg_s=1.0,
                tilt_start_s=1.0, hold_s=60.0)
WALK_SCEN = dict(name="bench-walk", walk_cycles=20.0)


def bench_env(env_id: str, scenario: dict, steps: int, warmup_s: float) -> float:
    env = gym.make(env_id, scenario=scenario, counterfactual=False)
    env.reset(seed=0)
    while env.unwrapped.sim.time < warmup_s:
        env.step(NOOP)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(NOOP)
        if term or trunc:
            raise RuntimeError(f"{env_id} episode ended during the benchmark")
    return (time.perf_counter() - t0) / steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    ant = min(bench_ant(args.steps) for _ in range(args.repeats))
    walk = min(bench_env("hexatip_gym/HexapodWalk-v0", WALK_SCEN, args.steps, 6.0) for _ in range(args.repeats))
    tip = min(bench_env("hexatip_gym/HexapodTip-v0", TIP_SCEN, args.steps, 1.0) for _ in range(args.repeats))
    ant = min(ant, min(bench_ant(args.steps) for _ in range(args.repeats)))
    print(f"Ant-v5 step (reference, same run):  {ant * 1e6:8.1f} µs   ({1 / ant:7.0f} steps/s)")
    print(f"HexapodTip-v0 tick (standing):      {tip * 1e6:8.1f} µs   ({1 / tip:7.0f} steps/s)")
    print(f"HexapodWalk-v0 tick (walking):      {walk * 1e6:8.1f} µs   ({1 / walk:7.0f} steps/s, "
          f"real-time factor {0.02 / walk:5.1f}×)")
    print(f"  walk / Ant-v5 = {walk / ant:4.2f}    walk / tip = {walk / tip:4.2f}")


if __name__ == "__main__":
    main()
