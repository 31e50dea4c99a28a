"""The detection track's report of one test draw, from its records (issue #25): every detector at its
default and tuned threshold, the false-alarm rate each would have at timely ≥ 0.95, per family, and the
learned detector against every tuned baseline on the same episodes (paired bootstrap).

    python scripts/detection_report.py DIR [--learned learned] [--timely 0.95]

Reads ``DIR/detection_episodes.jsonl`` (``hexatip-evaluate --detectors ...``); prints markdown (saved as
``report.txt`` when scripts/reproduce.py runs it).  "FAR at timely ≥ 0.95" is read off the draw's own ROC
(each detector's threshold chosen on these episodes): a diagnostic of how well a detector *could* rank
these episodes, not an operating point — the operating points are the default and tuned thresholds,
chosen before the draw was made.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from hexatip_gym.detection import RULE_SEP, paired_differences, summarize
from hexatip_gym.tuning import record_maxima, timely_threshold

N_BOOT = 1000


def family(scenario: str) -> str:
    """``detect-v2-tipping-007`` → ``tipping`` (a suite without families: its label)."""
    return scenario.rsplit("-", 1)[0].split("-")[-1]


def far_at_timely(records: list[dict], det: str, timely: float) -> float:
    """FAR at the highest threshold whose timely rate over these records' recoverable falls is ≥ ``timely``."""
    pre, safe = record_maxima(records, det)
    if not pre.size or not safe.size:
        return math.nan
    return float((safe >= timely_threshold(pre, timely)).mean())


def far_at_timely_ci(records: list[dict], dets: list[str], timely: float, seed: int = 0) -> dict:
    """{det: (value, lo, hi)} and {(a, b): (diff, lo, hi)}: percentile bootstrap over episodes, the same
    resamples for every detector (so differences are paired)."""
    n = len(records)
    boot = np.random.default_rng(seed).integers(0, n, (N_BOOT, n))
    full = {d: far_at_timely(records, d, timely) for d in dets}
    samples = {d: [] for d in dets}
    for idx in boot:
        rs = [records[i] for i in idx]
        for d in dets:
            samples[d].append(far_at_timely(rs, d, timely))
    return full, {d: np.asarray(v, float) for d, v in samples.items()}


def _ci(v: np.ndarray) -> tuple[float, float]:
    v = v[np.isfinite(v)]
    return tuple(np.percentile(v, [2.5, 97.5]).tolist()) if v.size else (math.nan, math.nan)


def _f(x, nd=2) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def detector_table(recs, names, timely) -> list[str]:
    rows = summarize(recs, names, n_boot=N_BOOT)
    full, samples = far_at_timely_ci(recs, names, timely)
    out = [f"| detector | rule | threshold | AUC | FAR | timely | late | missed | lead median s | ttf error median s "
           f"| FAR at timely ≥ {timely:g} (this draw's ROC) |", "|" + "---|" * 11]
    for name, r in zip(names, rows):
        lo, hi = _ci(samples[name])
        cell = lambda k: f"{_f(r[k])} [{_f(r[k + '_lo'])}, {_f(r[k + '_hi'])}]"  # noqa: E731
        out.append(f"| {r['detector']} | {r['threshold_rule']} | {r['threshold']:.4g} | {cell('auc')} | {cell('far')} | "
                   f"{cell('timely_rate')} | {cell('late_rate')} | {cell('missed_rate')} | {cell('lead_time_median_s')} | "
                   f"{cell('ttf_error_median_s')} | {_f(full[name])} [{_f(lo)}, {_f(hi)}] |")
    return out


def family_table(recs, names) -> list[str]:
    fams = list(dict.fromkeys(family(r["scenario"]) for r in recs))
    out = ["| detector | rule | " + " | ".join(f"{f}: FAR / timely (n safe, n recoverable)" for f in fams) + " |",
           "|" + "---|" * (2 + len(fams))]
    for name in names:
        cells = []
        for f in fams:
            rs = [r for r in recs if family(r["scenario"]) == f]
            row = summarize(rs, [name], n_boot=1)[0]
            ns = sum(not r["would_fall"] for r in rs)
            cells.append(f"{_f(row['far'])} / {_f(row['timely_rate'])} ({ns}, {row['n_recoverable']})")
        entry = recs[0]["detectors"][name]
        out.append(f"| {name.split(RULE_SEP)[0]} | {entry.get('threshold_rule', 'default')} | " + " | ".join(cells) + " |")
    return out


def paired_table(recs, learned, others, timely) -> list[str]:
    full, samples = far_at_timely_ci(recs, [learned, *others], timely)
    out = [f"| {learned} − | FAR diff [95 % CI] | timely diff | AUC diff | median lead diff s "
           f"| FAR at timely ≥ {timely:g} diff |", "|" + "---|" * 6]
    for o in others:
        d = paired_differences(recs, learned, o, n_boot=N_BOOT)
        cells = [f"{v:+.3f} [{lo:+.3f}, {hi:+.3f}]" for v, lo, hi in
                 (d[k] for k in ("far", "timely_rate", "auc", "lead_time_median_s"))]
        lo, hi = _ci(samples[learned] - samples[o])
        cells.append(f"{full[learned] - full[o]:+.3f} [{lo:+.3f}, {hi:+.3f}]")
        label = o.replace(RULE_SEP, " (") + ")" if RULE_SEP in o else o      # "|" would split the markdown cell
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir")
    ap.add_argument("--learned", default="learned")
    ap.add_argument("--timely", type=float, default=0.95)
    a = ap.parse_args(argv)
    recs = [json.loads(x) for x in (Path(a.dir) / "detection_episodes.jsonl").read_text().splitlines() if x.strip()]
    names = list(recs[0]["detectors"])
    falls = sum(r["would_fall"] for r in recs)
    print(f"# Detection report: {recs[0]['suite']} ({len(recs)} episodes, {falls} would fall, "
          f"{sum(r['recoverable'] for r in recs)} recoverable; reference recovery {recs[0]['reference']})\n")
    print("95 % percentile-bootstrap intervals over episodes (1000 resamples).\n")
    print("\n".join(detector_table(recs, names, a.timely)))
    print("\n## Per family (at each row's threshold)\n")
    print("\n".join(family_table(recs, names)))
    if a.learned in names:
        others = [n for n in names if n.endswith(RULE_SEP + "tuned")]
        print(f"\n## {a.learned} against every tuned baseline, paired (the same episodes in every resample)\n")
        print("\n".join(paired_table(recs, a.learned, others, a.timely)))


if __name__ == "__main__":
    main()
