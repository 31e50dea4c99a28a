"""Cost of the deck's job (issue #22): a lean HexapodTip-v0 tick holding the tripod (job: hold) against
stepping in place (job: gait), measured alternately in one process (best of 3 × 600 ticks each).

    python benchmarks/bench_job.py
"""
from __future__ import annotations

import time

import gymnasium as gym

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP


def tick_us(job: str, n: int = 600, rep: int = 3) -> float:
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario={"stance": "135", "job": job, "tilt_peak_deg": 10.0,
                                                          "hold_s": 30.0}, counterfactual=False, info_level="lean")
    best = float("inf")
    for _ in range(rep):
        env.reset(seed=0)
        t = time.perf_counter()
        for _ in range(n):
            env.step(NOOP)
        best = min(best, (time.perf_counter() - t) / n)
    return best * 1e6


if __name__ == "__main__":
    for _ in range(2):
        h, g = tick_us("hold"), tick_us("gait")
        print(f"lean tick: hold {h:.0f} us, gait {g:.0f} us, gait/hold {g / h:.2f}")
