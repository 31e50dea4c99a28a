"""Simple baselines. Each sees only the observation vector (the robot's own sensors + estimated FASM).

* ``none``: never acts — the no-intervention reference.
* ``random``: at the FASM trigger (estimated margin < ξ_f) swings a uniformly random swing leg to a
  uniformly random foothold of its reachable region, with a random swing time.
* ``threshold``: at the FASM trigger swings a fixed leg (default: the lowest-numbered swing leg) to the
  centre of its reachable region in 1 s — a detector with a naive recovery.
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.commands import NOOP


class _Base:
    name = "base"

    def __init__(self, obs_names: list[str], xi_f_deg: float = 20.0):
        if not xi_f_deg >= 0:
            raise ValueError(f"xi_f_deg must be >= 0, got {xi_f_deg}")
        self.xi_f = xi_f_deg
        self.i_margin = obs_names.index("fasm_est_deg")
        self.i_stance = [obs_names.index(f"stance{n}") for n in range(1, 7)]
        self.rng = np.random.default_rng(0)
        self.done = False

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.done = False

    def triggered(self, obs: np.ndarray) -> bool:
        return (not self.done) and float(obs[self.i_margin]) < self.xi_f

    def swing_legs(self, obs: np.ndarray) -> list[int]:
        return [i for i, k in enumerate(self.i_stance) if obs[k] < 0.5]

    def act(self, obs: np.ndarray) -> dict:
        return NOOP


class NonePolicy(_Base):
    name = "none"


class RandomPolicy(_Base):
    name = "random"

    def act(self, obs):
        if not self.triggered(obs) or not self.swing_legs(obs):
            return NOOP
        self.done = True
        legs = self.swing_legs(obs)
        return {"recover": 1, "leg": int(self.rng.choice(legs)),
                "foothold": self.rng.uniform(-1, 1, 2).astype(np.float32),
                "swing_time": np.array([self.rng.uniform(0.5, 2.0)], dtype=np.float32)}


class ThresholdPolicy(_Base):
    name = "threshold"

    def __init__(self, obs_names, xi_f_deg: float = 20.0, leg: int | None = None, swing_time: float = 1.0):
        super().__init__(obs_names, xi_f_deg)
        self.leg, self.swing_time = leg, swing_time

    def act(self, obs):
        if not self.triggered(obs) or not self.swing_legs(obs):
            return NOOP
        self.done = True
        legs = self.swing_legs(obs)
        leg = self.leg - 1 if self.leg is not None and (self.leg - 1) in legs else legs[0]
        return {"recover": 1, "leg": leg, "foothold": np.zeros(2, dtype=np.float32),
                "swing_time": np.array([self.swing_time], dtype=np.float32)}
