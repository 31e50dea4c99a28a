"""Evaluate policies on scenario suites of HexapodTip-v0 (or HexapodWalk-v0) and print one table of scores.

    python evaluate.py                     # default: none,random,table-nearest,paper,oracle on paper6
    python evaluate.py --policy none,paper --suite random --seed 7 --workers 2 --out results/r7 --plots results/r7/plots

Walking suites (``env: walk`` in their YAML: walk-flat, cliff, cliff-paper) run on HexapodWalk-v0.
Every episode is seeded from (suite, scenario index), so results do not depend on ``--workers``;
``--seed N`` re-draws a randomized suite from another base seed (held-out draws).  A suite's
``env_kwargs:`` (e.g. the hard suite's ``max_recoveries: 3``) are passed to the env of its episodes.

``--out DIR`` appends one JSON record per episode to DIR/episodes.jsonl as episodes finish (so an
interrupted run keeps what it finished; ``--resume`` continues it), then rewrites it in suite order and
writes DIR/summary.csv.  An existing DIR/episodes.jsonl is refused unless ``--resume`` or
``--overwrite`` is given.  One run at a time writes into DIR (a lock, DIR/.lock; a second run exits 2);
DIR/run_settings.json records what the records depend on (suites, seed, policies, episodes,
counterfactual, env kwargs, numerics, a digest of the scenarios) and ``--resume`` with other settings is refused (exit 2), so a
resumed run never mixes in, rewrites or drops the finished records.  An episode that raises is recorded with its ``error`` and the run goes on
(exit status 1); a worker that dies is replaced and its episodes are re-run once, then recorded as
errors.  ``--plots DIR`` draws per-episode figures like the paper's Fig. 6.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import re
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np

from hexatip_gym.params import NUMERICS_VERSION, resolve_model_path
from hexatip_gym.scenarios import available_suites, family_of, load_suite_file, suite_label, suite_scenarios, suite_seed

SUMMARY_COLS = ["suite", "policy", "episodes", "errors", "score_mean", "score_mean_lo", "score_mean_hi", "score_iqm",
                "score_iqm_lo", "score_iqm_hi", "job_progress_mean", "n_commands_mean", "t_first_command_median",
                "rescue_rate", "needless_rate", "harm_rate", "success_rate", "success_ci95_lo", "success_ci95_hi",
                "fallen_rate", "slid_rate", "would_fall_rate", "recovered_rate", "false_alarm_rate", "latency_median_s", "latency_p95_s",
                "lead_time_median_s", "post_margin_mean_deg", "post_margin_min_deg", "adjust_time_mean_s",
                "peak_foot_force_kN", "qp_failures", "cone_drops", "qp_time_us", "max_slip_m", "counterfactual"]
# the terminal table (fits 120 columns); summary.csv has every column
TABLE_COLS = [("policy", "policy"), ("episodes", "eps"), ("errors", "err"), ("score", "score [95% CI]"),
              ("rescue_rate", "rescue"), ("needless_rate", "needless"), ("harm_rate", "harm"),
              ("success", "success [95% CI]"), ("would_fall_rate", "would_fall"), ("recovered_rate", "recovered"),
              ("false_alarm_rate", "false_alarm"), ("lead_time_median_s", "lead_s")]
TIMING_FIELDS = ("wall_s", "qp_time_mean_us")
MAX_ATTEMPTS = 2          # a job whose worker died is re-run once, then recorded as an error


# ============================================================================== one episode (in a worker)
def run_episode(job: dict) -> tuple[dict, dict | None]:
    """One episode → (record, trace).  Never raises: an exception becomes the record's ``error``."""
    try:
        return _episode(job)
    except Exception as e:                       # noqa: BLE001 — recorded, the run goes on
        rec = {"policy": job["policy"], "suite": job["label"], "scenario": job["scenario"].name,
               "seed": job["seed"], "error": f"{type(e).__name__}: {e}"}
        return rec, None


def _episode(job: dict) -> tuple[dict, dict | None]:
    import gymnasium as gym

    import hexatip_gym  # noqa: F401  (registers the envs)
    from hexatip_gym.baselines import make_policy

    scenario, seed = job["scenario"], job["seed"]
    env = gym.make(scenario.env_id, scenario=scenario, **job["env_kwargs"])   # the scenario type picks the env
    obs, info = env.reset(seed=seed)
    policy = make_policy(job["policy"], env)
    policy.reset(seed)
    trace = {k: [] for k in ("t", "margin_true", "margin_est", "axis", "fz", "tilt", "stance")} if job["trace"] else None
    t0 = time.perf_counter()
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
        if trace is not None:
            trace["t"].append(info["time"])
            trace["margin_true"].append(info["fasm_true_deg"])
            trace["margin_est"].append(info["fasm_est_deg"])
            ax = info["tipping_axis"]
            trace["axis"].append(f"a{min(ax)}{max(ax)}" if ax else "none")
            trace["fz"].append(np.asarray(info["foot_forces"])[:, 2].tolist())
            trace["tilt"].append(info["platform_tilt_deg"])
            trace["stance"].append(info["stance_legs"])
        if terminated or truncated:
            break
    wall = time.perf_counter() - t0
    env.close()
    rec = {"policy": job["policy"], "rollouts": getattr(policy, "rollouts", 0), "suite": job["label"],
           "scenario": scenario.name, "family": job.get("family") or family_of(scenario.name), "seed": seed, "stance_legs": list(scenario.stance_legs), **info["scores"],
           "steps": steps, "wall_s": wall, "counterfactual": job["env_kwargs"]["counterfactual"],
           "numerics": NUMERICS_VERSION, "error": None}
    if isinstance(getattr(policy, "log", None), list):      # a policy's own decision record (ppo v2)
        rec["policy_log"] = [{k: v for k, v in e.items() if k != "candidates"} for e in policy.log]
    return rec, trace


def job_key(rec_or_job: dict) -> tuple:
    return (rec_or_job["policy"], rec_or_job.get("suite", rec_or_job.get("label")), rec_or_job["seed"])


# ============================================================================== summary
def _clean(vals):
    return [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]


def _q(vals, q):
    vals = _clean(vals)
    return float(np.quantile(vals, q)) if vals else float("nan")


def _mean(vals):
    vals = _clean(vals)
    return float(np.mean(vals)) if vals else float("nan")


def bootstrap_ci(vals, n: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean (seeded: the same records give the same interval)."""
    x = np.asarray(_clean(vals), dtype=float)
    if len(x) == 0:
        return float("nan"), float("nan")
    means = x[np.random.default_rng(seed).integers(0, len(x), (n, len(x)))].mean(axis=1)
    a = (1 - level) / 2
    return float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


def summarize(records: list[dict], saturated: dict | None = None) -> list[dict]:
    """One row per (suite, policy): the job score (hexatip_gym.stats: mean and IQM over the suite's
    non-saturated families with stratified-bootstrap intervals; rescue / needless / harm against ``none``
    where it ran on the same episodes) beside the success and the recovery track's older columns."""
    from hexatip_gym.stats import job_summary
    job = {}
    for suite in dict.fromkeys(r["suite"] for r in records):
        rs = [r for r in records if r["suite"] == suite and not r.get("error") and "score" in r]
        for row in job_summary(rs, saturated=(saturated or {}).get(suite, ())):
            job[(suite, row["policy"])] = row
    rows = []
    for suite, pol in dict.fromkeys((r["suite"], r["policy"]) for r in records):
        allr = [r for r in records if r["policy"] == pol and r["suite"] == suite]
        rs = [r for r in allr if not r.get("error")]
        trig = [r for r in rs if r["triggered"]]
        succ = [float(r["success"]) for r in rs]
        lo, hi = bootstrap_ci(succ)
        j = job.get((suite, pol), {})
        rows.append({
            "suite": suite, "policy": pol, "episodes": len(allr), "errors": len(allr) - len(rs),
            **{c: j.get(c, float("nan")) for c in ("score_mean", "score_mean_lo", "score_mean_hi", "score_iqm",
                                                  "score_iqm_lo", "score_iqm_hi", "job_progress_mean", "n_commands_mean",
                                                  "t_first_command_median", "rescue_rate", "needless_rate", "harm_rate")},
            "success_rate": _mean(succ), "success_ci95_lo": lo, "success_ci95_hi": hi,
            "fallen_rate": _mean([float(r["fallen"]) for r in rs]),
            "slid_rate": _mean([float(r.get("slid", False)) for r in rs]),
            "would_fall_rate": _mean([float(r["would_fall"]) for r in rs]),
            "recovered_rate": _mean([float(r["recovered"]) for r in trig]) if trig else float("nan"),
            "false_alarm_rate": _mean([float(r["false_alarm"]) for r in trig]) if trig else float("nan"),
            "latency_median_s": _q([r["detect_latency"] for r in rs], 0.5),
            "latency_p95_s": _q([r["detect_latency"] for r in rs], 0.95),
            "lead_time_median_s": _q([r["lead_time"] for r in rs], 0.5),
            "post_margin_mean_deg": _mean([r["post_recovery_margin_mean"] for r in rs]),
            "post_margin_min_deg": _q([r["post_recovery_margin_min"] for r in rs], 0.0),
            "adjust_time_mean_s": _mean([r["adjust_time"] for r in rs]),
            "peak_foot_force_kN": _q([r["peak_foot_force"] / 1e3 for r in rs], 1.0),
            "qp_failures": int(sum(r["qp_failures"] for r in rs)),
            "cone_drops": int(sum(r["cone_drops"] for r in rs)),
            "qp_time_us": _mean([r["qp_time_mean_us"] for r in rs]),
            "max_slip_m": _q([r["max_foot_slip"] for r in rs], 1.0),
            "counterfactual": all(r.get("counterfactual", True) for r in rs),
        })
    return rows


def _fmt(v) -> str:
    if isinstance(v, float):
        return "—" if math.isnan(v) else f"{v:.3g}"
    return str(v)


def format_table(rows: list[dict], fmt: str = "text") -> str:
    """The result table: ``text`` (≤ 120 columns), ``markdown`` or ``csv`` (every summary column)."""
    if fmt == "csv":
        lines = [",".join(SUMMARY_COLS)] + [",".join(_fmt(r[c]) for c in SUMMARY_COLS) for r in rows]
        return "\n".join(lines)
    cells = []
    for r in rows:
        ci = "" if math.isnan(r["success_ci95_lo"]) else f" [{r['success_ci95_lo']:.2f}, {r['success_ci95_hi']:.2f}]"
        sci = "" if math.isnan(r["score_mean_lo"]) else f" [{r['score_mean_lo']:.2f}, {r['score_mean_hi']:.2f}]"
        cells.append([_fmt(r["success_rate"]) + ci if k == "success" else _fmt(r["score_mean"]) + sci if k == "score"
                      else _fmt(r[k]) for k, _ in TABLE_COLS])
    heads = [h for _, h in TABLE_COLS]
    out = []
    if not all(r["counterfactual"] for r in rows):
        out.append("(--no-counterfactual: would_fall, false_alarm, latency and lead time come from the episode "
                   "itself, not from exact no-intervention rollouts)")
    if fmt == "markdown":
        out += ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
        out += ["| " + " | ".join(c) + " |" for c in cells]
        return "\n".join(out)
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    line = " ".join(h.rjust(w) for h, w in zip(heads, widths))
    out += [line, "-" * len(line)] + [" ".join(v.rjust(w) for v, w in zip(c, widths)) for c in cells]
    return "\n".join(out)


# ============================================================================== leg confusion (ppo:PATH vs paper)
def leg_confusion(records: list[dict], policy: str, ref: str = "paper") -> dict:
    """Which leg ``policy`` chose where ``ref`` (the paper's Table II) chose which, on the same episodes.

    Returns {"counts": {(ref_leg, leg): n}, "success": {(ref_leg, leg): n_success}, "same_leg_foothold_dist_m":
    [...], "episodes": n} over the episodes where both made a decision."""
    by = {(r["scenario"], r["seed"]): r for r in records if r["policy"] == ref and not r.get("error")}
    counts, succ, dist = {}, {}, []
    for r in records:
        if r["policy"] != policy or r.get("error") or r["chosen_leg"] is None:
            continue
        q = by.get((r["scenario"], r["seed"]))
        if q is None or q["chosen_leg"] is None:
            continue
        key = (q["chosen_leg"], r["chosen_leg"])
        counts[key] = counts.get(key, 0) + 1
        succ[key] = succ.get(key, 0) + int(bool(r["success"]))
        if key[0] == key[1] and r["target_foothold_body"] and q["target_foothold_body"]:
            dist.append(float(np.linalg.norm(np.subtract(r["target_foothold_body"], q["target_foothold_body"]))))
    return {"counts": counts, "success": succ, "same_leg_foothold_dist_m": dist, "episodes": sum(counts.values())}


def format_confusion(conf: dict, policy: str, ref: str = "paper") -> str:
    legs = sorted({k for pair in conf["counts"] for k in pair})
    head = f"{ref} leg \\ {policy} leg".ljust(24) + "".join(f"{leg:>10d}" for leg in legs)
    lines = [f"Adjustment leg: {policy} vs {ref} (Table II) on {conf['episodes']} shared decisions; "
             "cell = episodes (successes)", head]
    for a in legs:
        cells = []
        for b in legs:
            n = conf["counts"].get((a, b), 0)
            cells.append(f"{n} ({conf['success'].get((a, b), 0)})" if n else "·")
        lines.append(f"{a:<24d}" + "".join(f"{c:>10s}" for c in cells))
    same = sum(n for (a, b), n in conf["counts"].items() if a == b)
    d = conf["same_leg_foothold_dist_m"]
    lines.append(f"same leg in {same}/{conf['episodes']}" +
                 (f"; foothold distance on those: median {np.median(d):.2f} m, max {np.max(d):.2f} m" if d else ""))
    return "\n".join(lines)


# ============================================================================== plots
def plot_file_name(rec: dict) -> str:
    """A file name for an episode's figure (a ppo:PATH policy name holds '/' and ':')."""
    return re.sub(r"[^\w.-]+", "_", f"{rec['policy']}_{rec['scenario']}") + ".png"


def plot_episode(rec: dict, trace: dict, path: Path, xi_f: float = 20.0) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(trace["t"])
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True, gridspec_kw={"height_ratios": [3, 1, 2, 1.2]})
    # the truth wide and light underneath, so the estimate stays visible where they coincide
    ax[0].plot(t, trace["margin_true"], color="tab:blue", lw=3.0, alpha=0.45, label="FASM true", zorder=1)
    ax[0].plot(t, trace["margin_est"], "--", color="tab:orange", lw=1.2, label="FASM estimated", zorder=2)
    ax[0].axhline(xi_f, color="r", lw=0.8, label="ξ_f")
    ax[0].axhline(0, color="k", lw=0.5)
    ax[0].set_ylabel("margin [deg]")
    ax[0].set_ylim(-20, 60)
    labels = sorted(set(trace["axis"]))
    ax[1].step(t, [labels.index(a) for a in trace["axis"]], where="post")
    ax[1].set_yticks(range(len(labels)), labels)
    ax[1].set_ylabel("tipping edge")
    fz = np.array(trace["fz"]) / 1e3
    for i in range(6):
        ax[2].plot(t, fz[:, i], label=f"leg {i + 1}")
    ax[2].set_ylabel("foot z force [kN]")
    ax[3].plot(t, trace["tilt"], color="k", lw=1.0)
    ax[3].set_ylabel("platform tilt [deg]")
    ax[3].set_xlabel("time [s]")
    for key, color, label in (("t_detect", "m", "trigger"), ("t_touchdown", "g", "touchdown")):
        if rec.get(key) is not None:
            for i, a in enumerate(ax):
                a.axvline(rec[key], color=color, ls=":", lw=1.2, label=label if i == 0 else None)
    ax[0].legend(loc="lower left", fontsize=8)
    ax[2].legend(loc="upper left", fontsize=7, ncol=3)
    fig.suptitle(f"{rec['policy']} · {rec['scenario']} · leg {rec['chosen_leg']} · "
                 f"{'success' if rec['success'] else 'FELL'}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# ============================================================================== running the jobs
def run_jobs(jobs: list[dict], workers: int, on_result) -> None:
    """Run every job, calling ``on_result(record, trace)`` as each finishes (in completion order).

    With ``workers > 1`` the jobs run in spawned processes; a worker that dies (killed, out of memory)
    breaks the pool: it is replaced and the jobs that were in flight are re-run, at most
    ``MAX_ATTEMPTS`` times each, then recorded as errors."""
    if workers <= 1:
        for job in jobs:
            on_result(*run_episode(job))
        return
    import multiprocessing as mp

    from hexatip_gym.kernel import warm
    warm.compile_before_workers()                  # a cold cache: compiled once here, loaded by each worker
    attempts = {id(j): 0 for j in jobs}
    pending = list(jobs)
    while pending:
        ex = ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=mp.get_context("spawn"))
        futs = {}
        try:
            futs = {ex.submit(run_episode, j): j for j in pending}
            pending = []
            not_done = set(futs)
            while not_done:
                done, not_done = wait(not_done, return_when=FIRST_COMPLETED)
                for f in done:
                    job = futs[f]
                    try:
                        on_result(*f.result())
                    except BrokenProcessPool:
                        attempts[id(job)] += 1
                        if attempts[id(job)] >= MAX_ATTEMPTS:
                            on_result({"policy": job["policy"], "suite": job["label"], "scenario": job["scenario"].name,
                                       "seed": job["seed"], "error": "worker process died (killed or crashed) twice"}, None)
                        else:
                            pending.append(job)
        finally:
            ex.shutdown(wait=True, cancel_futures=True)


def run_jobs_ray(jobs: list[dict], workers: int, on_result, address: str | None = None) -> None:
    """The same jobs as Ray tasks (``--backend ray``): a local Ray starts by itself when ``address`` is
    None; with an address (``ray://host:10001`` or ``auto``) they spread over a cluster.  Ray re-runs a
    task whose worker died (``max_retries``); results stream back as they finish."""
    try:
        import ray
    except ImportError as e:
        raise SystemExit("--backend ray needs the dist extra: pip install -e '.[dist]'") from e
    if address is None:                            # a local Ray: its workers load what this compiles
        from hexatip_gym.kernel import warm
        warm.compile_before_workers()
    started = not ray.is_initialized()
    if started:
        kw = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
        ray.init(log_to_driver=False, **kw)
    try:
        task = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1, retry_exceptions=False)(run_episode)
        refs = {task.remote(j): j for j in jobs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                job = refs[ref]
                try:
                    on_result(*ray.get(ref))
                except ray.exceptions.RayError as e:      # retries used up (a worker died twice)
                    on_result({"policy": job["policy"], "suite": job["label"], "scenario": job["scenario"].name,
                               "seed": job["seed"], "error": f"ray: {type(e).__name__}: {e}"[:500]}, None)
    finally:
        if started:
            ray.shutdown()


# ============================================================================== output directory
SETTINGS_FILE = "run_settings.json"      # beside episodes.jsonl: what the records were made with (--resume checks it)
LOCK_FILE = ".lock"                      # held (flock) by the one run writing into the directory


def _refuse(msg: str):
    """One line on stderr and exit status 2 (a usage error, like argparse's): nothing was run or changed."""
    print(f"error: {msg}", file=sys.stderr)
    raise SystemExit(2)


@contextlib.contextmanager
def hold_out(out: Path | None):
    """Hold an exclusive lock on ``out`` for the whole run: a second run into the same directory would
    interleave its records with this one's and its final rewrite would drop them, so it is refused.
    The lock file stays (removing it would let a third run lock a different inode); the kernel releases
    the lock when this process ends, however it ends."""
    if out is None:
        yield
        return
    import fcntl
    if out.exists() and not out.is_dir():
        _refuse(f"--out {out} is a file, not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:
        _refuse(f"--out {out}: cannot write there ({e.strerror or e})")
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            _refuse(f"--out {out} is in use by another evaluate run (pid {holder}); wait for it or use another --out")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)                        # releases the lock


def run_settings(args, jobs: list[dict]) -> dict:
    """What a run's records depend on (not --workers / --backend: the records do not), as JSON values.
    ``scenarios`` is a digest of every job's (suite, scenario, seed): a suite file edited between a run
    and its --resume gives the same job keys for other episodes, and would mix them in unnoticed."""
    import hashlib
    env_kwargs = {s: load_suite_file(s).get("env_kwargs", {}) for s in args.suites}
    episodes = "\n".join(repr((j["label"], j["scenario"], j["seed"])) for j in jobs)
    return json.loads(json.dumps({"suites": args.suites, "seed": args.seed, "policies": args.policies,
                                  "episodes": args.episodes, "counterfactual": not args.no_counterfactual,
                                  "env_kwargs": env_kwargs, "numerics": NUMERICS_VERSION,
                                  "scenarios": hashlib.sha256(episodes.encode()).hexdigest()}))


def check_settings(out: Path, settings: dict, done: list[dict], jobs: list[dict]) -> None:
    """--resume: refuse to continue a run made with other settings (its records would be mixed with, or
    replaced by, records of another experiment)."""
    path = out / SETTINGS_FILE
    if path.exists():
        try:
            recorded = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            _refuse(f"--resume: {path} is not JSON ({e}); use --overwrite to start again")
        diff = [f"{k} {recorded.get(k)!r} → {v!r}" for k, v in settings.items() if recorded.get(k) != v]
        if diff:
            _refuse(f"--resume: the run in {out} was made with other settings ({'; '.join(diff)}); "
                    "rerun with its arguments, or use --overwrite or another --out")
        return
    # a run from before the settings were recorded: its records must all be episodes of this run
    keys = {job_key(j) for j in jobs}
    cf = settings["counterfactual"]
    stray = [r for r in done if job_key(r) not in keys or r.get("counterfactual", True) != cf
             or r.get("numerics") != NUMERICS_VERSION]
    if stray:
        _refuse(f"--resume: {len(stray)} record(s) in {out} are not episodes of this run (first: {job_key(stray[0])}, "
                f"counterfactual {stray[0].get('counterfactual')}, numerics {stray[0].get('numerics')}); "
                "rerun with that run's arguments, or use --overwrite or another --out")


def prepare_out(out: Path, resume: bool, overwrite: bool, settings: dict | None = None,
                jobs: list[dict] | None = None) -> list[dict]:
    """Check ``out`` is writable now (not after the run); return the records of a run to resume.
    Call it under :func:`hold_out`.  With ``settings``, a resumed run must have been made with them
    (:func:`check_settings`) and they are written beside the records."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "episodes.jsonl"
    if path.exists() and not (resume or overwrite):
        raise SystemExit(f"error: {path} exists; pass --resume to continue that run or --overwrite to replace it")
    done = []
    if path.exists() and resume:
        for line in path.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:       # a line cut by a kill: that episode runs again
                continue
            if not rec.get("error"):
                done.append(rec)
    if resume and settings is not None and (done or (out / SETTINGS_FILE).exists()):
        check_settings(out, settings, done, jobs or [])
    if overwrite or not resume:
        for stale in ("episodes.jsonl", "summary.csv", "confusion.csv", SETTINGS_FILE):
            (out / stale).unlink(missing_ok=True)
    if settings is not None and not (out / SETTINGS_FILE).exists():
        tmp = out / (SETTINGS_FILE + ".tmp")
        tmp.write_text(json.dumps(settings, indent=1) + "\n")
        tmp.replace(out / SETTINGS_FILE)
    with open(path, "w") as f:                 # proves the directory is writable before any episode runs
        for rec in done:
            f.write(json.dumps(rec) + "\n")
    return done


# ============================================================================== CLI
def parse_args(argv=None) -> argparse.Namespace:
    from hexatip_gym.baselines.policies import available_policies, check_policy
    from hexatip_gym.detectors import available_detectors, check_detector
    from hexatip_gym.plugins import PluginError

    try:
        policy_names, detector_names = available_policies(), available_detectors()
    except PluginError as e:                   # a broken installed entry point: say which, then stop
        raise SystemExit(f"error: {e}") from None
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", default="none,random,table-nearest,paper,oracle",
                    help="comma-separated: " + ", ".join(policy_names) + ", ppo:PATH (a model from train.py), "
                         "sb3:PATH (a per-tick SB3 PPO/SAC agent on BoxAction), job-ppo:PATH (issue #22's job agent), detect:DETECTOR+paper (a detector "
                         "triggers the paper's recovery), guard:NAME (the missed-touchdown rule in front of policy NAME), "
                         "MODULE:FACTORY or path/to/file.py:FACTORY (a plug-in: FACTORY(env) returns an object with "
                         "reset(seed) and act(obs); docs/plugins.md) (default: %(default)s)")
    ap.add_argument("--detectors", default=None,
                    help="run the DETECTION track instead of policies: 'all' or comma-separated detector names "
                         "(" + ", ".join(detector_names) + ", or a plug-in MODULE:FACTORY / file.py:FACTORY); "
                         "one no-intervention rollout per episode, "
                         "writes DIR/detection.csv, DIR/roc.png, DIR/detection_episodes.jsonl")
    ap.add_argument("--tuned", default=None, help="with --detectors: a tuned-thresholds YAML (hexatip_gym.tuning) each "
                    "built-in is also scored at (threshold_rule=tuned); default configs/detectors/tuned.yaml if present; 'none'")
    ap.add_argument("--suite", default="paper6",
                    help="comma-separated suite names or YAML paths; available: " + ", ".join(available_suites())
                         + " (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=None,
                    help="re-draw randomized suites from this base seed (held-out draws; default: the suite's own)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="worker processes (default: %(default)s); results do not depend on it")
    ap.add_argument("--episodes", type=int, default=None, help="use only the first N scenarios of each suite")
    ap.add_argument("--out", type=Path, default=None, help="directory for episodes.jsonl, summary.csv (+ confusion.csv)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out (skip finished episodes)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing run in --out")
    ap.add_argument("--plots", type=Path, default=None, help="directory for per-episode figures (Fig. 6 style)")
    ap.add_argument("--format", choices=("text", "markdown", "csv"), default="text", help="table format (default: %(default)s)")
    ap.add_argument("--backend", choices=("process", "ray"), default="process",
                    help="process: a local pool of --workers processes; ray: Ray tasks (dist extra), a local Ray "
                         "with --workers CPUs unless --address names a cluster (default: %(default)s)")
    ap.add_argument("--address", default=None, help="Ray cluster address for --backend ray (e.g. ray://head:10001, auto)")
    ap.add_argument("--no-counterfactual", action="store_true",
                    help="skip the exact no-intervention rollouts (would-fall, false alarm and lead time then come "
                         "from the episode itself; the table says so)")
    args = ap.parse_args(argv)
    if args.detectors is not None:
        names = detector_names if args.detectors == "all" else [d.strip() for d in args.detectors.split(",") if d.strip()]
        if not names:
            ap.error(f"--detectors names no detector; available: {detector_names} or 'all'")
        for d in names:
            try:
                check_detector(d)
            except ValueError as e:             # PluginError included: one line naming the spec
                ap.error(f"--detectors: {e}")
        args.detector_names = names
    args.policies = [p.strip() for p in args.policy.split(",") if p.strip()]
    if not args.policies:
        ap.error("--policy names no policy")
    for p in args.policies:
        try:
            check_policy(p)
        except ValueError as e:
            ap.error(f"--policy: {e}")
        for prefix in ("ppo:", "sb3:", "job-ppo:"):
            if p.startswith(prefix) and not resolve_model_path(p[len(prefix):]).is_file():
                ap.error(f"{p}: no such model file")
    args.suites = [s.strip() for s in args.suite.split(",") if s.strip()]
    if not args.suites:
        ap.error("--suite names no suite")
    for s in args.suites:
        try:
            load_suite_file(s)
        except ValueError as e:
            ap.error(str(e))
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    if args.episodes is not None and args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.resume and args.overwrite:
        ap.error("--resume and --overwrite exclude each other")
    if (args.resume or args.overwrite) and args.out is None:
        ap.error("--resume / --overwrite need --out")
    if args.address and args.backend != "ray":
        ap.error("--address is for --backend ray")
    return args


def saturated_families(args) -> dict[str, list[str]]:
    """{suite label: its saturated families} (the suite files' ``saturated:``, issue #22)."""
    out = {}
    for suite in args.suites:
        label = suite_label(suite) if args.seed is None else f"{suite_label(suite)}@{args.seed}"
        out[label] = list(load_suite_file(suite).get("saturated", []))
    return out


def make_jobs(args) -> list[dict]:
    jobs = []
    for suite in args.suites:
        # a suite's own env kwargs (issue #13's hard suite: max_recoveries, posture_action)
        env_kwargs = {**load_suite_file(suite).get("env_kwargs", {}), "counterfactual": not args.no_counterfactual}
        label = suite_label(suite) if args.seed is None else f"{suite_label(suite)}@{args.seed}"
        scenarios = suite_scenarios(suite, seed=args.seed)
        if args.episodes:
            scenarios = scenarios[:args.episodes]
        for p in args.policies:
            for i, sc in enumerate(scenarios):
                jobs.append({"policy": p, "label": label, "scenario": sc, "seed": suite_seed(label, i),
                             "trace": args.plots is not None, "env_kwargs": env_kwargs})
    return jobs


def main(argv=None) -> int:
    args = parse_args(argv)
    with hold_out(args.out):                   # one run at a time writes into --out
        if args.detectors is not None:
            from hexatip_gym.detection import run_detection_track
            return run_detection_track(args)
        return _run_policies(args)


def _run_policies(args) -> int:
    from tqdm import tqdm

    jobs = make_jobs(args)
    done = prepare_out(args.out, args.resume, args.overwrite, run_settings(args, jobs), jobs) if args.out else []
    finished = {job_key(r): (r, None) for r in done}
    todo = [j for j in jobs if job_key(j) not in finished]
    if args.plots:
        args.plots.mkdir(parents=True, exist_ok=True)
    workers = min(args.workers, max(1, len(todo)))     # never more processes than episodes
    stream = open(args.out / "episodes.jsonl", "a") if args.out else None
    bar = tqdm(total=len(todo), desc=",".join(args.suites), unit="ep")

    def on_result(rec, trace):
        finished[job_key(rec)] = (rec, trace)
        if stream:
            stream.write(json.dumps(rec) + "\n")
            stream.flush()
        if args.plots and trace is not None:
            plot_episode(rec, trace, args.plots / plot_file_name(rec))
        bar.update(1)

    t0 = time.perf_counter()
    interrupted = False
    try:
        if args.backend == "ray":
            run_jobs_ray(todo, workers, on_result, args.address)
        else:
            run_jobs(todo, workers, on_result)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        if stream:
            stream.close()
    wall = time.perf_counter() - t0
    records = [finished[job_key(j)][0] for j in jobs if job_key(j) in finished]   # suite order
    rows = summarize(records, saturated_families(args))
    print()
    print(format_table(rows, args.format))
    errors = [r for r in records if r.get("error")]
    where = f"Ray ({args.address or f'local, {workers} CPUs'})" if args.backend == "ray" else f"{workers} worker(s)"
    print(f"\n{len(records)} of {len(jobs)} episodes ({len(todo)} run now) in {wall:.1f} s with {where}"
          + (f"; {len(errors)} error(s), first: {errors[0]['scenario']} {errors[0]['error']}" if errors else ""))
    confusions = {p: leg_confusion(records, p) for p in args.policies if p.startswith("ppo:") and "paper" in args.policies}
    for p, conf in confusions.items():
        print()
        print(format_confusion(conf, p))
    if args.out:
        write_outputs(args.out, records, rows, confusions)
    if interrupted:
        print("interrupted: the finished episodes are in the records; --resume continues", file=sys.stderr)
        return 130
    return 1 if errors else 0


def write_outputs(out: Path, records: list[dict], rows: list[dict], confusions: dict) -> None:
    tmp = out / "episodes.jsonl.tmp"
    with open(tmp, "w") as f:                   # in suite order, whatever order the workers finished in
        for r in records:
            f.write(json.dumps(r) + "\n")
    tmp.replace(out / "episodes.jsonl")
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_COLS)
        w.writeheader()
        w.writerows(rows)
    if confusions:
        with open(out / "confusion.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["policy", "paper_leg", "policy_leg", "episodes", "successes"])
            for p, conf in confusions.items():
                for (a, b), n in sorted(conf["counts"].items()):
                    w.writerow([p, a, b, n, conf["success"][(a, b)]])
    print(f"wrote {out / 'episodes.jsonl'} and {out / 'summary.csv'}")


def entry() -> None:
    """The console script ``hexatip-evaluate``."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
