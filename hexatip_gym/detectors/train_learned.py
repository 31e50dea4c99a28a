"""Training of the ``learned`` detector (:mod:`hexatip_gym.detectors.learned`: features, network, rule).

``python train.py --task detector [--config configs/detector.yaml]`` or ``python -m
hexatip_gym.detectors.train_learned``.  Kept apart from the detector itself: it uses
:mod:`hexatip_gym.detection` (the labelled rollouts), which uses the detectors.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hexatip_gym.detection import auc_mann_whitney, suite_reference
from hexatip_gym.detectors.learned import MODELS_DIR, N_FEATURES, FeatureMap, build_net
from hexatip_gym.tuning import timely_threshold


def collect(suite: str, episodes: int | None, workers: int, seed: int | None = None, detectors=(),
            records_to: str | Path | None = None) -> list[dict]:
    """Labelled no-intervention rollouts (:func:`hexatip_gym.detection.run_episode`, keeping the
    observations): per episode ``obs``, ``times``, ``would_fall``, ``t_fall``, ``t_last``.

    ``detectors`` (built-in names) are scored on the same rollouts and ``records_to`` receives their
    records (``detection_episodes.jsonl``, without the observations) — what :mod:`hexatip_gym.tuning`
    tunes on — so one collection of a training draw serves both the tuning and the learned detector."""
    from hexatip_gym.detection import detector_specs, run_episodes
    from hexatip_gym.scenarios import suite_label, suite_scenarios, suite_seed
    scs = suite_scenarios(suite, seed=seed, episodes=episodes)
    label = suite_label(suite) if seed is None else f"{suite_label(suite)}@{int(seed)}"
    ref = suite_reference(suite)                 # t_last with the suite's reference recovery
    specs = detector_specs(list(detectors))
    jobs = [(label, i, sc, specs, suite_seed(label, i), True, ref) for i, sc in enumerate(scs)]
    recs = run_episodes(jobs, workers, f"collect {label}")
    if records_to is not None:
        Path(records_to).parent.mkdir(parents=True, exist_ok=True)
        with open(records_to, "w") as f:
            f.writelines(json.dumps({k: v for k, v in r.items() if k not in ("obs", "times")}) + "\n" for r in recs)
    return [{"obs": r["obs"], "t": np.asarray(r["times"]), "fell": r["would_fall"], "t_fall": r["t_fall"],
             "t_last": r["t_last"], "scenario": r["scenario"]} for r in recs]


def save_data(eps: list[dict], path: str | Path, obs_names: list[str]) -> None:
    """The collected episodes as one ``.npz`` (no pickle): concatenated observations + per-episode labels."""
    nan = math.nan
    np.savez_compressed(
        path, obs=np.concatenate([e["obs"] for e in eps]), t=np.concatenate([e["t"] for e in eps]),
        n=np.array([len(e["t"]) for e in eps]), fell=np.array([e["fell"] for e in eps]),
        t_fall=np.array([nan if e["t_fall"] is None else e["t_fall"] for e in eps]),
        t_last=np.array([nan if e["t_last"] is None else e["t_last"] for e in eps]),
        scenario=np.array([e["scenario"] for e in eps]), obs_names=np.array(obs_names))


def load_data(path: str | Path) -> tuple[list[dict], list[str]]:
    with np.load(path, allow_pickle=False) as npz:
        z = {k: npz[k] for k in npz.files}        # each NpzFile access decompresses anew: read once
    off = np.concatenate([[0], np.cumsum(z["n"])])
    eps = []
    for i in range(len(z["n"])):
        a, b = off[i], off[i + 1]
        eps.append({"obs": z["obs"][a:b], "t": z["t"][a:b], "fell": bool(z["fell"][i]),
                    "t_fall": None if np.isnan(z["t_fall"][i]) else float(z["t_fall"][i]),
                    "t_last": None if np.isnan(z["t_last"][i]) else float(z["t_last"][i]),
                    "scenario": str(z["scenario"][i])})
    return eps, [str(x) for x in z["obs_names"]]


def _obs_names() -> list[str]:
    from hexatip_gym.envs.obs import observation_layout
    return list(observation_layout(False).names)


def featurize(eps: list[dict], obs_names: list[str]) -> None:
    """Adds ``x`` (ticks × features, float32) to every episode."""
    fmap = FeatureMap(obs_names)
    for e in eps:
        if "x" in e:
            continue
        e["x"] = np.asarray([fmap(o) for o in e["obs"]], np.float32)


def _window_index(n: int, w: int) -> np.ndarray:
    """(n, w) indices into the episode's ticks padded in front with w − 1 copies of its first tick."""
    return np.arange(n)[:, None] + np.arange(w)[None]


def _padded(ep: dict, w: int) -> np.ndarray:
    return np.concatenate([np.repeat(ep["x"][:1], w - 1, axis=0), ep["x"]])


def _labels(ep: dict, horizon_s: float, neg_stride: int) -> tuple[np.ndarray, np.ndarray]:
    """(y, keep) per tick, ``label_mode: fall`` (v2): every tick of a falling episode from ``horizon_s``
    before the fall on is positive, every ``neg_stride``-th tick of a safe episode negative."""
    n = len(ep["t"])
    if not ep["fell"]:
        return np.zeros(n, np.float32), np.arange(n) % neg_stride == 0
    pos = ep["t"] >= ep["t_fall"] - horizon_s
    return pos.astype(np.float32), pos


def tick_labels(ep: dict, label_mode: str = "t_last", horizon_s: float = 3.0, pre_s: float = 2.0,
                post_weight: float = 0.25, unrecoverable_weight: float = 0.5, neg_stride: int = 4,
                pos_stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(y, weight) per tick; weight 0 = left out.  Each episode's weights sum to its episode weight.

    ``t_last`` (v3): a *recoverable* fall (``t_last`` known) is positive on ``[t_last − pre_s, t_last]``
    (the detector must fire before the recovery window closes; those ticks share weight 1 − post_weight)
    and on ``(t_last, t_fall]`` (weight ``post_weight``); earlier ticks are left out.  A fall with no
    ``t_last`` is positive from ``horizon_s`` before the fall (episode weight ``unrecoverable_weight``).
    A safe episode is negative on every ``neg_stride``-th tick (episode weight 1).  Positive ticks are
    thinned to every ``pos_stride``-th.  ``fall``: the v2 labels (:func:`_labels`), every kept tick weight 1.
    """
    t, n = np.asarray(ep["t"]), len(ep["t"])
    if label_mode == "fall":
        y, keep = _labels(ep, horizon_s, neg_stride)
        return y, keep.astype(np.float32)
    if label_mode != "t_last":
        raise ValueError(f"label_mode must be 't_last' or 'fall', got {label_mode!r}")
    w = np.zeros(n, np.float32)
    if not ep["fell"]:
        keep = np.arange(n) % neg_stride == 0
        w[keep] = 1.0 / keep.sum()
        return np.zeros(n, np.float32), w
    thin = np.arange(n) % pos_stride == 0
    if ep["t_last"] is None:
        pos = (t >= ep["t_fall"] - horizon_s) & thin
        if pos.any():
            w[pos] = unrecoverable_weight / pos.sum()
        return np.ones(n, np.float32), w
    tl = ep["t_last"]
    pre = (t >= tl - pre_s) & (t <= tl + 1e-9) & thin
    post = (t > tl + 1e-9) & thin
    if not post.any():
        pre_w = 1.0
    else:
        pre_w = 1.0 - post_weight
        w[post] = post_weight / post.sum()
    if pre.any():
        w[pre] = pre_w / pre.sum()
    return np.ones(n, np.float32), w


def _episode_scores(net, eps, cfg, mean, std, with_ttf: bool = False):
    """Per episode the logit per tick (``with_ttf``: also the time-to-fall head's seconds, or None)."""
    out, ttfs, w = [], [], int(cfg["window"])
    scale = cfg.get("ttf_scale_s")
    with torch.no_grad():
        for ep in eps:
            xp = (_padded(ep, w) - mean[None]) / std[None]
            xw = xp[_window_index(len(ep["t"]), w)].transpose(0, 2, 1)
            y = torch.cat([net(torch.from_numpy(xw[b:b + 4096].astype(np.float32)))
                           for b in range(0, len(xw), 4096)]).numpy()
            out.append(y[:, 0])
            ttfs.append(np.maximum(0.0, y[:, 1] * scale) if scale is not None and y.shape[1] > 1 else None)
    return (out, ttfs) if with_ttf else out


def ttf_error_at_fire(scores, ttfs, eps, threshold: float) -> dict:
    """The time-to-fall head at each fall's first tick with score ≥ θ (fired before the fall): median
    |predicted − (t_fall − t_detect)| and median lead, as :mod:`hexatip_gym.detection` scores them."""
    err, lead = [], []
    for s, tt, e in zip(scores, ttfs, eps):
        if not e["fell"] or tt is None:
            continue
        fire = np.flatnonzero(s >= threshold)
        if fire.size and e["t"][fire[0]] < e["t_fall"]:
            left = e["t_fall"] - e["t"][fire[0]]
            lead.append(left)
            err.append(abs(float(tt[fire[0]]) - left))
    return {"ttf_error_median_s": float(np.median(err)) if err else math.nan,
            "lead_median_s": float(np.median(lead)) if lead else math.nan, "ttf_falls": len(err)}


def fasm_scores(eps: list[dict], obs_names: list[str], xi_f_deg: float = 20.0) -> list[np.ndarray]:
    """The paper's ``fasm`` detector's score per tick (ξ_f − S_est from the observation; fires at ≥ 0)."""
    i = list(obs_names).index("fasm_est_deg")
    return [xi_f_deg - np.asarray(e["obs"][:, i], float) for e in eps]


def operating_point(scores, eps, threshold: float) -> dict:
    """FAR (safe episodes whose max score reaches θ), timely rate (recoverable falls whose max score up
    to ``t_last`` reaches θ) and AUC, as :mod:`hexatip_gym.detection` scores them."""
    safe = np.array([s.max() for s, e in zip(scores, eps) if not e["fell"]])
    pre = np.array([s[e["t"] <= e["t_last"]].max() for s, e in zip(scores, eps)
                    if e["fell"] and e["t_last"] is not None])
    return {"far": float((safe >= threshold).mean()) if safe.size else math.nan,
            "timely": float((pre >= threshold).mean()) if pre.size else math.nan,
            "auc": auc_mann_whitney(pre, safe), "safe": int(safe.size), "recoverable": int(pre.size)}


def calibrate(scores, eps, min_timely: float) -> dict:
    """The highest threshold (lowest validation FAR) whose validation timely rate is ≥ ``min_timely``
    (:func:`hexatip_gym.tuning.timely_threshold`, the rule the built-in detectors are tuned by).

    Timely: a recoverable fall (``t_last`` known) whose max score up to ``t_last`` reaches θ; false alarm:
    a safe episode whose max score reaches θ (as :mod:`hexatip_gym.detection` scores them)."""
    safe = np.array([s.max() for s, e in zip(scores, eps) if not e["fell"]])
    pre = np.array([s[e["t"] <= e["t_last"]].max() for s, e in zip(scores, eps)
                    if e["fell"] and e["t_last"] is not None])
    caught_1s = np.array([s[e["t"] <= e["t_fall"] - 1.0].max() if (e["t"] <= e["t_fall"] - 1.0).any() else -np.inf
                          for s, e in zip(scores, eps) if e["fell"]])
    th = timely_threshold(pre, min_timely)       # the one rule every detector is tuned by (hexatip_gym.tuning)
    return {"threshold": th, "rule": f"highest threshold with validation timely rate >= {min_timely}",
            "val_far": float((safe >= th).mean()) if safe.size else math.nan,
            "val_timely": float((pre >= th).mean()) if pre.size else math.nan,
            "val_auc": auc_mann_whitney(pre, safe),
            "val_caught_1s": float((caught_1s >= th).mean()) if caught_1s.size else math.nan,
            "val_safe": int(safe.size), "val_falls": int(caught_1s.size), "val_recoverable": int(pre.size)}


def _category(e: dict) -> int:
    return 0 if not e["fell"] else (1 if e["t_last"] is not None else 2)


def stratified_folds(eps: list[dict], k: int, rng: np.random.Generator) -> np.ndarray:
    """Fold index per episode: each category (safe, recoverable fall, other fall) dealt round-robin over
    the ``k`` folds in a seeded random order, so every fold holds about 1/k of the recoverable falls."""
    fold = np.zeros(len(eps), int)
    cats = np.array([_category(e) for e in eps])
    start = 0
    for c in (0, 1, 2):
        idx = np.flatnonzero(cats == c)
        idx = idx[rng.permutation(idx.size)]
        fold[idx] = (start + np.arange(idx.size)) % k
        start = (start + idx.size) % k
    return fold


def ttf_labels(ep: dict, horizon_s: float, scale_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(target, weight) per tick of the time-to-fall head: on a fall, every tick of its last ``horizon_s``
    has target ``(t_fall − t) / scale_s`` and the episode's weight 1 shared among them; elsewhere weight 0."""
    t, n = np.asarray(ep["t"]), len(ep["t"])
    target, w = np.zeros(n, np.float32), np.zeros(n, np.float32)
    if ep["fell"] and ep["t_fall"] is not None:
        left = ep["t_fall"] - t
        on = (left >= 0.0) & (left <= horizon_s)
        target[on] = left[on] / scale_s
        if on.any():
            w[on] = 1.0 / on.sum()
    return target, w


def _window_set(eps, w, mean, std, lab, ttf=None):
    """(padded normalised ticks, window start indices, labels, weights[, ttf targets, ttf weights]) over
    ``eps``: the ticks the tipping labels keep, plus (``ttf`` = {horizon_s, scale_s}) those the
    time-to-fall head trains on (each with weight 0 in the other loss)."""
    xs, idx, ys, ws, ts, tws, off = [], [], [], [], [], [], 0
    for ep in eps:
        y, wt = tick_labels(ep, **lab)
        tt, tw = ttf_labels(ep, **ttf) if ttf else (np.zeros_like(wt), np.zeros_like(wt))
        keep = (wt > 0) | (tw > 0)
        xs.append((_padded(ep, w) - mean[None]) / std[None])
        idx.append(_window_index(len(ep["t"]), w)[keep] + off)
        ys.append(y[keep])
        ws.append(wt[keep])
        ts.append(tt[keep])
        tws.append(tw[keep])
        off += len(ep["t"]) + w - 1
    X = torch.from_numpy(np.concatenate(xs).astype(np.float32))
    out = (X, torch.from_numpy(np.concatenate(idx)), torch.from_numpy(np.concatenate(ys)), np.concatenate(ws))
    if not ttf:
        return out
    tw = np.concatenate(tws)
    tw = tw * (np.count_nonzero(tw) / tw.sum()) if tw.sum() > 0 else tw        # mean 1 over its own ticks
    return (*out, torch.from_numpy(np.concatenate(ts)), torch.from_numpy(tw.astype(np.float32)))


def _class_balanced(y: torch.Tensor, w: np.ndarray) -> torch.Tensor:
    """Weights scaled so that positives and negatives carry the same total, mean weight 1."""
    w = torch.from_numpy(w.astype(np.float32)).clone()
    pos = y > 0.5
    if pos.any() and (~pos).any():
        w[pos] *= w[~pos].sum() / w[pos].sum()
    return w * (len(w) / w.sum())


def _member_loss(net, xb, y, w, tt, tw, ttf_weight: float, reduce: str = "mean") -> torch.Tensor:
    """Weighted BCE of the logit (+ ``ttf_weight`` × weighted Huber of the time-to-fall head, δ = 1 in
    ``ttf_scale_s`` units, when the net has that head)."""
    out = net(xb)
    loss = nn.functional.binary_cross_entropy_with_logits(out[:, 0], y, reduction="none") * w
    if tt is not None and out.shape[1] > 1:
        loss = loss + ttf_weight * nn.functional.huber_loss(out[:, 1], tt, reduction="none", delta=1.0) * tw
    return loss.mean() if reduce == "mean" else loss.sum()


def fit_member(tr: list[dict], es: list[dict], cfg: dict, mean, std, lab: dict, seed: int, lr: float = 1e-3,
               weight_decay: float = 1e-3, aug_noise: float = 0.0, max_epochs: int = 30, patience: int = 4,
               minutes: float = 6.0, batch: int = 512, ttf: dict | None = None,
               ttf_weight: float = 1.0) -> tuple[nn.Module, dict]:
    """One network trained on ``tr`` (weighted BCE on the :func:`tick_labels` windows, class-balanced;
    with ``ttf`` = {horizon_s, scale_s} also the time-to-fall head on :func:`ttf_labels`, weighted
    ``ttf_weight``; Gaussian input noise ``aug_noise`` in normalised units), early-stopped on the
    weighted loss over ``es`` (``patience`` epochs without improvement; the best epoch's weights kept)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    w = int(cfg["window"])

    def windows(eps):
        ws = _window_set(eps, w, mean, std, lab, ttf)
        ws = ws if ttf else (*ws, None, None)
        return (*ws[:3], _class_balanced(ws[2], ws[3]), *ws[4:])

    XA, It, Yt, Wt, Tt, TWt = windows(tr)
    XE, Ie, Ye, We, Te, TWe = windows(es) if es else (None,) * 6
    net = build_net(cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
    t0, losses, es_losses, best, best_state, since = time.perf_counter(), [], [], math.inf, None, 0
    gen = torch.Generator().manual_seed(seed)

    def part(a, i):
        return None if a is None else a[i]

    for epoch in range(max_epochs):
        if time.perf_counter() - t0 > 60.0 * minutes:
            break
        net.train()
        perm = torch.from_numpy(rng.permutation(len(It)))
        tot = 0.0
        for b in range(0, len(perm), batch):
            i = perm[b:b + batch]
            xb = XA[It[i]].transpose(1, 2)           # (batch, features, window)
            if aug_noise > 0:
                xb = xb + aug_noise * torch.randn(xb.shape, generator=gen)
            opt.zero_grad()
            loss = _member_loss(net, xb, Yt[i], Wt[i], part(Tt, i), part(TWt, i), ttf_weight)
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(i)
        losses.append(tot / len(perm))
        if not es:
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
            continue
        net.eval()
        with torch.no_grad():
            el = sum(float(_member_loss(net, XE[Ie[b:b + 4096]].transpose(1, 2), Ye[b:b + 4096], We[b:b + 4096],
                                        part(Te, slice(b, b + 4096)), part(TWe, slice(b, b + 4096)), ttf_weight,
                                        reduce="sum"))
                     for b in range(0, len(Ie), 4096)) / len(Ie)
        es_losses.append(el)
        if el < best - 1e-6:
            best, best_state, since = el, {k: v.clone() for k, v in net.state_dict().items()}, 0
        else:
            since += 1
            if since >= patience:
                break
    net.load_state_dict(best_state)
    net.eval()
    return net, {"epochs": len(losses), "best_epoch": (int(np.argmin(es_losses)) + 1) if es_losses else len(losses),
                 "loss": losses, "es_loss": es_losses, "windows": len(It),
                 "positive_frac": float(Yt.float().mean()), "train_s": time.perf_counter() - t0}


def _feature_cache(path) -> Path:
    return Path(path).with_suffix(".features.npz")


def _load_features(eps: list[dict], path) -> None:
    """Features of a draw saved beside its ``.npz`` by :func:`save_features` (used when they match the
    episodes' tick counts and this code's feature count; featurizing costs ≈ 0.6 s per episode)."""
    p = _feature_cache(path)
    if not p.exists():
        return
    with np.load(p, allow_pickle=False) as z:
        if int(z["features"]) != N_FEATURES or len(z["n"]) < len(eps) or any(
                int(k) != len(e["t"]) for k, e in zip(z["n"], eps)):
            return
        x, off = z["x"], np.concatenate([[0], np.cumsum(z["n"])])
    for i, e in enumerate(eps):
        e["x"] = x[off[i]:off[i + 1]]


def save_features(eps: list[dict], path) -> None:
    """The featurized ticks of a draw (``x``) beside its ``.npz`` (``<name>.features.npz``)."""
    np.savez_compressed(_feature_cache(path), x=np.concatenate([e["x"] for e in eps]),
                        n=np.array([len(e["t"]) for e in eps]), features=np.array(N_FEATURES))


def collect_draws(suite: str, seeds, episodes, workers: int, data=None) -> tuple[list[dict], list[str], list[dict]]:
    """Episodes of every draw of ``suite`` (``seeds``: ``null`` = the suite's own seed, else a
    ``--seed``-style re-draw; ``episodes``: one count or one per draw, ``null`` = all).  ``data``: one
    ``.npz`` per draw (:func:`save_data`): loaded when it exists, else the draw is collected and saved there."""
    seeds = list(seeds)
    eps_n = list(episodes) if isinstance(episodes, (list, tuple)) else [episodes] * len(seeds)
    paths = list(data) if isinstance(data, (list, tuple)) else ([data] * len(seeds) if data is None else [data])
    if len(eps_n) != len(seeds) or len(paths) != len(seeds):
        raise ValueError("seeds, episodes and data need one entry per draw")
    out, names, info = [], None, []
    for seed, n, path in zip(seeds, eps_n, paths):
        t0 = time.perf_counter()
        if path is not None and Path(path).exists():
            eps, nm = load_data(path)
            if n is not None:
                eps = eps[:int(n)]
            collect_s = None
            _load_features(eps, path)
        else:
            eps, nm = collect(suite, n, workers, seed=seed), _obs_names()
            collect_s = time.perf_counter() - t0
            if path is not None:
                save_data(eps, path, nm)
        if names is not None and nm != names:
            raise ValueError(f"draw {seed}: other observation names")
        names = nm
        for e in eps:
            e["draw"] = seed
        out += eps
        info.append({"seed": seed, "episodes": len(eps), "falls": sum(e["fell"] for e in eps),
                     "recoverable": sum(e["fell"] and e["t_last"] is not None for e in eps), "collect_s": collect_s})
    return out, names, info


def _training_episodes(suite, episodes, workers, data, seeds, save_data_to):
    """The featurised training episodes: collected (or loaded from ``data``), one or several draws.
    Returns (episodes, observation names, draws, collection s, featurisation s)."""
    t0 = time.perf_counter()
    if seeds is not None:
        eps, names, draws = collect_draws(suite, seeds, episodes, workers, data)
        t_collect = sum(d["collect_s"] or 0.0 for d in draws) or None
    elif data is not None and Path(data).exists():
        eps, names = load_data(data)
        t_collect, draws = None, None
    else:
        eps, names = collect(suite, episodes, workers), _obs_names()
        t_collect, draws = time.perf_counter() - t0, None
        if save_data_to is not None:
            save_data(eps, save_data_to, names)
    t1 = time.perf_counter()
    missing = seeds is not None and any("x" not in e for e in eps)
    featurize(eps, names)
    t_feat = time.perf_counter() - t1
    if missing and isinstance(data, (list, tuple)):
        for seed_d, path in zip(seeds, data):
            if path is not None:
                save_features([e for e in eps if e["draw"] == seed_d], path)
    return eps, names, draws, t_collect, t_feat


def train_learned_detector(out_path: str | Path = MODELS_DIR / "detector_cnn.pt", episodes=None,
                           seed: int = 0, minutes: float = 6.0, suite: str = "detect-train", workers: int = 1,
                           horizon_s: float = 3.0, min_timely: float | str = 0.95, val_frac: float = 1 / 3,
                           window: int = 50, channels: int = 32, kernel: int = 5, dilations=(1, 2, 4),
                           neg_stride: int = 4, max_epochs: int = 30, data=None,
                           save_data_to: str | Path | None = None, seeds=None, label_mode: str = "fall",
                           pre_s: float = 2.0, post_weight: float = 0.25, unrecoverable_weight: float = 0.5,
                           pos_stride: int = 1, folds: int = 0, es_frac: float = 0.15, patience: int = 4,
                           dropout: float = 0.0, lr: float = 2e-3, weight_decay: float = 1e-4,
                           aug_noise: float = 0.0, ttf_scale_s: float | None = None, ttf_horizon_s: float = 15.0,
                           ttf_weight: float = 1.0) -> dict:
    """Collect ``suite`` (or load ``data``), train, calibrate, write ``out_path`` (+ ``.json``); return the
    JSON record.

    ``folds: 0`` (v2): one network on a ``val_frac`` split, the threshold on the validation episodes.
    ``folds: K`` (v3): K-fold cross-fitting over all episodes (stratified, :func:`stratified_folds`): member
    k trains on the other folds (early-stopped on ``es_frac`` of them) and scores fold k; the threshold is
    chosen on these out-of-fold scores of every episode; the detector is the K members' mean logit.
    ``min_timely: fasm`` = the paper's ``fasm`` detector's timely rate on the same episodes (the target:
    timely equal to fasm's).  ``seeds``: several draws of ``suite`` (:func:`collect_draws`)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    eps, names, draws, t_collect, t_feat = _training_episodes(suite, episodes, workers, data, seeds, save_data_to)
    cfg = {"window": int(window), "channels": int(channels), "kernel": int(kernel), "dilations": [int(d) for d in dilations],
           "horizon_s": horizon_s, "features": N_FEATURES}
    if dropout > 0:
        cfg["dropout"] = float(dropout)
    ttf = None
    if ttf_scale_s is not None:                  # the time-to-fall head (learned.n_heads)
        cfg["ttf_scale_s"] = float(ttf_scale_s)
        ttf = {"horizon_s": float(ttf_horizon_s), "scale_s": float(ttf_scale_s), "weight": float(ttf_weight)}
    lab = {"label_mode": label_mode, "horizon_s": horizon_s, "pre_s": pre_s, "post_weight": post_weight,
           "unrecoverable_weight": unrecoverable_weight, "neg_stride": neg_stride, "pos_stride": pos_stride}
    if folds and folds > 1:
        return _train_cross_fitted(eps, names, cfg, lab, rng, seed, out_path, suite, draws, t_collect, t_feat,
                                   min_timely, folds, es_frac, patience, dropout, lr, weight_decay, aug_noise,
                                   max_epochs, minutes, ttf)
    if ttf is not None:
        raise ValueError("the time-to-fall head (ttf_scale_s) needs cross-fitting (folds >= 2)")
    return _train_split(eps, names, cfg, rng, seed, out_path, suite, t_collect, t_feat, min_timely, val_frac,
                        horizon_s, neg_stride, lr, weight_decay, max_epochs, minutes)


def _train_split(eps, names, cfg, rng, seed, out_path, suite, t_collect, t_feat, min_timely, val_frac,
                 horizon_s, neg_stride, lr, weight_decay, max_epochs, minutes) -> dict:
    """v2 (``folds: 0``): one network on a ``val_frac`` split, the threshold on the validation episodes."""
    order = rng.permutation(len(eps))
    n_val = max(1, int(round(len(eps) * val_frac)))
    val, tr = [eps[i] for i in order[:n_val]], [eps[i] for i in order[n_val:]]
    w = cfg["window"]
    allx = np.concatenate([ep["x"] for ep in tr])
    mean, std = allx.mean(0), allx.std(0) + 1e-3
    # windows as indices into one padded, normalised array (memory: ticks × features, not × window)
    xs, idx, ys, off = [], [], [], 0
    for ep in tr:
        y, keep = _labels(ep, horizon_s, neg_stride)
        xs.append((_padded(ep, w) - mean[None]) / std[None])
        idx.append(_window_index(len(ep["t"]), w)[keep] + off)
        ys.append(y[keep])
        off += len(ep["t"]) + w - 1
    XA = torch.from_numpy(np.concatenate(xs).astype(np.float32))
    I, Y = np.concatenate(idx), np.concatenate(ys)
    net = build_net(cfg)
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=weight_decay)
    pos_w = torch.tensor(float((1 - Y).sum() / max(Y.sum(), 1.0)))
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=pos_w)
    It, Yt = torch.from_numpy(I), torch.from_numpy(Y)
    t_train0, epoch, losses = time.perf_counter(), 0, []
    while time.perf_counter() - t_train0 < 60.0 * minutes and epoch < max_epochs:
        perm = torch.from_numpy(rng.permutation(len(It)))
        tot = 0.0
        for b in range(0, len(perm), 512):
            i = perm[b:b + 512]
            xb = XA[It[i]].transpose(1, 2)           # (batch, features, window)
            opt.zero_grad()
            loss = loss_fn(net(xb)[:, 0], Yt[i])
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(i)
        losses.append(tot / len(perm))
        epoch += 1
    net.eval()
    t_train = time.perf_counter() - t_train0
    if min_timely == "fasm":
        min_timely = operating_point(fasm_scores(val, names), val, 0.0)["timely"]
    cal = calibrate(_episode_scores(net, val, cfg, mean, std), val, float(min_timely))
    rec = {**cfg, "mean": mean.tolist(), "std": std.tolist(), "threshold": cal["threshold"],
           "threshold_rule": cal["rule"] + " (validation split of the training suite; test suites never used)",
           "training": {"suite": suite, "episodes": len(eps), "train_episodes": len(tr), "val_episodes": len(val),
                        "windows": int(len(I)), "positive_frac": float(Y.mean()), "epochs": epoch,
                        "loss": losses, "seed": seed, "collect_s": t_collect, "featurize_s": t_feat,
                        "train_s": t_train, "torch_threads": torch.get_num_threads(), **cal}}
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(net.state_dict(), out)
    out.with_suffix(".json").write_text(json.dumps(rec, indent=1))
    return rec


def _train_cross_fitted(eps, names, cfg, lab, rng, seed, out_path, suite, draws, t_collect, t_feat, min_timely,
                        folds, es_frac, patience, dropout, lr, weight_decay, aug_noise, max_epochs, minutes,
                        ttf=None) -> dict:
    allx = np.concatenate([ep["x"] for ep in eps])       # normalisation: every episode's ticks (no labels)
    mean, std = allx.mean(0), allx.std(0) + 1e-3
    fold = stratified_folds(eps, folds, rng)
    members, oof, oof_ttf, logs = [], [None] * len(eps), [None] * len(eps), []
    head = {"horizon_s": ttf["horizon_s"], "scale_s": ttf["scale_s"]} if ttf else None
    t_train0 = time.perf_counter()
    for k in range(folds):
        rest = np.flatnonzero(fold != k)
        es_mask = stratified_folds([eps[i] for i in rest], max(2, round(1 / es_frac)), rng) == 0
        tr = [eps[i] for i in rest[~es_mask]]
        es = [eps[i] for i in rest[es_mask]]
        net, log = fit_member(tr, es, cfg, mean, std, lab, seed + k, lr=lr, weight_decay=weight_decay,
                              aug_noise=aug_noise, max_epochs=max_epochs, patience=patience,
                              minutes=minutes / folds, ttf=head, ttf_weight=ttf["weight"] if ttf else 1.0)
        held = np.flatnonzero(fold == k)
        sc, tt = _episode_scores(net, [eps[i] for i in held], cfg, mean, std, with_ttf=True)
        for i, s, t in zip(held, sc, tt):
            oof[i], oof_ttf[i] = s, t
        members.append(net)
        logs.append({"fold": k, "train_episodes": len(tr), "es_episodes": len(es), "held_out": int(held.size), **log})
    t_train = time.perf_counter() - t_train0
    fasm = operating_point(fasm_scores(eps, names), eps, 0.0)
    target = fasm["timely"] if min_timely == "fasm" else float(min_timely)
    cal = calibrate(oof, eps, target)
    rule = (f"highest threshold whose out-of-fold timely rate (max score up to t_last over the recoverable falls "
            f"of all {len(eps)} training-draw episodes, each scored by the member that did not train on it) is "
            f">= {target:g}" + (" = the paper's fasm timely rate on the same episodes" if min_timely == "fasm" else "")
            + "; applied to the members' mean logit; test suites never used")
    if ttf:
        cal.update({"oof_" + k: v for k, v in ttf_error_at_fire(oof, oof_ttf, eps, cal["threshold"]).items()})
    rec = {**cfg, "members": folds, "mean": mean.tolist(), "std": std.tolist(), "threshold": cal["threshold"],
           "threshold_rule": rule, "labels": lab, **({"ttf_head": ttf} if ttf else {}),
           "training": {"suite": suite, "draws": draws, "episodes": len(eps), "folds": folds, "seed": seed,
                        "lr": lr, "weight_decay": weight_decay, "aug_noise": aug_noise, "dropout": dropout,
                        "es_frac": es_frac, "patience": patience, "members": logs, "collect_s": t_collect,
                        "featurize_s": t_feat, "train_s": t_train, "torch_threads": torch.get_num_threads(),
                        **{("oof_" + k[4:] if k.startswith("val_") else k): v for k, v in cal.items()},
                        "fasm_oof_far": fasm["far"], "fasm_oof_timely": fasm["timely"], "fasm_oof_auc": fasm["auc"],
                        "oof_recoverable_pre_max": sorted(
                            [[e["scenario"], round(float(s[e["t"] <= e["t_last"]].max()), 4)]
                             for s, e in zip(oof, eps) if e["fell"] and e["t_last"] is not None], key=lambda r: r[1])[:10],
                        "oof_safe_max_top": sorted([[e["scenario"], round(float(s.max()), 4)]
                                                    for s, e in zip(oof, eps) if not e["fell"]], key=lambda r: -r[1])[:10]}}
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({f"m{i}.{k}": v for i, net in enumerate(members) for k, v in net.state_dict().items()}, out)
    out.with_suffix(".json").write_text(json.dumps(rec, indent=1))
    return rec


def run_from_config(cfg: dict) -> dict:
    """``python train.py --task detector [--config configs/detector.yaml]``: the YAML's keys are
    :func:`train_learned_detector`'s keyword arguments (plus ``threads``)."""
    cfg = dict(cfg)
    torch.set_num_threads(int(cfg.pop("threads", 1)))
    if isinstance(cfg.get("data"), str) and "," in cfg["data"]:
        cfg["data"] = cfg["data"].split(",")                # one .npz per draw (``seeds:``)
    for k in ("out_path", "data", "save_data_to"):       # relative paths: from the repository root
        v = cfg.get(k)
        if isinstance(v, (list, tuple)):
            cfg[k] = [x if x is None or Path(x).is_absolute() else MODELS_DIR.parent / x for x in v]
        elif v is not None and not Path(v).is_absolute():
            cfg[k] = MODELS_DIR.parent / v
    rec = train_learned_detector(**cfg)
    t = rec["training"]
    if "members" in rec:
        print(f"trained {rec['members']} cross-fitted members ({sum(m['epochs'] for m in t['members'])} epochs in all) "
              f"in {t['train_s']:.0f} s (collect {t['collect_s'] or 0:.0f} s, featurize {t['featurize_s']:.0f} s); "
              f"threshold {rec['threshold']:.3f}: out-of-fold FAR {t['oof_far']:.3f} (fasm {t['fasm_oof_far']:.3f}), "
              f"timely {t['oof_timely']:.3f} ({t['oof_recoverable']} recoverable), AUC {t['oof_auc']:.3f} "
              f"(fasm {t['fasm_oof_auc']:.3f})" + (
                  f"; time to fall at the first fire: median error {t['oof_ttf_error_median_s']:.2f} s, median "
                  f"lead {t['oof_lead_median_s']:.2f} s ({t['oof_ttf_falls']} falls)" if "oof_ttf_falls" in t else ""))
    else:
        print(f"trained {t['epochs']} epochs on {t['windows']} windows in {t['train_s']:.0f} s "
              f"(collect {t['collect_s'] or 0:.0f} s); threshold {rec['threshold']:.3f}: validation FAR {t['val_far']:.3f}, "
              f"timely {t['val_timely']:.3f} ({t['val_recoverable']} recoverable), AUC {t['val_auc']:.3f}")
    return rec


def main(argv=None) -> None:
    import argparse
    p = argparse.ArgumentParser(description="train the learned tip-over detector (1D CNN) on detect-train")
    p.add_argument("--out", default=str(MODELS_DIR / "detector_cnn.pt"))
    p.add_argument("--suite", default="detect-train")
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--minutes", type=float, default=6.0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--data", default=None, help="an .npz of collected episodes to train on (skips the collection)")
    p.add_argument("--save-data", default=None, help="write the collected episodes to this .npz")
    p.add_argument("--collect-only", action="store_true", help="collect --suite [--draw-seed] into --save-data and stop")
    p.add_argument("--draw-seed", type=int, default=None, help="a --seed-style re-draw of --suite (training seeds only)")
    p.add_argument("--detectors", default="", help="with --collect-only: built-ins scored on the same rollouts")
    p.add_argument("--records-out", default=None, help="with --collect-only: their detection_episodes.jsonl")
    a = p.parse_args(argv)
    if a.collect_only:
        if not a.save_data:
            p.error("--collect-only needs --save-data")
        if not a.suite.endswith("-train"):
            p.error(f"--suite {a.suite}: the learned detector trains on training draws (a '-train' suite) only")
        t0 = time.perf_counter()
        eps = collect(a.suite, a.episodes, a.workers, seed=a.draw_seed,
                      detectors=[d for d in a.detectors.split(",") if d], records_to=a.records_out)
        save_data(eps, a.save_data, _obs_names())
        print(f"collected {len(eps)} episodes ({sum(e['fell'] for e in eps)} falls, "
              f"{sum(e['fell'] and e['t_last'] is not None for e in eps)} recoverable) in "
              f"{time.perf_counter() - t0:.0f} s -> {a.save_data}")
        return
    run_from_config({"out_path": a.out, "episodes": a.episodes, "seed": a.seed, "minutes": a.minutes, "suite": a.suite,
                     "workers": a.workers, "threads": a.threads, "data": a.data, "save_data_to": a.save_data})


if __name__ == "__main__":
    main()
