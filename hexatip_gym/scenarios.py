"""Scenarios and seeded suites: what the platform (or the ground) does, the stance, friction, payload and
sensor noise of one episode.

Two kinds share one base (:class:`ScenarioBase`: name, friction, payload, sensor noise, seed):

* :class:`Scenario` (HexapodTip-v0, §5.2): the moving plate tilts about a horizontal axis through its
  centre (azimuth ``tilt_azimuth_deg`` in the world x–y plane, right-hand rule) at ``tilt_rate_deg_s`` up
  to the signed ``tilt_peak_deg`` and holds it.  Signs are explicit because the paper's wording is
  ambiguous (ERRATA E9): azimuth 90° (axis +y), negative peak → the front rises: **climbing**; positive
  peak → **descending**; azimuth 0° (axis +x), negative peak → the left (+y) side drops: **lateral**.
* :class:`WalkScenario` (HexapodWalk-v0, §5.1): the tripod gait on fixed ground (flat or the unilateral
  cliff).

Suites live in ``configs/scenarios/*.yaml`` (package data): ``env: walk`` marks a walking suite; a suite
is a list of named scenarios (``scenarios:``, with shared ``defaults:``) or a randomized
``distribution:`` with a fixed base ``seed`` and an ``episodes`` count.  In a distribution a ``[lo, hi]``
pair is uniform, a list of strings is a uniform choice, a scalar is fixed; ``payload_offset_{x,y,z}``
build ``payload_offset``; a list of ``[lo, hi]`` pairs is a union of ranges (one picked uniformly, then
uniform in it).  A suite may instead list ``families:`` (issue #13's hard suite), each with its own
``name``, ``episodes`` and ``distribution`` (over the suite's ``distribution`` as shared defaults): the
scenarios are the families' draws in order, named ``<suite>-<family>-<i>``.  A suite's ``env_kwargs:``
are HexapodTip-v0 kwargs evaluate.py passes for that suite (e.g. ``max_recoveries``).
:func:`suite_seed` is the one per-episode seed of a suite's episode.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hexatip_gym._yaml import safe_load
from hexatip_gym.control.gait import TripodGait
from hexatip_gym.params import CONFIG_DIR, STANCE_SETS
from hexatip_gym.sim.motion import MotionProfile
from hexatip_gym.sim.stewart import PlatformPoseError, StewartGeometry, TiltProfile
from hexatip_gym.sim.terrain import Terrain
from hexatip_gym.validation import coerce_fields

SCENARIO_DIR = CONFIG_DIR / "scenarios"


@dataclass(frozen=True, kw_only=True)
class ScenarioBase:
    """Fields every scenario has: ground friction, payload, sensor noise (standard deviations), seed."""

    kind: ClassVar[str] = ""
    env_id: ClassVar[str] = ""          # the Gymnasium id that runs this kind
    # draws of a distribution in this order (then any other key, sorted): the order fixes the suites
    sample_order: ClassVar[tuple[str, ...]] = ()

    name: str = "custom"
    friction: float = 0.8
    payload_mass: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.3)
    noise_attitude_deg: float = 0.0
    noise_gyro: float = 0.0
    noise_accel: float = 0.0
    noise_joint: float = 0.0
    noise_force_frac: float = 0.0
    # sensor realism (issue #12; NoiseParams): per-episode IMU bias levels, foot-force delay and dropout
    noise_gyro_bias: float = 0.0
    noise_attitude_bias_deg: float = 0.0
    noise_force_delay_ticks: int = 0
    noise_force_dropout: float = 0.0
    seed: int | None = None

    # drawn after every other key of a distribution, so that adding them to a suite leaves the suite's
    # other draws as they were
    sample_last: ClassVar[tuple[str, ...]] = (
        "noise_gyro_bias", "noise_attitude_bias_deg", "noise_force_delay_ticks", "noise_force_dropout")

    def __post_init__(self) -> None:
        d = self.noise_force_delay_ticks
        if isinstance(d, (int, float)) and not isinstance(d, bool) and d < 0:
            raise ValueError(f"{type(self).__name__}.noise_force_delay_ticks must be >= 0, got {d}")
        if isinstance(d, float) and math.isfinite(d):
            object.__setattr__(self, "noise_force_delay_ticks", int(d))   # a drawn float → its floor
        coerce_fields(self)     # types, finiteness, tuple lengths
        if self.friction <= 0 or self.payload_mass < 0:
            raise ValueError(f"{type(self).__name__}: friction must be > 0 and payload_mass >= 0")
        for f in fields(self):
            if f.name.startswith("noise_") and getattr(self, f.name) < 0:
                raise ValueError(f"{type(self).__name__}.{f.name} must be >= 0, got {getattr(self, f.name)}")
        if self.noise_force_dropout > 1:
            raise ValueError(f"{type(self).__name__}.noise_force_dropout is a probability in [0, 1], got {self.noise_force_dropout}")

    def noise_kwargs(self) -> dict[str, float]:
        return dict(attitude_deg=self.noise_attitude_deg, gyro=self.noise_gyro, accel=self.noise_accel,
                    joint=self.noise_joint, force_frac=self.noise_force_frac, gyro_bias=self.noise_gyro_bias,
                    attitude_bias_deg=self.noise_attitude_bias_deg, force_delay_ticks=self.noise_force_delay_ticks,
                    force_dropout=self.noise_force_dropout)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True, kw_only=True)
class Scenario(ScenarioBase):
    kind: ClassVar[str] = "tilt"
    env_id: ClassVar[str] = "hexatip_gym/HexapodTip-v0"
    sample_order: ClassVar[tuple[str, ...]] = (
        "stance", "tilt_azimuth_deg", "tilt_peak_deg", "tilt_rate_deg_s", "tilt_start_s", "friction",
        "payload_mass", "payload_offset_x", "payload_offset_y", "noise_attitude_deg", "noise_gyro",
        "noise_accel", "noise_joint", "noise_force_frac")

    stance: str = "135"
    # the robot's job on the deck (issue #22): "hold" — the paper's §5.2 experiment, the stance tripod
    # holds and the lifted legs hang until a command puts them down (paper6, random, detect); "gait" —
    # the robot is stepping in place with the §5.1 tripod gait (β, T, lift height: TripodGait's paper
    # values, step length 0), the scenario's lifted legs being its first swing group, so the §5.2 tripod
    # is a snapshot of a walking robot; the job's progress is the steps it completes (scoring.py)
    job: str = "hold"
    tilt_azimuth_deg: float = 90.0
    tilt_rate_deg_s: float = 1.5
    tilt_peak_deg: float = -30.0
    tilt_start_s: float = 3.0
    tilt_ramp_s: float = 0.5
    hold_s: float = 5.0
    # extra platform motion (hexatip_gym.sim.motion), superposed on the ramp; the defaults add none, and
    # then profile() is the plain TiltProfile (every older scenario and suite is bit-identical)
    sine_amplitude_deg: float = 0.0
    sine_period_s: float = 8.0
    sine_azimuth_deg: float = 0.0
    sine_phase_deg: float = 0.0
    jolt_time_s: float = 0.0
    jolt_rate_deg_s: float = 0.0
    jolt_duration_s: float = 0.0
    jolt_azimuth_deg: float = 0.0
    random_motion_deg: float = 0.0          # total tilt RMS of the band-limited random motion
    random_band_lo_hz: float = 0.05
    random_band_hi_hz: float = 0.3
    random_motion_seed: int = 0
    motion_end_s: float = 0.0               # the motion counts as going on until then (hold_s after it)
    # issue #13's loose cargo: a crate on the deck that slides on it (its own body, Coulomb friction
    # ``cargo_friction`` with the deck, stopped by the deck's rim; hexatip_gym.sim.model._cargo_xml) — a
    # CoG disturbance the robot's own estimate does not know about (it knows neither the crate nor where
    # it is; the mass it weighs while settling includes it).  cargo_mass = 0 (the default): no crate, and
    # the model is the one without it (every older scenario and suite is bit-identical).
    cargo_mass: float = 0.0                 # kg
    cargo_x: float = 0.0                    # m, the crate's CoM at the start, torso frame (deck centre = 0)
    cargo_y: float = 0.0
    cargo_z: float = 0.75                   # m, its CoM height (torso frame; the deck's top face is 0.25)
    cargo_half_size: float = 0.5            # m, the crate's half-extent in x and y (the rim stops it there)
    cargo_friction: float = 0.4             # crate–deck Coulomb friction coefficient
    cargo_release_s: float = 0.0            # s: lashed (held in x, y) until then; 0: loose from the start
    # a prescribed shift (a deck crane, gantry or the robot's own arm carrying the crate): held from the
    # start, moved from its start to (cargo_shift_to_x, cargo_shift_to_y) along a quintic over
    # cargo_shift_duration_s from cargo_shift_start_s, then held there (or let go at cargo_release_s, if
    # given, not before the shift ends); duration 0 (the default): no shift
    cargo_shift_to_x: float = 0.0
    cargo_shift_to_y: float = 0.0
    cargo_shift_start_s: float = 0.0
    cargo_shift_duration_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "random_motion_seed", int(self.random_motion_seed))   # a drawn float → int
        if self.stance not in STANCE_SETS:
            raise ValueError(f"Scenario.stance must be one of {sorted(STANCE_SETS)}, got {self.stance!r}")
        if self.job not in DECK_JOBS:
            raise ValueError(f"Scenario.job must be one of {DECK_JOBS}, got {self.job!r}")
        super().__post_init__()
        if self.tilt_rate_deg_s <= 0 or self.tilt_start_s < 0 or self.hold_s < 0 or self.tilt_ramp_s < 0:
            raise ValueError("Scenario: tilt_rate_deg_s must be > 0; tilt_start_s, tilt_ramp_s, hold_s >= 0")
        for name in ("cargo_mass", "cargo_release_s", "cargo_shift_start_s", "cargo_shift_duration_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"Scenario.{name} must be >= 0, got {getattr(self, name)}")
        if self.has_cargo:
            from hexatip_gym.params import RobotParams
            from hexatip_gym.sim.simulator import check_cargo
            # against the default robot's deck (an env with another robot checks its own at reset)
            check_cargo(RobotParams().body_size, self.cargo_mass, (self.cargo_x, self.cargo_y, self.cargo_z),
                        self.cargo_friction, self.cargo_half_size)
            if self.cargo_shift_duration_s > 0:
                check_cargo(RobotParams().body_size, self.cargo_mass,
                            (self.cargo_shift_to_x, self.cargo_shift_to_y, self.cargo_z), self.cargo_friction,
                            self.cargo_half_size, what="cargo_shift_to")
                end = self.cargo_shift_start_s + self.cargo_shift_duration_s
                if 0 < self.cargo_release_s < end:
                    raise ValueError(f"Scenario.cargo_release_s ({self.cargo_release_s}) must be 0 (held) or >= the "
                                     f"shift's end ({end} s): the carried crate is let go after it is moved")

    @property
    def has_cargo(self) -> bool:
        return self.cargo_mass > 0

    @property
    def stance_legs(self) -> tuple[int, ...]:
        return STANCE_SETS[self.stance]

    @property
    def has_extra_motion(self) -> bool:
        return bool(self.sine_amplitude_deg or self.jolt_rate_deg_s or self.random_motion_deg or self.motion_end_s)

    def profile(self) -> TiltProfile | MotionProfile:
        ramp = TiltProfile(azimuth_deg=self.tilt_azimuth_deg, rate_deg_s=self.tilt_rate_deg_s,
                           peak_deg=self.tilt_peak_deg, start_s=self.tilt_start_s, ramp_s=self.tilt_ramp_s)
        if not self.has_extra_motion:
            return ramp
        mp = MotionProfile(
            ramp, sine=(self.sine_amplitude_deg, self.sine_period_s, self.sine_azimuth_deg, self.sine_phase_deg),
            jolt=(self.jolt_time_s, self.jolt_rate_deg_s, self.jolt_duration_s, self.jolt_azimuth_deg),
            random=(self.random_motion_deg, self.random_band_lo_hz, self.random_band_hi_hz, self.random_motion_seed),
            end_s=self.motion_end_s)
        return dataclasses.replace(mp, horizon_s=mp.end_time() + self.hold_s)

    def duration_s(self) -> float:
        return self.profile().end_time() + self.hold_s

    def deck_gait(self, t0: float) -> TripodGait | None:
        """The gait of ``job: gait`` (None for ``hold``): stepping in place, its first swing group the
        scenario's lifted legs (all six standing: legs 1-3-5 first), lifting off at ``t0`` (the episode's
        first step)."""
        if self.job != "gait":
            return None
        g = TripodGait(step_length=0.0)
        lifted = tuple(n for n in range(1, 7) if n not in self.stance_legs)
        groups = (lifted, self.stance_legs) if lifted else g.groups
        return dataclasses.replace(g, stand_s=max(t0 - g.six_leg_s, 0.0), groups=groups)


DECK_JOBS = ("hold", "gait")


@dataclass(frozen=True, kw_only=True)
class WalkScenario(ScenarioBase):
    kind: ClassVar[str] = "walk"
    env_id: ClassVar[str] = "hexatip_gym/HexapodWalk-v0"

    name: str = "walk"
    terrain: str = "flat"
    walk_cycles: float = 10.0
    # gait (paper §5.1 values; see hexatip_gym.control.gait for the meaning of each)
    duty_factor: float = 14.0 / 24.0
    step_length: float = 0.5
    cycle_s: float = 6.0
    stand_s: float = 3.0
    direction_deg: float = 0.0
    lift_height: float = 0.25
    step_length_means: str = "stride"
    # unilateral cliff (hexatip_gym.sim.terrain)
    cliff_x: float = 3.64
    cliff_side: str = "right"
    cliff_depth: float = 2.0
    cliff_y: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.walk_cycles > 0:
            raise ValueError(f"WalkScenario.walk_cycles must be > 0, got {self.walk_cycles}")
        self.gait()        # validates the gait kwargs
        self.terrain_spec()

    @property
    def stance_legs(self) -> tuple[int, ...]:
        return (1, 2, 3, 4, 5, 6)        # the robot starts standing on all six legs

    def gait(self) -> TripodGait:
        return TripodGait(duty_factor=self.duty_factor, step_length=self.step_length, cycle_s=self.cycle_s,
                          stand_s=self.stand_s, direction_deg=self.direction_deg, lift_height=self.lift_height,
                          step_length_means=self.step_length_means)

    def terrain_spec(self) -> Terrain:
        return Terrain(kind=self.terrain, cliff_x=self.cliff_x, cliff_side=self.cliff_side,
                       cliff_depth=self.cliff_depth, cliff_y=self.cliff_y)

    def duration_s(self) -> float:
        return self.stand_s + self.walk_cycles * self.cycle_s


KINDS: dict[str, type[ScenarioBase]] = {"tilt": Scenario, "walk": WalkScenario}
SCENARIO_FIELDS = {f.name for f in fields(Scenario)}
WALK_FIELDS = {f.name for f in fields(WalkScenario)}


def field_names(cls: type[ScenarioBase]) -> set[str]:
    return {f.name for f in fields(cls)}


def _clean(d: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


def _check_fields(cls: type[ScenarioBase], keys) -> None:
    unknown = set(keys) - field_names(cls)
    if unknown:
        raise TypeError(f"unknown {cls.__name__} field(s) {sorted(unknown)}; valid: {sorted(field_names(cls))}")


def make_scenario(spec: ScenarioBase | dict | str | None, cls: type[ScenarioBase] = Scenario,
                  **overrides: Any) -> ScenarioBase:
    """A scenario of type ``cls`` from an instance, a dict of its fields, a name (from the suites of
    that kind) or None (the defaults), with ``overrides`` replacing single fields."""
    if spec is None:
        base = cls()
    elif isinstance(spec, cls):
        base = spec
    elif isinstance(spec, str):
        base = named_scenario(spec, cls)
    elif isinstance(spec, dict):
        _check_fields(cls, spec)
        base = cls(**_clean(spec))
    else:
        raise TypeError(f"scenario must be a {cls.__name__}, dict or name, got {type(spec).__name__}")
    if overrides:
        _check_fields(cls, overrides)
        base = dataclasses.replace(base, **_clean(overrides))
    return base


def _draw(key: str, spec, rng: np.random.Generator):
    """One value of a distribution entry: ``[lo, hi]`` uniform, a list of strings a uniform choice, a
    scalar fixed, or ``{p: P, draw: SPEC, else: VALUE}`` — SPEC's draw with probability P, else VALUE
    (default 0.0; both draws are always made, so the stream does not depend on the outcome)."""
    if isinstance(spec, dict):
        if set(spec) - {"p", "draw", "else"} or "p" not in spec or "draw" not in spec:
            raise ValueError(f"distribution {key}: a gated entry is {{p, draw[, else]}}, got {spec}")
        on = float(rng.uniform()) < float(spec["p"])
        val = _draw(key, spec["draw"], rng)
        return val if on else spec.get("else", 0.0)
    if isinstance(spec, (list, tuple)) and spec and all(isinstance(x, str) for x in spec):
        return str(rng.choice(spec))
    if isinstance(spec, (list, tuple)) and spec and all(isinstance(x, (list, tuple)) for x in spec):
        if any(len(r) != 2 for r in spec):
            raise ValueError(f"distribution {key}: a union is a list of [lo, hi] ranges, got {spec}")
        return float(rng.uniform(*spec[int(rng.integers(len(spec)))]))
    if isinstance(spec, (list, tuple)):
        if len(spec) != 2:
            raise ValueError(f"distribution {key}: a range is [lo, hi], got {spec}")
        return float(rng.uniform(*spec))
    return spec


def sample_scenario(dist: dict, rng: np.random.Generator, name: str, cls: type[ScenarioBase] = Scenario,
                    defaults: dict | None = None, stewart: StewartGeometry | None = None) -> ScenarioBase:
    """Draw one scenario from a distribution (see the module docstring); ``defaults`` fill the rest."""
    kw = dict(defaults or {})
    off = list(kw.pop("payload_offset", cls.payload_offset if hasattr(cls, "payload_offset") else (0.0, 0.0, 0.3)))
    last = [k for k in cls.sample_last if k in dist]
    order = ([k for k in cls.sample_order if k in dist]
             + sorted(k for k in dist if k not in cls.sample_order and k not in last) + last)
    for key in order:
        val = _draw(key, dist[key], rng)
        if key.startswith("payload_offset_"):
            off["xyz".index(key[-1])] = float(val)
        else:
            kw[key] = val
    kw["payload_offset"] = tuple(off)
    _check_fields(cls, kw)
    sc = cls(**_clean(dict(kw, name=name)))
    if stewart is not None:
        sc.profile().validate(stewart)
    return sc


# ------------------------------------------------------------------------------------------------ suites
# ``saturated`` (issue #22): families reported but left out of a suite's aggregate score, fixed from its
# development draws (the suite file says by which rule)
SUITE_KEYS = frozenset({"seed", "episodes", "env", "env_kwargs", "unreachable", "beyond_friction", "defaults",
                        "distribution", "families", "scenarios", "saturated", "reference_recovery"})
FAMILY_KEYS = frozenset({"name", "episodes", "distribution", "env", "defaults"})
REDRAW_RULES = ("unreachable", "beyond_friction")       # draw rules: absent, or "redraw"


class BeyondFrictionError(ValueError):
    """A drawn plate tilt steeper than the friction angle atan μ (``beyond_friction: redraw``)."""


def check_suite_spec(spec: dict, name: str = "suite") -> dict:
    """Unknown keys (suite or family level) and unknown draw-rule values are errors, not ignored."""
    if not isinstance(spec, dict):
        raise ValueError(f"{name}: a suite file must be a mapping, got {type(spec).__name__}")
    bad = sorted(set(spec) - SUITE_KEYS)
    if bad:
        raise ValueError(f"{name}: unknown suite key(s) {bad}; allowed: {sorted(SUITE_KEYS)}")
    sat = spec.get("saturated", [])
    names = [f.get("name") for f in spec.get("families", []) if isinstance(f, dict)]
    if not isinstance(sat, list) or any(x not in names for x in sat):
        raise ValueError(f"{name}: saturated must list family names of the suite ({names}), got {sat!r}")
    for rule in REDRAW_RULES:
        if spec.get(rule, "redraw") != "redraw":
            raise ValueError(f"{name}: {rule} must be 'redraw' (or absent), got {spec[rule]!r}")
    for fam in spec.get("families", []):
        bad = sorted(set(fam) - FAMILY_KEYS) if isinstance(fam, dict) else ["<not a mapping>"]
        if bad:
            raise ValueError(f"{name}: unknown family key(s) {bad}; allowed: {sorted(FAMILY_KEYS)}")
        if "env" in fam:
            suite_kind(fam)           # a known kind
        if "defaults" in fam and fam.get("env", spec.get("env", "tilt")) == spec.get("env", "tilt"):
            raise ValueError(f"{name}: family {fam.get('name')!r}: own defaults only for a family of another env "
                             f"(its kind differs from the suite's)")
    return spec


_SUITE_CACHE: dict[tuple, dict] = {}


def load_suite_file(name: str) -> dict:
    """A suite by name (``configs/scenarios/<name>.yaml``) or by path to a YAML file.

    Parsed and checked once per file content: an env's randomized mode draws every reset's scenario
    from its suite, and parsing the YAML cost more than the draw (≈ 10 ms for ``hard``).  The key is the
    text itself (not a modification time, which a quick rewrite can leave unchanged); each call returns
    its own deep copy, so a caller may change what it gets."""
    path = Path(name) if name.endswith((".yaml", ".yml")) else SCENARIO_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"unknown suite {name!r}; available: {available_suites()}")
    key = (name, path.read_text())
    spec = _SUITE_CACHE.get(key)
    if spec is None:
        spec = check_suite_spec(safe_load(key[1]), name)
        if len(_SUITE_CACHE) >= 64:              # a bound for a long session of edited files
            _SUITE_CACHE.clear()
        _SUITE_CACHE[key] = spec
    return copy.deepcopy(spec)


def check_friction_feasible(sc: ScenarioBase) -> None:
    """Raise :class:`BeyondFrictionError` if the plate ever tilts past the friction angle atan μ.

    Why: on a plane tilted by θ the feet must carry a tangential force m g sin θ against a normal
    m g cos θ, whatever the stance or posture (the tangential/normal ratio of the total is tan θ), so past
    atan μ every method slides; such a draw measures the friction coefficient, not the recovery."""
    peak = sc.profile().peak_tilt_deg()
    limit = math.degrees(math.atan(float(sc.friction)))
    if peak > limit:
        raise BeyondFrictionError(f"{sc.name}: plate tilt {peak:.2f} deg > friction angle atan({sc.friction:.3f}) "
                                  f"= {limit:.2f} deg")


def available_suites() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def suite_label(name: str) -> str:
    return Path(name).stem if name.endswith((".yaml", ".yml")) else name


def suite_kind(spec: dict) -> type[ScenarioBase]:
    kind = spec.get("env", "tilt")
    if kind not in KINDS:
        raise ValueError(f"suite kind (env:) must be one of {sorted(KINDS)}, got {kind!r}")
    return KINDS[kind]


def hash_suite(name: str) -> int:
    return sum((i + 1) * ord(c) for i, c in enumerate(name))   # stable across processes (unlike hash())


def suite_seed(label: str, index: int) -> int:
    """The env seed of episode ``index`` of suite ``label`` (evaluate.py, the decision env)."""
    return 1000 * (hash_suite(label) % 100000) + index


def named_scenario(name: str, cls: type[ScenarioBase] = Scenario) -> ScenarioBase:
    """A scenario by name from the named-list suites of its kind (e.g. ``climb-135`` from paper6)."""
    names = []
    for suite in available_suites():
        spec = load_suite_file(suite)
        if "scenarios" not in spec or suite_kind(spec) is not cls:
            continue
        for sc in suite_scenarios(suite):
            if sc.name == name:
                return sc
            names.append(sc.name)
    raise ValueError(f"unknown {cls.__name__} {name!r}; named ones: {names}")


def _draw_rules(spec: dict) -> tuple[StewartGeometry | None, bool]:
    """The suite's plate draw rules: (the Stewart geometry for ``unreachable: redraw`` or None, ``beyond_friction``)."""
    return (StewartGeometry() if spec.get("unreachable") == "redraw" else None), spec.get("beyond_friction") == "redraw"


def _suite_groups(spec: dict, label: str, episodes: int | None = None) -> list[tuple]:
    """(label, distribution, episodes, scenario class, defaults, plate rules apply) per family of a
    randomized suite, in order (one group without ``families:``).  Issue #13: each family draws over the
    suite's shared distribution; a family of another kind (``env: walk`` in a plate suite) draws from its
    own distribution and defaults only (the shared ones are plate fields), and the plate's draw rules do
    not apply to it."""
    cls, defaults, kind = suite_kind(spec), spec.get("defaults", {}), spec.get("env", "tilt")
    if "families" not in spec:
        n = int(spec.get("episodes", 1)) if episodes is None else int(episodes)
        return [(label, spec["distribution"], n, cls, defaults, True)]
    out = []
    for fam in spec["families"]:
        if fam.get("env", kind) != kind:
            out.append((f"{label}-{fam['name']}", dict(fam["distribution"]), int(fam["episodes"]), suite_kind(fam),
                        fam.get("defaults", {}), False))
        else:
            out.append((f"{label}-{fam['name']}", {**spec.get("distribution", {}), **fam["distribution"]},
                        int(fam["episodes"]), cls, defaults, True))
    return out


def _draw_episode(dist: dict, cls: type[ScenarioBase], defaults: dict, name: str, seed_i: int,
                  stewart: StewartGeometry | None, friction_rule: bool) -> ScenarioBase:
    """One episode's draw from its seed, re-drawn from ``default_rng([seed_i, k])`` while the draw rules
    refuse it (see :func:`suite_scenarios`); the scenario keeps the seed it drew with."""
    for k in range(100 if stewart is not None or friction_rule else 1):
        s_k = seed_i if k == 0 else int(np.random.default_rng([seed_i, k]).integers(2**31 - 1))
        try:
            sc = sample_scenario(dist, np.random.default_rng(s_k), name, cls, defaults, stewart)
            if friction_rule:
                check_friction_feasible(sc)
            return dataclasses.replace(sc, seed=s_k)
        except (PlatformPoseError, BeyondFrictionError):
            continue
    raise ValueError(f"{name}: no draw passing the suite's redraw rules in 100 tries")


def sample_suite_episode(name: str, rng: np.random.Generator, kind: type[ScenarioBase] = Scenario) -> ScenarioBase:
    """One draw of randomized suite ``name`` for an env's randomized mode (``gym.make(id, scenario=SUITE)``):
    a family of ``kind`` (the env's) picked with probability ∝ its episodes, drawn as
    :func:`suite_scenarios` draws an episode — the family's distribution, the suite's defaults and draw
    rules — from a seed taken from ``rng`` (deterministic for a seeded ``rng``)."""
    spec = load_suite_file(name)
    groups = [g for g in _suite_groups(spec, suite_label(name)) if g[3] is kind]
    if not groups:
        raise ValueError(f"suite {name!r} has no {kind.__name__} family")
    w = np.array([g[2] for g in groups], dtype=float)
    glabel, dist, _, cls, defaults, plate = groups[int(rng.choice(len(groups), p=w / w.sum()))]
    stewart, friction_rule = _draw_rules(spec) if plate else (None, False)
    return _draw_episode(dist, cls, defaults, glabel, int(rng.integers(2**31 - 1)), stewart, friction_rule)


def family_of(scenario_name: str) -> str:
    """The family of a drawn scenario (``<suite>-<family>-<i>``, ``<suite>@<seed>-<family>-<i>``), or
    the name itself where it has none (a named scenario such as ``climb-135``)."""
    m = re.fullmatch(r".+?-([A-Za-z0-9_]+)-\d{3}", scenario_name)
    return m.group(1) if m else scenario_name


def suite_scenarios(name: str, seed: int | None = None, episodes: int | None = None) -> list[ScenarioBase]:
    """The scenarios of a suite, in a fixed order; randomized suites are drawn from their seed.

    ``seed`` replaces a randomized suite's base seed (held-out draws: the names become
    ``<label>@<seed>-<i>``), ``episodes`` its episode count (a prefix of the same stream when smaller).
    A suite with ``unreachable: redraw`` checks every draw against the Stewart platform's strokes
    (:meth:`Scenario.profile` ``.validate``) and re-draws an unreachable one from the episode seed
    ``default_rng([seed_i, k])`` for k = 1, 2, … (deterministic; the episode keeps the seed it drew with);
    ``beyond_friction: redraw`` re-draws, the same way, a draw whose plate tilts past atan μ
    (:func:`check_friction_feasible`).
    """
    spec = load_suite_file(name)
    cls = suite_kind(spec)
    defaults = spec.get("defaults", {})
    if "scenarios" in spec:
        return [make_scenario({**defaults, **s}, cls) for s in spec["scenarios"]]
    rng = np.random.default_rng(int(spec["seed"]) if seed is None else int(seed))
    label = suite_label(name) if seed is None else f"{suite_label(name)}@{int(seed)}"
    stewart, friction_rule = _draw_rules(spec)
    out = []
    for glabel, dist, n, gcls, gdefaults, plate in _suite_groups(spec, label, episodes):
        for i in range(n):
            seed_i = int(rng.integers(2**31 - 1))
            out.append(_draw_episode(dist, gcls, gdefaults, f"{glabel}-{i:03d}", seed_i,
                                     *((stewart, friction_rule) if plate else (None, False))))
    if "families" in spec and episodes is not None:
        out = out[:int(episodes)]
    return out


# the walking env's names for the same functions
def make_walk_scenario(spec, **overrides) -> WalkScenario:
    return make_scenario(spec, WalkScenario, **overrides)


def sample_walk_scenario(dist: dict, defaults: dict, rng: np.random.Generator, name: str) -> WalkScenario:
    return sample_scenario(dist, rng, name, WalkScenario, defaults)
