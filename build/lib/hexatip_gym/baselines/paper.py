"""``paper``: the paper's judgment and recovery (§3–§4) as a scripted policy.

A thin adapter over :class:`hexatip_gym.method.paper_method.PaperMethod`: it reads the robot's own
sensors from the observation (:mod:`hexatip_gym.observation`), runs the method, and turns its decision
into HexapodTip-v0's recovery command (leg, (u, v) of the env's reachable region, eq. 15 swing time).
``nearest=True`` is the ``table-nearest`` baseline (Table II leg, the reachable point nearest the foot).
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.commands import NOOP
from hexatip_gym.method.paper_method import PaperMethod, RecoveryDecision
from hexatip_gym.observation import ObservationReader


def decision_command(d: RecoveryDecision) -> dict:
    """HexapodTip-v0's recovery command for a method decision."""
    u, v = (float(np.clip(x, -1.0, 1.0)) for x in d.uv)
    return {"recover": 1, "leg": d.leg - 1, "foothold": np.array([u, v], np.float32),
            "swing_time": np.array([d.adjust_time], np.float32)}


class PaperPolicy:
    name = "paper"

    def __init__(self, obs_names, robot, env_rho: float, dt: float = 0.02, nearest: bool = False, **method_kw):
        self.reader = ObservationReader(obs_names, robot)
        self.method = PaperMethod(robot, env_rho, dt, nearest=nearest, **method_kw)

    @property
    def decision(self) -> RecoveryDecision | None:
        return self.method.decision

    def reset(self, seed: int | None = None) -> None:
        self.method.reset()

    def act(self, obs) -> dict:
        if not self.method.observe(self.reader.read(obs)) or self.method.decision is None:
            return NOOP
        return decision_command(self.method.decision)
