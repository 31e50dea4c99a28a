"""The saturation rule of a suite with a job (issue #22), applied to development-draw records:

    python scripts/saturation.py docs/job/dev/episodes.jsonl

A family is *saturated* when no two reference methods differ in score on any of its development
episodes (they then cannot separate methods there); the suite file lists such families under
``saturated:`` before any test draw is run, and the aggregate leaves them out (hexatip_gym.stats).
Reference methods: the no-intervention baseline, the paper's method and its extensions, and the oracle.
"""
from __future__ import annotations

import sys

from hexatip_gym import stats
from hexatip_gym.leaderboard import read_records

REFERENCE = ("none", "paper", "paper-posture", "paper-guard", "oracle-any")


def saturated(records: list[dict], reference=REFERENCE, tol: float = 1e-9) -> tuple[list[str], dict]:
    eps = stats.by_episode(records)
    refs = [p for p in reference if p in eps]
    keys = stats.common_keys(eps, refs)
    fams: dict[str, bool] = {}
    for k in keys:
        f = stats.family(eps[refs[0]][k])
        vals = [float(eps[p][k]["score"]) for p in refs]
        fams[f] = fams.get(f, True) and max(vals) - min(vals) <= tol
    return [f for f, same in fams.items() if same], fams


if __name__ == "__main__":
    sat, fams = saturated(read_records(sys.argv[1]))
    for f, same in fams.items():
        print(f"{f}: {'saturated' if same else 'separates methods'}")
    print("saturated:", sat)
