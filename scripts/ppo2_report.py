"""Learning v2 (issue #13) records: learning curves from the training monitors and learned-action
statistics from evaluate.py's episodes.jsonl.

    python scripts/ppo2_report.py curve runs/ppo2-s0 runs/ppo2-s1 runs/ppo2-s2 --out docs/ppo/v2
    python scripts/ppo2_report.py actions /work/runs/ppo2-hard/episodes.jsonl --out docs/ppo/v2_actions_hard.json

``curve``: per seed, training episodes binned by wall time (2 min): success rate, mean reward, decisions,
and the share of decisions taking the paper's choice / a posture / stop → ``<out>_curve.csv``, one png
(``<out>_curve.png``) and the train summaries (``<out>_train_summary.json``).
``actions``: per policy (a v2 model's ``policy_log``): decisions per episode, kinds (paper / other leg /
posture-only / stop), posture levels, the leg chosen vs Table II (the paper's leg at that decision),
commands per episode, success by family; for a v4 model (``guard_decisions``) the missed-touchdown decisions
by action (wait / no leg / the missed leg's foothold, posture level) and the success of their episodes.
"""
from __future__ import annotations

import argparse
import collections
import csv
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def curve(runs: list[str], out: str, bin_s: float = 120.0) -> None:
    from train import training_episodes
    rows, summaries = [], {}
    for run in map(Path, runs):
        eps = training_episodes(run)
        s = json.loads((run / "train_summary.json").read_text()) if (run / "train_summary.json").exists() else {}
        summaries[run.name] = s
        if not eps:
            continue
        t_end = eps[-1]["t"]
        for b0 in np.arange(0.0, t_end + 1e-9, bin_s):
            e = [x for x in eps if b0 <= x["t"] < b0 + bin_s]
            if not e:
                continue
            nd = sum(int(x["n_decisions"]) for x in e)
            rows.append({"run": run.name, "t_end_s": float(min(b0 + bin_s, t_end)), "episodes": len(e),
                         "cum_episodes": sum(1 for x in eps if x["t"] < b0 + bin_s), "decisions": nd,
                         "success": float(np.mean([x["success"] for x in e])), "reward": float(np.mean([x["r"] for x in e])),
                         "paper_share": sum(int(x["n_paper"]) for x in e) / max(nd, 1),
                         "posture_share": sum(int(x["n_posture"]) for x in e) / max(nd, 1),
                         "stop_share": sum(x["stopped"] == "True" for x in e) / max(nd, 1)})
    with open(f"{out}_curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
    Path(f"{out}_train_summary.json").write_text(json.dumps(summaries, indent=1))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
        for i, name in enumerate(summaries):
            rr = [r for r in rows if r["run"] == name]
            t = [r["t_end_s"] / 60 for r in rr]
            ax[0].plot(t, [r["success"] for r in rr], "o-", color=f"C{i}", label=name)
            ax[1].plot(t, [r["posture_share"] for r in rr], "o-", color=f"C{i}", label=f"{name} posture")
            ax[1].plot(t, [r["paper_share"] for r in rr], "x--", color=f"C{i}", label=f"{name} paper's choice")
        ax[0].set_title("training episodes' success (2-min bins; decision episodes only)", fontsize=9)
        ax[1].set_title("share of decisions: with posture (o) / the paper's choice (x)", fontsize=9)
        for a in ax:
            a.set_xlabel("wall time (min, 2 shared cores, one process)")
            a.set_ylim(0, 1.02)
        ax[0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(f"{out}_curve.png", dpi=90)
    except ImportError:
        pass
    print(f"wrote {out}_curve.csv ({len(rows)} rows)")


def actions(path: str, out: str) -> None:
    recs = [r for r in (json.loads(x) for x in open(path) if x.strip()) if not r.get("error")]
    by = collections.defaultdict(list)
    for r in recs:
        by[r["policy"]].append(r)
    res = {}
    for pol, rs in by.items():
        logs = [r.get("policy_log") or [] for r in rs]
        dec = [e for lg in logs for e in lg]
        kinds = collections.Counter(e["kind"] for e in dec)
        post = collections.Counter(e["posture"] for e in dec)
        leg_dec = [e for e in dec if e["kind"] in ("paper", "leg")]
        same = sum(e.get("leg") == e.get("paper_leg") for e in leg_dec if e.get("paper_leg") is not None)
        with_paper = sum(e.get("paper_leg") is not None for e in leg_dec)
        conf = collections.Counter(f"{e.get('paper_leg')}->{e.get('leg')}" for e in leg_dec)
        fam = collections.defaultdict(list)
        for r in rs:
            fam[r["scenario"].split("-")[-2]].append(bool(r["success"]))
        res[pol] = {"episodes": len(rs), "success": float(np.mean([r["success"] for r in rs])),
                    "episodes_with_decision": sum(bool(lg) for lg in logs), "decisions": len(dec),
                    "decisions_per_decided_episode": len(dec) / max(sum(bool(lg) for lg in logs), 1),
                    "kinds": dict(kinds), "posture_levels": {str(k): v for k, v in sorted(post.items())},
                    "commands_per_episode": dict(collections.Counter(int(r.get("n_commands", 0)) for r in rs)),
                    "leg_equals_table_ii": f"{same}/{with_paper}", "leg_confusion_paper_to_chosen": dict(conf),
                    "first_decision_kinds": dict(collections.Counter(lg[0]["kind"] for lg in logs if lg)),
                    "success_by_family": {f: f"{sum(v)}/{len(v)}" for f, v in sorted(fam.items())}}
        guard = [(r, e) for r, lg in zip(rs, logs) for e in lg if "guard_leg" in e]
        if guard:                            # a v4 model's missed-touchdown decisions (guard_decisions)
            def label(e):
                what = "wait" if e["kind"] == "wait" else (f"leg foothold {e['foothold']}" if e["kind"] == "leg" else "no leg")
                return f"{what}, posture {e['posture']}"
            ok = collections.defaultdict(list)
            for r, e in guard:
                ok[label(e)].append(bool(r["success"]))
            res[pol]["guard_decisions"] = {
                "n": len(guard), "episodes": len({r["scenario"] for r, _ in guard}),
                "by_action": dict(collections.Counter(label(e) for _, e in guard)),
                "success_by_action": {k: f"{sum(v)}/{len(v)}" for k, v in sorted(ok.items())}}
    Path(out).write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))


def table(paths: list[str], out: str) -> None:
    """Markdown table from evaluate.py records (its own ``summarize``: success [bootstrap 95 %], recovered
    rate, post-recovery margin mean), PPO v2 as mean ± std over the seeds, and paired wins/losses of each
    ppo model against paper-repeat / paper-posture / oracle-seq where those records are given."""
    from evaluate import summarize
    recs = [json.loads(x) for p in paths for x in open(p) if x.strip()]
    rows = summarize(recs)
    lines = ["| policy | episodes | success [95 % CI] | recovered | post-margin mean ° | commands / ep |", "|---|---|---|---|---|---|"]
    stats = {}
    for r in rows:
        pol = r["policy"]
        cmds = np.mean([x.get("n_commands", 0) for x in recs if x["policy"] == pol and not x.get("error")])
        stats[pol] = {"success": r["success_rate"], "recovered": r["recovered_rate"], "post_margin": r["post_margin_mean_deg"],
                      "commands": float(cmds)}
        lines.append(f"| {pol} | {r['episodes']} (err {r['errors']}) | {r['success_rate']:.3f} [{r['success_ci95_lo']:.2f}, "
                     f"{r['success_ci95_hi']:.2f}] | {r['recovered_rate']:.3f} | {r['post_margin_mean_deg']:.1f} | {cmds:.2f} |")
    ppo = [p for p in stats if p.startswith("ppo:")]
    by = collections.defaultdict(dict)
    for x in recs:
        if not x.get("error"):
            by[x["policy"]][(x["scenario"], x["seed"])] = x
    if ppo:
        lines.append("")
        for key in ("success", "recovered", "post_margin", "commands"):
            v = [stats[p][key] for p in ppo]
            lines.append(f"PPO v2 {key}: {np.mean(v):.3f} ± {np.std(v, ddof=1) if len(v) > 1 else 0.0:.3f} (mean ± std over {len(v)} seeds)  ")
        for ref in ("paper-repeat", "paper-posture", "oracle-seq"):
            for p in ppo if ref in by else []:
                keys = set(by[p]) & set(by[ref])
                w = sum(by[p][k]["success"] and not by[ref][k]["success"] for k in keys)
                l_ = sum(by[ref][k]["success"] and not by[p][k]["success"] for k in keys)
                sp = np.mean([by[p][k]["success"] for k in keys]) if keys else float("nan")
                sr = np.mean([by[ref][k]["success"] for k in keys]) if keys else float("nan")
                lines.append(f"{p} vs {ref} on {len(keys)} shared episodes: {sp:.3f} vs {sr:.3f}; "
                             f"saves {w} that {ref} loses, loses {l_} that {ref} saves  ")
    txt = "\n".join(lines)
    Path(out).write_text(txt + "\n")
    print(txt)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["curve", "actions", "table"])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if a.what == "curve":
        curve(a.paths, a.out)
    elif a.what == "table":
        table(a.paths, a.out)
    else:
        actions(a.paths[0], a.out)


if __name__ == "__main__":
    main()
