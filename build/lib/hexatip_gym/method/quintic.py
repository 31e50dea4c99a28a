"""Quintic-polynomial point-to-point foot trajectory, paper §4.2.

"When the robot is judged to be tipping, the start position, velocity, and acceleration of the
adjusting leg can be determined.  After setting the target velocity and acceleration ..., the foot
trajectory can be planned using a quintic polynomial."  Six boundary conditions (p, v, a at 0 and T)
fix the six coefficients per coordinate:

    p(τ T) = c0 + c1 t + … + c5 t⁵,  c0 = p0, c1 = v0, c2 = a0/2,
    c3 = ( 20Δ − (8 v1 + 12 v0) T − (3 a0 −  a1) T²) / (2 T³)
    c4 = (−30Δ + (14 v1 + 16 v0) T + (3 a0 − 2 a1) T²) / (2 T⁴)
    c5 = ( 12Δ −  6 (v1 +  v0) T + (a1 −  a0) T²) / (2 T⁵),   Δ = p1 − p0.

Outside [0, T] the time is clamped: ``eval(t<0) = (p0, v0, a0)``, ``eval(t>T) = (p1, v1, a1)``.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["Quintic"]


class Quintic:
    """Quintic trajectory for scalar or vector positions (all boundary values broadcast together)."""

    def __init__(self, p0, v0, a0, p1, v1, a1, T: float) -> None:
        T = float(T)
        if not (math.isfinite(T) and T > 0.0):
            raise ValueError(f"Quintic duration T must be finite and > 0, got {T}")
        p0, v0, a0, p1, v1, a1 = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                       for x in (p0, v0, a0, p1, v1, a1)))
        if not all(np.all(np.isfinite(x)) for x in (p0, v0, a0, p1, v1, a1)):
            raise ValueError("Quintic boundary values must be finite")
        self.T = T
        d = p1 - p0
        self.coef = np.stack([
            p0, v0, 0.5 * a0,
            (20 * d - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3),
            (-30 * d + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4),
            (12 * d - 6 * (v1 + v0) * T + (a1 - a0) * T**2) / (2 * T**5),
        ])  # (6, *shape)

    def eval(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a) at time t (clamped to [0, T]); each has the shape of the boundary values."""
        t = min(max(float(t), 0.0), self.T)
        c = self.coef
        p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
        v = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
        a = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
        return p, v, a
