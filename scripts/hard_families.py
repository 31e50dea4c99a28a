"""Per-family successes of a hard-suite run, and where the methods differ.

    python scripts/hard_families.py DIR/episodes.jsonl [MORE.jsonl ...]

Prints, per family, the successes of every policy in the records, and per episode class:
``trivial`` (``none`` succeeds), ``paper`` (the paper's method saves it), ``headroom`` (only a
better sequence saves it: the best of the records' policies, usually oracle-seq-first), ``hopeless``
(no policy in the records saves it), with the gap best − paper and the share lost by every policy.
"""
from __future__ import annotations

import collections
import json
import sys


def main(paths: list[str]) -> None:
    recs = [json.loads(line) for p in paths for line in open(p) if line.strip()]
    recs = [r for r in recs if not r.get("error")]
    pols = list(dict.fromkeys(r["policy"] for r in recs))
    by = collections.defaultdict(dict)
    for r in recs:
        by[r["scenario"]][r["policy"]] = r
    fams = collections.defaultdict(list)
    for sc in by:
        fams[sc.rsplit("-", 2)[-2]].append(sc)
    print("family (n): " + " / ".join(pols))
    total = collections.Counter()
    for fam, scs in fams.items():
        cnt = [sum(bool(by[s].get(p, {}).get("success")) for s in scs) for p in pols]
        cls = collections.Counter()
        for s in scs:
            d = by[s]
            any_ok = any(d[p]["success"] for p in d)
            if not any_ok:
                c = "hopeless"
            elif d.get("none", {}).get("success"):
                c = "trivial"
            elif d.get("paper", {}).get("success"):
                c = "paper"
            else:
                c = "headroom"
            cls[c] += 1
        total.update(cls)
        print(f"  {fam} ({len(scs)}): " + " / ".join(map(str, cnt)) + "   classes: " + dict(cls).__repr__())
    n = sum(total.values())
    print(f"all ({n}): classes {dict(total)}; best-of-records − paper = {total['headroom'] / n:.3f}, "
          f"lost by every policy {total['hopeless'] / n:.3f}")


if __name__ == "__main__":
    main(sys.argv[1:])
