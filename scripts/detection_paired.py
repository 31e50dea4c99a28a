"""Paired bootstrap differences of one detector against others on the same episodes (issue #25).

    python scripts/detection_paired.py DIR/detection_episodes.jsonl learned [fasm|tuned,tilt|tuned,...]

Without a list: against every ``<name>|tuned`` entry of the records (each built-in at its tuned threshold).
"""
from __future__ import annotations

import json
import sys

from hexatip_gym.detection import paired_differences


def main(argv: list[str]) -> None:
    path, det = argv[0], argv[1]
    recs = [json.loads(x) for x in open(path) if x.strip()]
    others = argv[2].split(",") if len(argv) > 2 else [k for k in recs[0]["detectors"] if k.endswith("|tuned")]
    print("| against | FAR diff [95 % CI] | timely diff | AUC diff | median lead diff s |")
    print("|---|---|---|---|---|")
    for o in others:
        d = paired_differences(recs, det, o)
        cells = [f"{v:+.3f} [{lo:+.3f}, {hi:+.3f}]" for v, lo, hi in
                 (d[k] for k in ("far", "timely_rate", "auc", "lead_time_median_s"))]
        print(f"| {det} − {o} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
