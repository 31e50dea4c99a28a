"""Typed parameters for robot, contact, control and scenario, loaded from YAML with provenance.

Every constant lives in ``configs/robot/hexapod_5t.yaml`` as ``name: {value: ..., source: ...}``:
``source`` says "paper §x / eq. (n)" or "assumed: why".  The dataclass defaults below are the same
numbers (a test checks the YAML and the defaults agree), so the package works without the file.

``split_kwargs`` routes flat ``gym.make`` kwargs to the right dataclass and refuses unknown names.
"""
from __future__ import annotations

import importlib.resources
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from hexatip_gym._yaml import safe_load
from hexatip_gym.validation import coerce_fields

# the shipped YAML (package data: the repository's configs/ installed as hexatip_gym.configs)
CONFIG_DIR = Path(str(importlib.resources.files("hexatip_gym.configs")))
# the shipped model files (package data: the repository's models/ installed as hexatip_gym.models)
MODELS_DIR = Path(str(importlib.resources.files("hexatip_gym.models")))
G = 9.81
# the version of the per-tick arithmetic: within one version (and one install) the same seed gives the same
# episode bit for bit; records carry it, and comparisons across versions are not bit-for-bit
NUMERICS_VERSION = 2   # 2: the compiled kernels (hexatip_gym/kernel), gravity compensation and the loaded swing servo on


def resolve_model_path(path: str | Path) -> Path:
    """A model file named on the command line: the path itself where it exists, else ``models/NAME`` from
    the installed package data (so ``ppo:models/ppo_v3_s0.zip`` works from any directory, wheel included)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    parts = p.parts
    shipped = MODELS_DIR.joinpath(*parts[1:]) if parts and parts[0] == "models" else MODELS_DIR / p
    return shipped if shipped.exists() else p

LEG_NAMES = ("1 left-front", "2 left-middle", "3 left-rear", "4 right-front", "5 right-middle", "6 right-rear")
STANCE_SETS = {"135": (1, 3, 5), "246": (2, 4, 6), "all": (1, 2, 3, 4, 5, 6)}


# --------------------------------------------------------------------------------------------------
def load_yaml_params(path: Path | str | None = None) -> dict[str, dict[str, Any]]:
    """Read the provenance YAML: {section: {name: {value, source}}} → {section: {name: value}}."""
    path = Path(path) if path else DEFAULT_ROBOT_CONFIG
    raw = safe_load(path.read_text())
    out: dict[str, dict[str, Any]] = {}
    for section, entries in raw.items():
        out[section] = {}
        for name, entry in entries.items():
            if not isinstance(entry, dict) or "value" not in entry or "source" not in entry:
                raise ValueError(f"{path}: {section}.{name} needs 'value' and 'source'")
            v = entry["value"]
            out[section][name] = tuple(v) if isinstance(v, list) else v
    return out


DEFAULT_ROBOT_CONFIG = CONFIG_DIR / "robot" / "hexapod_5t.yaml"
# The shipped robot YAML is the one source of every default below (each field's default is read
# from it; a test checks that the file and the dataclasses name the same fields).
_YAML_DEFAULTS = load_yaml_params(DEFAULT_ROBOT_CONFIG)


def _default(section: str, name: str):
    try:
        return _YAML_DEFAULTS[section][name]
    except KeyError:
        raise RuntimeError(f"{DEFAULT_ROBOT_CONFIG}: missing {section}.{name}") from None


@dataclass(frozen=True)
class RobotParams:
    """§2.1 robot. Lengths m, masses kg, angles rad; joint values in foot-space units (see kinematics)."""

    body_mass: float = _default("robot", "body_mass")
    leg_mass: float = _default("robot", "leg_mass")
    body_size: tuple[float, float, float] = _default("robot", "body_size")
    body_com_offset: tuple[float, float, float] = _default("robot", "body_com_offset")
    coxa_x: tuple[float, float, float] = _default("robot", "coxa_x")   # front, middle, rear
    coxa_y: float = _default("robot", "coxa_y")
    coxa_z: float = _default("robot", "coxa_z")
    kx: float = _default("robot", "kx")
    kz: float = _default("robot", "kz")
    l1: float = _default("robot", "l1")
    l2: float = _default("robot", "l2")
    stance_height: float = _default("robot", "stance_height")
    foot_y_corner: float = _default("robot", "foot_y_corner")
    foot_y_middle: float = _default("robot", "foot_y_middle")
    theta_range: tuple[float, float] = _default("robot", "theta_range")
    qx_range: tuple[float, float] = _default("robot", "qx_range")
    qz_range: tuple[float, float] = _default("robot", "qz_range")
    force_limit: tuple[float, float, float] = _default("robot", "force_limit")  # θ [N·m], q_x [N], q_z [N]
    armature: tuple[float, float, float] = _default("robot", "armature")
    joint_damping: tuple[float, float, float] = _default("robot", "joint_damping")
    leg_mass_split: tuple[float, float, float] = _default("robot", "leg_mass_split")   # thigh, carriage, shank
    foot_radius: float = _default("robot", "foot_radius")
    swing_lift: float = _default("robot", "swing_lift")
    thigh_com_z: float = _default("robot", "thigh_com_z")
    carriage_com_frac: float = _default("robot", "carriage_com_frac")
    shank_com_up: float = _default("robot", "shank_com_up")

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
        _positive(self, "force_limit", "body_size")
        _positive(self, "armature", "joint_damping", "leg_mass_split", allow_zero=True)
        if not self.qz_range[0] > -self.l2:
            raise ValueError(f"RobotParams.qz_range: the leg length q_z + L2 must stay > 0, got {self.qz_range} "
                             f"with l2 = {self.l2}")
        if not (-math.pi / 2 < self.theta_range[0] and self.theta_range[1] < math.pi / 2):
            raise ValueError(f"RobotParams.theta_range must lie within (−π/2, π/2), got {self.theta_range}")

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
    timestep: float = _default("contact", "timestep")
    solref: tuple[float, float] = _default("contact", "solref")
    solimp: tuple[float, float, float] = _default("contact", "solimp")
    cone: str = _default("contact", "cone")
    impratio: float = _default("contact", "impratio")
    platform_mass: float = _default("contact", "platform_mass")
    platform_thickness: float = _default("contact", "platform_thickness")

    def __post_init__(self) -> None:
        _check_finite(self)
        if self.timestep <= 0:
            raise ValueError("ContactParams.timestep must be > 0")
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"ContactParams.cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        # MuJoCo's solref is (time constant, damping ratio) > 0, or (−stiffness, −damping) < 0
        if not (all(x > 0 for x in self.solref) or all(x < 0 for x in self.solref)):
            raise ValueError(f"ContactParams.solref must be two positive or two negative numbers, got {self.solref}")
        d0, dw, width = self.solimp
        if not (0 < d0 < 1 and 0 < dw < 1 and width > 0):
            raise ValueError(f"ContactParams.solimp needs 0 < d0, d_width < 1 and width > 0, got {self.solimp}")
        _positive(self, "impratio", "platform_mass", "platform_thickness")


@dataclass(frozen=True)
class ControlParams:
    control_dt: float = _default("control", "control_dt")
    posture_freq_hz: float = _default("control", "posture_freq_hz")
    posture_damping: float = _default("control", "posture_damping")
    swing_kp: tuple[float, float, float] = _default("control", "swing_kp")
    swing_kv: tuple[float, float, float] = _default("control", "swing_kv")
    swing_loaded_gain: float = _default("control", "swing_loaded_gain")   # servo stiffening of a loaded swing foot
    stance_kv: tuple[float, float, float] = _default("control", "stance_kv")
    stance_gravity_comp: bool = _default("control", "stance_gravity_comp")   # stance legs' own weight in the joint forces
    qp_mu: float | None = _default("control", "qp_mu")          # None: qp_mu_scale × the scenario's plate friction
    qp_mu_scale: float = _default("control", "qp_mu_scale")
    qp_fz_max_frac: float = _default("control", "qp_fz_max_frac")
    qp_solver: str = _default("control", "qp_solver")
    contact_threshold: float = _default("control", "contact_threshold")
    xi_f_deg: float = _default("control", "xi_f_deg")
    fall_tilt_deg: float = _default("control", "fall_tilt_deg")
    press_speed: float = _default("control", "press_speed")
    press_depth: float = _default("control", "press_depth")
    settle_s: float = _default("control", "settle_s")
    edge_seat_tol: float = _default("control", "edge_seat_tol")
    cone_max_force_error: float = _default("control", "cone_max_force_error")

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
        if not 0 <= self.xi_f_deg < 90:
            raise ValueError(f"ControlParams.xi_f_deg (ξ_f, §5.1) must lie in [0, 90), got {self.xi_f_deg}")
        _positive(self, "swing_kp", "swing_kv", "press_speed", "press_depth", "posture_damping",
                  "qp_fz_max_frac", "cone_max_force_error")
        _positive(self, "stance_kv", "settle_s", "edge_seat_tol", allow_zero=True)
        if not isinstance(self.stance_gravity_comp, bool):
            raise ValueError(f"ControlParams.stance_gravity_comp must be true or false, got {self.stance_gravity_comp!r}")
        if not self.swing_loaded_gain >= 1.0:
            raise ValueError(f"ControlParams.swing_loaded_gain must be >= 1 (1: the bare PD), got {self.swing_loaded_gain}")


@dataclass(frozen=True)
class NoiseParams:
    """Sensor noise and realism; all zero by default (issue #2: noise off by default), and then the
    readings are the exact simulator values with no random draw at all.

    White noise (standard deviations, drawn every tick): ``attitude_deg``, ``gyro`` (rad/s), ``accel``
    (m/s²), ``joint``, ``force_frac`` (fraction of the per-foot share of the nominal weight).
    Realism (issue #12): ``gyro_bias`` (rad/s) and ``attitude_bias_deg`` — standard deviations per axis of
    a constant IMU bias drawn once per episode; ``force_delay_ticks`` — the foot-force sensors report the
    reading of that many control ticks ago; ``force_dropout`` — the probability per foot and tick that a
    foot-force reading is lost (the foot's last reported value is held).
    """

    attitude_deg: float = 0.0
    gyro: float = 0.0
    accel: float = 0.0
    joint: float = 0.0
    force_frac: float = 0.0
    gyro_bias: float = 0.0
    attitude_bias_deg: float = 0.0
    force_delay_ticks: int = 0
    force_dropout: float = 0.0

    def __post_init__(self) -> None:
        _check_finite(self)
        for f in fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"NoiseParams.{f.name} must be >= 0, got {getattr(self, f.name)}")
        if self.force_dropout > 1:
            raise ValueError(f"NoiseParams.force_dropout is a probability in [0, 1], got {self.force_dropout}")


def _check_finite(obj: Any) -> None:
    coerce_fields(obj)      # types, finiteness, tuple lengths (hexatip_gym.validation)


def _positive(obj: Any, *names: str, allow_zero: bool = False) -> None:
    for name in names:
        v = getattr(obj, name)
        for x in (v if isinstance(v, tuple) else (v,)):
            if x < 0 or (x == 0 and not allow_zero):
                raise ValueError(f"{type(obj).__name__}.{name} must be {'>= 0' if allow_zero else '> 0'}, got {v}")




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
    """Defaults (the shipped YAML) ← another robot YAML (``yaml_path``, e.g. ``gym.make(...,
    robot_config=PATH)``; it may name any subset of the fields) ← flat overrides.

    Unknown sections or names, in the file or the overrides, raise ``TypeError`` listing valid ones."""
    base = load_yaml_params(yaml_path) if yaml_path else {}
    for sec, entries in base.items():
        if sec not in SECTIONS:
            raise TypeError(f"{yaml_path}: unknown section {sec!r}; valid: {sorted(SECTIONS)}")
        bad = sorted(set(entries) - {f.name for f in fields(SECTIONS[sec])})
        if bad:
            raise TypeError(f"{yaml_path}: unknown {sec} parameter(s) {bad}; valid: "
                            f"{sorted(f.name for f in fields(SECTIONS[sec]))}")
    per: dict[str, dict[str, Any]] = {s: dict(base.get(s, {})) for s in SECTIONS}
    for name, value in (overrides or {}).items():
        sec = FIELD_SECTION.get(name)
        if sec is None:
            raise TypeError(f"unknown parameter {name!r}; valid: {sorted(FIELD_SECTION)}")
        per[sec][name] = tuple(value) if isinstance(value, (list, np.ndarray)) else value
    return tuple(SECTIONS[s](**per[s]) for s in SECTIONS)
