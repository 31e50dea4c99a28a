"""Wrappers for learners that need a flat action: :class:`BoxAction` encodes the recovery command of
HexapodTip-v0 / HexapodWalk-v0 in one ``Box(-1, 1, (5,))`` so that SB3's PPO (which cannot act in a Dict
with Discrete and Box parts) trains on the main env.

Encoding, ``a = (a_rec, a_leg, u, v, a_t)`` ∈ [-1, 1]⁵:

* ``recover = 1`` iff ``a_rec > 0``;
* ``leg = min(5, floor((a_leg + 1) / 2 · 6))`` — six equal bins of [-1, 1], legs 1..6;
* ``foothold = (u, v)`` as in the env (its leg's reachable region on the fitted ground, §4.2);
* ``swing_time = 0.2 + (a_t + 1) / 2 · (4.0 − 0.2)`` s.

Out-of-range values are clipped first (Gymnasium's Box convention); NaN raises ``ValueError``.
:meth:`BoxAction.encode` is the inverse for a given command (centre of the leg's bin).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexatip_gym.commands import SWING_TIME_RANGE


class BoxAction(gym.ActionWrapper):
    def __init__(self, env: gym.Env):
        super().__init__(env)
        if set(getattr(env.action_space, "spaces", {})) != {"recover", "leg", "foothold", "swing_time"}:
            raise TypeError(f"BoxAction wraps a HexapodTip/HexapodWalk env, got action space {env.action_space}")
        self.action_space = spaces.Box(-1.0, 1.0, (5,), dtype=np.float32)

    def action(self, action) -> dict:
        a = np.asarray(action, dtype=float)
        if a.shape != (5,):
            raise ValueError(f"BoxAction: action must have shape (5,), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"BoxAction: action contains NaN/inf: {a}")
        a = np.clip(a, -1.0, 1.0)
        lo, hi = SWING_TIME_RANGE
        return {"recover": int(a[0] > 0.0), "leg": int(min(5, np.floor((a[1] + 1.0) / 2.0 * 6.0))),
                "foothold": a[2:4].astype(np.float32),
                "swing_time": np.array([lo + (a[4] + 1.0) / 2.0 * (hi - lo)], dtype=np.float32)}

    @staticmethod
    def encode(command: dict) -> np.ndarray:
        lo, hi = SWING_TIME_RANGE
        ts = float(np.asarray(command["swing_time"]).reshape(-1)[0])
        return np.array([1.0 if command["recover"] else -1.0, (int(command["leg"]) + 0.5) / 6.0 * 2.0 - 1.0,
                         *np.asarray(command["foothold"], dtype=float).reshape(2), (ts - lo) / (hi - lo) * 2.0 - 1.0],
                        dtype=np.float32)
