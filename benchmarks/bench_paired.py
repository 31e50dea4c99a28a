"""The vector env's wall time per robot-tick as a ratio to an Ant-v5 step, **paired**: one vector env is
built once, then short blocks of Ant-v5 steps and of vector steps alternate, and each vector block is
divided by the Ant block just before it.  The host's speed drifts (on these shared machines an Ant step's
time moves by up to 1.8× within a minute), and a pair sees the same host; the median over the pairs and
its spread are what to read.  (bench_ratio.py's ``vecw`` builds a new vector env per figure, times 25
steps at N = 64 and divides by the fastest Ant run of the whole process: one slow moment decides it.)

    python benchmarks/bench_paired.py [--n 64] [--workers 2] [--workers-only] [--pairs 15] [--ticks 20] [--ant-steps 400]
    python benchmarks/bench_paired.py --ab [--n 64] [--workers 2]   # the two layouts against each other

``--ab``: both layouts of ``num_workers`` (the caller stepping the first block, and W spawned workers)
alive at once, 15 steps of each alternated ``--pairs`` times (15); the ratio default / workers-only of each
pair's wall time (no Ant reference: the two are compared directly).

One JSON line: the per-pair ratios (wall), their median and quartiles, the workers' CPU per robot-tick as
a ratio to the paired Ant step's CPU (``wcpu``: every process stepping robots, this one included when it
steps a block), and the load average.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import hexatip_gym  # noqa: E402,F401
from bench_env import AntReference  # noqa: E402
from bench_speed import VEC_SCEN, _proc_cpu  # noqa: E402
from hexatip_gym.commands import NOOP  # noqa: E402


def _make(n: int, w: int, caller: bool):
    kw = dict(num_workers=w, caller_steps=caller) if w > 1 else {}
    return gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        scenario=VEC_SCEN, counterfactual=False, info_level="lean", **kw)


def ab(n: int, w: int, pairs: int, steps: int = 15) -> dict:
    """Wall time of the default layout over that of W spawned workers, pair by pair."""
    envs = {True: _make(n, w, True), False: _make(n, w, False)}
    act = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    for e in envs.values():
        e.reset(seed=0)
        for _ in range(10):
            e.step(act)
    r = []
    for _ in range(pairs):
        t = {}
        for c, e in envs.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                e.step(act)
            t[c] = time.perf_counter() - t0
        r.append(t[True] / t[False])
    for e in envs.values():
        e.close()
    q = np.quantile(r, [0.25, 0.5, 0.75])
    return {"n": n, "workers": w, "pairs": pairs, "default_over_workers_only_median": round(float(q[1]), 3),
            "q25": round(float(q[0]), 3), "q75": round(float(q[2]), 3)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=64, help="robots")
    ap.add_argument("--workers", type=int, default=2, help="num_workers (1: one process)")
    ap.add_argument("--workers-only", action="store_true",
                    help="caller_steps=False: W spawned workers (default: this process steps the first block)")
    ap.add_argument("--ab", action="store_true", help="the default layout against --workers-only, directly")
    ap.add_argument("--pairs", type=int, default=15)
    ap.add_argument("--ticks", type=int, default=20, help="vector steps a block")
    ap.add_argument("--ant-steps", type=int, default=400, help="Ant-v5 steps a block")
    args = ap.parse_args(argv)
    n, w = args.n, args.workers
    load0 = os.getloadavg()[0]
    caller = not args.workers_only
    if args.ab:
        res = {**ab(n, w, args.pairs), "load": round(load0, 2)}
        print(json.dumps(res), flush=True)
        return res
    v = _make(n, w, caller)
    v.reset(seed=0)
    act = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    for _ in range(10):
        v.step(act)
    pids = v.unwrapped.worker_pids + ([os.getpid()] if caller else []) if w > 1 else []
    ant = AntReference()
    ratios, wcpu, ants = [], [], []
    for _ in range(args.pairs):
        aw, ac = ant.block(args.ant_steps)
        c0 = _proc_cpu(pids) if pids else time.process_time()
        t0 = time.perf_counter()
        for _ in range(args.ticks):
            v.step(act)
        wall = (time.perf_counter() - t0) / (args.ticks * n)
        cpu = ((_proc_cpu(pids) if pids else time.process_time()) - c0) / (args.ticks * n)
        ratios.append(wall / aw)
        wcpu.append(cpu / ac)
        ants.append(aw)
    v.close()
    ant.close()
    q = np.quantile(ratios, [0.25, 0.5, 0.75])
    res = {"n": n, "workers": w, "caller_steps": caller if w > 1 else None, "pairs": args.pairs, "ticks": args.ticks,
           "ratio_median": round(float(q[1]), 3), "ratio_q25": round(float(q[0]), 3),
           "ratio_q75": round(float(q[2]), 3), "ratio_min": round(min(ratios), 3),
           "ratio_max": round(max(ratios), 3), "wcpu_median": round(float(np.median(wcpu)), 3),
           "ant_wall_us_median": round(float(np.median(ants)) * 1e6, 1),
           "ant_spread": round(max(ants) / min(ants), 2),
           "ratios": [round(r, 3) for r in ratios],
           "load": round(load0, 2), "load_end": round(os.getloadavg()[0], 2)}
    print(json.dumps(res), flush=True)
    return res


if __name__ == "__main__":
    main()
