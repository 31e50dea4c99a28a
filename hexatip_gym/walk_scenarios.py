"""Walking scenarios (§5.1): gait, terrain (flat / unilateral cliff), payload, friction and sensor noise.

Suites live in ``configs/scenarios/*.yaml`` with ``env: walk`` at the top: a list of named scenarios
(``walk-flat``, ``cliff-paper``) or a randomized distribution with a fixed base seed and an episode count
(``cliff``), drawn exactly like the tilting suites (:func:`hexatip_gym.scenarios.suite_scenarios`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from hexatip_gym.control.gait import TripodGait
from hexatip_gym.scenarios import check_finite, check_ground_and_payload
from hexatip_gym.sim.terrain import Terrain

WALK_SUITES = ("walk-flat", "cliff-paper")   # suites whose named scenarios can be picked by name


@dataclass(frozen=True)
class WalkScenario:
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
        check_finite(self)
        if not self.walk_cycles > 0:
            raise ValueError(f"WalkScenario.walk_cycles must be > 0, got {self.walk_cycles}")
        check_ground_and_payload(self)
        if len(self.payload_offset) != 3:
            raise ValueError("WalkScenario.payload_offset must be (x, y, z)")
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

    def noise_kwargs(self) -> dict[str, float]:
        return dict(attitude_deg=self.noise_attitude_deg, gyro=self.noise_gyro, accel=self.noise_accel,
                    joint=self.noise_joint, force_frac=self.noise_force_frac)


WALK_FIELDS = {f.name for f in fields(WalkScenario)}


def _clean(d: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


def make_walk_scenario(spec: WalkScenario | dict | str | None, **overrides: Any) -> WalkScenario:
    if spec is None:
        base = WalkScenario()
    elif isinstance(spec, WalkScenario):
        base = spec
    elif isinstance(spec, str):
        base = named_walk_scenario(spec)
    elif isinstance(spec, dict):
        unknown = set(spec) - WALK_FIELDS
        if unknown:
            raise TypeError(f"unknown walking-scenario field(s) {sorted(unknown)}; valid: {sorted(WALK_FIELDS)}")
        base = WalkScenario(**_clean(spec))
    else:
        raise TypeError(f"scenario must be a WalkScenario, dict or name, got {type(spec).__name__}")
    if overrides:
        unknown = set(overrides) - WALK_FIELDS
        if unknown:
            raise TypeError(f"unknown walking-scenario field(s) {sorted(unknown)}; valid: {sorted(WALK_FIELDS)}")
        base = dataclasses.replace(base, **_clean(overrides))
    return base


def named_walk_scenario(name: str) -> WalkScenario:
    from hexatip_gym.scenarios import suite_scenarios
    names = []
    for suite in WALK_SUITES:
        for sc in suite_scenarios(suite):
            if sc.name == name:
                return sc
            names.append(sc.name)
    raise ValueError(f"unknown walking scenario {name!r}; named ones: {names}; randomized suite: 'cliff'")


def sample_walk_scenario(dist: dict, defaults: dict, rng: np.random.Generator, name: str) -> WalkScenario:
    """Draw one walking scenario: every list [lo, hi] in ``dist`` is uniform, scalars are fixed."""
    kw = dict(defaults)
    off = list(kw.pop("payload_offset", (0.0, 0.0, 0.3)))
    for key in sorted(dist):
        spec = dist[key]
        val = float(rng.uniform(*spec)) if isinstance(spec, (list, tuple)) else spec
        if key.startswith("payload_offset_"):
            off["xyz".index(key[-1])] = float(val)
        else:
            kw[key] = val
    kw["payload_offset"] = tuple(off)
    return make_walk_scenario(dict(kw, name=name))


def walk_suite_scenarios(label: str, spec: dict) -> list[WalkScenario]:
    defaults = spec.get("defaults", {})
    if "scenarios" in spec:
        return [make_walk_scenario({**defaults, **s}) for s in spec["scenarios"]]
    rng = np.random.default_rng(int(spec["seed"]))
    out = []
    for i in range(int(spec["episodes"])):
        seed = int(rng.integers(2**31 - 1))
        sc = sample_walk_scenario(spec["distribution"], defaults, np.random.default_rng(seed), name=f"{label}-{i:03d}")
        out.append(dataclasses.replace(sc, seed=seed))
    return out
