"""A trained decision policy (``train.py``: SB3 PPO / MaskablePPO) acting on HexapodTip-v0.

``evaluate.py --policy ppo:PATH`` runs it beside the scripted baselines on the same seeded episodes.
It does what :class:`~hexatip_gym.envs.decision_env.HexapodTipDecisionEnv` does around the model, using
the same :class:`~hexatip_gym.envs.decision_features.DecisionFeaturizer`: the paper's judgment decides
*when* (S_est < ξ_f), the model picks the leg candidate and the (u, v) grid foothold from the decision
features (deterministic: the most likely action under the action mask), the swing time is eq. (15).
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from hexatip_gym.envs.decision_features import DecisionFeaturizer

from hexatip_gym.commands import NOOP


def load_model(path: str | Path):
    """An SB3 model saved by train.py (MaskablePPO when sb3-contrib can read it, else PPO)."""
    p = Path(path)
    if not p.is_file() or not zipfile.is_zipfile(p):
        raise FileNotFoundError(f"ppo:{p}: not a saved SB3 model (.zip written by train.py)")
    try:
        import torch
        torch.set_num_threads(1)            # one decision at a time; evaluate.py parallelises episodes
    except ImportError as e:
        raise ImportError("ppo:PATH needs the train extra: pip install -e '.[train]'") from e
    try:
        from sb3_contrib import MaskablePPO
        try:
            return MaskablePPO.load(p, device="cpu"), True
        except Exception:                   # noqa: BLE001 — a plain PPO archive
            pass
    except ImportError:
        pass
    try:
        from stable_baselines3 import PPO
    except ImportError as e:
        raise ImportError("ppo:PATH needs the train extra: pip install -e '.[train]'") from e
    return PPO.load(p, device="cpu"), False


class PPOPolicy:
    name = "ppo"

    def __init__(self, env, path: str | Path, n_u: int = 5, n_v: int = 5, rate_ticks: int = 5, model=None):
        u = env.unwrapped
        self.model, self.maskable = model if model is not None else load_model(path)
        self.featurizer = DecisionFeaturizer(u, rate_ticks)
        want = (len(self.featurizer.obs_names),)
        got = tuple(self.model.observation_space.shape)
        if got != want:
            raise ValueError(f"model {path} expects observations of shape {got}, the decision features have {want}")
        nvec = list(getattr(self.model.action_space, "nvec", []))
        if nvec != [3, n_u, n_v]:
            raise ValueError(f"model {path} has action space {self.model.action_space}, expected MultiDiscrete([3, {n_u}, {n_v}])")
        self.u_grid, self.v_grid = np.linspace(-1, 1, n_u), np.linspace(-1, 1, n_v)
        self.n_u, self.n_v = n_u, n_v
        self.done, self.decision = False, {}
        self.last_features: np.ndarray | None = None

    def reset(self, seed: int | None = None) -> None:
        self.featurizer.reset()
        self.done, self.decision = False, {}

    def act(self, obs) -> dict:
        if self.done:
            return NOOP
        if not self.featurizer.observe(obs):
            return NOOP
        self.done = True
        dec = self.featurizer.decide(obs)
        if isinstance(dec, str):             # no swing leg / nothing reachable: nothing to command
            return NOOP
        mask = np.concatenate([dec.mask, np.ones(self.n_u + self.n_v, dtype=bool)])
        kw = {"action_masks": mask} if self.maskable else {}
        self.last_features = dec.features
        a, _ = self.model.predict(dec.features, deterministic=True, **kw)
        k, i, j = (int(x) for x in np.asarray(a).reshape(-1))
        if not dec.mask[k]:                  # plain PPO ignores the mask: fall back to the first valid leg
            k = int(np.flatnonzero(dec.mask)[0])
        self.decision = {"leg": dec.candidates[k], "uv": (self.u_grid[i], self.v_grid[j]), "adjust_time": dec.adjust_time,
                         "paper_leg": dec.paper_decision.leg if dec.paper_decision else None}
        return dec.command(k, (self.u_grid[i], self.v_grid[j]))
