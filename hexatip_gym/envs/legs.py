"""Leg geometry shared by the env and its ground drivers: nominal joints, limits and foot → joint targets."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexatip_gym.control.stance import swing_hold_target
from hexatip_gym.method import kinematics
from hexatip_gym.params import RobotParams


@dataclass(frozen=True)
class LegGeometry:
    coxa: np.ndarray            # (6,3) coxa positions, body frame
    l1: np.ndarray              # (6,) signed thigh lengths
    l2: float
    q_lo: np.ndarray            # (3,) joint limits (θ, q_x, q_z)
    q_hi: np.ndarray
    nominal_feet: np.ndarray    # (6,3) nominal stance feet, body frame
    q_nominal: np.ndarray       # (6,3) joints of the nominal stance
    q_hold: np.ndarray          # (6,3) joints that hold a swing leg above its nominal foothold

    @classmethod
    def of(cls, robot: RobotParams) -> LegGeometry:
        coxa, l1 = robot.coxa_positions(), robot.l1_signed()
        nom = robot.nominal_feet_body()
        q_nominal = np.array([kinematics.q_from_foot(nom[i] - coxa[i], l1[i], robot.l2) for i in range(6)])
        return cls(coxa=coxa, l1=l1, l2=robot.l2,
                   q_lo=np.array([robot.theta_range[0], robot.qx_range[0], robot.qz_range[0]]),
                   q_hi=np.array([robot.theta_range[1], robot.qx_range[1], robot.qz_range[1]]),
                   nominal_feet=nom, q_nominal=q_nominal,
                   q_hold=np.array([swing_hold_target(robot, i) for i in range(6)]))

    def joints_for(self, leg: int, p_body: np.ndarray) -> np.ndarray:
        """Joint positions that put foot ``leg`` (0..5) at ``p_body``; ``ValueError`` if out of reach."""
        return kinematics.q_from_foot(p_body - self.coxa[leg], self.l1[leg], self.l2)

    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.q_lo, self.q_hi)
