"""Same-process ratios to a Gymnasium Ant-v5 step, in wall time and in CPU time, for comparing two trees
on a shared, loaded machine (docs/speed.md, third pass).  Runs the code of the tree first on PYTHONPATH:

    cd TREE && PYTHONPATH=TREE python /path/to/benchmarks/bench_ratio.py MODE [ARG]

MODE: ``tick`` (full / lean single tick), ``vec`` (vector env per robot-tick, N = 1, 4, 16, 64), ``vecw W``
(the same with W worker processes, ``num_workers``, N = 2, 4, 16, 64; wall time, and the workers' CPU per
robot-tick ``N*_wcpu`` with the ratio that CPU would give on W free cores, ``N*_if_cores_free``), ``veca`` (Gymnasium's
``vectorization_mode="async"``, N = 2, 16; wall time), ``dec``
(HexapodTipDecision-v0, warm pool, 1 process), ``dec2 W`` (W SubprocVecEnv workers, decisions/s, and the workers' CPU per decision; ``DEC2_N=n``: n
decisions per worker, default 16), ``decv2``
(HexapodTipMultiDecision-v0 on hard-small, cached), ``p99 R`` (paper6 × paper R times: the recovery
steps' wall and CPU time).  One JSON line.  CPU time is ``time.process_time`` (all threads of the
process; the recovery steps: ``time.thread_time``): what the work costs without the waits of a core
shared with other jobs.  Alternate the trees line by line (before, after, before, after).
"""
from __future__ import annotations

import json, os, sys, time
os.environ.setdefault("OMP_NUM_THREADS", "1")
root = os.environ["PYTHONPATH"].split(":")[0]
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))   # one harness (this file's benchmarks/) for both trees
import numpy as np
import gymnasium as gym


def clocks():
    return time.perf_counter(), time.process_time()


def ant(steps=1600):
    """(wall, CPU) seconds per Ant-v5 step: bench_env's reference, both clocks."""
    from bench_env import bench_ant
    return bench_ant(steps, cpu=True)


def _extra(mode, res):
    """dec2 / decv2 / p99 (wall time; p99 also CPU time)."""
    import time
    arg = int(sys.argv[2]) if len(sys.argv) > 2 else None
    if mode == "decv2":
        from hexatip_gym.envs.multi_decision_env import HexapodTipMultiDecisionEnv
        from hexatip_gym.envs.multi_decision import NVEC
        env = HexapodTipMultiDecisionEnv(scenarios="hard-small", cache=True)
        for i in range(len(env.pool)):               # warm: every entry's first decision cached
            try:
                env.reset(options={"index": i})
            except RuntimeError:
                pass
        rng = np.random.default_rng(0)
        def run(n_eps):
            steps = 0
            t = time.perf_counter()
            for e in range(n_eps):
                try:
                    env.reset(options={"index": e % len(env.pool)})
                except RuntimeError:
                    continue
                while True:
                    m = env.action_masks()
                    a = [int(rng.choice(np.flatnonzero(m[o:o + k]))) for o, k in zip(np.cumsum([0] + NVEC[:-1]), NVEC)]
                    steps += 1
                    if env.step(a)[2]:
                        break
            return steps / (time.perf_counter() - t)
        res["dec_s"] = max(run(12) for _ in range(2))
    elif mode == "dec2":
        from bench_train import decisions_vec
        w = (arg or 2)
        res["workers"] = w
        cpu = []
        res["dec_s"] = decisions_vec(w, int(os.environ.get("DEC2_N", 16)) * w, pool=8, cpu=cpu)
        res["worker_cpu_ms_per_dec"] = round(cpu[0] * 1e3, 1)
        # what that CPU gives on min(W, cores) free cores (no lockstep waits, no other jobs)
        res["dec_s_if_cores_free"] = round(min(w, os.cpu_count() or 1) / cpu[0], 2)
    elif mode == "p99":
        from bench_speed import recovery_latency    # the same measurement as bench_speed's p99 row
        cpu = []
        rec, other = recovery_latency(cpu, arg or 1)
        cpu = np.array(cpu)
        res["n"] = len(rec)
        res["p50_ms"], res["p99_ms"], res["max_ms"] = np.median(rec) * 1e3, np.quantile(rec, 0.99) * 1e3, rec.max() * 1e3
        res["cpu_p50_ms"], res["cpu_p99_ms"] = np.median(cpu) * 1e3, np.quantile(cpu, 0.99) * 1e3
        res["other_p99_ms"] = np.quantile(other, 0.99) * 1e3


def main():
    import hexatip_gym  # noqa: F401
    from bench_speed import VEC_SCEN
    from hexatip_gym.commands import NOOP
    mode = sys.argv[1]
    res = {"tree": os.path.basename(root), "mode": mode, "load": round(os.getloadavg()[0], 2)}
    out = {}
    ants = [ant()]

    def tick(lvl, steps=800):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario=VEC_SCEN, counterfactual=False, info_level=lvl)
        env.reset(seed=0)
        for _ in range(20):
            env.step(NOOP)
        w0, c0 = clocks()
        for _ in range(steps):
            env.step(NOOP)
        w1, c1 = clocks()
        return (w1 - w0) / steps, (c1 - c0) / steps

    wcpu: dict = {}                                   # vecw: the workers' CPU per robot-tick, per N

    def vec(n, steps=1600, workers=1, mode="vector_entry_point"):
        from bench_speed import vector_tick         # bench_speed's vector row, both clocks
        got = []
        w, c = vector_tick(n, steps, cpu=True, workers=workers, mode=mode, worker_cpu=got)
        if got:
            wcpu.setdefault(n, []).append((c, got[0]))
        return w, c

    def dec(n=16):
        from bench_train import make_warm, valid_action
        env = make_warm(0, pool=8)()
        rng = np.random.default_rng(0)
        env.reset()
        w0, c0 = clocks()
        for _ in range(n):
            env.step(valid_action(env.action_masks(), rng))
            env.reset()
        w1, c1 = clocks()
        return (w1 - w0) / n, (c1 - c0) / n

    if mode in ("dec2", "decv2", "p99"):
        _extra(mode, res)
        res["ant_wall_us"] = round(min(a[0] for a in ants + [ant()]) * 1e6, 1)
        res["load_end"] = round(os.getloadavg()[0], 2)
        print(json.dumps(res), flush=True)
        return
    jobs = {"tick": [("full", lambda: tick("full")), ("lean", lambda: tick("lean"))],
            "vec": [(f"N{n}", (lambda n=n: vec(n))) for n in (1, 4, 16, 64)],
            # Gymnasium's own async vector env (one process and one message per robot), for comparison
            "veca": [(f"N{n}", (lambda n=n: vec(n, steps=800, mode="async"))) for n in (2, 16)],
            # W worker processes (num_workers): wall time only (the CPU column is this process's alone)
            "vecw": [(f"N{n}", (lambda n=n: vec(n, workers=int(sys.argv[2]) if len(sys.argv) > 2 else 2)))
                     for n in (2, 4, 16, 64)],
            "dec": [("dec", dec)]}[mode]
    for name, f in jobs:
        best = min((f() for _ in range(2)), key=lambda x: x[1])
        ants.append(ant())
        out[name] = best
    aw = min(a[0] for a in ants)
    ac = min(a[1] for a in ants)
    res["ant_wall_us"], res["ant_cpu_us"] = round(aw * 1e6, 1), round(ac * 1e6, 1)
    res["ant_spread"] = round(max(a[0] for a in ants) / aw, 2)
    for name, (w, c) in out.items():
        if name == "dec":
            res["dec_per_s_wall"] = round(1 / w, 2)
            res["dec_cost_ant_steps_cpu"] = round(c / ac, 1)
            res["dec_cost_ant_steps_wall"] = round(w / aw, 1)
        else:
            res[name + "_wall"], res[name + "_cpu"] = round(w / aw, 3), round(c / ac, 3)
    # vecw on a loaded machine: the workers' CPU per robot-tick (all workers), and what that CPU and this
    # process' would give on W free cores (the workers in parallel, this process' merge after them)
    for n, runs in wcpu.items():
        c, wc = min(runs, key=lambda x: x[1])
        res[f"N{n}_wcpu"] = round(wc / ac, 3)
        res[f"N{n}_if_cores_free"] = round((wc / int(sys.argv[2] if len(sys.argv) > 2 else 2) + c) / ac, 3)
    res["load_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
