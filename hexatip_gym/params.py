"""Typed parameters for robot, contact, control and scenario, loaded from YAML with provenance.

Every constant lives in ``configs/robot/hexapod_5t.yaml`` as ``name: {value: ..., source: ...}``:
``source`` says "paper §x / eq. (n)" or "assumed: why".  The dataclass defaults below are the same
numbers (a test checks the YAML and the defaults agree), so the package works without the file.

``split_kwargs`` routes flat ``gym.make`` kwargs to the right dataclass and refuses unknown names.
"""
from __future__ import annotations

import dataclasses
import importlib.resources
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

# the shipped YAML (package data: the repository's configs/ installed as hexatip_gym.configs)
CONFIG_DIR = Path(str(importlib.resources.files("hexatip_gym.configs")))
G = 9.81

LEG_NAMES = ("1 left-front", "2 left-middle", "3 left-rear", "4 right-front", "5 right-middle", "6 right-rear")
STANCE_SETS = {"135": (1, 3, 5), "246": (2, 4, 6), "all": (1, 2, 3, 4, 5, 6)}


@dataclass(frozen=True)
class RobotParams:
    """§2.1 robot. Lengths m, masses kg, angles rad; joint values in foot-space units (see kinematics)."""

    body_mass: float = 4400.0
    leg_mass: float = 100.0
    body_size: tuple[float, float, float] = (4.7, 2.5, 0.5)
    body_com_offset: tuple[float, float, float] = (0.06, 0.0, 0.0)
    coxa_x: tuple[float, float, float] = (2.49, 0.0, -2.39)   # front, middle, rear
    coxa_y: float = 1.25
    coxa_z: float = 0.0
    kx: float = 5.0
    kz: float = 4.0
    l1: float = 0.66
    l2: float = 1.0
    stance_height: float = 1.75
    foot_y_corner: float = 1.910
    foot_y_middle: float = 1.894
    theta_range: tuple[float, float] = (-0.35, 0.35)
    qx_range: tuple[float, float] = (-0.6, 0.6)
    qz_range: tuple[float, float] = (0.15, 1.3)
    force_limit: tuple[float, float, float] = (120e3, 60e3, 120e3)  # θ [N·m], q_x [N], q_z [N]
    armature: tuple[float, float, float] = (500.0, 100.0, 100.0)
    joint_damping: tuple[float, float, float] = (200.0, 200.0, 200.0)
    leg_mass_split: tuple[float, float, float] = (0.4, 0.3, 0.3)   # thigh, carriage, shank
    foot_radius: float = 0.12
    swing_lift: float = 0.5

    def __post_init__(self) -> None:
        _check_finite(self)
        for name in ("body_mass", "leg_mass", "kx", "kz", "l2", "stance_height", "foot_radius"):
            if getattr(self, name) <= 0:
                raise ValueError(f"RobotParams.{name} must be > 0, got {getattr(self, name)}")
        for name in ("theta_range", "qx_range", "qz_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"RobotParams.{name} must be (lo, hi) with lo < hi, got {(lo, hi)}")
        if abs(sum(self.leg_mass_split) - 1.0) > 1e-9:
            raise ValueError("RobotParams.leg_mass_split must sum to 1")

    @property
    def total_mass(self) -> float:
        return self.body_mass + 6 * self.leg_mass   # nominal, without a scenario's payload

    def coxa_positions(self) -> np.ndarray:
        """(6,3) coxa origins l_i in the body frame, legs 1..6 (1-3 left front→rear, 4-6 right)."""
        xs = self.coxa_x
        rows = [(xs[0], self.coxa_y), (xs[1], self.coxa_y), (xs[2], self.coxa_y),
                (xs[0], -self.coxa_y), (xs[1], -self.coxa_y), (xs[2], -self.coxa_y)]
        return np.array([[x, y, self.coxa_z] for x, y in rows])

    def l1_signed(self) -> np.ndarray:
        """L1 per leg: positive on the left, negative on the right (§2.1)."""
        return np.array([self.l1] * 3 + [-self.l1] * 3)

    def nominal_feet_body(self) -> np.ndarray:
        """(6,3) nominal stance foot tips in the body frame (§5.2; ERRATA E2 for the middle |y|)."""
        c = self.coxa_positions()
        ys = np.array([self.foot_y_corner, self.foot_y_middle, self.foot_y_corner])
        y = np.concatenate([ys, -ys])
        return np.stack([c[:, 0], y, np.full(6, -self.stance_height)], axis=1)


@dataclass(frozen=True)
class ContactParams:
    timestep: float = 0.002
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.002)
    cone: str = "elliptic"
    impratio: float = 10.0

    def __post_init__(self) -> None:
        _check_finite(self)
        if self.timestep <= 0:
            raise ValueError("ContactParams.timestep must be > 0")
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"ContactParams.cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")


@dataclass(frozen=True)
class ControlParams:
    control_dt: float = 0.02
    posture_freq_hz: float = 1.0
    posture_damping: float = 1.0
    swing_kp: tuple[float, float, float] = (2.0e5, 4.0e4, 4.0e4)
    swing_kv: tuple[float, float, float] = (2.0e4, 4.0e3, 4.0e3)
    stance_kv: tuple[float, float, float] = (2.0e4, 4.0e3, 4.0e3)
    qp_mu: float | None = None          # None: qp_mu_scale × the scenario's plate friction
    qp_mu_scale: float = 0.8
    qp_fz_max_frac: float = 1.0
    qp_solver: str = "daqp"
    contact_threshold: float = 200.0
    xi_f_deg: float = 20.0
    fall_tilt_deg: float = 10.0

    def __post_init__(self) -> None:
        _check_finite(self)
        if self.control_dt <= 0 or self.posture_freq_hz <= 0:
            raise ValueError("ControlParams.control_dt and posture_freq_hz must be > 0")
        if self.qp_solver not in ("osqp", "daqp"):
            raise ValueError(f"ControlParams.qp_solver must be 'osqp' or 'daqp', got {self.qp_solver!r}")
        if not 0 < self.fall_tilt_deg < 90:
            raise ValueError("ControlParams.fall_tilt_deg must lie in (0, 90)")
        if not 0 < self.qp_mu_scale <= 1 or (self.qp_mu is not None and self.qp_mu <= 0):
            raise ValueError("ControlParams.qp_mu must be > 0 and qp_mu_scale in (0, 1]")
        if self.contact_threshold < 0:
            raise ValueError("ControlParams.contact_threshold must be >= 0")


@dataclass(frozen=True)
class NoiseParams:
    """Sensor noise standard deviations; all zero by default (issue #2: noise off by default)."""

    attitude_deg: float = 0.0
    gyro: float = 0.0
    accel: float = 0.0
    joint: float = 0.0
    force_frac: float = 0.0

    def __post_init__(self) -> None:
        _check_finite(self)
        for f in fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"NoiseParams.{f.name} must be >= 0")


def _check_finite(obj: Any) -> None:
    for f in fields(obj):
        v = getattr(obj, f.name)
        vals = v if isinstance(v, tuple) else (v,)
        for x in vals:
            if isinstance(x, (int, float)) and not math.isfinite(x):
                raise ValueError(f"{type(obj).__name__}.{f.name} must be finite, got {v}")


# --------------------------------------------------------------------------------------------------
def load_yaml_params(path: Path | str | None = None) -> dict[str, dict[str, Any]]:
    """Read the provenance YAML: {section: {name: {value, source}}} → {section: {name: value}}."""
    path = Path(path) if path else CONFIG_DIR / "robot" / "hexapod_5t.yaml"
    raw = yaml.safe_load(path.read_text())
    out: dict[str, dict[str, Any]] = {}
    for section, entries in raw.items():
        out[section] = {}
        for name, entry in entries.items():
            if not isinstance(entry, dict) or "value" not in entry or "source" not in entry:
                raise ValueError(f"{path}: {section}.{name} needs 'value' and 'source'")
            v = entry["value"]
            out[section][name] = tuple(v) if isinstance(v, list) else v
    return out


SECTIONS = {"robot": RobotParams, "contact": ContactParams, "control": ControlParams}


def _field_index() -> dict[str, str]:
    idx: dict[str, str] = {}
    for sec, cls in SECTIONS.items():
        for f in fields(cls):
            if f.name in idx:
                raise RuntimeError(f"duplicate parameter name {f.name}")
            idx[f.name] = sec
    return idx


FIELD_SECTION = _field_index()


def build_params(overrides: dict[str, Any] | None = None, yaml_path: Path | str | None = None):
    """Defaults ← YAML file ← flat overrides. Unknown names raise ``TypeError`` listing valid ones."""
    base = load_yaml_params(yaml_path) if yaml_path else {}
    per: dict[str, dict[str, Any]] = {s: dict(base.get(s, {})) for s in SECTIONS}
    for name, value in (overrides or {}).items():
        sec = FIELD_SECTION.get(name)
        if sec is None:
            raise TypeError(f"unknown parameter {name!r}; valid: {sorted(FIELD_SECTION)}")
        per[sec][name] = tuple(value) if isinstance(value, (list, np.ndarray)) else value
    return tuple(SECTIONS[s](**per[s]) for s in SECTIONS)
