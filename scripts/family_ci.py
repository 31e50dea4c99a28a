"""Success per family and policy with evaluate.py's seeded 95 % bootstrap interval, as CSV.

    python scripts/family_ci.py DIR/episodes.jsonl [MORE.jsonl ...] > families.csv

A family is the part of a scenario name before its index (``<suite>-<family>-<i>``), as in
scripts/hard_families.py; records with an ``error`` are left out.
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from evaluate import bootstrap_ci  # noqa: E402


def main(paths: list[str]) -> None:
    recs = [json.loads(line) for p in paths for line in open(p) if line.strip()]
    groups: dict[tuple[str, str], list[bool]] = {}
    for r in recs:
        if not r.get("error"):
            groups.setdefault((r["scenario"].rsplit("-", 2)[-2], r["policy"]), []).append(bool(r["success"]))
    out = csv.writer(sys.stdout)
    out.writerow(["family", "policy", "episodes", "successes", "success", "ci95_lo", "ci95_hi"])
    for (fam, pol), s in groups.items():
        lo, hi = bootstrap_ci(s)
        out.writerow([fam, pol, len(s), sum(s), f"{sum(s) / len(s):.3f}", f"{lo:.3f}", f"{hi:.3f}"])


if __name__ == "__main__":
    main(sys.argv[1:])
