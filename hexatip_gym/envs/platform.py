"""The ground of HexapodTip-v0: the Stewart platform's plate, tilted per the scenario (§5.2)."""
from __future__ import annotations

import numpy as np

from hexatip_gym.params import ContactParams, ControlParams, RobotParams
from hexatip_gym.scenarios import SCENARIO_FIELDS, Scenario, load_suite_file, make_scenario, sample_scenario
from hexatip_gym.sim.render import render_frame
from hexatip_gym.sim.simulator import HexapodSim
from hexatip_gym.sim.stewart import StewartGeometry, TiltProfile
from hexatip_gym.envs.legs import LegGeometry

_NO_LEGS = np.zeros(6, dtype=bool)
_NO_LEGS.setflags(write=False)


def _randomized_suite(scenario) -> dict | None:
    """The suite file named by ``scenario`` when it is a randomized tilting suite (random, detect, ...)."""
    if not isinstance(scenario, str):
        return None
    try:
        spec = load_suite_file(scenario)
    except ValueError:                       # a scenario name such as climb-135
        return None
    return spec if "distribution" in spec and spec.get("env", "tilt") == "tilt" else None


class PlatformDriver:
    """Scenario resolution and sampling for tilting scenarios, and the plate's pose every tick.

    The robot's stance set is fixed by the scenario; nothing here changes it, so there is no
    per-episode state to snapshot besides the scenario's tilt profile (constant over an episode).
    """

    env_name = "HexapodTip-v0"
    scenario_fields = SCENARIO_FIELDS

    def __init__(self, scenario: Scenario | dict | str | None, scen_kw: dict, *, robot: RobotParams,
                 contact: ContactParams, control: ControlParams, legs: LegGeometry):
        self.robot, self.contact, self.control = robot, contact, control
        self.stewart = StewartGeometry()
        self._random: tuple | None = None      # (distribution, suite name, overrides) of a randomized suite
        spec = _randomized_suite(scenario)
        if spec is not None:
            # scenario-field kwargs apply to every draw (they replace the drawn values)
            self._random = (spec["distribution"], scenario, dict(scen_kw))
            self.scenario = self.make_scenario(None, scen_kw)
        else:
            self.scenario = self.make_scenario(scenario, scen_kw)
            self.scenario.profile().validate(self.stewart)
        self.profile: TiltProfile | None = None

    # the calls into hexatip_gym.scenarios, one place each
    @staticmethod
    def make_scenario(spec, overrides: dict | None = None) -> Scenario:
        return make_scenario(spec, **(overrides or {}))

    def sample_scenario(self, rng: np.random.Generator) -> Scenario:
        dist, name, overrides = self._random
        sc = sample_scenario(dist, rng, name=name)
        return self.make_scenario(sc, overrides) if overrides else sc

    @property
    def randomized(self) -> bool:
        """The constructor named a randomized suite: every reset draws a scenario."""
        return self._random is not None

    # ------------------------------------------------------------------ per episode
    def make_sim(self) -> HexapodSim:
        return HexapodSim(self.robot, self.contact, self.control, self.stewart)

    def begin(self, sc: Scenario, sim: HexapodSim) -> HexapodSim:
        """Check the scenario's tilt against the actuator limits; the plate model serves every episode."""
        self.profile = sc.profile()
        self.profile.validate(self.stewart)
        return sim

    # ------------------------------------------------------------------ every tick
    def before_control(self, t: float, sim: HexapodSim, rd, stance: np.ndarray, controller) -> None:
        # the plate's pose at the middle of the tick: its motion over the tick is then second-order
        rot, omega = self.profile.pose(t + 0.5 * self.control.control_dt)
        sim.set_platform(rot, omega)

    def after_control(self, t: float, rd, stance: np.ndarray, controller, motor: np.ndarray, servo: np.ndarray) -> None:
        """Nothing to add: the stance legs hold their footholds on the plate."""

    def on_recovery(self, leg: int, t: float, controller) -> None:
        """Nothing to stop: the stance set is the scenario's until the recovery leg lands."""

    def swinging(self) -> np.ndarray:
        return _NO_LEGS

    # ------------------------------------------------------------------ info, state, rendering
    def begin_step(self) -> None:
        pass

    def add_info(self, info: dict, sim: HexapodSim) -> None:
        pass

    def end_step(self, info: dict, sim: HexapodSim) -> None:
        pass

    def snapshot(self) -> None:
        return None

    def restore(self, snap: None) -> None:
        pass

    def render(self, renderer, sim: HexapodSim, camera: str) -> np.ndarray:
        return render_frame(renderer, sim, self.stewart, camera)
