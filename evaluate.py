"""Evaluate policies on a scenario suite of HexapodTip-v0 (or HexapodWalk-v0) and print one table of scores.

    python evaluate.py                     # default: none,random,table-nearest,paper,oracle on paper6
    python evaluate.py --policy none,threshold --suite random --workers 2 --out results/ --plots results/plots

Walking suites (``env: walk`` in their YAML: walk-flat, cliff, cliff-paper) run on HexapodWalk-v0.
Every episode is seeded from (suite, scenario index), so results do not depend on --workers.
``--out DIR`` writes DIR/episodes.jsonl (one record per episode) and DIR/summary.csv;
``--plots DIR`` draws per-episode figures like the paper's Fig. 6 (margin with ξ_f, tipping edge,
stance-foot z forces, trigger and touchdown marked).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

from hexatip_gym.scenarios import suite_label, suite_scenarios, suite_seed

SUMMARY_COLS = ["policy", "episodes", "success_rate", "would_fall_rate", "recovered_rate", "false_alarm_rate",
                "latency_median_s", "latency_p95_s", "lead_time_median_s", "post_margin_mean_deg",
                "post_margin_min_deg", "adjust_time_mean_s", "peak_foot_force_kN", "qp_failures", "cone_drops", "qp_time_us",
                "max_slip_m"]


def run_episode(job: tuple) -> tuple[dict, dict | None]:
    """One episode → (record, trace). Runs in a worker process."""
    import gymnasium as gym

    import hexatip_gym  # noqa: F401  (registers the env)
    from hexatip_gym.baselines import make_policy

    policy_name, suite, index, scenario, want_trace, env_kwargs = job
    # the scenario type picks the env: walking suites (env: walk) → HexapodWalk-v0
    env = gym.make(scenario.env_id, scenario=scenario, **env_kwargs)
    seed = suite_seed(suite_label(suite), index)
    obs, info = env.reset(seed=seed)
    policy = make_policy(policy_name, env)
    policy.reset(seed)
    trace = {k: [] for k in ("t", "margin_true", "margin_est", "axis", "fz", "tilt", "stance")} if want_trace else None
    t0 = time.perf_counter()
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
        if trace is not None:
            trace["t"].append(info["time"])
            trace["margin_true"].append(info["fasm_true_deg"])
            trace["margin_est"].append(info["fasm_est_deg"])
            ax = info["tipping_axis"]
            trace["axis"].append(f"a{min(ax)}{max(ax)}" if ax else "none")
            trace["fz"].append(np.asarray(info["foot_forces"])[:, 2].tolist())
            trace["tilt"].append(info["platform_tilt_deg"])
            trace["stance"].append(info["stance_legs"])
        if terminated or truncated:
            break
    wall = time.perf_counter() - t0
    env.close()
    s = info["scores"]
    rec = {"policy": policy_name, "rollouts": getattr(policy, "rollouts", 0), "suite": suite_label(suite), "scenario": scenario.name, "seed": seed,
           "stance_legs": list(scenario.stance_legs), **s, "steps": steps, "wall_s": wall}
    return rec, trace


def _q(vals, q):
    vals = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.quantile(vals, q)) if vals else float("nan")


def _mean(vals):
    vals = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.mean(vals)) if vals else float("nan")


def summarize(records: list[dict]) -> list[dict]:
    rows = []
    for pol in dict.fromkeys(r["policy"] for r in records):
        rs = [r for r in records if r["policy"] == pol]
        trig = [r for r in rs if r["triggered"]]
        rows.append({
            "policy": pol, "episodes": len(rs),
            "success_rate": _mean([float(r["success"]) for r in rs]),
            "would_fall_rate": _mean([float(r["would_fall"]) for r in rs]),
            "recovered_rate": _mean([float(r["recovered"]) for r in trig]) if trig else float("nan"),
            "false_alarm_rate": _mean([float(r["false_alarm"]) for r in rs if not r["would_fall"]]),
            "latency_median_s": _q([r["detect_latency"] for r in rs], 0.5),
            "latency_p95_s": _q([r["detect_latency"] for r in rs], 0.95),
            "lead_time_median_s": _q([r["lead_time"] for r in rs], 0.5),
            "post_margin_mean_deg": _mean([r["post_recovery_margin_mean"] for r in rs]),
            "post_margin_min_deg": _q([r["post_recovery_margin_min"] for r in rs], 0.0),
            "adjust_time_mean_s": _mean([r["adjust_time"] for r in rs]),
            "peak_foot_force_kN": _q([r["peak_foot_force"] / 1e3 for r in rs], 1.0),
            "qp_failures": int(sum(r["qp_failures"] for r in rs)),
            "cone_drops": int(sum(r["cone_drops"] for r in rs)),
            "qp_time_us": _mean([r["qp_time_mean_us"] for r in rs]),
            "max_slip_m": _q([r["max_foot_slip"] for r in rs], 1.0),
        })
    return rows


def format_table(rows: list[dict]) -> str:
    def fmt(v):
        if isinstance(v, float):
            return "—" if math.isnan(v) else f"{v:.3g}"
        return str(v)
    cols = SUMMARY_COLS
    cells = [[fmt(r[c]) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    line = "  ".join(c.rjust(w) for c, w in zip(cols, widths))
    out = [line, "-" * len(line)]
    out += ["  ".join(v.rjust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(out)


def leg_confusion(records: list[dict], policy: str, ref: str = "paper") -> dict:
    """Which leg ``policy`` chose where ``ref`` (the paper's Table II) chose which, on the same episodes.

    Returns {"counts": {(ref_leg, leg): n}, "success": {(ref_leg, leg): n_success}, "same_leg_foothold_dist_m":
    [...], "episodes": n} over the episodes where both made a decision."""
    by = {(r["scenario"], r["seed"]): r for r in records if r["policy"] == ref}
    counts, succ, dist = {}, {}, []
    for r in records:
        if r["policy"] != policy or r["chosen_leg"] is None:
            continue
        q = by.get((r["scenario"], r["seed"]))
        if q is None or q["chosen_leg"] is None:
            continue
        key = (q["chosen_leg"], r["chosen_leg"])
        counts[key] = counts.get(key, 0) + 1
        succ[key] = succ.get(key, 0) + int(bool(r["success"]))
        if key[0] == key[1] and r["target_foothold_body"] and q["target_foothold_body"]:
            dist.append(float(np.linalg.norm(np.subtract(r["target_foothold_body"], q["target_foothold_body"]))))
    return {"counts": counts, "success": succ, "same_leg_foothold_dist_m": dist, "episodes": sum(counts.values())}


def format_confusion(conf: dict, policy: str, ref: str = "paper") -> str:
    legs = sorted({k for pair in conf["counts"] for k in pair})
    head = f"{ref} leg \\ {policy} leg".ljust(24) + "".join(f"{leg:>10d}" for leg in legs)
    lines = [f"Adjustment leg: {policy} vs {ref} (Table II) on {conf['episodes']} shared decisions; "
             "cell = episodes (successes)", head]
    for a in legs:
        cells = []
        for b in legs:
            n = conf["counts"].get((a, b), 0)
            cells.append(f"{n} ({conf['success'].get((a, b), 0)})" if n else "·")
        lines.append(f"{a:<24d}" + "".join(f"{c:>10s}" for c in cells))
    same = sum(n for (a, b), n in conf["counts"].items() if a == b)
    d = conf["same_leg_foothold_dist_m"]
    lines.append(f"same leg in {same}/{conf['episodes']}" +
                 (f"; foothold distance on those: median {np.median(d):.2f} m, max {np.max(d):.2f} m" if d else ""))
    return "\n".join(lines)


def plot_episode(rec: dict, trace: dict, path: Path, xi_f: float = 20.0) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(trace["t"])
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(t, trace["margin_true"], label="FASM true")
    ax[0].plot(t, trace["margin_est"], "--", label="FASM estimated")
    ax[0].axhline(xi_f, color="r", lw=0.8, label="ξ_f")
    ax[0].axhline(0, color="k", lw=0.5)
    ax[0].set_ylabel("margin [deg]")
    ax[0].set_ylim(-20, 60)
    labels = sorted(set(trace["axis"]))
    ax[1].step(t, [labels.index(a) for a in trace["axis"]], where="post")
    ax[1].set_yticks(range(len(labels)), labels)
    ax[1].set_ylabel("tipping edge")
    fz = np.array(trace["fz"]) / 1e3
    for i in range(6):
        ax[2].plot(t, fz[:, i], label=f"leg {i + 1}")
    ax[2].set_ylabel("foot z force [kN]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        for key, style in (("t_detect", "m:"), ("t_touchdown", "g:")):
            if rec.get(key) is not None:
                a.axvline(rec[key], color=style[0], ls=":", lw=1.2)
    ax[0].legend(loc="lower left", fontsize=8)
    ax[2].legend(loc="upper left", fontsize=7, ncol=3)
    fig.suptitle(f"{rec['policy']} · {rec['scenario']} · leg {rec['chosen_leg']} · "
                 f"{'success' if rec['success'] else 'FELL'}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", default="none,random,table-nearest,paper,oracle", help="comma-separated: none, random, threshold, table-nearest, paper, oracle, ppo:PATH (model from train.py)")
    ap.add_argument("--suite", default="paper6", help="paper6 | random | random-small (configs/scenarios/)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--episodes", type=int, default=None, help="use only the first N scenarios of the suite")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--plots", type=Path, default=None)
    ap.add_argument("--no-counterfactual", action="store_true", help="skip the exact no-intervention rollouts")
    args = ap.parse_args(argv)

    from tqdm import tqdm

    from hexatip_gym.baselines import POLICIES, is_known
    policies = [p.strip() for p in args.policy.split(",") if p.strip()]
    for p in policies:
        if not is_known(p):
            ap.error(f"unknown policy {p!r}; available: {sorted(POLICIES)} or ppo:PATH (a model saved by train.py)")
        if p.startswith("ppo:") and not Path(p[4:]).is_file():
            ap.error(f"{p}: no such model file")
    scenarios = suite_scenarios(args.suite)
    if args.episodes:
        scenarios = scenarios[:args.episodes]
    env_kwargs = {"counterfactual": not args.no_counterfactual}
    jobs = [(p, args.suite, i, sc, args.plots is not None, env_kwargs) for p in policies for i, sc in enumerate(scenarios)]
    t0 = time.perf_counter()
    results = []
    if args.workers > 1:
        ctx = mp.get_context("spawn")
        with ctx.Pool(args.workers) as pool:
            for res in tqdm(pool.imap(run_episode, jobs), total=len(jobs), desc=f"{args.suite}", unit="ep"):
                results.append(res)
    else:
        for job in tqdm(jobs, desc=f"{args.suite}", unit="ep"):
            results.append(run_episode(job))
    wall = time.perf_counter() - t0
    records = [r for r, _ in results]
    rows = summarize(records)
    print()
    print(format_table(rows))
    print(f"\n{len(records)} episodes in {wall:.1f} s with {args.workers} worker(s)")
    confusions = {p: leg_confusion(records, p) for p in policies if p.startswith("ppo:") and "paper" in policies}
    for p, conf in confusions.items():
        print()
        print(format_confusion(conf, p))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "episodes.jsonl", "w") as f:
            for r in records:
                f.write(json.dumps(r) + "\n")
        with open(args.out / "summary.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=SUMMARY_COLS)
            w.writeheader()
            w.writerows(rows)
        if confusions:
            with open(args.out / "confusion.csv", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["policy", "paper_leg", "policy_leg", "episodes", "successes"])
                for p, conf in confusions.items():
                    for (a, b), n in sorted(conf["counts"].items()):
                        w.writerow([p, a, b, n, conf["success"][(a, b)]])
        print(f"wrote {args.out / 'episodes.jsonl'} and {args.out / 'summary.csv'}")
    if args.plots:
        args.plots.mkdir(parents=True, exist_ok=True)
        for rec, tr in results:
            plot_episode(rec, tr, args.plots / f"{rec['policy']}_{rec['scenario']}.png")
        print(f"wrote {len(results)} figures to {args.plots}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
