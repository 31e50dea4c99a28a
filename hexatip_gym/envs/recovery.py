"""The recovery swing (§4.2): foothold on the fitted ground, quintic swing, touchdown search."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hexatip_gym.envs.legs import LegGeometry
from hexatip_gym.method import Quintic, fit_plane, reachable_region_for_leg
from hexatip_gym.params import ControlParams, RobotParams

# a touchdown search longer than the press itself plus this margin (s) is reported as failed
TOUCHDOWN_GRACE_S = 0.5


@dataclass
class SwingState:
    """One commanded recovery swing; the arrays are never written after planning."""

    leg: int                    # 0..5
    t0: float                   # s, when it was commanded
    T: float                    # s, swing time
    target: np.ndarray          # (3,) foothold, body frame
    normal: np.ndarray          # (3,) fitted ground normal, body frame (the touchdown search direction)
    trajectory: Quintic
    touchdown: bool = False

    def copy(self) -> SwingState:
        return dataclasses.replace(self)

    @property
    def in_air(self) -> bool:
        return not self.touchdown

    def foot_target(self, t: float, control: ControlParams) -> np.ndarray:
        """Foot position at ``t`` (body frame): the quintic, then lowered along the normal until contact."""
        tau = t - self.t0
        p, _, _ = self.trajectory.eval(min(tau, self.T))
        if tau > self.T:
            p = p - self.normal * min(control.press_speed * (tau - self.T), control.press_depth)
        return p

    def joint_target(self, t: float, control: ControlParams, legs: LegGeometry, hold: np.ndarray) -> np.ndarray:
        """Servo target at ``t``; ``hold`` (the current target) where the foot is out of reach."""
        try:
            q = legs.joints_for(self.leg, self.foot_target(t, control))
        except ValueError:
            return hold
        return legs.clip(q)

    def touches(self, force_body: np.ndarray, control: ControlParams) -> bool:
        return bool(force_body @ self.normal > control.contact_threshold)

    def search_failed(self, t: float, control: ControlParams) -> bool:
        return t - self.t0 > self.T + control.press_depth / control.press_speed + TOUCHDOWN_GRACE_S


def plan_foothold(robot: RobotParams, feet: np.ndarray, stance: np.ndarray, leg: int, uv: np.ndarray,
                  rho: float) -> tuple[np.ndarray, np.ndarray] | str:
    """(target, ground normal) for foothold (u, v) of ``leg``'s reachable region on the ground fitted
    through the stance feet (§4.2, eqs. 10–13), or why there is none."""
    normal, point = fit_plane(feet[np.flatnonzero(stance)])
    try:
        region = reachable_region_for_leg(robot, leg + 1, normal, point, rho)
    except ValueError as e:
        return f"leg {leg + 1}: {e}"
    if region is None:
        return f"leg {leg + 1}: no reachable ground"
    return region.map(float(uv[0]), float(uv[1])), normal


def start_swing(leg: int, t: float, swing_time: float, start: np.ndarray, target: np.ndarray,
                normal: np.ndarray) -> SwingState:
    z = np.zeros(3)
    return SwingState(leg=leg, t0=t, T=swing_time, target=target, normal=normal,
                      trajectory=Quintic(start, z, z, target, z, z, swing_time))
