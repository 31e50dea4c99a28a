"""The leaderboard, generated from committed records — never hand-edited.

``docs/leaderboard.yaml`` (the manifest) names, per track, the runs that feed the table: the records'
path, the draw, the command that made them (``scripts/reproduce.py`` runs exactly those commands) and
the methods to show; each run directory's ``run.json`` (written by the reproduce script) gives the
commit it was made at.  ``python scripts/leaderboard.py`` writes ``docs/leaderboard.md``; a test checks
that the committed file equals what this module makes from the committed records.  ``hexatip-evaluate``
prints a user's own run in the same row format (:func:`recovery_rows`).

Recovery (the job): per method its kind (trivial / scripted / learned / oracle / user), the score's mean
and IQM with stratified-bootstrap 95 % intervals over the suite's non-saturated families on each test
draw (:mod:`hexatip_gym.stats`), rescue / needless / harm against ``none``, and per-family means.
Detection: each detector's AUC, false alarms and timely rate at its threshold, with intervals.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from hexatip_gym import stats
from hexatip_gym._yaml import safe_load

TRIVIAL = {"none", "random", "threshold", "crouch-t0", "legs-down-t0", "crouch-legs-t0", "stop-walking"}


def kind_of(policy: str) -> str:
    """trivial / scripted / learned / oracle / user (a MODULE:FACTORY plug-in)."""
    if policy in TRIVIAL:
        return "trivial"
    if policy.startswith("oracle"):
        return "oracle"
    if policy.startswith(("ppo:", "sb3:")) or "learned" in policy or "ppo:" in policy:
        return "learned"
    if policy.startswith(("paper", "table-", "guard:", "detect:")):
        return "scripted"
    return "user"


def read_records(path: Path) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def _ci(v: float, lo: float, hi: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.3f} [{lo:.2f}, {hi:.2f}]"


def _f(v, nd: int = 2) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}f}"


def recovery_rows(records: list[dict], saturated=(), policies=None) -> tuple[list[str], list[list[str]], list[str]]:
    """(header, rows, families) of the job table of one draw's records."""
    rows = stats.job_summary(records, saturated=saturated)
    if policies is not None:
        order = {p: i for i, p in enumerate(policies)}
        rows = sorted((r for r in rows if r["policy"] in order), key=lambda r: order[r["policy"]])
    fams = list(dict.fromkeys(stats.family(r) for r in records if not r.get("error")))
    head = ["method", "kind", "score mean [95 % CI]", "IQM [95 % CI]", "rescue", "needless", "harm",
            *[f"{f}{' (sat.)' if f in saturated else ''}" for f in fams]]
    out = [[f"`{r['policy']}`", kind_of(r["policy"]), _ci(r["score_mean"], r["score_mean_lo"], r["score_mean_hi"]),
            _ci(r["score_iqm"], r["score_iqm_lo"], r["score_iqm_hi"]), _f(r["rescue_rate"]), _f(r["needless_rate"]),
            _f(r["harm_rate"]), *[_f(r.get(f"score_{f}")) for f in fams]] for r in rows]
    return head, out, fams


def _md(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


def _commit(run_dir: Path) -> str:
    """The commit (10 characters, ``-dirty`` kept) and the numerics version a run was made with (run.json)."""
    p = run_dir / "run.json"
    if p.is_file():
        run = json.loads(p.read_text())
        c = run.get("commit")
        if c:
            dirty = "-dirty" if c.endswith("-dirty") else ""
            return c[:10] + dirty + (f" numerics {run['numerics']}" if "numerics" in run else "")
    return "—"


def detection_rows(csv_path: Path, detectors=None) -> tuple[list[str], list[list[str]]]:
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if detectors is not None:
        rows = [r for r in rows if r["detector"] in detectors]

    def c(r, k):
        return f"{float(r[k]):.2f} [{float(r[k + '_lo']):.2f}, {float(r[k + '_hi']):.2f}]"
    head = ["detector", "threshold", "AUC [95 % CI]", "false alarms", "timely", "median lead (s)"]
    # a csv with a threshold_rule column (issue #25) has each built-in at its default and its tuned threshold
    rule = lambda r: f" ({r['threshold_rule']})" if r.get("threshold_rule") else ""   # noqa: E731
    return head, [[f"`{r['detector']}`{rule(r)}", r["threshold"], c(r, "auc"), c(r, "far"), c(r, "timely_rate"),
                   _f(float(r["lead_time_median_s"]), 1)] for r in rows]


def render(manifest_path: Path, root: Path | None = None) -> str:
    """The leaderboard's markdown from the manifest and the records it names."""
    manifest_path = Path(manifest_path)
    root = Path(root) if root is not None else manifest_path.parent.parent
    m = safe_load(manifest_path.read_text())
    out = ["# Leaderboard", "",
           f"Generated by `python scripts/leaderboard.py` from the records named in `{manifest_path.relative_to(root)}` "
           "(do not edit by hand; `python scripts/reproduce.py` re-runs every command below).", ""]
    for t in m.get("recovery", []):
        out += [f"## Recovery: {t['title']}", "", t.get("about", "").strip(), ""]
        for d in t["draws"]:
            paths = d["records"] if isinstance(d["records"], list) else [d["records"]]
            recs = [r for path in paths for r in read_records(root / path) if r.get("policy") in t["policies"]]
            head, rows, _ = recovery_rows(recs, saturated=t.get("saturated", ()), policies=t["policies"])
            n = len({(r["suite"], r["scenario"]) for r in recs})
            commits = ", ".join(dict.fromkeys(_commit((root / path).parent) for path in paths))
            out += [f"### Draw `{d['draw']}` ({n} episodes; commit {commits})", "",
                    f"`{d['command']}`", ""] + _md(head, rows) + [""]
            for a, b in t.get("paired", []):
                pr = stats.paired(recs, a, b, saturated=t.get("saturated", ()))
                if pr["episodes"]:
                    out.append(f"- `{a}` − `{b}`: {pr['diff']:+.3f} [{pr['lo']:+.3f}, {pr['hi']:+.3f}] "
                               f"({pr['wins']} wins, {pr['losses']} losses of {pr['episodes']})")
            out.append("")
    for t in m.get("detection", []):
        out += [f"## Detection: {t['title']}", "", t.get("about", "").strip(), ""]
        for d in t["draws"]:
            path = root / d["csv"]
            head, rows = detection_rows(path, t.get("detectors"))
            out += [f"### Draw `{d['draw']}` (commit {_commit(path.parent)})", "", f"`{d['command']}`", ""]
            out += _md(head, rows) + [""]
    return "\n".join(out).rstrip() + "\n"
