"""Training of the ``learned`` detector (:mod:`hexatip_gym.detectors.learned`: features, network, rule).

``python train.py --task detector [--config configs/detector.yaml]`` or ``python -m
hexatip_gym.detectors.train_learned``.  Kept apart from the detector itself: it uses
:mod:`hexatip_gym.detection` (the labelled rollouts), which uses the detectors.
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hexatip_gym.detection import auc_mann_whitney, run_episode
from hexatip_gym.detectors.learned import MODELS_DIR, N_FEATURES, FeatureMap, build_net


def collect(suite: str, episodes: int | None, workers: int, seed: int | None = None) -> list[dict]:
    """Labelled no-intervention rollouts (:func:`hexatip_gym.detection.run_episode` with no detector,
    keeping the observations): per episode ``obs``, ``times``, ``would_fall``, ``t_fall``, ``t_last``."""
    from tqdm import tqdm

    from hexatip_gym.scenarios import suite_label, suite_scenarios, suite_seed
    scs = suite_scenarios(suite, seed=seed, episodes=episodes)
    label = suite_label(suite) if seed is None else f"{suite_label(suite)}@{int(seed)}"
    jobs = [(label, i, sc, (), suite_seed(label, i), True) for i, sc in enumerate(scs)]
    if workers > 1:
        with mp.get_context("spawn").Pool(workers) as pool:
            recs = list(tqdm(pool.imap(run_episode, jobs), total=len(jobs), desc=f"collect {label}"))
    else:
        recs = [run_episode(j) for j in tqdm(jobs, desc=f"collect {label}")]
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
        e["x"] = np.asarray([fmap(o) for o in e["obs"]], np.float32)


def _window_index(n: int, w: int) -> np.ndarray:
    """(n, w) indices into the episode's ticks padded in front with w − 1 copies of its first tick."""
    return np.arange(n)[:, None] + np.arange(w)[None]


def _padded(ep: dict, w: int) -> np.ndarray:
    return np.concatenate([np.repeat(ep["x"][:1], w - 1, axis=0), ep["x"]])


def _labels(ep: dict, horizon_s: float, neg_stride: int) -> tuple[np.ndarray, np.ndarray]:
    """(y, keep) per tick: see the module docstring (every ``neg_stride``-th tick of a safe episode)."""
    n = len(ep["t"])
    if not ep["fell"]:
        return np.zeros(n, np.float32), np.arange(n) % neg_stride == 0
    pos = ep["t"] >= ep["t_fall"] - horizon_s
    return pos.astype(np.float32), pos


def _episode_scores(net, eps, cfg, mean, std) -> list[np.ndarray]:
    out, w = [], int(cfg["window"])
    with torch.no_grad():
        for ep in eps:
            xp = (_padded(ep, w) - mean[None]) / std[None]
            xw = xp[_window_index(len(ep["t"]), w)].transpose(0, 2, 1)
            out.append(torch.cat([net(torch.from_numpy(xw[b:b + 4096].astype(np.float32)))[:, 0]
                                  for b in range(0, len(xw), 4096)]).numpy())
    return out


def calibrate(scores, eps, min_timely: float) -> dict:
    """The highest threshold (lowest validation FAR) whose validation timely rate is ≥ ``min_timely``.

    Timely: a recoverable fall (``t_last`` known) whose max score up to ``t_last`` reaches θ; false alarm:
    a safe episode whose max score reaches θ (as :mod:`hexatip_gym.detection` scores them)."""
    safe = np.array([s.max() for s, e in zip(scores, eps) if not e["fell"]])
    pre = np.array([s[e["t"] <= e["t_last"]].max() for s, e in zip(scores, eps)
                    if e["fell"] and e["t_last"] is not None])
    caught_1s = np.array([s[e["t"] <= e["t_fall"] - 1.0].max() if (e["t"] <= e["t_fall"] - 1.0).any() else -np.inf
                          for s, e in zip(scores, eps) if e["fell"]])
    th = -math.inf
    if pre.size:
        # θ = a pre-deadline max itself: the largest one with ≥ min_timely of them at or above it
        ps = np.sort(pre)[::-1]
        k = int(math.ceil(min_timely * ps.size - 1e-9))
        th = float(ps[max(k, 1) - 1])
    return {"threshold": th, "rule": f"highest threshold with validation timely rate >= {min_timely}",
            "val_far": float((safe >= th).mean()) if safe.size else math.nan,
            "val_timely": float((pre >= th).mean()) if pre.size else math.nan,
            "val_auc": auc_mann_whitney(pre, safe),
            "val_caught_1s": float((caught_1s >= th).mean()) if caught_1s.size else math.nan,
            "val_safe": int(safe.size), "val_falls": int(caught_1s.size), "val_recoverable": int(pre.size)}


def train_learned_detector(out_path: str | Path = MODELS_DIR / "detector_cnn.pt", episodes: int | None = None,
                           seed: int = 0, minutes: float = 6.0, suite: str = "detect-train", workers: int = 1,
                           horizon_s: float = 3.0, min_timely: float = 0.95, val_frac: float = 1 / 3,
                           window: int = 50, channels: int = 32, kernel: int = 5, dilations=(1, 2, 4),
                           neg_stride: int = 4, max_epochs: int = 30, data: str | Path | None = None,
                           save_data_to: str | Path | None = None) -> dict:
    """Collect ``suite`` (first ``episodes``; or load ``data``, an ``.npz`` of :func:`save_data`), train the
    CNN for at most ``minutes``, calibrate the threshold on the validation split, write ``out_path``
    (+ ``.json``); return the JSON record."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    if data is not None and Path(data).exists():
        eps, names = load_data(data)
        t_collect = None
    else:
        eps, names = collect(suite, episodes, workers), _obs_names()
        t_collect = time.perf_counter() - t0
        if save_data_to is not None:
            save_data(eps, save_data_to, names)
    t1 = time.perf_counter()
    featurize(eps, names)
    t_feat = time.perf_counter() - t1
    order = rng.permutation(len(eps))
    n_val = max(1, int(round(len(eps) * val_frac)))
    val, tr = [eps[i] for i in order[:n_val]], [eps[i] for i in order[n_val:]]
    cfg = {"window": int(window), "channels": int(channels), "kernel": int(kernel), "dilations": [int(d) for d in dilations],
           "horizon_s": horizon_s, "features": N_FEATURES}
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
    opt = torch.optim.Adam(net.parameters(), lr=2e-3, weight_decay=1e-4)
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
    cal = calibrate(_episode_scores(net, val, cfg, mean, std), val, min_timely)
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


def run_from_config(cfg: dict) -> dict:
    """``python train.py --task detector [--config configs/detector.yaml]``: the YAML's keys are
    :func:`train_learned_detector`'s keyword arguments (plus ``threads``)."""
    cfg = dict(cfg)
    torch.set_num_threads(int(cfg.pop("threads", 1)))
    for k in ("out_path", "data", "save_data_to"):       # relative paths: from the repository root
        if cfg.get(k) is not None and not Path(cfg[k]).is_absolute():
            cfg[k] = MODELS_DIR.parent / cfg[k]
    rec = train_learned_detector(**cfg)
    t = rec["training"]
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
    a = p.parse_args(argv)
    run_from_config({"out_path": a.out, "episodes": a.episodes, "seed": a.seed, "minutes": a.minutes, "suite": a.suite,
                     "workers": a.workers, "threads": a.threads, "data": a.data, "save_data_to": a.save_data})


if __name__ == "__main__":
    main()
