"""The hand-made detectors: the paper's FASM judgment, its eq. (15) time to fall, an IMU attitude
threshold, a centre-of-pressure (ZMP-type) margin and the normalised energy stability margin.

All read only the observation (:mod:`hexatip_gym.observation` for the encoder-kinematics foot
positions): IMU quaternion (body → world), foot forces in the body frame (units of m·g), contact
flags, the estimated FASM margin.  Frames: body x forward, y left, z up.
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym.method import fasm as fasm_mod
from hexatip_gym.method.ground import fit_plane
from hexatip_gym.method.paper_method import Judgment
from hexatip_gym.method.timing import time_to_zero_margin
from hexatip_gym.observation import ObservationReader
from hexatip_gym.params import NoiseParams, RobotParams

TTF_CAP_S = 60.0    # predicted times to fall above this (or ∞) are reported as this


def up_in_body(quat) -> np.ndarray:
    """World +z in the body frame from the IMU quaternion (w, x, y, z): the third row of R(q)."""
    w, x, y, z = (float(v) for v in quat)
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n if n > 0 else 0.0
    return np.array([s * (x * z - y * w), s * (y * z + x * w), 1.0 - s * (x * x + y * y)])


class _Base:
    """Shared plumbing: observation indices, the reader, a threshold."""

    name = "base"

    def __init__(self, obs_names: list[str], robot: RobotParams, dt: float, threshold: float = 0.0):
        self.obs_names, self.robot, self.dt = list(obs_names), robot, float(dt)
        self.threshold = float(threshold)
        ix = {n: i for i, n in enumerate(self.obs_names)}
        self.i_quat = [ix[n] for n in ("imu_qw", "imu_qx", "imu_qy", "imu_qz")]
        self.i_margin = ix["fasm_est_deg"]
        self.i_contact = np.array([ix[f"contact{n}"] for n in range(1, 7)])
        self.reader = ObservationReader(self.obs_names, robot)

    def reset(self) -> None:
        pass

    def time_to_fall(self) -> float | None:
        return None

    def contact_legs(self, obs) -> np.ndarray:
        return np.flatnonzero(np.asarray(obs)[self.i_contact] > 0.5)


class FasmDetector(_Base):
    """The paper's judgment (§3): score ξ_f − S_est (deg); threshold 0 ⇔ S_est ≤ ξ_f."""

    name = "fasm"

    def __init__(self, obs_names, robot, dt, threshold: float = 0.0, xi_f_deg: float = 20.0):
        super().__init__(obs_names, robot, dt, threshold)
        self.xi_f = float(xi_f_deg)

    def update(self, obs) -> float:
        return self.xi_f - float(obs[self.i_margin])


class FasmTtfDetector(_Base):
    """Eq. (15) with ERRATA E4: the time until the estimated margin reaches 0 from the quadratic fit of
    its recent history (:class:`~hexatip_gym.method.paper_method.Judgment`); score −ttf (s, capped at
    ``TTF_CAP_S``), so it fires when ttf ≤ τ = −threshold."""

    name = "fasm-ttf"

    def __init__(self, obs_names, robot, dt, threshold: float = -2.5, rate_window_s: float = 0.4):
        super().__init__(obs_names, robot, dt, threshold)
        self.judgment = Judgment(0.0, rate_window_s, dt)
        self._ttf = TTF_CAP_S

    def reset(self) -> None:
        self.judgment.reset()
        self._ttf = TTF_CAP_S

    def update(self, obs) -> float:
        s = float(obs[self.i_margin])
        self.judgment.update(s)
        h = self.judgment.history
        if len(h) < h.maxlen:           # the fit needs its full window (0.4 s) first
            self._ttf = TTF_CAP_S
            return -self._ttf
        v, a = self.judgment.margin_rate()
        self._ttf = min(time_to_zero_margin(s, v, a), TTF_CAP_S)
        return -self._ttf

    def time_to_fall(self) -> float | None:
        return self._ttf


class TiltDetector(_Base):
    """A plain attitude threshold: the body's tilt from the vertical (deg, IMU quaternion)."""

    name = "tilt"

    def update(self, obs) -> float:
        up = up_in_body(np.asarray(obs)[self.i_quat])
        return math.degrees(math.acos(max(-1.0, min(1.0, float(up[2])))))


def _edge_distances(xy: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Signed distances (positive inside) of the 2-D point ``p`` to the edges of the counterclockwise
    polygon ``xy`` (m, 2)."""
    a = xy
    b = np.roll(xy, -1, axis=0)
    e = b - a
    ln = np.hypot(e[:, 0], e[:, 1])
    return (e[:, 0] * (p[1] - a[:, 1]) - e[:, 1] * (p[0] - a[:, 0])) / np.maximum(ln, 1e-12)


def _plane_xy(points: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Coordinates of ``points`` in a right-handed basis (e1, e2) of the plane ⟂ ``up``."""
    e1 = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    return np.stack([points @ e1, points @ e2], axis=1)


class CopDetector(_Base):
    """ZMP-type margin: the centre of pressure of the measured foot forces in the support plane (the
    plane fitted through the contact feet, §4.2), its distance d to the nearest edge of the contact
    feet's convex hull, normalised by the hull centroid's distance d_c to that edge: score 1 − d/d_c
    (0 at the centroid, 1 on the edge).  Fewer than three contacts, or no pressure: score 1."""

    name = "zmp"

    def __init__(self, obs_names, robot, dt, threshold: float = 0.9):
        super().__init__(obs_names, robot, dt, threshold)

    def update(self, obs) -> float:
        legs = self.contact_legs(obs)
        if len(legs) < 3:
            return 1.0
        view = self.reader.read(obs)
        feet, f = view.feet_body[legs], view.forces_body[legs]
        n, _ = fit_plane(feet)
        n = n if n[2] > 0 else -n
        fn = f @ n
        if fn.sum() <= 1e-6:
            return 1.0
        cop = (fn[:, None] * feet).sum(0) / fn.sum()
        order = fasm_mod.support_polygon(feet, up=n)
        if len(order) < 3:
            return 1.0
        xy = _plane_xy(feet[order], n)
        p = _plane_xy(cop[None, :], n)[0]
        d = _edge_distances(xy, p)
        k = int(np.argmin(d))
        dc = _edge_distances(xy, xy.mean(axis=0))[k]
        return float(1.0 - d[k] / max(dc, 1e-6))


class NesmDetector(_Base):
    """Normalised energy stability margin (Hirose et al.): the height the CoG must rise to tip over the
    weakest edge of the contact feet's convex hull (seen along gravity), from the robot's own CoG
    estimate (nominal mass model and the encoders, as the env's FASM estimate) and the IMU's vertical.
    For edge (a, b) with unit u and r the CoG's offset ⟂ u: h = |r| √(1 − (u·ẑ)²) − r·ẑ, negative when
    the CoG is already beyond the edge.  Score −min h (m)."""

    name = "nesm"

    def __init__(self, obs_names, robot, dt, threshold: float = -0.05):
        super().__init__(obs_names, robot, dt, threshold)
        from hexatip_gym.sim.sensors import SensorSuite      # its nominal CoG model (no simulator used)
        self._cog_model = SensorSuite(None, robot, NoiseParams())
        ix = {n: i for i, n in enumerate(self.obs_names)}
        self.i_q = np.array([[ix[f"q_{j}{n}"] for j in ("theta", "x", "z")] for n in range(1, 7)])

    def update(self, obs) -> float:
        obs = np.asarray(obs, dtype=float)
        legs = self.contact_legs(obs)
        if len(legs) < 2:
            return 1.0
        up = up_in_body(obs[self.i_quat])
        view = self.reader.read(obs)
        feet = view.feet_body[legs]
        g = self._cog_model.cog_body(obs[self.i_q])
        order = fasm_mod.support_polygon(feet, up=up)
        a = feet[order]
        b = np.roll(a, -1, axis=0)
        u = b - a
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        ga = g - a
        r = ga - (ga * u).sum(1, keepdims=True) * u
        rz = r @ up
        uz = u @ up
        h = np.linalg.norm(r, axis=1) * np.sqrt(np.maximum(0.0, 1.0 - uz * uz)) - rz
        inside = (np.cross(up, u) * r).sum(1) >= 0.0      # counterclockwise about up: up × u points inward
        h = np.where(inside, h, -h)
        return float(-h.min())
