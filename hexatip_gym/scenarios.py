"""Scenarios: platform motion, stance set, friction, payload and sensor noise; named fixed-seed suites.

A scenario tilts the moving plate about a horizontal axis through its centre (azimuth ``tilt_azimuth_deg``
in the world x–y plane, right-hand rule) at ``tilt_rate_deg_s`` up to the signed ``tilt_peak_deg`` and
holds it.  Signs are explicit because the paper's wording is ambiguous (ERRATA E9):

* azimuth 90° (axis +y), negative peak → the front (+x) rises: **climbing** (robot tips backwards);
* azimuth 90°, positive peak → the front drops: **descending** (tips forwards);
* azimuth 0° (axis +x), negative peak → the left (+y) side drops: **lateral**, legs 1 and 3 take the
  load as the paper's text says.

Suites live in ``configs/scenarios/*.yaml``: a list of named scenarios (``paper6``) or a randomized
distribution with a fixed base seed and an episode count (``random``, ``random-small``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hexatip_gym.params import CONFIG_DIR, STANCE_SETS
from hexatip_gym.sim.stewart import StewartGeometry, TiltProfile

SCENARIO_DIR = CONFIG_DIR / "scenarios"


def check_finite(sc) -> None:
    """Every float field (and every float in a tuple field) of a scenario dataclass is finite."""
    for f in fields(sc):
        v = getattr(sc, f.name)
        for x in (v if isinstance(v, tuple) else (v,)):
            if isinstance(x, float) and not math.isfinite(x):
                raise ValueError(f"{type(sc).__name__}.{f.name} must be finite, got {v}")


def check_ground_and_payload(sc) -> None:
    if sc.friction <= 0 or sc.payload_mass < 0:
        raise ValueError(f"{type(sc).__name__}: friction must be > 0 and payload_mass >= 0")


@dataclass(frozen=True)
class Scenario:
    name: str = "custom"
    stance: str = "135"
    tilt_azimuth_deg: float = 90.0
    tilt_rate_deg_s: float = 1.5
    tilt_peak_deg: float = -30.0
    tilt_start_s: float = 3.0
    tilt_ramp_s: float = 0.5
    hold_s: float = 5.0
    friction: float = 0.8
    payload_mass: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.3)
    noise_attitude_deg: float = 0.0
    noise_gyro: float = 0.0
    noise_accel: float = 0.0
    noise_joint: float = 0.0
    noise_force_frac: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.stance not in STANCE_SETS:
            raise ValueError(f"Scenario.stance must be one of {sorted(STANCE_SETS)}, got {self.stance!r}")
        check_finite(self)
        if self.tilt_rate_deg_s <= 0 or self.tilt_start_s < 0 or self.hold_s < 0 or self.tilt_ramp_s < 0:
            raise ValueError("Scenario: tilt_rate_deg_s must be > 0; tilt_start_s, tilt_ramp_s, hold_s >= 0")
        check_ground_and_payload(self)

    @property
    def stance_legs(self) -> tuple[int, ...]:
        return STANCE_SETS[self.stance]

    def profile(self) -> TiltProfile:
        return TiltProfile(azimuth_deg=self.tilt_azimuth_deg, rate_deg_s=self.tilt_rate_deg_s,
                           peak_deg=self.tilt_peak_deg, start_s=self.tilt_start_s, ramp_s=self.tilt_ramp_s)

    def duration_s(self) -> float:
        return self.profile().end_time() + self.hold_s

    def noise_kwargs(self) -> dict[str, float]:
        return dict(attitude_deg=self.noise_attitude_deg, gyro=self.noise_gyro, accel=self.noise_accel,
                    joint=self.noise_joint, force_frac=self.noise_force_frac)


SCENARIO_FIELDS = {f.name for f in fields(Scenario)}


def make_scenario(spec: Scenario | dict | str | None, **overrides: Any) -> Scenario:
    if spec is None:
        base = Scenario()
    elif isinstance(spec, Scenario):
        base = spec
    elif isinstance(spec, str):
        base = named_scenario(spec)
    elif isinstance(spec, dict):
        unknown = set(spec) - SCENARIO_FIELDS
        if unknown:
            raise TypeError(f"unknown scenario field(s) {sorted(unknown)}; valid: {sorted(SCENARIO_FIELDS)}")
        base = Scenario(**{k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()})
    else:
        raise TypeError(f"scenario must be a Scenario, dict or name, got {type(spec).__name__}")
    if overrides:
        unknown = set(overrides) - SCENARIO_FIELDS
        if unknown:
            raise TypeError(f"unknown scenario field(s) {sorted(unknown)}; valid: {sorted(SCENARIO_FIELDS)}")
        base = dataclasses.replace(base, **{k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()})
    return base


# ------------------------------------------------------------------------------------------------ suites
def load_suite_file(name: str) -> dict:
    """A suite by name (``configs/scenarios/<name>.yaml``) or by path to a YAML file."""
    path = Path(name) if name.endswith((".yaml", ".yml")) else SCENARIO_DIR / f"{name}.yaml"
    if not path.exists():
        avail = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
        raise ValueError(f"unknown suite {name!r}; available: {avail}")
    return yaml.safe_load(path.read_text())


def suite_label(name: str) -> str:
    return Path(name).stem if name.endswith((".yaml", ".yml")) else name


def named_scenario(name: str) -> Scenario:
    """A scenario by name from the ``paper6`` suite (e.g. ``climb-135``)."""
    for sc in suite_scenarios("paper6"):
        if sc.name == name:
            return sc
    raise ValueError(f"unknown scenario {name!r}; paper6 has {[s.name for s in suite_scenarios('paper6')]}")


def sample_scenario(dist: dict, rng: np.random.Generator, name: str, stewart: StewartGeometry | None = None) -> Scenario:
    """Draw one scenario from a distribution spec (see configs/scenarios/random.yaml)."""
    def u(key):
        lo, hi = dist[key]
        return float(rng.uniform(lo, hi))
    stance = str(rng.choice(dist["stance"]))
    az = u("tilt_azimuth_deg")
    peak = u("tilt_peak_deg")
    sc = Scenario(
        name=name, stance=stance, tilt_azimuth_deg=az, tilt_rate_deg_s=u("tilt_rate_deg_s"),
        tilt_peak_deg=peak, tilt_start_s=u("tilt_start_s"), tilt_ramp_s=float(dist.get("tilt_ramp_s", 0.5)),
        hold_s=float(dist.get("hold_s", 5.0)), friction=u("friction"), payload_mass=u("payload_mass"),
        payload_offset=(u("payload_offset_x"), u("payload_offset_y"), float(dist.get("payload_offset_z", 0.3))),
        noise_attitude_deg=u("noise_attitude_deg"), noise_gyro=u("noise_gyro"), noise_accel=u("noise_accel"),
        noise_joint=u("noise_joint"), noise_force_frac=u("noise_force_frac"),
    )
    if stewart is not None:
        sc.profile().validate(stewart)
    return sc


def suite_scenarios(name: str) -> list[Scenario]:
    """The scenarios of a named suite, in a fixed order; randomized suites are drawn from their seed."""
    spec = load_suite_file(name)
    if spec.get("env") == "walk":          # walking suites (§5.1): hexatip_gym.walk_scenarios
        from hexatip_gym.walk_scenarios import walk_suite_scenarios
        return walk_suite_scenarios(suite_label(name), spec)
    if "scenarios" in spec:
        defaults = spec.get("defaults", {})
        return [make_scenario({**defaults, **s}) for s in spec["scenarios"]]
    dist = spec["distribution"]
    rng = np.random.default_rng(int(spec["seed"]))
    out = []
    for i in range(int(spec["episodes"])):
        seed = int(rng.integers(2**31 - 1))
        sc = sample_scenario(dist, np.random.default_rng(seed), name=f"{suite_label(name)}-{i:03d}")
        out.append(dataclasses.replace(sc, seed=seed))
    return out
