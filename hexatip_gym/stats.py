"""Aggregate scores as the field reports them: per family, and across families the mean and the
interquartile mean (IQM) with stratified-bootstrap 95 % intervals, and paired differences on the same
episodes — through ``rliable`` (Agarwal et al., "Deep RL at the edge of the statistical precipice",
NeurIPS 2021), not re-implemented here.

Families are rliable's *tasks* and a family's episodes its *runs*: the stratified bootstrap resamples
episodes within each family, so every resample keeps the suite's family mix.  A suite's ``saturated``
families (its file says by which rule, fixed on development draws) are reported per family but left out
of the aggregate.  Every interval is seeded, so the same records give the same table.

Beside the score, against ``none`` on the same episodes (issue #22): **rescue** — success on the episodes
``none`` loses; **needless** — episodes ``none`` saves on which the method commanded anything; **harm**
— episodes ``none`` saves that the method loses.
"""
from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

REPS = 2000          # bootstrap resamples (rliable's default is 50,000; 2,000 keep a table under a second)
SEED = 0


def _rliable():
    from rliable import library as rly
    from rliable import metrics
    return rly, metrics


def by_episode(records: list[dict]) -> dict[str, dict[tuple, dict]]:
    """{policy: {(suite, scenario): record}} over the records without an error."""
    out: dict[str, dict[tuple, dict]] = defaultdict(dict)
    for r in records:
        if not r.get("error"):
            out[r["policy"]][(r["suite"], r["scenario"])] = r
    return out


def family(rec: dict) -> str:
    return rec.get("family") or rec["suite"]


def score_matrix(recs: dict[tuple, dict], keys: list[tuple], fams: list[str], field: str = "score") -> np.ndarray:
    """(episodes per family, families) of ``field`` over ``keys`` (equal counts per family), as rliable
    takes them; unequal counts: the episodes as one task, (episodes, 1)."""
    cols = [[float(recs[k][field]) for k in keys if family(recs[k]) == f] for f in fams]
    if len({len(c) for c in cols}) == 1:
        return np.array(cols, dtype=float).T
    return np.array([x for c in cols for x in c], dtype=float)[:, None]


def _interval(mats: dict[str, np.ndarray], agg) -> tuple[dict, dict]:
    """rliable's stratified-bootstrap intervals, seeded.  With arch 7 (the last that rliable 1.2 admits)
    a ``random_state`` passed through rliable is not used — the resamples come from numpy's global
    generator, so the same records gave other intervals on each call — hence the global generator is
    seeded for the call and put back after it."""
    import warnings
    rly, _ = _rliable()
    saved = np.random.get_state()
    try:
        np.random.seed(SEED)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            return rly.get_interval_estimates(mats, agg, reps=REPS)
    finally:
        np.random.set_state(saved)


def aggregate(mats: dict[str, np.ndarray]) -> dict[str, dict]:
    """{name: {mean, mean_lo, mean_hi, iqm, iqm_lo, iqm_hi}} of score matrices (stratified bootstrap)."""
    _, metrics = _rliable()
    if not mats:
        return {}
    agg = lambda x: np.array([metrics.aggregate_mean(x), metrics.aggregate_iqm(x)])   # noqa: E731
    pe, ci = {}, {}
    for k, m in mats.items():         # each with its own seeded resamples: a method's interval does not
        p1, c1 = _interval({k: m}, agg)   # depend on which other methods share the records
        pe[k], ci[k] = p1[k], c1[k]
    return {k: {"mean": float(pe[k][0]), "mean_lo": float(ci[k][0, 0]), "mean_hi": float(ci[k][1, 0]),
                "iqm": float(pe[k][1]), "iqm_lo": float(ci[k][0, 1]), "iqm_hi": float(ci[k][1, 1])} for k in mats}


def common_keys(eps: dict, policies: list[str]) -> list[tuple]:
    """The episodes every one of ``policies`` has a record of, in the first one's order."""
    keys = list(eps[policies[0]])
    return [k for k in keys if all(k in eps[p] for p in policies)]


def job_summary(records: list[dict], ref: str = "none", saturated=()) -> list[dict]:
    """One row per policy: the score aggregated over the non-saturated families (mean, IQM, intervals),
    per-family means, and rescue / needless / harm against ``ref`` on the same episodes."""
    eps = by_episode(records)
    pols = [p for p in dict.fromkeys(r["policy"] for r in records) if eps.get(p)]
    rows, mats = [], {}
    for p in pols:
        keys = list(eps[p])
        fams_all = list(dict.fromkeys(family(eps[p][k]) for k in keys))
        fams = [f for f in fams_all if f not in saturated]
        agg_keys = [k for k in keys if family(eps[p][k]) in fams]
        row = {"policy": p, "episodes": len(keys), "families": len(fams_all), "saturated": [f for f in fams_all if f in saturated]}
        if agg_keys:
            mats[p] = score_matrix(eps[p], agg_keys, fams)
        for f in fams_all:
            vals = [float(eps[p][k]["score"]) for k in keys if family(eps[p][k]) == f]
            row[f"score_{f}"] = float(np.mean(vals))
        row["success_rate"] = float(np.mean([bool(eps[p][k]["success"]) for k in keys]))
        row["job_progress_mean"] = float(np.mean([float(eps[p][k]["job_progress"]) for k in keys]))
        row["n_commands_mean"] = float(np.mean([int(eps[p][k].get("n_commands") or 0) for k in keys]))
        t1 = [eps[p][k]["t_first_command"] for k in keys if eps[p][k].get("t_first_command") is not None]
        row["t_first_command_median"] = float(np.median(t1)) if t1 else math.nan
        row.update(versus(eps, p, ref))
        rows.append(row)
    ag = aggregate(mats)
    for row in rows:
        row.update({f"score_{k}": v for k, v in ag.get(row["policy"], {}).items()})
    return rows


def versus(eps: dict, p: str, ref: str) -> dict:
    """Rescue, needless and harm of ``p`` against ``ref`` on their common episodes (NaN without ``ref``)."""
    nan = {"rescue_rate": math.nan, "needless_rate": math.nan, "harm_rate": math.nan, "ref_lost": 0, "ref_saved": 0}
    if ref not in eps:
        return nan
    keys = [k for k in eps[p] if k in eps[ref]]
    lost = [k for k in keys if not eps[ref][k]["success"]]
    saved = [k for k in keys if eps[ref][k]["success"]]
    return {"rescue_rate": float(np.mean([bool(eps[p][k]["success"]) for k in lost])) if lost else math.nan,
            "needless_rate": float(np.mean([int(eps[p][k].get("n_commands") or 0) > 0 for k in saved])) if saved else math.nan,
            "harm_rate": float(np.mean([not eps[p][k]["success"] for k in saved])) if saved else math.nan,
            "ref_lost": len(lost), "ref_saved": len(saved)}


def paired(records: list[dict], a: str, b: str, saturated=()) -> dict:
    """Score of ``a`` − score of ``b`` on the same episodes (non-saturated families): the mean
    difference with its stratified-bootstrap 95 % interval, wins and losses."""
    eps = by_episode(records)
    keys = common_keys(eps, [a, b])
    keys = [k for k in keys if family(eps[a][k]) not in saturated]
    if not keys:
        return {"a": a, "b": b, "episodes": 0}
    fams = list(dict.fromkeys(family(eps[a][k]) for k in keys))
    diff = score_matrix(eps[a], keys, fams) - score_matrix(eps[b], keys, fams)
    _, metrics = _rliable()
    pe, ci = _interval({"d": diff}, lambda x: np.array([metrics.aggregate_mean(x)]))
    sa = [float(eps[a][k]["score"]) for k in keys]
    sb = [float(eps[b][k]["score"]) for k in keys]
    return {"a": a, "b": b, "episodes": len(keys), "diff": float(pe["d"][0]), "lo": float(ci["d"][0, 0]),
            "hi": float(ci["d"][1, 0]), "wins": sum(x > y + 1e-12 for x, y in zip(sa, sb)),
            "losses": sum(y > x + 1e-12 for x, y in zip(sa, sb))}
