"""What a policy can read from HexapodTip-v0's observation (the robot's own sensors only).

Foot positions come from the joint encoders through eq. (1) with the robot's *nominal* geometry
(``RobotParams``) — the robot knows its own kinematics, not the ground truth.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexatip_gym.method import fasm
from hexatip_gym.method import kinematics
from hexatip_gym.params import RobotParams


_Z_UP = np.array([0.0, 0.0, 1.0])


@dataclass
class ObsView:
    margin_deg: float
    stance: np.ndarray           # (6,) bool
    feet_body: np.ndarray        # (6,3) m
    forces_body: np.ndarray      # (6,3) in units of m·g
    tipping_axis: tuple | None   # estimated min-margin edge (legs 1..6)

    @property
    def stance_legs(self) -> list[int]:
        return [int(i) + 1 for i in np.flatnonzero(self.stance)]

    @property
    def swing_legs(self) -> list[int]:
        return [int(i) + 1 for i in np.flatnonzero(~self.stance)]

    def effective_support_legs(self) -> tuple[int, int]:
        """§2.2: the two stance legs with the largest z forces, largest first."""
        legs = np.flatnonzero(self.stance)
        return fasm.effective_support_legs(self.forces_body[legs], _Z_UP, tuple(int(i) + 1 for i in legs))


class ObservationReader:
    def __init__(self, obs_names: list[str], robot: RobotParams | None = None):
        self.robot = robot or RobotParams()
        ix = {n: i for i, n in enumerate(obs_names)}
        self.i_margin = ix["fasm_est_deg"]
        self.i_stance = np.array([ix[f"stance{n}"] for n in range(1, 7)])
        self.i_q = np.array([[ix[f"q_{j}{n}"] for j in ("theta", "x", "z")] for n in range(1, 7)])
        self.i_f = np.array([[ix[f"force_{a}{n}"] for a in "xyz"] for n in range(1, 7)])
        self.i_axis = np.array([ix[f"tip_axis{n}"] for n in range(1, 7)])
        self.coxa = self.robot.coxa_positions()
        self.l1 = self.robot.l1_signed()

    def read(self, obs: np.ndarray) -> ObsView:
        obs = np.asarray(obs, dtype=float)
        q = obs[self.i_q]
        feet = self.coxa + kinematics.foot_from_q(q, self.l1, self.robot.l2)
        axis_legs = np.flatnonzero(obs[self.i_axis] > 0.5)
        axis = (int(axis_legs[0]) + 1, int(axis_legs[1]) + 1) if len(axis_legs) == 2 else None
        return ObsView(float(obs[self.i_margin]), obs[self.i_stance] > 0.5, feet, obs[self.i_f], axis)
