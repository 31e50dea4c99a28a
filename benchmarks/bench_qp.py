"""Benchmark of the foot-force QP (hexatip_gym.method.force_qp, eqs. 17-18): OSQP vs DAQP.

Prints µs per ``ForceQP.solve`` call (whole call: data build + solver + checks;
median and p95) for k = 3, 4, 6 stance feet, without and with 24 extra rows,
in two scenarios:

* ``seq``:    a slowly varying 0.02 s control-loop sequence (body roll/pitch
              oscillating, CoG drifting, body moments varying) -- the warm-start
              case of the real controller;
* ``random``: independent random problems (tilted ground, wrenches near
              gravity, some asking for more friction or larger moments than
              the feet can give) -- warm start is of little use here.

The 24 extra rows stand in for eq. (24): the net ground force Σ f_i is kept
inside a 24-facet pyramid of half-angle 12° around body z (rows
(cos φ_j, sin φ_j, −tan 12°)·Σ f_i ≤ 0); they are active in part of the problems.

Every call passes ``tangent=F`` (the demanded force), as the stance controller
does (hexatip_gym/control/stance.py); ``--no-tangent`` uses the default pyramid
orientation instead.

It also reports OSQP's accuracy against DAQP's exact dense solution
(max ‖x − x*‖/‖x*‖, max constraint violation) and how many OSQP solves ended
as the flagged fallback (iteration limit).

    python benchmarks/bench_qp.py [--n 300] [--seed 0] [--no-tangent]
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numpy as np

from hexatip_gym.method.force_qp import OSQP_SETTINGS, ForceQP
from hexatip_gym.params import G

M = 5000.0
MG = M * G
LEG_ANGLES = np.deg2rad([60.0, 120.0, 180.0, 240.0, 300.0, 0.0])
R0 = np.c_[2.4 * np.cos(LEG_ANGLES), 2.4 * np.sin(LEG_ANGLES), np.full(6, -1.7)]
FEET = {3: np.array([0, 2, 4]), 4: np.array([0, 2, 3, 5]), 6: np.arange(6)}


def cone_rows(k: int, n_rows: int = 24, half_angle_deg: float = 12.0) -> tuple[np.ndarray, np.ndarray]:
    phi = 2 * np.pi * np.arange(n_rows) / n_rows
    d = np.c_[np.cos(phi), np.sin(phi), np.full(n_rows, -math.tan(math.radians(half_angle_deg)))]
    return np.tile(d, (1, k)), np.zeros(n_rows)          # d_jᵀ Σ_i f_i ≤ 0


def seq_problems(k: int, n: int):
    feet = FEET[k]
    out = []
    for t in range(n):
        s = 0.02 * t
        roll, pitch = 0.25 * math.sin(1.3 * s), 0.15 * math.sin(0.7 * s)
        g_body = np.array([-math.sin(pitch), math.sin(roll), math.cos(roll) * math.cos(pitch)])
        b = np.r_[MG * g_body, 0.1 * MG * np.array([math.sin(s), math.cos(0.8 * s), 0.1 * math.sin(2 * s)])]
        r = R0[feet] + np.array([0.15 * math.sin(0.5 * s), 0.1 * math.sin(0.3 * s), 0.0])
        out.append((feet, r, b, g_body))
    return out


def random_problems(k: int, n: int, rng: np.random.Generator):
    out = []
    for i in range(n):
        feet = np.sort(rng.choice(6, k, replace=False))
        r = R0[feet] + np.c_[rng.normal(0, 0.2, (k, 2)), rng.normal(0, 0.1, k)]
        r[:, :2] += rng.normal(0, 0.2, 2)
        nrm = np.array([*rng.normal(0, 0.15, 2), 1.0])
        nrm /= np.linalg.norm(nrm)
        b = np.r_[MG * nrm + rng.normal(0, 0.05, 3) * MG, rng.normal(0, 0.05, 3) * MG]
        if i % 3 == 1:
            b[:2] += rng.normal(0, 0.4, 2) * MG          # more friction than available
        elif i % 3 == 2:
            b[3:] += rng.normal(0, 0.3, 3) * MG          # large moments: feet unload
        out.append((feet, r, b, nrm))
    return out


def run(solver: str, problems, extra: bool, tangent: bool = True):
    qp = ForceQP(M, solver=solver)
    k = len(problems[0][0])
    G, h = cone_rows(k) if extra else (None, None)
    tan = [p[2][:3] if tangent else None for p in problems]      # the controller passes tangent=F
    for p, t in zip(problems[:10], tan):                 # warm-up (imports, caches)
        qp.solve(*p, G=G, h=h, tangent=t)
    qp = ForceQP(M, solver=solver)
    times, forces, status, viol = [], [], [], 0.0
    for p, t in zip(problems, tan):
        t0 = time.perf_counter()
        res = qp.solve(*p, G=G, h=h, tangent=t)
        times.append(time.perf_counter() - t0)
        forces.append(res.forces)
        status.append(res.status)
        viol = max(viol, res.violation_N if res.status == "solved" else 0.0)
    t = np.array(times) * 1e6
    n_active = 0
    if extra:
        n_active = sum(bool(np.any(G @ f.ravel() - h > -1.0)) for f in forces)
    return dict(med=float(np.median(t)), p95=float(np.percentile(t, 95)), forces=forces,
                status=status, viol=viol, n_active=n_active)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="solves per configuration")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-tangent", action="store_true", help="solve without the tangent= direction")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)

    print(f"python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} CPUs, "
          f"{platform.processor() or platform.machine()}")
    print("OSQP settings:", {k: v for k, v in OSQP_SETTINGS.items() if k != "verbose"})
    print(f"{args.n} solves per row; µs per ForceQP.solve call (wall clock, whole call); "
          f"tangent={'none' if args.no_tangent else 'F'}\n")
    hdr = (f"{'scenario':8s} {'k':>2s} {'extra':>5s} | {'osqp med':>9s} {'p95':>8s} | "
           f"{'daqp med':>9s} {'p95':>8s} | {'speed-up':>8s} | {'osqp err':>9s} {'viol N':>7s} | "
           f"{'G active':>8s} | fallbacks osqp/daqp")
    print(hdr)
    print("-" * len(hdr))
    summary = []
    for scen in ("seq", "random"):
        for k in (3, 4, 6):
            probs = seq_problems(k, args.n) if scen == "seq" else random_problems(k, args.n, rng)
            for extra in (False, True):
                o = run("osqp", probs, extra, not args.no_tangent)
                d = run("daqp", probs, extra, not args.no_tangent)
                errs = [np.linalg.norm(fo - fd) / np.linalg.norm(fd)
                        for fo, fd, so, sd in zip(o["forces"], d["forces"], o["status"], d["status"])
                        if so == sd == "solved"]
                n_fo = sum(s != "solved" for s in o["status"])
                n_fd = sum(s != "solved" for s in d["status"])
                err = max(errs) if errs else float("nan")
                print(f"{scen:8s} {k:2d} {24 if extra else 0:5d} | {o['med']:9.0f} {o['p95']:8.0f} | "
                      f"{d['med']:9.0f} {d['p95']:8.0f} | {o['med'] / d['med']:7.1f}x | {err:9.1e} "
                      f"{o['viol']:7.3f} | {d['n_active']:4d}/{args.n:<3d} | {n_fo}/{n_fd}")
                summary.append((o["med"], d["med"], err))
    med_o = np.median([s[0] for s in summary])
    med_d = np.median([s[1] for s in summary])
    worst = np.nanmax([s[2] for s in summary])
    winner = "daqp" if med_d < med_o else "osqp"
    print(f"\nmedian over rows: osqp {med_o:.0f} µs, daqp {med_d:.0f} µs -> {winner} wins "
          f"({max(med_o, med_d) / min(med_o, med_d):.1f}x); worst OSQP relative error vs DAQP {worst:.1e}")
    print("(p95 on a shared machine includes scheduler noise; 'G active' counts problems where an "
          "extra row is active at the DAQP solution)")


if __name__ == "__main__":
    main()
