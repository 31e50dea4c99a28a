"""Training throughput of HexapodTipDecision-v0 (issue #4): env decisions per second and SB3 fps.

    python benchmarks/bench_train.py [--decisions 24]

Measures, on the training configuration (configs/ppo.yaml's env section: the random distribution,
horizon "window"; the pool size is set here):

1. one env in this process, cold (every decision runs up to its FASM trigger) and warm (pool of trigger
   states cached: a decision is only the rollout from the trigger to the scenario's end);
2. warm, 1, 2 and 4 envs in SubprocVecEnv — how decisions/s scale with workers on this machine (the vec
   env waits for its slowest env each step, and decisions vary 0.3–4 s, so more envs than cores helps);
3. MaskablePPO ``learn`` on 4 warm envs (configs/ppo.yaml's n_envs) — SB3's fps (decisions/s including the policy updates);
4. Gymnasium's Ant-v5 steps/s in the same run, so that numbers from this shared, noisy machine can be
   compared as "one decision ≈ N Ant steps".
Needs the train extra (pip install -e '.[train]').
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

import yaml  # noqa: E402

ENV_KW = {k: v for k, v in yaml.safe_load((ROOT / "configs" / "ppo.yaml").read_text())["env"].items()
          if k != "pool_size"}


def ant_rate(steps: int = 3000) -> float:
    """Ant-v5 steps per second (bench_env.py's reference loop)."""
    from bench_env import bench_ant
    return 1.0 / bench_ant(steps)


def valid_action(mask: np.ndarray, rng) -> np.ndarray:
    legs = np.flatnonzero(mask[:3])
    return np.array([rng.choice(legs), rng.integers(5), rng.integers(5)])


def make_warm(rank: int, pool: int, base_seed: int = 1000):
    """An env whose pool (started by reset(seed=base_seed + rank), the seed SB3 gives env ``rank`` of a
    model with seed ``base_seed``) has every trigger state cached."""
    def _thunk():
        import hexatip_gym  # noqa: F401
        from hexatip_gym.envs.decision_env import HexapodTipDecisionEnv
        env = HexapodTipDecisionEnv(pool_size=pool, **ENV_KW)
        env.reset(seed=base_seed + rank)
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


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc; NaN elsewhere)."""
    try:
        f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return float("nan")


def decisions_vec(n_envs: int, n: int, pool: int, cpu: list | None = None) -> float:
    """Decisions/s of ``n_envs`` SubprocVecEnv workers (warm pools); ``cpu``: gets the workers' CPU seconds
    per decision over the same steps appended (what the rate would be on free cores: n_envs / that)."""
    from stable_baselines3.common.vec_env import SubprocVecEnv
    venv = SubprocVecEnv([make_warm(r, pool) for r in range(n_envs)])
    rng = np.random.default_rng(0)
    venv.reset()
    steps = max(n // n_envs, 1)
    pids = [p.pid for p in venv.processes]
    c0 = sum(map(_cpu_s, pids))
    t = time.perf_counter()
    for _ in range(steps):
        masks = venv.env_method("action_masks")
        venv.step(np.stack([valid_action(m, rng) for m in masks]))
    rate = steps * n_envs / (time.perf_counter() - t)
    if cpu is not None:
        cpu.append((sum(map(_cpu_s, pids)) - c0) / (steps * n_envs))
    venv.close()
    return rate


def sb3_fps(n: int, pool: int) -> float:
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.vec_env import SubprocVecEnv
    venv = SubprocVecEnv([make_warm(r, pool, base_seed=1000) for r in range(4)])
    # same seed as the pools: learn()'s seeded reset keeps them (another seed would start cold pools)
    model = MaskablePPO("MlpPolicy", venv, seed=1000, n_steps=max(n // 4, 8), batch_size=32, n_epochs=10, gamma=0.0,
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

    ant = ant_rate()
    rng = np.random.default_rng(0)
    cold_env = HexapodTipDecisionEnv(**ENV_KW)
    cold_env.reset(seed=7)
    cold, sim_cold = decisions_inline(cold_env, args.decisions, rng)
    warm_env = make_warm(0, args.pool)()
    warm, sim_warm = decisions_inline(warm_env, args.decisions, rng)
    v1 = decisions_vec(1, args.decisions, args.pool)
    v2 = decisions_vec(2, args.decisions, args.pool)
    v4 = decisions_vec(4, 2 * args.decisions, args.pool)
    fps = sb3_fps(4 * max(args.decisions // 2, 8), args.pool)
    ant2 = ant_rate()
    ant = 0.5 * (ant + ant2)
    print(f"Ant-v5 reference: {ant:8.0f} steps/s (mean of a run before and after)")
    print(f"{'measurement':<44}{'decisions/s':>12}{'Ant steps per decision':>24}")
    for name, r in [(f"1 env, cold (run-up + rollout, {sim_cold:.1f} s sim)", cold),
                    (f"1 env, warm (cached trigger, {sim_warm:.1f} s sim)", warm),
                    ("SubprocVecEnv 1 env, warm", v1), ("SubprocVecEnv 2 envs, warm", v2),
                    ("SubprocVecEnv 4 envs, warm (2 per core)", v4),
                    ("MaskablePPO.learn, 4 envs (SB3 fps)", fps)]:
        print(f"{name:<44}{r:12.2f}{ant / r:24.0f}")
    print(f"scaling 1 → 2 envs: {v2 / v1:.2f}×, 1 → 4 envs: {v4 / v1:.2f}×   cache speed-up: {warm / cold:.2f}×")


if __name__ == "__main__":
    main()
