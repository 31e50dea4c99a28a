"""``learned``: a small 1D CNN over the last 0.5 s (25 ticks) of normalised sensor features.

Features per tick (observation only, 34): the world vertical in the body frame from the IMU quaternion
(3), gyro (3), accelerometer / g (3), the 18 body-frame foot forces (units of m·g), the 6 contact
flags and the estimated FASM margin / 45° (clipped to [−2, 2]).  Score: the network's logit
(higher = tipping); it fires at ``threshold``.

Training (:func:`train_learned_detector`, CLI :func:`main`) on ``detect-train`` (a different seed from
``detect``): one no-intervention rollout per episode; a tick is *positive* in an episode that falls,
from ``horizon_s`` before the fall on, *negative* in an episode that does not fall, and left out
(ambiguous) earlier in a falling episode.  80 % of the episodes train, 20 % validate: the threshold is
the lowest logit whose episode-level false-alarm rate on the validation episodes is ≤ ``target_far``.

Files: ``models/detector_cnn.pt`` (a plain ``state_dict``) and ``models/detector_cnn.json`` (architecture,
feature normalisation, threshold, training record); loaded with ``torch.load(weights_only=True)`` into
a network built from the JSON — no pickled code.  Needs torch (the ``train`` extra).
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import time
from collections import deque
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hexatip_gym.detectors.builtin import _Base, up_in_body
from hexatip_gym.params import G

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
N_FEATURES = 34


class FeatureMap:
    """Observation → the 34 features of one tick."""

    def __init__(self, obs_names: list[str]):
        ix = {n: i for i, n in enumerate(obs_names)}
        self.i_quat = [ix[n] for n in ("imu_qw", "imu_qx", "imu_qy", "imu_qz")]
        self.i_rest = ([ix[f"gyro_{a}"] for a in "xyz"] + [ix[f"acc_{a}"] for a in "xyz"]
                       + [ix[f"force_{a}{n}"] for n in range(1, 7) for a in "xyz"] + [ix[f"contact{n}"] for n in range(1, 7)])
        self.i_margin = ix["fasm_est_deg"]
        self.scale = np.ones(len(self.i_rest))
        self.scale[3:6] = 1.0 / G

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=float)
        return np.concatenate([up_in_body(obs[self.i_quat]), obs[self.i_rest] * self.scale,
                               [float(np.clip(obs[self.i_margin] / 45.0, -2.0, 2.0))]])


def build_net(cfg: dict) -> nn.Module:
    c, k = int(cfg["channels"]), int(cfg["kernel"])
    return nn.Sequential(nn.Conv1d(N_FEATURES, c, k), nn.ReLU(), nn.Conv1d(c, c, k, dilation=2), nn.ReLU(),
                         nn.AdaptiveAvgPool1d(1), nn.Flatten(), nn.Linear(c, 1))


def load_model(weights: str | Path) -> tuple[nn.Module, dict]:
    """(network, config) from ``<name>.pt`` (state_dict, ``weights_only=True``) and ``<name>.json``."""
    p = Path(weights)
    if not p.is_absolute() and not p.exists():
        p = MODELS_DIR / p
    cfg = json.loads(p.with_suffix(".json").read_text())
    net = build_net(cfg)
    net.load_state_dict(torch.load(p, weights_only=True, map_location="cpu"))
    net.eval()
    return net, cfg


class LearnedDetector(_Base):
    name = "learned"

    def __init__(self, obs_names, robot, dt, weights: str = "detector_cnn.pt", threshold: float | None = None):
        self.net, self.cfg = load_model(weights)
        super().__init__(obs_names, robot, dt, self.cfg["threshold"] if threshold is None else threshold)
        self.features = FeatureMap(obs_names)
        self.mean = np.asarray(self.cfg["mean"], dtype=np.float32)
        self.std = np.asarray(self.cfg["std"], dtype=np.float32)
        self.window = int(self.cfg["window"])
        self.buf: deque = deque(maxlen=self.window)

    def reset(self) -> None:
        self.buf.clear()

    def update(self, obs) -> float:
        f = (self.features(obs).astype(np.float32) - self.mean) / self.std
        if not self.buf:
            self.buf.extend([f] * self.window)       # pad the first window with the first tick
        self.buf.append(f)
        x = torch.from_numpy(np.stack(self.buf, axis=1)[None])
        with torch.no_grad():
            return float(self.net(x)[0, 0])


# ------------------------------------------------------------------------------------------- training
def _collect_episode(job) -> dict:
    """One no-intervention rollout → per-tick features, times, would_fall, t_fall."""
    import gymnasium as gym

    from hexatip_gym.commands import NOOP

    sc, env_seed = job
    env = gym.make(sc.env_id, scenario=sc, counterfactual=False)
    obs, info = env.reset(seed=env_seed, options={"scenario": sc})
    fmap = FeatureMap(env.unwrapped.obs_names)
    feats, times = [], []
    while True:
        feats.append(fmap(obs))
        times.append(float(info["time"]))
        obs, _, term, trunc, info = env.step(NOOP)
        if term or trunc:
            break
    env.close()
    fell = bool(info["fallen"] or info.get("sim_error"))
    return {"x": np.asarray(feats, np.float32), "t": np.asarray(times), "fell": fell,
            "t_fall": float(info["time"]) if fell else None}


def collect(suite: str, episodes: int | None, workers: int, seed: int | None = None) -> list[dict]:
    from tqdm import tqdm

    from hexatip_gym.scenarios import suite_label, suite_scenarios, suite_seed
    scs = suite_scenarios(suite, seed=seed, episodes=episodes)
    label = suite_label(suite) if seed is None else f"{suite_label(suite)}@{int(seed)}"
    jobs = [(sc, suite_seed(label, i)) for i, sc in enumerate(scs)]
    if workers > 1:
        with mp.get_context("spawn").Pool(workers) as pool:
            return list(tqdm(pool.imap(_collect_episode, jobs), total=len(jobs), desc=f"collect {label}"))
    return [_collect_episode(j) for j in tqdm(jobs, desc=f"collect {label}")]


def _windows(ep: dict, w: int) -> np.ndarray:
    """All windows (n, F, w) of an episode, the first ones padded with its first tick."""
    x = np.concatenate([np.repeat(ep["x"][:1], w - 1, axis=0), ep["x"]])
    idx = np.arange(len(ep["x"]))[:, None] + np.arange(w)[None]
    return x[idx].transpose(0, 2, 1)


def _labels(ep: dict, horizon_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(y, keep) per tick: see the module docstring."""
    n = len(ep["t"])
    if not ep["fell"]:
        return np.zeros(n, np.float32), np.arange(n) % 2 == 0     # every second tick (memory)
    pos = ep["t"] >= ep["t_fall"] - horizon_s
    return pos.astype(np.float32), pos


def _episode_scores(net, eps, cfg, mean, std) -> list[np.ndarray]:
    out = []
    with torch.no_grad():
        for ep in eps:
            x = (_windows(ep, cfg["window"]) - mean[None, :, None]) / std[None, :, None]
            out.append(net(torch.from_numpy(x.astype(np.float32)))[:, 0].numpy())
    return out


def _calibrate(scores, eps, target_far: float, deadline_s: float) -> dict:
    """Lowest threshold with validation FAR ≤ target; its rate of falls caught ≥ deadline_s before the fall."""
    safe = np.array([s.max() for s, e in zip(scores, eps) if not e["fell"]])
    falls = np.array([s[e["t"] <= e["t_fall"] - deadline_s].max() if (e["t"] <= e["t_fall"] - deadline_s).any()
                      else -np.inf for s, e in zip(scores, eps) if e["fell"]])
    cands = np.sort(np.concatenate([safe, falls[np.isfinite(falls)], [np.inf]]))
    th = next(float(c) + 1e-6 for c in cands if (safe >= c + 1e-6).mean() <= target_far) if safe.size else 0.0
    return {"threshold": th, "val_far": float((safe >= th).mean()) if safe.size else math.nan,
            "val_caught_1s": float((falls >= th).mean()) if falls.size else math.nan,
            "val_safe": int(safe.size), "val_falls": int(falls.size)}


def train_learned_detector(out_path: str | Path = MODELS_DIR / "detector_cnn.pt", episodes: int | None = None,
                           seed: int = 0, minutes: float = 5.0, suite: str = "detect-train", workers: int = 2,
                           horizon_s: float = 3.0, target_far: float = 0.05, data: list[dict] | None = None) -> dict:
    """Collect ``suite`` (first ``episodes``), train the CNN for at most ``minutes``, calibrate the threshold
    on the validation split, write ``out_path`` (+ ``.json``); return the JSON record."""
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    eps = data if data is not None else collect(suite, episodes, workers)
    t_collect = time.perf_counter() - t0
    order = rng.permutation(len(eps))
    n_val = max(1, len(eps) // 5)
    val, tr = [eps[i] for i in order[:n_val]], [eps[i] for i in order[n_val:]]
    cfg = {"window": 25, "channels": 32, "kernel": 5, "horizon_s": horizon_s, "features": N_FEATURES}
    xs, ys = [], []
    for ep in tr:
        y, keep = _labels(ep, horizon_s)
        xs.append(_windows(ep, cfg["window"])[keep])
        ys.append(y[keep])
    X, Y = np.concatenate(xs), np.concatenate(ys)
    allx = np.concatenate([ep["x"] for ep in tr])
    mean, std = allx.mean(0), allx.std(0) + 1e-3
    X = ((X - mean[None, :, None]) / std[None, :, None]).astype(np.float32)
    net = build_net(cfg)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3, weight_decay=1e-4)
    pos_w = torch.tensor(float((1 - Y).sum() / max(Y.sum(), 1.0)))
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=pos_w)
    Xt, Yt = torch.from_numpy(X), torch.from_numpy(Y)
    t_train0, epoch, losses = time.perf_counter(), 0, []
    while time.perf_counter() - t_train0 < 60.0 * minutes and epoch < 30:
        perm = torch.from_numpy(rng.permutation(len(Xt)))
        tot = 0.0
        for b in range(0, len(perm), 512):
            i = perm[b:b + 512]
            opt.zero_grad()
            loss = loss_fn(net(Xt[i])[:, 0], Yt[i])
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(i)
        losses.append(tot / len(perm))
        epoch += 1
    net.eval()
    t_train = time.perf_counter() - t_train0
    cal = _calibrate(_episode_scores(net, val, cfg, mean, std), val, target_far, deadline_s=1.0)
    rec = {**cfg, "mean": mean.tolist(), "std": std.tolist(), "threshold": cal["threshold"],
           "training": {"suite": suite, "episodes": len(eps), "train_episodes": len(tr), "windows": int(len(X)),
                        "positive_frac": float(Y.mean()), "epochs": epoch, "loss": losses, "seed": seed,
                        "collect_s": t_collect, "train_s": t_train, **cal}}
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(net.state_dict(), out)
    out.with_suffix(".json").write_text(json.dumps(rec, indent=1))
    return rec


def main(argv=None) -> None:
    import argparse
    p = argparse.ArgumentParser(description="train the learned tip-over detector (1D CNN) on detect-train")
    p.add_argument("--out", default=str(MODELS_DIR / "detector_cnn.pt"))
    p.add_argument("--suite", default="detect-train")
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--minutes", type=float, default=5.0)
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    torch.set_num_threads(max(1, a.workers))
    rec = train_learned_detector(a.out, a.episodes, a.seed, a.minutes, a.suite, a.workers)
    t = rec["training"]
    print(f"trained {t['epochs']} epochs on {t['windows']} windows in {t['train_s']:.0f} s "
          f"(collect {t['collect_s']:.0f} s); threshold {rec['threshold']:.3f}: validation FAR {t['val_far']:.3f}, "
          f"falls caught ≥ 1 s ahead {t['val_caught_1s']:.3f}")


if __name__ == "__main__":
    main()
