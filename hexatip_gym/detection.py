"""The detection track: honest labels and detector scores in one pass per episode.

Per episode (:func:`run_episode`):

1. ONE no-intervention rollout (``NOOP`` every tick) records every detector's score on every
   observation, the true and the estimated FASM margin, and an exact env snapshot (``save_state`` +
   the env generator's state) at every tick.
2. Labels from that rollout: ``would_fall`` (the robot fell — a simulation failure counts as a fall, as in
   the env's own counterfactual) and ``t_fall`` (the time of the fall).
3. ``t_last``: the latest tick at which the *reference recovery* still saves the robot (no fall until the
   scenario's end).  The reference recovery is the suite's ``reference_recovery`` (:func:`suite_reference`):
   ``paper`` (default) — the paper's method (:func:`~hexatip_gym.method.paper_method.decide`) decided
   from that tick's observation with its eq. (15) margin history, commanded through the env
   (:func:`~hexatip_gym.baselines.paper.decision_command`), one command; ``paper-posture`` — the
   recovery track's best scripted method (:func:`posture_recovery_saves`: the same decision plus the
   posture, or the posture alone on six legs, then that policy to the end), which needs the suite's
   ``env_kwargs`` posture action and several commands; ``paper+paper-posture`` — saved if either saves.
   Found by bisection over the saved states,
   ASSUMING monotonicity (saved at t ⇒ saved at every t' in [t_lo, t]) on [t_lo, t_fall), where t_lo
   is the start of the final excursion: the last tick before the fall with S_true ≥ ξ_f (tick 0 if
   none).  If the recovery at t_lo fails, ``t_last = None`` (not recoverable by the reference recovery).
   Cost: 1 + ⌈log2(n)⌉ recovery rollouts (per reference) per would-fall episode (n ticks in the excursion).

Scores (:func:`summarize`), per detector at its default threshold and, for the built-ins in a tuned
file (:mod:`hexatip_gym.tuning`), at its tuned one (column ``threshold_rule``; fires on the first tick with
score ≥ threshold): on a recoverable would-fall episode *timely* if it fires at or before t_last, *late*
if after, *missed* if never (these three rates are over the recoverable would-fall episodes); a *false
alarm* if it fires on an episode that would not fall (rate over those); ``lead_time = t_fall − t_detect``
(detected would-fall episodes, fired before the fall); ``ttf_error = |ttf − (t_fall − t_detect)|`` for
detectors that predict a time to fall.  ROC over all thresholds: the false-alarm rate (max score of a
safe episode ≥ θ) against the timely rate (max score up to t_last ≥ θ); AUC = the Mann–Whitney
probability that a recoverable falling episode's pre-deadline max beats a safe episode's max (ties ½).
95 % intervals: percentile bootstrap over episodes (seeded).  Deterministic for any number of workers.
"""
from __future__ import annotations

import csv
import json
import math
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from hexatip_gym._yaml import safe_load
from hexatip_gym.scenarios import suite_label, suite_scenarios, suite_seed

DEFAULT_DETECTORS = ("fasm", "fasm-ttf", "tilt", "zmp", "nesm", "learned")
RULE_SEP = "|"          # record key of a detector at another threshold: "<name>|<rule>" (e.g. "fasm|tuned")
TABLE_COLS = ["detector", "threshold_rule", "episodes", "n_would_fall", "n_recoverable", "threshold", "auc", "far",
              "timely_rate", "late_rate", "missed_rate", "lead_time_median_s", "ttf_error_median_s"]
TUNABLE = ("fasm", "fasm-ttf", "tilt", "zmp", "nesm")        # the built-ins hexatip_gym.tuning tunes
TRAINING_KEYS = ("far", "timely", "auc", "target", "episodes", "safe", "recoverable", "default_threshold",
                 "default_far", "default_timely")
CI_STATS = ("auc", "far", "timely_rate", "late_rate", "missed_rate", "lead_time_median_s", "ttf_error_median_s")


# ------------------------------------------------------------------------------------------- rollouts
REFERENCES = ("paper", "paper-posture")       # the reference recoveries t_last can be computed with
# ``reference_recovery`` of a suite: one of REFERENCES, or several joined by "+" (saved if any saves)


def _make_env(scenario, env_kwargs: dict | None = None):
    import gymnasium as gym

    import hexatip_gym  # noqa: F401  (registers the env)
    return gym.make(scenario.env_id, scenario=scenario, counterfactual=False, **(env_kwargs or {}))


def suite_reference(suite: str) -> tuple[str, dict]:
    """(reference recovery, env kwargs) of a suite: its ``reference_recovery`` (default ``paper``) and
    ``env_kwargs``; ``paper-posture`` needs the posture action and more than one command."""
    from hexatip_gym.scenarios import load_suite_file
    spec = load_suite_file(suite)
    ref, kw = spec.get("reference_recovery", "paper"), dict(spec.get("env_kwargs") or {})
    parts = str(ref).split("+")
    if not parts or any(x not in REFERENCES for x in parts) or len(set(parts)) != len(parts):
        raise ValueError(f"{suite}: reference_recovery must be one of {REFERENCES} or several joined by '+', "
                         f"got {ref!r}")
    if "paper-posture" in parts and not (kw.get("posture_action") and int(kw.get("max_recoveries", 1)) > 1):
        raise ValueError(f"{suite}: reference_recovery paper-posture needs env_kwargs posture_action: true and "
                         f"max_recoveries > 1")
    return ref, kw


def _restore(env, snap) -> None:
    env.load_state(snap[0])
    env.np_random.bit_generator.state = snap[1]


def recovery_saves(env, snap, obs, margin_hist, method) -> bool:
    """Trigger the reference recovery from a saved tick: True when the robot does not fall to the end."""
    from hexatip_gym.baselines.paper import decision_command
    from hexatip_gym.commands import NOOP
    from hexatip_gym.observation import ObservationReader

    _restore(env, snap)
    method.reset()
    method.judgment.history.extend(margin_hist)
    view = ObservationReader(env.obs_names, env.robot).read(obs)
    if not view.swing_legs:
        return False
    d = method.decide(view)
    if d is None:
        return False
    _, _, term, trunc, info = env.step(decision_command(d))
    if info.get("command") != "accepted":
        return False
    while not (term or trunc):
        _, _, term, trunc, info = env.step(NOOP)
    return not (info["fallen"] or info.get("sim_error"))


def posture_recovery_saves(env, snap, obs, margin_hist) -> bool:
    """``paper-posture`` (the recovery track's best scripted method) triggered at a saved tick: the paper's
    decision with the posture shifted away from its tipping edge (no swing leg: the posture alone, away
    from the estimated minimum-margin edge), then that policy to the end (it judges again after each
    touchdown).  True when the robot does not fall to the end."""
    from hexatip_gym.baselines.paper import (
        PaperPosturePolicy,
        away_from_edge,
        decision_command,
        posture_keys,
    )
    from hexatip_gym.commands import NOOP

    _restore(env, snap)
    pol = PaperPosturePolicy(env.obs_names, env.robot, env.rho, env.dt)
    pol.reset()
    m = pol.method
    m.judgment.history.extend(margin_hist)
    view = pol.reader.read(obs)
    if view.swing_legs:                          # forced: the trigger is this tick, whatever the judgment says
        m.done, m.decision = True, m.decide(view)
        if m.decision is None:
            return False
        pol._fired_with = len(view.stance_legs)
        cmd = {**decision_command(m.decision), **posture_keys(away_from_edge(view.feet_body, view.stance_legs,
                                                                               m.decision.axis))}
    else:
        pol._posture_only = True
        cmd = {**NOOP, **posture_keys(away_from_edge(view.feet_body, view.stance_legs, view.tipping_axis))}
    obs, _, term, trunc, info = env.step(cmd)
    if info.get("command") != "accepted":
        return False
    while not (term or trunc):
        obs, _, term, trunc, info = env.step(pol.act(obs))
    return not (info["fallen"] or info.get("sim_error"))


def detector_of(name: str) -> str:
    """The detector a column name builds: ``tilt:tight`` (a built-in with a label for its kwargs) → ``tilt``;
    a plug-in ``pkg.mod:make`` is its own name."""
    from hexatip_gym.detectors import BUILTIN_NAMES
    head = name.partition(":")[0]
    return head if head in BUILTIN_NAMES else name


def _first_fire(sc: np.ndarray, ttf: list, times_a: np.ndarray, threshold: float) -> dict:
    """The first tick with score >= ``threshold``: its time and the detector's predicted time to fall there."""
    fire = np.flatnonzero(sc >= threshold)
    i = int(fire[0]) if fire.size else None
    return {"threshold": float(threshold), "t_detect": float(times_a[i]) if i is not None else None,
            "ttf_at_detect": ttf[i] if i is not None and not math.isnan(ttf[i]) else None}


def run_episode(job: tuple) -> dict:
    """One episode → its record (labels, per-detector first-fire times and ROC summaries).

    ``job`` = (label, index, scenario, [(detector, kwargs[, {rule: threshold}])], env seed[, keep_obs]); a
    spec's third entry adds the same scores fired at other thresholds (records ``<name>|<rule>``, e.g. the
    tuned one); with ``keep_obs`` the record also holds ``obs`` (ticks × observation, float32) and ``times``
    (the learned detector's data)."""
    from hexatip_gym.commands import NOOP
    from hexatip_gym.detectors import make_detector
    from hexatip_gym.method.paper_method import PaperMethod

    label, index, scenario, det_specs, env_seed = job[:5]
    reference, env_kwargs = job[6] if len(job) > 6 else ("paper", {})
    extras = {spec[0]: dict(spec[2]) for spec in det_specs if len(spec) > 2}
    det_specs = [spec[:2] for spec in det_specs]
    keep_obs = len(job) > 5 and bool(job[5])     # the training collection also keeps every observation
    t_wall = time.perf_counter()
    env = _make_env(scenario, env_kwargs)
    u = env.unwrapped
    obs, info = env.reset(seed=env_seed, options={"scenario": scenario})
    dets = {name: make_detector(detector_of(name), u.obs_names, u.robot, u.dt, **kw) for name, kw in det_specs}
    for d in dets.values():
        d.reset()
    snaps, observations, times, s_true, s_est = [], [], [], [], []
    scores = {n: [] for n in dets}
    ttf = {n: [] for n in dets}
    fell = False
    while True:
        snaps.append((u.save_state(), u.np_random.bit_generator.state))
        observations.append(obs)
        times.append(float(info["time"]))
        s_true.append(float(info["fasm_true_deg"]))
        s_est.append(float(info["fasm_est_deg"]))
        for n, d in dets.items():
            scores[n].append(float(d.update(obs)))
            tf = d.time_to_fall() if hasattr(d, "time_to_fall") else None
            ttf[n].append(math.nan if tf is None else float(tf))
        obs, _, term, trunc, info = env.step(NOOP)
        if term or trunc:
            fell = bool(info["fallen"] or info.get("sim_error"))
            break
    t_fall = float(info["time"]) if fell else None
    t_last, rollouts, t_lo = None, 0, None
    if fell:
        method = PaperMethod(u.robot, u.rho, u.dt)
        window = method.judgment.history.maxlen
        xi_f = method.cfg.xi_f_deg
        above = [i for i, s in enumerate(s_true) if s >= xi_f]
        lo, hi = (above[-1] if above else 0), len(snaps)

        def saves(i):          # any of the reference recoveries saves the robot from tick i
            hist = s_est[max(0, i - window + 1):i + 1]
            return any(posture_recovery_saves(u, snaps[i], observations[i], hist) if ref == "paper-posture"
                       else recovery_saves(u, snaps[i], observations[i], hist, method) for ref in reference.split("+"))

        t_lo = times[lo]
        rollouts = 1
        if saves(lo):
            while hi - lo > 1:
                mid = (lo + hi) // 2
                rollouts += 1
                if saves(mid):
                    lo = mid
                else:
                    hi = mid
            t_last = times[lo]
    env.close()
    times_a = np.asarray(times)
    rec = {"suite": label, "index": index, "scenario": scenario.name, "seed": env_seed,
           "stance": scenario.stance, "would_fall": fell, "t_fall": t_fall, "t_last": t_last, "t_lo": t_lo,
           "recoverable": t_last is not None, "reference": reference, "min_margin_true_deg": float(min(s_true)),
           "ticks": len(times), "rollouts": rollouts, "detectors": {}}
    for n, d in dets.items():
        sc = np.asarray(scores[n])
        pre = sc[times_a <= t_last] if t_last is not None else sc[:0]
        maxima = {"max_score": float(sc.max()), "max_score_pre_deadline": float(pre.max()) if pre.size else None}
        rule = "tuned" if detector_of(n) == "learned" else "default"     # its shipped threshold is the rule's
        rec["detectors"][n] = {**_first_fire(sc, ttf[n], times_a, d.threshold), **maxima, "threshold_rule": rule}
        for extra, thr in extras.get(n, {}).items():          # the same scores at another threshold (tuned)
            rec["detectors"][f"{n}{RULE_SEP}{extra}"] = {**_first_fire(sc, ttf[n], times_a, thr), **maxima,
                                                         "threshold_rule": extra}
    if keep_obs:
        rec["obs"] = np.asarray(observations, np.float32)
        rec["times"] = times_a
    rec["wall_s"] = time.perf_counter() - t_wall
    return rec


# ------------------------------------------------------------------------------------------- scoring
def auc_mann_whitney(pos, neg) -> float:
    """P(pos > neg) + ½ P(pos = neg) over all pairs (NaN if either side is empty); −inf entries allowed."""
    pos, neg = np.asarray(pos, float), np.asarray(neg, float)
    if pos.size == 0 or neg.size == 0:
        return math.nan
    neg_s = np.sort(neg)
    below = np.searchsorted(neg_s, pos, side="left")
    le = np.searchsorted(neg_s, pos, side="right")
    return float((below + 0.5 * (le - below)).sum() / (pos.size * neg.size))


def roc_curve(pos, neg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(thresholds, far, timely) for every distinct score, descending threshold, from (0, 0) to (1, 1)."""
    pos, neg = np.asarray(pos, float), np.asarray(neg, float)
    th = np.unique(np.concatenate([pos, neg]))[::-1]
    th = th[np.isfinite(th)]
    far = np.array([0.0] + [float((neg >= t).mean()) if neg.size else math.nan for t in th] + [1.0])
    tpr = np.array([0.0] + [float((pos >= t).mean()) if pos.size else math.nan for t in th] + [1.0])
    return np.concatenate([[math.inf], th, [-math.inf]]), far, tpr


def _episode_arrays(records: list[dict], det: str) -> dict:
    """Per-episode indicator/value arrays of one detector (NaN where not applicable)."""
    wf = np.array([r["would_fall"] for r in records])
    recov = np.array([r["recoverable"] for r in records])
    nan = math.nan
    td = np.array([nan if r["detectors"][det]["t_detect"] is None else r["detectors"][det]["t_detect"]
                   for r in records])
    tl = np.array([nan if r["t_last"] is None else r["t_last"] for r in records])
    tf = np.array([nan if r["t_fall"] is None else r["t_fall"] for r in records])
    fired = ~np.isnan(td)
    ttf = np.array([nan if r["detectors"][det]["ttf_at_detect"] is None else r["detectors"][det]["ttf_at_detect"]
                    for r in records])
    lead = np.where(wf & fired & (td < tf), tf - td, nan)
    pre = np.array([-math.inf if r["detectors"][det]["max_score_pre_deadline"] is None
                    else r["detectors"][det]["max_score_pre_deadline"] for r in records])
    mx = np.array([r["detectors"][det]["max_score"] for r in records])
    return {"safe": ~wf, "rwf": wf & recov, "fa": ~wf & fired, "timely": wf & recov & fired & (td <= tl),
            "late": wf & recov & fired & (td > tl), "missed": wf & recov & ~fired, "lead": lead,
            "ttf_err": np.where(~np.isnan(lead), np.abs(ttf - lead), nan), "pre": pre, "max": mx}


def _stats(a: dict, idx: np.ndarray) -> dict:
    """The table's statistics of one detector on the episodes ``idx`` (a resample)."""
    safe, rwf = a["safe"][idx], a["rwf"][idx]
    ns, nr = safe.sum(), rwf.sum()

    def rate(key, n):
        return float(a[key][idx].sum() / n) if n else math.nan

    lead, te = a["lead"][idx], a["ttf_err"][idx]
    return {"auc": auc_mann_whitney(a["pre"][idx][rwf], a["max"][idx][safe]), "far": rate("fa", ns),
            "timely_rate": rate("timely", nr), "late_rate": rate("late", nr),
            "missed_rate": rate("missed", nr),
            "lead_time_median_s": float(np.nanmedian(lead)) if np.isfinite(lead).any() else math.nan,
            "ttf_error_median_s": float(np.nanmedian(te)) if np.isfinite(te).any() else math.nan}


def summarize(records: list[dict], detectors: list[str] | None = None, n_boot: int = 1000,
              seed: int = 0) -> list[dict]:
    """The detection table (one row per detector) with percentile-bootstrap 95 % intervals."""
    if not records:
        return []
    detectors = detectors or list(records[0]["detectors"])
    n = len(records)
    rng = np.random.default_rng(seed)
    boot = rng.integers(0, n, (n_boot, n))
    rows = []
    for det in detectors:
        a = _episode_arrays(records, det)
        entry = records[0]["detectors"][det]
        row = {"detector": det.split(RULE_SEP)[0], "threshold_rule": entry.get("threshold_rule", "default"),
               "episodes": n, "n_would_fall": int(sum(r["would_fall"] for r in records)),
               "n_recoverable": int(a["rwf"].sum()), "threshold": records[0]["detectors"][det]["threshold"],
               **_stats(a, np.arange(n))}
        bs = [_stats(a, b) for b in boot]
        for k in CI_STATS:
            vals = np.array([s[k] for s in bs], float)
            vals = vals[np.isfinite(vals)]
            row[f"{k}_lo"], row[f"{k}_hi"] = ((float(np.percentile(vals, 2.5)), float(np.percentile(vals, 97.5)))
                                              if vals.size else (math.nan, math.nan))
        rows.append(row)
    return rows


def paired_differences(records: list[dict], det_a: str, det_b: str, n_boot: int = 1000, seed: int = 0,
                       keys=("far", "timely_rate", "auc", "lead_time_median_s")) -> dict:
    """``det_a − det_b`` of each statistic on the same episodes, with a paired percentile-bootstrap 95 %
    interval (each resample of episodes scores both detectors): {key: (diff, lo, hi)}."""
    n = len(records)
    a, b = _episode_arrays(records, det_a), _episode_arrays(records, det_b)
    full_a, full_b = _stats(a, np.arange(n)), _stats(b, np.arange(n))
    boot = np.random.default_rng(seed).integers(0, n, (n_boot, n))
    diffs = {k: [] for k in keys}
    for idx in boot:
        sa, sb = _stats(a, idx), _stats(b, idx)
        for k in keys:
            d = sa[k] - sb[k]
            if math.isfinite(d):
                diffs[k].append(d)
    return {k: (full_a[k] - full_b[k], *(np.percentile(diffs[k], [2.5, 97.5]).tolist() if diffs[k] else
                                          [math.nan, math.nan])) for k in keys}


def plot_roc(records: list[dict], detectors: list[str], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    colors = {}
    for det in detectors:
        a = _episode_arrays(records, det)
        base = det.split(RULE_SEP)[0]
        if base not in colors:          # one curve per detector (its thresholds share the scores)
            _, far, tpr = roc_curve(a["pre"][a["rwf"]], a["max"][a["safe"]])
            auc = auc_mann_whitney(a["pre"][a["rwf"]], a["max"][a["safe"]])
            line, = ax.plot(far, tpr, drawstyle="steps-post", label=f"{base} (AUC {auc:.3f})")
            colors[base] = line.get_color()
        st = _stats(a, np.arange(len(records)))
        ax.plot([st["far"]], [st["timely_rate"]], "x" if RULE_SEP in det else "o", color=colors[base])
    ax.plot([0, 1], [0, 1], ":", color="grey")
    ax.set(xlabel="false-alarm rate (safe episodes)", ylabel="timely rate (recoverable falls)", xlim=(-0.02, 1.02),
           ylim=(-0.02, 1.02), title=f"detection ROC ({len(records)} episodes; o default, x tuned)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------------------------------- driver
def init_worker() -> None:
    """A detection worker's start: torch (the learned detector) on one thread, as each worker has one core."""
    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:
        pass


def detector_specs(detectors, tuned: dict | None = None) -> list[tuple]:
    """(name, kwargs[, {"tuned": threshold}]) per detector; a plain built-in name in ``tuned`` also gets
    its tuned threshold (from :func:`hexatip_gym.tuning.load_tuned`)."""
    out = []
    for d in detectors:
        spec = (d, {}) if isinstance(d, str) else (d[0], dict(d[1]))
        if tuned and isinstance(d, str) and d in tuned:
            thr = float(tuned[d])
            if not math.isfinite(thr):
                raise ValueError(f"tuned threshold of {d} must be finite, got {thr!r}")
            spec = (*spec, {"tuned": thr})
        out.append(spec)
    return out


def run_episodes(jobs: list, workers: int = 1, desc: str = "detect", progress: bool = True) -> list[dict]:
    """:func:`run_episode` over ``jobs`` (its argument tuples), in ``workers`` spawned processes
    (:func:`init_worker`) or here, in order, with a progress bar."""
    from tqdm import tqdm

    if workers > 1:
        from hexatip_gym.kernel import warm
        warm.compile_before_workers()              # a cold cache: compiled once here, loaded by each worker
        with mp.get_context("spawn").Pool(workers, initializer=init_worker) as pool:
            return list(tqdm(pool.imap(run_episode, jobs), total=len(jobs), disable=not progress, desc=desc))
    return [run_episode(j) for j in tqdm(jobs, disable=not progress, desc=desc)]


def run_detection(suite: str, detectors=DEFAULT_DETECTORS, workers: int = 1, out_dir: str | Path | None = None,
                  seed: int | None = None, episodes: int | None = None, n_boot: int = 1000,
                  progress: bool = True, tuned: dict | None = None) -> list[dict]:
    """Label and score ``suite`` (``seed``: a held-out re-draw of a randomized suite; ``episodes``: the
    first N) with ``detectors`` (names, or (name, kwargs) pairs); write ``detection.csv``, ``roc.png``
    and ``detection_episodes.jsonl`` to ``out_dir``; return the table rows.  ``tuned`` ({name:
    threshold}, :func:`hexatip_gym.tuning.load_tuned`): those detectors are also scored at their tuned
    threshold (rows with ``threshold_rule`` ``tuned`` after the ``default`` ones)."""
    scs = suite_scenarios(suite, seed=seed, episodes=episodes)
    label = suite_label(suite) if seed is None else f"{suite_label(suite)}@{int(seed)}"
    specs = detector_specs(detectors, tuned)
    ref = suite_reference(suite)
    jobs = [(label, i, sc, specs, suite_seed(label, i), False, ref) for i, sc in enumerate(scs)]
    t0 = time.perf_counter()
    if workers <= 1:
        init_worker()
    records = run_episodes(jobs, workers, f"detect {label}", progress)
    wall = time.perf_counter() - t0
    names = [n for sp in specs for n in ([sp[0]] + ([f"{sp[0]}{RULE_SEP}tuned"] if len(sp) > 2 else []))]
    rows = summarize(records, names, n_boot=n_boot)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        cols = TABLE_COLS + [f"{k}_{s}" for k in CI_STATS for s in ("lo", "hi")]
        with open(out / "detection.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            for r in rows:
                w.writerow({k: (f"{r[k]:.4g}" if isinstance(r[k], float) else r[k]) for k in cols})
        with open(out / "detection_episodes.jsonl", "w") as f:
            for r in records:
                f.write(json.dumps(r) + "\n")
        plot_roc(records, names, out / "roc.png")
        (out / "run.json").write_text(json.dumps({"suite": suite, "seed": seed, "episodes": len(records),
                                                  "workers": workers, "wall_s": wall}, indent=1))
    return rows


def _fmt(v) -> str:
    if isinstance(v, float):
        return "—" if math.isnan(v) else f"{v:.3g}"
    return str(v)


def validate_tuned(raw, where) -> dict:
    """{detector: threshold} from a parsed tuned-thresholds YAML (:mod:`hexatip_gym.tuning`): known
    detectors and keys only, a finite numeric threshold whose source starts ``tuned:``.  ValueError
    (naming ``where`` and the key) otherwise."""
    p = where
    if not isinstance(raw, dict):
        raise ValueError(f"{p}: not a mapping of detectors")
    out = {}
    for det, entry in raw.items():
        if det not in TUNABLE:
            raise ValueError(f"{p}: unknown detector {det!r} (tunable: {', '.join(TUNABLE)})")
        if not isinstance(entry, dict) or set(entry) - {"threshold", "training"} or "threshold" not in entry:
            bad = sorted(set(entry) - {"threshold", "training"}) if isinstance(entry, dict) else entry
            raise ValueError(f"{p}: {det} needs 'threshold' (and optionally 'training'); unknown: {bad!r}")
        th = entry["threshold"]
        if not isinstance(th, dict) or set(th) != {"value", "source"}:
            raise ValueError(f"{p}: {det}.threshold needs exactly 'value' and 'source'")
        v = th["value"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{p}: {det}.threshold must be a finite number, got {v!r}")
        if not str(th["source"]).startswith("tuned:"):
            raise ValueError(f"{p}: {det}.threshold.source must start with 'tuned:'")
        extra = set(entry.get("training") or {}) - set(TRAINING_KEYS)
        if extra:
            raise ValueError(f"{p}: {det}.training has unknown keys {sorted(extra)}")
        out[det] = float(v)
    return out


def tuned_thresholds(spec: str | None) -> dict | None:
    """``--tuned``: {detector: threshold} (:func:`hexatip_gym.tuning.load_tuned`, validated); None for
    'none', or for no ``spec`` when ``configs/detectors/tuned.yaml`` is absent."""
    from hexatip_gym.params import CONFIG_DIR
    default = CONFIG_DIR / "detectors" / "tuned.yaml"
    if spec == "none" or (spec is None and not default.is_file()):
        return None
    raw = safe_load(Path(spec or default).read_text())
    return validate_tuned(raw, spec or default)


def run_detection_track(args) -> int:
    """``evaluate.py --detectors``: label and score every suite's episodes for each detector, each built-in
    also at its tuned threshold (``--tuned``)."""
    try:
        tuned = tuned_thresholds(getattr(args, "tuned", None))
    except (OSError, ValueError) as e:
        raise SystemExit(f"error: --tuned: {e}") from None
    for suite in args.suites:
        out = None
        if args.out:
            out = args.out if len(args.suites) == 1 else args.out / suite_label(suite)
        t0 = time.perf_counter()
        rows = run_detection(suite, args.detector_names, args.workers, out, seed=args.seed, episodes=args.episodes,
                             tuned=tuned)
        cols = [c for c in TABLE_COLS if c not in ("n_would_fall", "n_recoverable")]
        print(f"\ndetection on {suite}" + (f"@{args.seed}" if args.seed is not None else "")
              + f": {rows[0]['episodes']} episodes, {rows[0]['n_would_fall']} would fall, "
              f"{rows[0]['n_recoverable']} recoverable ({time.perf_counter() - t0:.0f} s)")
        cells = [[_fmt(r[c]) for c in cols] for r in rows]
        widths = [max(len(c), *(len(x[i]) for x in cells)) for i, c in enumerate(cols)]
        print(" ".join(c.rjust(w) for c, w in zip(cols, widths)))
        for x in cells:
            print(" ".join(v.rjust(w) for v, w in zip(x, widths)))
        if out:
            print(f"wrote {out}/detection.csv, roc.png, detection_episodes.jsonl")
    return 0


def main(argv=None) -> None:
    import argparse
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--suite", default="detect")
    p.add_argument("--detectors", default=",".join(DEFAULT_DETECTORS))
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", default="results/detection")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--tuned", default=None, help="a tuned-thresholds YAML (hexatip_gym.tuning): also score at those")
    a = p.parse_args(argv)
    tuned = tuned_thresholds(a.tuned or "none")
    rows = run_detection(a.suite, a.detectors.split(","), a.workers, a.out, a.seed, a.episodes, tuned=tuned)
    for r in rows:
        print(" ".join(f"{k}={r[k]:.3f}" if isinstance(r[k], float) else f"{k}={r[k]}" for k in TABLE_COLS))


if __name__ == "__main__":
    main()
