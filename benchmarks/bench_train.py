"""Training throughput of HexapodTipDecision-v0 (issue #4): env decisions per second and SB3 fps.

    python benchmarks/bench_train.py [--decisions 24]

Measures, on the training configuration (random distribution, horizon "episode", configs/ppo.yaml):

1. one env in this process, cold (every decision runs up to its FASM trigger) and warm (pool of trigger
   states cached: a decision is only the rollout from the trigger to the scenario's end);
2. warm, 1 vs 2 envs in SubprocVecEnv — how decisions/s scale with workers on this machine;
3. MaskablePPO ``learn`` on 2 warm envs — SB3's fps (decisions/s including the policy updates);
4. Gymnasium's Ant-v5 steps/s in the same run, so that numbers from this shared, noisy machine can be
   compared as "one decision ≈ N Ant steps".
Needs the train extra (pip install -e '.[train]').
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ENV_KW = dict(suite="random", horizon="episode", max_tries=50)


def bench_ant(steps: int = 3000) -> float:
    import gymnasium as gym
    env = gym.make("Ant-v5")
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t)


def valid_action(mask: np.ndarray, rng) -> np.ndarray:
    legs = np.flatnonzero(mask[:3])
    return np.array([rng.choice(legs), rng.integers(5), rng.integers(5)])


def make_warm(rank: int, pool: int):
    def _thunk():
        import hexatip_gym  # noqa: F401
        from hexatip_gym.envs.decision_env import HexapodTipDecisionEnv
        env = HexapodTipDecisionEnv(pool_size=pool, **ENV_KW)
        env.reset(seed=1000 + rank)
        while len(env._store) < pool:        # visit every pool entry once: all trigger states cached
            env.reset()
        return env
    return _thunk


def decisions_inline(env, n: int, rng) -> tuple[float, float]:
    """(decisions/s, mean simulated seconds per decision) for n reset+step pairs."""
    t, sim = time.perf_counter(), 0.0
    for _ in range(n):
        _, info = env.reset()
        t0 = env.inner.sim.time
        env.step(valid_action(env.action_masks(), rng))
        sim += env.inner.sim.time - t0
    return n / (time.perf_counter() - t), sim / n


def decisions_vec(n_envs: int, n: int, pool: int) -> float:
    from stable_baselines3.common.vec_env import SubprocVecEnv
    venv = SubprocVecEnv([make_warm(r, pool) for r in range(n_envs)])
    rng = np.random.default_rng(0)
    venv.reset()
    steps = max(n // n_envs, 1)
    t = time.perf_counter()
    for _ in range(steps):
        masks = venv.env_method("action_masks")
        venv.step(np.stack([valid_action(m, rng) for m in masks]))
    rate = steps * n_envs / (time.perf_counter() - t)
    venv.close()
    return rate


def sb3_fps(n: int, pool: int) -> float:
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.vec_env import SubprocVecEnv
    venv = SubprocVecEnv([make_warm(r, pool) for r in range(2)])
    model = MaskablePPO("MlpPolicy", venv, seed=0, n_steps=max(n // 2, 8), batch_size=32, n_epochs=10, gamma=0.0,
                        verbose=0)
    t = time.perf_counter()
    model.learn(total_timesteps=n)
    fps = model.num_timesteps / (time.perf_counter() - t)
    venv.close()
    return fps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--decisions", type=int, default=24, help="decisions per measurement")
    ap.add_argument("--pool", type=int, default=6, help="pool entries per env for the warm runs")
    args = ap.parse_args()
    import hexatip_gym  # noqa: F401
    from hexatip_gym.envs.decision_env import HexapodTipDecisionEnv

    ant = bench_ant()
    rng = np.random.default_rng(0)
    cold_env = HexapodTipDecisionEnv(**ENV_KW)
    cold_env.reset(seed=7)
    cold, sim_cold = decisions_inline(cold_env, args.decisions, rng)
    warm_env = make_warm(0, args.pool)()
    warm, sim_warm = decisions_inline(warm_env, args.decisions, rng)
    v1 = decisions_vec(1, args.decisions, args.pool)
    v2 = decisions_vec(2, args.decisions, args.pool)
    fps = sb3_fps(2 * max(args.decisions // 2, 8), args.pool)
    ant2 = bench_ant()
    ant = 0.5 * (ant + ant2)
    print(f"Ant-v5 reference: {ant:8.0f} steps/s (mean of a run before and after)")
    print(f"{'measurement':<44}{'decisions/s':>12}{'Ant steps per decision':>24}")
    for name, r in [(f"1 env, cold (run-up + rollout, {sim_cold:.1f} s sim)", cold),
                    (f"1 env, warm (cached trigger, {sim_warm:.1f} s sim)", warm),
                    ("SubprocVecEnv 1 env, warm", v1), ("SubprocVecEnv 2 envs, warm", v2),
                    ("MaskablePPO.learn, 2 envs (SB3 fps)", fps)]:
        print(f"{name:<44}{r:12.2f}{ant / r:24.0f}")
    print(f"scaling 1 → 2 envs: {v2 / v1:.2f}×   cache speed-up: {warm / cold:.2f}×")


if __name__ == "__main__":
    main()
