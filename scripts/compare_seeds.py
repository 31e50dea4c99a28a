"""PPO seeds vs the paper baseline and the oracle on the same seeded random-suite episodes.

    python scripts/compare_seeds.py results/ppo-random/episodes.jsonl [results/oracle-random/episodes.jsonl]

The first file holds the evaluate.py records of none, paper and the ppo:... policies; the optional
second one supplies the oracle's records (the oracle costs 54 rollouts per triggered episode, so it is
reused from the baseline comparison; the script first checks that the paper baseline's records are
identical in both files, i.e. the episodes are the same).  Prints success, post-recovery margin and
the regret to the oracle (per seed, and mean ± standard deviation over seeds).
"""
from __future__ import annotations

import json
import sys

import numpy as np

TIMING = {"wall_s", "qp_time_mean_us", "rollouts"}
GROUP = "ppo:models/"          # the seeds aggregated as mean ± std (other ppo:... rows, e.g. controls, are listed only)


def load(path):
    return [json.loads(line) for line in open(path)]


def by_policy(recs):
    out = {}
    for r in recs:
        out.setdefault(r["policy"], {})[(r["scenario"], r["seed"])] = r
    return out


def main(argv):
    recs = by_policy(load(argv[0]))
    if len(argv) > 1:
        ref = by_policy(load(argv[1]))
        strip = lambda r: {k: v for k, v in r.items() if k not in TIMING}  # noqa: E731
        same = all(strip(recs["paper"][k]) == strip(ref["paper"][k]) for k in recs["paper"])
        print(f"paper records identical in both files: {same}")
        if not same:
            sys.exit("the two evaluations are not the same episodes: rerun the oracle")
        recs["oracle"] = ref["oracle"]
    if "oracle" not in recs:
        print("(no oracle records: regret column empty)")
    keys = sorted(recs["paper"])
    ppo = [p for p in recs if p.startswith("ppo:")]
    rows = []
    for pol in ["none", "paper", "oracle", *ppo]:
        if pol not in recs:
            continue
        rs = [recs[pol][k] for k in keys]
        post = [r["post_recovery_margin_mean"] for r in rs if r["post_recovery_margin_mean"] is not None]
        pmin = [r["post_recovery_margin_min"] for r in rs if r["post_recovery_margin_min"] is not None]
        reg = []
        if "oracle" in recs and pol != "oracle":
            for k in keys:
                a, o = recs[pol][k]["post_recovery_margin_mean"], recs["oracle"][k]["post_recovery_margin_mean"]
                if a is not None and o is not None:
                    reg.append(o - a)
        rows.append((pol, np.mean([r["success"] for r in rs]), sum(r["success"] for r in rs), len(rs),
                     np.mean(post) if post else float("nan"), np.mean(pmin) if pmin else float("nan"),
                     np.mean(reg) if reg else float("nan"), len(reg)))
    print(f"{'policy':<28}{'success':>12}{'post mean°':>12}{'post min°':>11}{'regret°':>10}{'n':>5}")
    for pol, s, ns, n, pm, pn, rg, nr in rows:
        print(f"{pol:<28}{s:>7.3f} {ns:>2}/{n:<2}{pm:>12.2f}{pn:>11.2f}{rg:>10.2f}{nr:>5}")
    pr = [r for r in rows if r[0].startswith(GROUP)]
    if pr:
        col = lambda i: np.array([r[i] for r in pr])  # noqa: E731
        print(f"{GROUP + '* (' + str(len(pr)) + ')':<28}{col(1).mean():>7.3f} ± {col(1).std():.3f}"
              f"{col(4).mean():>9.2f} ± {col(4).std():.2f}{col(5).mean():>8.2f} ± {col(5).std():.2f}"
              f"{col(6).mean():>7.2f} ± {col(6).std():.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
