"""``learned``: a small 1D CNN over the last second (50 ticks) of normalised sensor features.

Features per tick (observation only, 37): the world vertical in the body frame from the IMU quaternion
(3), gyro (3), accelerometer / g (3), the 18 body-frame foot forces (units of m·g), the 6 contact
flags, the estimated FASM margin / 45° (clipped to [−2, 2]) and three physics features of the support
polygon from the same observation: the body tilt (rad), the ``zmp`` detector's centre-of-pressure score
and the ``nesm`` detector's energy margin (m, both clipped to [−2, 2]).  Score: the network's logit
(higher = tipping); it fires at ``threshold``.  A model with ``ttf_scale_s`` in its JSON has a second
output, the predicted time to the fall (``t_fall − t`` on falls), read by :meth:`LearnedDetector.time_to_fall`
and scored as ``ttf_error_median_s`` at the detection time.

Training (:mod:`hexatip_gym.detectors.train_learned`; ``python train.py --task detector`` or ``python -m
hexatip_gym.detectors.train_learned``) on draws of a training suite (v4, shipped: ``detect-v2-train``, its
own seed 99177 and the re-draw 99178 — never a test suite nor a test ``--seed``): one labelled
no-intervention rollout per episode, exactly as :func:`hexatip_gym.detection.run_episode` scores
(``would_fall``, ``t_fall``, ``t_last`` with the suite's reference recovery).  Labels (``label_mode:
t_last``, :func:`~hexatip_gym.detectors.train_learned.tick_labels`): a recoverable fall is positive on
``[t_last − pre_s, t_last]`` (and, down-weighted, after ``t_last``), a fall with no ``t_last`` on its last
``horizon_s``, a safe episode negative; the time-to-fall head on every fall's last ``ttf_horizon_s``
(:func:`~hexatip_gym.detectors.train_learned.ttf_labels`).  K cross-fitted members (``members: K`` in the
JSON), the outputs their mean (:func:`merge_members`).  **Operating threshold** (rule recorded in the
JSON): the highest one whose *out-of-fold* timely rate over the recoverable falls of the training draws
is ≥ ``min_timely`` (v4: 0.95; v3: the ``fasm`` detector's timely rate on the same episodes) —
:func:`hexatip_gym.tuning.timely_threshold`, the rule every built-in is tuned by; the test suites are
never used.  (v2, ``folds: 0``: one network, the threshold on a validation split.)

Files: ``models/detector_cnn.pt`` (a plain ``state_dict``; v3: keys ``m<i>.<key>`` per member) and ``models/detector_cnn.json`` (architecture,
feature normalisation, threshold, training record); loaded with ``torch.load(weights_only=True)`` into
a network built from the JSON — no pickled code.  Needs torch (the ``train`` extra).
"""
from __future__ import annotations

import json
import math
import re
from collections import deque
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hexatip_gym.detectors.builtin import CopDetector, NesmDetector, _Base, up_in_body
from hexatip_gym.params import MODELS_DIR, G, RobotParams  # noqa: F401  (MODELS_DIR: train_learned)

N_FEATURES = 37


class FeatureMap:
    """Observation → the 37 features of one tick (stateless: the zmp / nesm scores are per tick)."""

    def __init__(self, obs_names: list[str], robot: RobotParams | None = None, dt: float = 0.02):
        ix = {n: i for i, n in enumerate(obs_names)}
        self.i_quat = [ix[n] for n in ("imu_qw", "imu_qx", "imu_qy", "imu_qz")]
        self.i_rest = ([ix[f"gyro_{a}"] for a in "xyz"] + [ix[f"acc_{a}"] for a in "xyz"]
                       + [ix[f"force_{a}{n}"] for n in range(1, 7) for a in "xyz"] + [ix[f"contact{n}"] for n in range(1, 7)])
        self.i_margin = ix["fasm_est_deg"]
        self.scale = np.ones(len(self.i_rest))
        self.scale[3:6] = 1.0 / G
        robot = robot or RobotParams()
        self.zmp = CopDetector(obs_names, robot, dt)
        self.nesm = NesmDetector(obs_names, robot, dt)

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=float)
        up = up_in_body(obs[self.i_quat])
        tilt = math.acos(max(-1.0, min(1.0, up[2] / max(np.linalg.norm(up), 1e-12))))
        return np.concatenate([up, obs[self.i_rest] * self.scale,
                               [float(np.clip(obs[self.i_margin] / 45.0, -2.0, 2.0)), tilt,
                                float(np.clip(self.zmp.update(obs), -2.0, 2.0)),
                                float(np.clip(self.nesm.update(obs), -2.0, 2.0))]])


def n_heads(cfg: dict) -> int:
    """1: the tipping logit; 2: the logit and the time-to-fall head (``ttf_scale_s`` units)."""
    return 2 if cfg.get("ttf_scale_s") is not None else 1


def build_net(cfg: dict) -> nn.Module:
    """Conv1d stack (kernel ``kernel``, dilations ``dilations``, ReLU) → mean over time → [dropout] →
    linear head: output 0 the logit; with ``ttf_scale_s`` in ``cfg`` output 1 the predicted time to the
    fall in units of ``ttf_scale_s`` (a second row of the same last layer: both read the same pooled
    features).  ``dropout`` > 0 (training only; the identity in eval mode) shifts the last layer's key."""
    c, k = int(cfg["channels"]), int(cfg["kernel"])
    layers, c_in = [], int(cfg.get("features", N_FEATURES))
    for d in cfg.get("dilations", [1, 2]):
        layers += [nn.Conv1d(c_in, c, k, dilation=int(d)), nn.ReLU()]
        c_in = c
    layers += [nn.AdaptiveAvgPool1d(1), nn.Flatten()]
    if float(cfg.get("dropout", 0.0)) > 0.0:
        layers.append(nn.Dropout(float(cfg["dropout"])))
    return nn.Sequential(*layers, nn.Linear(c, n_heads(cfg)))


def merge_members(nets: list[nn.Module], cfg: dict) -> nn.Module:
    """One network whose outputs (logit, and time to fall when present) are exactly the mean of ``nets``'
    outputs (an ensemble of :func:`build_net` members in one call): the first conv's output channels
    concatenated, the later convs grouped (one group per member), the final linear over all members'
    pooled channels with weights / K."""
    K, c = len(nets), int(cfg["channels"])
    convs = [[m for m in net if isinstance(m, nn.Conv1d)] for net in nets]
    lins = [next(m for m in net if isinstance(m, nn.Linear)) for net in nets]
    layers = []
    for j, conv0 in enumerate(convs[0]):
        merged = nn.Conv1d(conv0.in_channels if j == 0 else K * c, K * c, conv0.kernel_size[0],
                           dilation=conv0.dilation[0], groups=1 if j == 0 else K)
        with torch.no_grad():
            merged.weight.copy_(torch.cat([cv[j].weight for cv in convs]))
            merged.bias.copy_(torch.cat([cv[j].bias for cv in convs]))
        layers += [merged, nn.ReLU()]
    lin = nn.Linear(K * c, n_heads(cfg))
    with torch.no_grad():
        lin.weight.copy_(torch.cat([m.weight for m in lins], dim=1) / K)
        lin.bias.copy_(torch.stack([m.bias for m in lins]).mean(0))
    return nn.Sequential(*layers, nn.AdaptiveAvgPool1d(1), nn.Flatten(), lin).eval()


MAX_CONFIG_BYTES = 1 << 20        # the shipped JSON: 6 kB
MAX_WINDOW = 10_000               # ticks (the shipped model: 50)
MAX_CHANNELS = 1024               # per conv layer (the shipped model: 32)


def check_config(cfg, where) -> None:
    """The detector JSON must describe a network that can run and a score that can fire: positive sizes
    within the budget, a window that covers the convs' receptive field, a finite threshold, finite
    normalisation with a positive std per feature.  One-line UntrustedModelError otherwise."""
    from hexatip_gym.baselines.ppo import UntrustedModelError

    def bad(msg):
        raise UntrustedModelError(f"{where}: {msg}")

    def posint(key, hi, default=None):
        v = cfg.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or not 0 < v <= hi:
            bad(f"{key} must be an integer in 1..{hi}, got {v!r}")
        return v

    if not isinstance(cfg, dict):
        bad("not a JSON object")
    if cfg.get("features", N_FEATURES) != N_FEATURES:
        bad(f"a model over {cfg.get('features')} features; this code makes {N_FEATURES} — retrain it")
    window, k = posint("window", MAX_WINDOW), posint("kernel", 64)
    posint("channels", MAX_CHANNELS)
    if "members" in cfg:
        posint("members", 64)
    dil = cfg.get("dilations", [1, 2])
    if not isinstance(dil, list) or not 0 < len(dil) <= 16 or any(
            isinstance(d, bool) or not isinstance(d, int) or not 0 < d <= MAX_WINDOW for d in dil):
        bad(f"dilations must be 1 to 16 positive integers, got {dil!r}")
    reach = (k - 1) * sum(dil) + 1
    if reach > window:
        bad(f"window {window} is shorter than the convs' receptive field ({reach} ticks)")
    ttf = cfg.get("ttf_scale_s")
    if ttf is not None and (isinstance(ttf, bool) or not isinstance(ttf, (int, float)) or not 0 < ttf < 1e4):
        bad(f"ttf_scale_s must be a positive number of seconds, got {ttf!r}")
    thr = cfg.get("threshold")
    if isinstance(thr, bool) or not isinstance(thr, (int, float)) or not math.isfinite(thr):
        bad(f"threshold must be a finite number, got {thr!r}")
    drop = cfg.get("dropout", 0.0)
    if isinstance(drop, bool) or not isinstance(drop, (int, float)) or not 0.0 <= drop < 1.0:
        bad(f"dropout must be in [0, 1), got {drop!r}")
    for key in ("mean", "std"):
        v = cfg.get(key)
        if not (isinstance(v, list) and len(v) == N_FEATURES and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
            bad(f"{key} must be {N_FEATURES} finite numbers")
    if min(cfg["std"]) <= 0:
        bad("std must be positive for every feature")


def load_model(weights: str | Path) -> tuple[nn.Module, dict]:
    """(network, config) from ``<name>.pt`` (state_dict, ``weights_only=True``) and ``<name>.json``.

    With ``members: K`` in the JSON the state_dict holds K networks (keys ``m<i>.<key>``) and the score is
    the mean of their logits (:func:`merge_members`)."""
    from hexatip_gym.baselines.ppo import UntrustedModelError, check_archive, check_finite
    p = Path(weights)
    if not p.is_absolute() and not p.exists():
        p = MODELS_DIR / p
    check_archive(p)                             # size budget, before torch unpacks anything
    j = p.with_suffix(".json")
    if j.stat().st_size > MAX_CONFIG_BYTES:
        raise UntrustedModelError(f"{j}: over {MAX_CONFIG_BYTES >> 10} kB")
    try:
        cfg = json.loads(j.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UntrustedModelError(f"{j}: not JSON: {e}") from None
    check_config(cfg, j)
    try:
        state = torch.load(p, weights_only=True, map_location="cpu")
    except Exception as e:                       # noqa: BLE001 — torch raises UnpicklingError and others
        raise UntrustedModelError(f"{p}: not a plain weights file: {type(e).__name__}: {e}") from None
    if not isinstance(state, dict):
        raise UntrustedModelError(f"{p}: not a state_dict")
    check_finite(state, str(p))
    K = int(cfg.get("members", 1))
    prefixes = {k.split(".", 1)[0] for k in state}
    found = len(prefixes) if prefixes and all(re.fullmatch(r"m\d+", x) for x in prefixes) else None
    if "members" in cfg and found != K or "members" not in cfg and found is not None:
        raise UntrustedModelError(f"{j}: members {cfg.get('members', '(absent: one network)')} but {p} holds "
                                  f"{found or 'one network'}" + (f" ({', '.join(sorted(prefixes))})" if found else ""))
    if K == 1 and "members" not in cfg:
        net = build_net(cfg)
        net.load_state_dict(state)
        return net.eval(), cfg
    nets = []
    for i in range(K):
        net = build_net(cfg)
        net.load_state_dict({k[len(f"m{i}."):]: v for k, v in state.items() if k.startswith(f"m{i}.")})
        nets.append(net.eval())
    return merge_members(nets, cfg), cfg


class LearnedDetector(_Base):
    name = "learned"

    def __init__(self, obs_names, robot, dt, weights: str = "detector_cnn.pt", threshold: float | None = None):
        # one tiny inference per tick: torch's intra-op threads only contend with evaluate.py's worker
        # processes (2 workers × 2 threads on 2 cores ran ≈ 20× slower); as baselines/ppo.py
        torch.set_num_threads(1)
        self.net, self.cfg = load_model(weights)
        if threshold is not None and not math.isfinite(threshold):       # NaN would never fire
            raise ValueError(f"threshold must be finite, got {threshold!r}")
        super().__init__(obs_names, robot, dt, self.cfg["threshold"] if threshold is None else threshold)
        self.features = FeatureMap(obs_names, robot, dt)
        self.mean = np.asarray(self.cfg["mean"], dtype=np.float32)
        self.std = np.asarray(self.cfg["std"], dtype=np.float32)
        self.window = int(self.cfg["window"])
        self.buf: deque = deque(maxlen=self.window)
        self.ttf_scale = self.cfg.get("ttf_scale_s")
        self._ttf: float | None = None

    def reset(self) -> None:
        self.buf.clear()
        self._ttf = None

    def time_to_fall(self) -> float | None:
        """The time-to-fall head's prediction at the last :meth:`update` (s, ≥ 0), None without a head."""
        return self._ttf

    def update(self, obs) -> float:
        f = (self.features(obs).astype(np.float32) - self.mean) / self.std
        if not self.buf:
            self.buf.extend([f] * self.window)       # pad the first window with the first tick
        self.buf.append(f)
        x = torch.from_numpy(np.stack(self.buf, axis=1)[None])
        with torch.no_grad():
            out = self.net(x)[0]
        if self.ttf_scale is not None:
            self._ttf = max(0.0, float(out[1]) * float(self.ttf_scale))
        return float(out[0])
