"""Label counts of a detection run per family: episodes, falls, recoverable falls, six-leg falls.

    python scripts/detection_counts.py DIR/detection_episodes.jsonl [...]
"""
from __future__ import annotations

import collections
import json
import sys


def family(scenario: str) -> str:
    """``detect-v2-dev-tipping-007`` → ``tipping``; a suite without families → its label."""
    return scenario.rsplit("-", 1)[0].split("-")[-1]


def counts(recs: list[dict]) -> dict:
    wf = [r for r in recs if r["would_fall"]]
    six = [r for r in wf if r["stance"] == "all"]
    return {"episodes": len(recs), "falls": len(wf), "recoverable": sum(r["recoverable"] for r in wf),
            "six_leg_episodes": sum(r["stance"] == "all" for r in recs), "six_leg_falls": len(six),
            "six_leg_recoverable": sum(r["recoverable"] for r in six), "rollouts": sum(r["rollouts"] for r in recs)}


def main(paths: list[str]) -> None:
    for path in paths:
        recs = [json.loads(x) for x in open(path) if x.strip()]
        groups = collections.defaultdict(list)
        for r in recs:
            groups[family(r["scenario"])].append(r)
        for name, rs in [*groups.items(), ("all", recs)]:
            c = counts(rs)
            print(f"{path} {name}: " + ", ".join(f"{k} {v}" for k, v in c.items())
                  + f", recoverable per episode {c['recoverable'] / max(1, c['episodes']):.3f}")


if __name__ == "__main__":
    main(sys.argv[1:])
