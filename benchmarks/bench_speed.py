"""Issue #14 (speed and scale): every figure as a ratio to a Gymnasium Ant-v5 step measured in the same run.

    python benchmarks/bench_speed.py [--steps 600] [--repeats 2] [--ns 1,4,16,64] [--decisions 12]
                                     [--decision-workers 2,4] [--recovery-repeats 1]

1. single-env HexapodTip-v0 tick (info_level full and lean) and its own physics (10 × mj_step);
2. the native vector env (gymnasium.make_vec(..., vectorization_mode="vector_entry_point")): wall time
   per robot-tick at N robots (info_level lean, threads = cores);
3. step() latency of the steps that command a recovery (paper6 × paper baseline, all 6 scenarios,
   counterfactual on): p50/p99/max wall time and CPU time (thread_time: without the preemption of a
   shared machine), and of all steps;
4. HexapodTipDecision-v0 decisions/s (configs/ppo.yaml env, warm trigger-state pool, one process; with
   ``--decision-workers``: that many SubprocVecEnv workers, train.py's way of using the cores).
Machines here are shared and noisy: read the ratios; each figure is the best of ``--repeats``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import hexatip_gym  # noqa: E402,F401
from bench_env import SCEN, bench_ant, bench_physics_only as physics_only  # noqa: E402
from hexatip_gym.commands import NOOP  # noqa: E402

VEC_SCEN = dict(SCEN, hold_s=600.0)       # never ends within a benchmark (no resets timed)


def single_tick(steps: int, info_level: str) -> float:
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=VEC_SCEN, counterfactual=False, info_level=info_level)
    env.reset(seed=0)
    for _ in range(20):
        env.step(NOOP)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(NOOP)
    return (time.perf_counter() - t0) / steps


def _proc_cpu(pids: list) -> float:
    """CPU seconds (user + system) that the processes ``pids`` have used so far (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in pids:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])      # utime, stime (fields 14, 15 of stat)
    return total / tick


def vector_tick(n: int, steps: int, cpu: bool = False, workers: int = 1, mode: str = "vector_entry_point",
                worker_cpu: list | None = None):
    """Wall seconds per robot-tick of the vector env with n robots (``cpu=True``: (wall, CPU) seconds; the
    CPU of this process only, so with ``workers`` > 1 processes, or ``mode="async"`` (Gymnasium's own async
    vector env, one process per robot, for comparison), it leaves out the workers' own: ``worker_cpu``, a
    list, receives the workers' CPU seconds per robot-tick, all workers together, when ``workers`` > 1)."""
    # caller_steps=False: W spawned workers and a parent that only waits (the layout of the earlier rounds'
    # figures; bench_paired.py measures the default, the caller stepping the first block)
    kw = dict(num_workers=workers, caller_steps=False) if mode == "vector_entry_point" else dict(vector_kwargs={"context": "spawn"})
    v = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=n, vectorization_mode=mode,
                     scenario=VEC_SCEN, counterfactual=False, info_level="lean", **kw)
    v.reset(seed=0)
    act = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    for _ in range(5):
        v.step(act)
    ticks = max(steps // n, 10)
    pids = v.unwrapped.worker_pids if worker_cpu is not None and workers > 1 else []
    w0 = _proc_cpu(pids)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(ticks):
        v.step(act)
    wall, proc = (time.perf_counter() - t0) / (ticks * n), (time.process_time() - c0) / (ticks * n)
    if pids:
        worker_cpu.append((_proc_cpu(pids) - w0) / (ticks * n))
    v.close()
    return (wall, proc) if cpu else wall


def recovery_latency(cpu: list | None = None, repeats: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(latencies of the steps commanding a recovery, of all other steps but the last) over paper6 × paper
    (``repeats`` times).  ``cpu``: a list that receives the recovery steps' CPU time of this thread
    (``time.thread_time``: what the step costs without the waits of a shared, preempting machine)."""
    from hexatip_gym.baselines import make_policy
    from hexatip_gym.scenarios import suite_scenarios, suite_seed
    rec, other = [], []
    for idx, sc in [x for _ in range(repeats) for x in enumerate(suite_scenarios("paper6"))]:
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc)
        obs, _ = env.reset(seed=suite_seed("paper6", idx))
        pol = make_policy("paper", env)
        pol.reset(suite_seed("paper6", idx))
        while True:
            a = pol.act(obs)
            c, t = time.thread_time(), time.perf_counter()
            obs, _, term, trunc, _ = env.step(a)
            dt, dc = time.perf_counter() - t, time.thread_time() - c
            if term or trunc:
                break                        # the last step runs the lazy counterfactual: reported apart
            (rec if a["recover"] == 1 else other).append(dt)
            if cpu is not None and a["recover"] == 1:
                cpu.append(dc)
    return np.array(rec), np.array(other)


def decisions_per_s(n: int) -> float:
    from bench_train import make_warm, valid_action
    env = make_warm(0, pool=8)()
    rng = np.random.default_rng(0)
    env.reset()
    t0 = time.perf_counter()
    for _ in range(n):
        env.step(valid_action(env.action_masks(), rng))
        env.reset()
    return n / (time.perf_counter() - t0)


def decisions_per_s_workers(n_workers: int, n: int) -> float:
    """Decisions/s of ``n_workers`` warm decision envs in SB3's SubprocVecEnv (train.py's way to use the cores)."""
    from bench_train import decisions_vec
    return decisions_vec(n_workers, n, pool=8)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--ns", default="1,4,16,64")
    ap.add_argument("--decisions", type=int, default=12)
    ap.add_argument("--decision-workers", default="", help="e.g. 2,4: also decisions/s of that many SubprocVecEnv "
                                                           "workers (needs the train extra)")
    ap.add_argument("--recovery-repeats", type=int, default=1, help="run paper6 × paper this many times (n = 6 × R)")
    args = ap.parse_args()
    best = lambda f, *a: min(f(*a) for _ in range(args.repeats))  # noqa: E731
    ant = best(bench_ant, 2 * args.steps)
    phys = best(physics_only, args.steps)
    full = best(single_tick, args.steps, "full")
    lean = best(single_tick, args.steps, "lean")
    vec = {int(n): best(vector_tick, int(n), 4 * args.steps) for n in args.ns.split(",")}
    ant = min(ant, best(bench_ant, 2 * args.steps))
    print(f"Ant-v5 step (reference, same run): {ant * 1e6:8.1f} µs")
    print(f"hexapod physics (10 × mj_step):     {phys * 1e6:8.1f} µs  = {phys / ant:4.2f}× Ant")
    for name, t in (("full", full), ("lean", lean)):
        print(f"single-env tick, info {name}:       {t * 1e6:8.1f} µs  = {t / ant:4.2f}× Ant, {t / phys:4.2f}× own physics")
    for n, t in vec.items():
        print(f"vector env N={n:3d}, per robot-tick: {t * 1e6:8.1f} µs  = {t / ant:4.2f}× Ant")
    cpu: list = []
    rec, other = recovery_latency(cpu, args.recovery_repeats)
    cpu = np.array(cpu)
    print(f"step() commanding a recovery (n={len(rec)}): p50 {np.median(rec) * 1e3:.2f} ms, "
          f"p99 {np.quantile(rec, 0.99) * 1e3:.2f} ms, max {rec.max() * 1e3:.2f} ms (CPU time p50 "
          f"{np.median(cpu) * 1e3:.2f}, p99 {np.quantile(cpu, 0.99) * 1e3:.2f} ms); "
          f"other steps p50 {np.median(other) * 1e3:.2f} ms, p99 {np.quantile(other, 0.99) * 1e3:.2f} ms")
    if args.decisions:
        print(f"decision env (warm pool, 1 process): {decisions_per_s(args.decisions):.1f} decisions/s")
        for w in filter(None, args.decision_workers.split(",")):
            print(f"decision env (warm pools, {int(w)} SubprocVecEnv workers): "
                  f"{decisions_per_s_workers(int(w), args.decisions):.1f} decisions/s")


if __name__ == "__main__":
    main()
