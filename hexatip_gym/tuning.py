"""One threshold rule for every detector (issue #25), and the tuned thresholds of the built-in detectors.

**The rule** (:func:`timely_threshold`): the highest threshold whose timely rate over the recoverable
falls of a *training* draw is ≥ ``target``.  A recoverable fall is timely at θ when its max score up to
``t_last`` reaches θ (as :mod:`hexatip_gym.detection` scores it), so the threshold is one of those
pre-deadline maxima: the k-th largest, k = ⌈target · n⌉.  The learned detector's training applies it to
its out-of-fold scores (:func:`hexatip_gym.detectors.train_learned.calibrate`); :func:`tune_records`
applies it to the built-in detectors' labelled rollouts of ``detect-train`` (``python -m
hexatip_gym.tuning``), which writes ``configs/detectors/tuned.yaml``.  ``target: fasm`` = the paper's
``fasm`` detector's timely rate at its default threshold on the same episodes (the learned detector's
``min_timely: fasm``).

Only training draws are tuned on: a suite whose name does not end in ``-train`` is refused.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import yaml

from hexatip_gym.detection import TRAINING_KEYS, TUNABLE, auc_mann_whitney, validate_tuned
from hexatip_gym.params import CONFIG_DIR
from hexatip_gym._yaml import safe_load

TUNED_CONFIG = CONFIG_DIR / "detectors" / "tuned.yaml"
RULE = "highest threshold whose timely rate over the training draw's recoverable falls is >= target"


def timely_threshold(pre_max, target: float) -> float:
    """The highest θ with ``mean(pre_max >= θ) >= target`` (θ is one of ``pre_max``); −inf when empty.

    ``pre_max``: per recoverable fall, the max score up to its ``t_last`` (−inf: never scored before it)."""
    if not 0.0 <= float(target) <= 1.0:
        raise ValueError(f"target must be a rate in [0, 1], got {target!r}")
    ps = np.sort(np.asarray(pre_max, float))[::-1]
    if not ps.size:
        return -math.inf
    k = int(math.ceil(float(target) * ps.size - 1e-9))
    return float(ps[max(k, 1) - 1])


def rates_at(pre_max, safe_max, threshold: float) -> dict:
    """FAR (safe episodes whose max score reaches θ) and timely rate (recoverable falls' pre-deadline max)."""
    pre, safe = np.asarray(pre_max, float), np.asarray(safe_max, float)
    return {"far": float((safe >= threshold).mean()) if safe.size else math.nan,
            "timely": float((pre >= threshold).mean()) if pre.size else math.nan}


def record_maxima(records: list[dict], det: str) -> tuple[np.ndarray, np.ndarray]:
    """(pre-deadline maxima of the recoverable falls, maxima of the safe episodes) of one detector from
    :func:`hexatip_gym.detection.run_episode` records."""
    pre = [-math.inf if r["detectors"][det]["max_score_pre_deadline"] is None
           else r["detectors"][det]["max_score_pre_deadline"] for r in records if r["would_fall"] and r["recoverable"]]
    safe = [r["detectors"][det]["max_score"] for r in records if not r["would_fall"]]
    return np.asarray(pre, float), np.asarray(safe, float)


def resolve_target(target, records: list[dict]) -> float:
    """A number, or ``fasm``: the fasm detector's timely rate at its default threshold on ``records``."""
    if isinstance(target, str) and target == "fasm":
        pre, safe = record_maxima(records, "fasm")
        return rates_at(pre, safe, records[0]["detectors"]["fasm"]["threshold"])["timely"]
    return float(target)


def tune_records(records: list[dict], detectors=TUNABLE, target="fasm") -> dict:
    """{detector: {threshold, far, timely, auc, ...}}: the rule on each detector's training records."""
    tgt = resolve_target(target, records)
    out = {}
    for det in detectors:
        pre, safe = record_maxima(records, det)
        if not pre.size:
            raise ValueError(f"{det}: no recoverable fall in the training records: nothing to tune on")
        th = timely_threshold(pre, tgt)
        if not math.isfinite(th):
            raise ValueError(f"{det}: the rule gives a non-finite threshold ({th}): a recoverable fall never scored")
        d0 = float(records[0]["detectors"][det]["threshold"])
        at, at0 = rates_at(pre, safe, th), rates_at(pre, safe, d0)
        out[det] = {"threshold": th, "far": at["far"], "timely": at["timely"], "auc": auc_mann_whitney(pre, safe),
                    "target": tgt, "episodes": len(records), "safe": int(safe.size), "recoverable": int(pre.size),
                    "default_threshold": d0, "default_far": at0["far"], "default_timely": at0["timely"]}
    return out


def write_tuned(tuned: dict, path: Path | str, draws: list[str], target, command: str) -> None:
    """``tuned.yaml``: per detector ``threshold: {value, source}`` and its ``training`` operating point."""
    lines = ["# Tuned thresholds of the built-in detectors (hexatip_gym.tuning; issue #25): ONE rule for every detector,",
             f"# the learned detector's: {RULE}.",
             f"# Written by: {command}",
             "# Training draws only (never detect nor a test --seed draw).  `training`: the operating point on those episodes."]
    body = {}
    for det, t in tuned.items():
        src = (f"tuned: {RULE} (target {t['target']:g}" + (" = fasm's default timely rate" if target == "fasm" else "")
               + f") on {', '.join(draws)}: {t['recoverable']} recoverable falls, {t['safe']} safe episodes")
        body[det] = {"threshold": {"value": round(float(t["threshold"]), 6), "source": src},
                     "training": {k: (round(float(t[k]), 6) if isinstance(t[k], float) else t[k]) for k in TRAINING_KEYS}}
    Path(path).write_text("\n".join(lines) + "\n" + yaml.safe_dump(body, sort_keys=False, allow_unicode=True, width=200))


def load_tuned(path: Path | str | None = None) -> dict:
    """{detector: threshold} from a tuned file (``yaml.safe_load``), validated
    (:func:`hexatip_gym.detection.validate_tuned`): ValueError naming the file and key otherwise."""
    p = Path(path or TUNED_CONFIG)
    return validate_tuned(safe_load(p.read_text()), p)


def _records(suite, seeds, episodes, workers, records_paths) -> tuple[list[dict], list[str]]:
    """Labelled training records: read from ``records_paths`` (detection_episodes.jsonl) or run."""
    from hexatip_gym.detection import run_detection
    from hexatip_gym.scenarios import suite_label
    recs, draws = [], []
    if records_paths:
        for path in records_paths:
            recs += [json.loads(x) for x in Path(path).read_text().splitlines() if x.strip()]
    else:
        for s in seeds:
            out = Path("results") / "tuning" / (suite_label(suite) + ("" if s is None else f"@{s}"))
            run_detection(suite, list(TUNABLE), workers, out, seed=s, episodes=episodes, n_boot=1)
            recs += [json.loads(x) for x in (out / "detection_episodes.jsonl").read_text().splitlines()]
    for label in dict.fromkeys(r["suite"] for r in recs):
        if not label.split("@")[0].endswith("-train"):
            raise ValueError(f"records of {label!r}: tuning runs on training draws (a '-train' suite) only")
        draws.append(f"{label} ({sum(r['suite'] == label for r in recs)} episodes)")
    return recs, draws


def main(argv=None) -> None:
    import argparse
    import sys
    p = argparse.ArgumentParser(description="tune every built-in detector's threshold by the learned detector's rule")
    p.add_argument("--suite", default="detect-train")
    p.add_argument("--seeds", default="", help="comma-separated --seed re-draws of the suite (empty: its own seed)")
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--records", default=None, help="comma-separated detection_episodes.jsonl of training draws")
    p.add_argument("--target", default="fasm", help="timely rate to keep, or 'fasm' (its default timely rate)")
    p.add_argument("--out", default=str(TUNED_CONFIG))
    a = p.parse_args(argv)
    if not a.suite.endswith("-train"):
        p.error(f"--suite {a.suite}: tuning runs on training draws (a '-train' suite) only")
    seeds = [None] if not a.seeds else [None if s == "own" else int(s) for s in a.seeds.split(",")]
    recs, draws = _records(a.suite, seeds, a.episodes, a.workers, a.records.split(",") if a.records else None)
    target = a.target if a.target == "fasm" else float(a.target)
    tuned = tune_records(recs, TUNABLE, target)
    write_tuned(tuned, a.out, draws, target, "python -m hexatip_gym.tuning " + " ".join(sys.argv[1:] if argv is None else argv))
    load_tuned(a.out)                           # what was written must load
    for det, t in tuned.items():
        print(f"{det}: threshold {t['threshold']:.4g} (default {t['default_threshold']:g}): training FAR {t['far']:.3f} "
              f"timely {t['timely']:.3f} (default {t['default_far']:.3f} / {t['default_timely']:.3f}), AUC {t['auc']:.3f}")


if __name__ == "__main__":
    main()
