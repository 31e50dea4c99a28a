"""Issue #22's job agent (configs/ppo_job.yaml) records: training curves from the monitors, and the
development-draw comparison with the reference methods.

    python scripts/job_ppo_report.py curve runs/jobppo-s0 runs/jobppo-s1 runs/jobppo-s2 --out docs/ppo/job
    python scripts/job_ppo_report.py compare docs/job/dev-jobppo/episodes.jsonl docs/job/dev/episodes.jsonl \
        --policies none,paper,paper-posture,paper-guard,oracle-any,job-ppo:models/job_ppo_s0.zip,... --out docs/ppo/job/dev_scores.md

``curve``: per seed, the training episodes in bins of ``--bin`` episodes: mean score (= the reward), success,
job progress, commands and resumes per episode → ``OUT/curve.csv``, ``OUT/curve.png`` and the runs' train
summaries (``OUT/train_summary.json``).  ``compare``: mean score overall and per family of every policy in
the given records (one table, markdown), the job-ppo seeds' mean ± std beside them.
"""
from __future__ import annotations

import argparse
import collections
import csv
import json
from pathlib import Path

import numpy as np


def curve(runs: list[str], out: str, bin_n: int = 25) -> None:
    from hexatip_gym.cli.train import training_episodes
    o = Path(out)
    o.mkdir(parents=True, exist_ok=True)
    rows, summaries = [], {}
    for run in map(Path, runs):
        eps = training_episodes(run)
        summaries[run.name] = json.loads((run / "train_summary.json").read_text()) if (run / "train_summary.json").exists() else {}
        for b0 in range(0, len(eps), bin_n):
            e = eps[b0:b0 + bin_n]
            rows.append({"run": run.name, "episodes_end": b0 + len(e), "t_end_s": round(e[-1]["t"], 1),
                         "decisions_end": sum(x["l"] for x in eps[:b0 + len(e)]),
                         "score": float(np.mean([x["r"] for x in e])), "success": float(np.mean([x["success"] for x in e])),
                         "job_progress": float(np.mean([float(x["job_progress"]) for x in e])),
                         "commands": float(np.mean([int(x["n_commands"]) for x in e])),
                         "resumes": float(np.mean([int(x["n_resumes"]) for x in e]))})
    with open(o / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
    (o / "train_summary.json").write_text(json.dumps(summaries, indent=1))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    for i, name in enumerate(summaries):
        rr = [r for r in rows if r["run"] == name]
        x = [r["decisions_end"] for r in rr]
        ax[0].plot(x, [r["score"] for r in rr], "o-", color=f"C{i}", label=name)
        ax[1].plot(x, [r["commands"] for r in rr], "o-", color=f"C{i}", label=f"{name} commands")
        ax[1].plot(x, [r["resumes"] for r in rr], "x--", color=f"C{i}", label=f"{name} resumes")
    ax[0].set_title(f"training episodes' job score (bins of {bin_n} episodes)", fontsize=9)
    ax[1].set_title("stops (commands, o) and resumes (x) per episode", fontsize=9)
    for a in ax:
        a.set_xlabel("decisions")
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(o / "curve.png", dpi=90)
    print(f"wrote {o / 'curve.csv'} ({len(rows)} rows), {o / 'curve.png'}")


def compare(paths: list[str], out: str | None, policies: list[str] | None = None) -> str:
    recs = [json.loads(x) for p in paths for x in open(p) if x.strip()]
    recs = [r for r in recs if not r.get("error")]
    by = collections.defaultdict(list)
    for r in recs:
        by[r["policy"]].append(r)
    names = policies or sorted(by, key=lambda p: (p.startswith("job-ppo"), p))
    fams = sorted({r["family"] for r in recs})
    def mean(rs, fam=None):
        s = [r["score"] for r in rs if fam is None or r["family"] == fam]
        return (float(np.mean(s)), len(s)) if s else (float("nan"), 0)
    lines = ["| policy | episodes | mean score | " + " | ".join(fams) + " | commands / ep | resumes / ep |",
             "|---|---|---|" + "---|" * len(fams) + "---|---|"]
    for p in names:
        rs = by.get(p, [])
        if not rs:
            continue
        m, n = mean(rs)
        lines.append(f"| {p} | {n} | {m:.3f} | " + " | ".join(f"{mean(rs, f)[0]:.3f}" for f in fams)
                     + f" | {np.mean([r['n_commands'] for r in rs]):.2f} | {np.mean([r.get('n_resumes', 0) for r in rs]):.2f} |")
    job = [p for p in names if p.startswith("job-ppo") and by.get(p)]
    if len(job) > 1:
        ms = [mean(by[p])[0] for p in job]
        per = [[mean(by[p], f)[0] for p in job] for f in fams]
        lines.append(f"| job-ppo, mean ± std of {len(job)} seeds | | {np.mean(ms):.3f} ± {np.std(ms, ddof=1):.3f} | "
                     + " | ".join(f"{np.mean(v):.3f} ± {np.std(v, ddof=1):.3f}" for v in per) + " | | |")
    text = "\n".join(lines) + "\n"
    if out:
        Path(out).write_text(text)
    print(text)
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("curve")
    c.add_argument("runs", nargs="+")
    c.add_argument("--out", required=True)
    c.add_argument("--bin", type=int, default=25)
    m = sub.add_parser("compare")
    m.add_argument("records", nargs="+")
    m.add_argument("--out", default=None)
    m.add_argument("--policies", default=None, help="comma-separated, in this order (default: all)")
    a = ap.parse_args()
    if a.cmd == "curve":
        curve(a.runs, a.out, a.bin)
    else:
        compare(a.records, a.out, a.policies.split(",") if a.policies else None)


if __name__ == "__main__":
    main()
