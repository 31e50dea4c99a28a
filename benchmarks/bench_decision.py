"""Speed of the paper baseline's decision and of the stability-constrained QP (issue: paper baseline).

    python benchmarks/bench_decision.py

Times, on states taken from a real climb-135 episode at the FASM trigger and after touchdown:
the decision (judgment + Table II leg + ground fit + reachable space + optimal foothold + eq. 15),
the plain stance QP and the QP with the §4.3 stability cone, each against the 0.02 s control period.
Median and p95 of repeated calls; machines here are shared, so read the ratios to the control period.
"""
from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.method.stability_cone import cone_rows, solve_with_cone

N = 300


def stats(fn, n=N):
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    ts = np.array(ts) * 1e6
    return np.median(ts), np.quantile(ts, 0.95)


def main() -> None:
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135", counterfactual=False)
    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    pol = make_policy("paper", env)
    pol.reset(0)
    while True:                         # run to the trigger, keep the observation
        a = pol.act(obs)
        if a["recover"] == 1:
            break
        obs, *_ = env.step(a)
    view = pol.reader.read(obs)
    d_med, d_p95 = stats(lambda: pol.decide(view))
    print(f"paper decision (leg + ground fit + reachable space + foothold + eq. 15): "
          f"median {d_med:7.1f} µs  p95 {d_p95:7.1f} µs  ({100 * d_med / 2e4:.2f} % of the 0.02 s period)")
    obs, *_ = env.step(a)
    while u.scorer.t_touchdown is None:
        obs, *_ = env.step(pol.act(obs))
    c, rd = u.controller, u.reading
    idx = np.flatnonzero(u.stance)
    feet = rd.feet[idx]
    from hexatip_gym.method import fit_plane
    n = fit_plane(feet)[0]
    _, info = c.compute(rd, u.stance)
    wrench = info["wrench_des"]
    for solver in ("daqp", "osqp"):
        from hexatip_gym.method.force_qp import ForceQP
        qp = ForceQP(c.m, mu=c.qp.mu, solver=solver)
        p_med, p_p95 = stats(lambda: qp.solve(idx, feet - rd.cog, wrench, n, tangent=wrench[:3]))
        r_med, r_p95 = stats(lambda: cone_rows(feet, rd.cog, c.cone_lambda, per_edge=False, plane_normal=n))
        k_med, k_p95 = stats(lambda: solve_with_cone(qp, idx, feet - rd.cog, wrench, n, feet, rd.cog,
                                                     c.cone_lambda, tangent=wrench[:3], per_edge=False,
                                                     plane_normal=n))
        e_med, e_p95 = stats(lambda: solve_with_cone(qp, idx, feet - rd.cog, wrench, n, feet, rd.cog,
                                                     c.cone_lambda, tangent=wrench[:3], per_edge=True,
                                                     plane_normal=n))
        print(f"\n{solver}: k = {len(idx)} stance feet after touchdown")
        print(f"  stance QP                         median {p_med:7.1f} µs  p95 {p_p95:7.1f} µs")
        print(f"  cone rows (resultant form)        median {r_med:7.1f} µs  p95 {r_p95:7.1f} µs")
        print(f"  QP + cone (resultant, default)    median {k_med:7.1f} µs  p95 {k_p95:7.1f} µs")
        print(f"  QP + cone (paper's per-edge form) median {e_med:7.1f} µs  p95 {e_p95:7.1f} µs")


if __name__ == "__main__":
    main()
