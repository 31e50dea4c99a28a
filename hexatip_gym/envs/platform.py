"""The ground of HexapodTip-v0: the Stewart platform's plate, tilted per the scenario (§5.2)."""
from __future__ import annotations

import numpy as np

from hexatip_gym.params import ContactParams, ControlParams, RobotParams
from hexatip_gym.scenarios import SCENARIO_FIELDS, Scenario, load_suite_file, make_scenario, sample_suite_episode
from hexatip_gym.sim.render import render_frame
from hexatip_gym.sim.simulator import HexapodSim, check_cargo
from hexatip_gym.sim.stewart import StewartGeometry, TiltProfile
from hexatip_gym.envs.gait_driver import MODE_NAMES, GaitRunner
from hexatip_gym.envs.legs import LegGeometry
from hexatip_gym.control.gait import reset_observation_time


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
        self.robot, self.contact, self.control, self.legs = robot, contact, control, legs
        self.runner: GaitRunner | None = None     # the deck's job "gait" (None: "hold")
        # no leg swings (job "hold"); writeable, as the gait's flags are: a read-only array would be another
        # type to the observation kernel, compiled and cached a second time
        self._no_legs = np.zeros(6, dtype=bool)
        self.stewart = StewartGeometry()
        self._random: tuple | None = None      # (suite name, overrides) of a randomized suite
        spec = _randomized_suite(scenario)
        if spec is not None:
            # scenario-field kwargs apply to every draw (they replace the drawn values)
            self._random = (scenario, dict(scen_kw))
            self.scenario = self.make_scenario(None, scen_kw)
        else:
            self.scenario = self.make_scenario(scenario, scen_kw)
            self.scenario.profile().validate(self.stewart)
        self.profile: TiltProfile | None = None
        self._release: float | None = None     # the cargo's lashing gives way then (None: no lashed cargo)
        self._shift: tuple | None = None       # (start s, duration s, dx m, dy m) of a prescribed cargo shift
        if getattr(self.scenario, "has_cargo", False):
            self._check_cargo(self.scenario)

    # the calls into hexatip_gym.scenarios, one place each
    @staticmethod
    def make_scenario(spec, overrides: dict | None = None) -> Scenario:
        return make_scenario(spec, **(overrides or {}))

    def sample_scenario(self, rng: np.random.Generator) -> Scenario:
        """A draw as the suite draws its episodes: a plate family ∝ its size, the suite's defaults and
        redraw rules (unreachable poses, tilts past atan μ) — :func:`sample_suite_episode`."""
        name, overrides = self._random
        sc = sample_suite_episode(name, rng, Scenario)
        return self.make_scenario(sc, overrides) if overrides else sc

    @property
    def randomized(self) -> bool:
        """The constructor named a randomized suite: every reset draws a scenario."""
        return self._random is not None

    # ------------------------------------------------------------------ per episode
    def make_sim(self, cargo: bool = False) -> HexapodSim:
        # the swing servo holds a loaded foot as the walking gait's does (numerics v2: a lifted leg that
        # touches the plate, or a deck gait's swing leg, is a position drive, not a soft spring)
        return HexapodSim(self.robot, self.contact, self.control, self.stewart, cargo=cargo,
                          swing_loaded_gain=self.control.swing_loaded_gain)

    def _check_cargo(self, sc: Scenario) -> None:
        check_cargo(self.robot.body_size, sc.cargo_mass, (sc.cargo_x, sc.cargo_y, sc.cargo_z), sc.cargo_friction,
                    sc.cargo_half_size)
        if sc.cargo_shift_duration_s > 0:
            check_cargo(self.robot.body_size, sc.cargo_mass, (sc.cargo_shift_to_x, sc.cargo_shift_to_y, sc.cargo_z),
                        sc.cargo_friction, sc.cargo_half_size, what="cargo_shift_to")

    def begin(self, sc: Scenario, sim: HexapodSim) -> HexapodSim:
        """Check the scenario's tilt against the actuator limits; the plate model serves every episode
        (issue #13: a scenario with loose cargo runs on the model with the crate, built when the previous
        episode had none, and one without on the plain model)."""
        self.profile = sc.profile()
        self.profile.validate(self.stewart)
        if sc.has_cargo != sim.has_cargo:
            sim = self.make_sim(cargo=sc.has_cargo)
        self._release = self._shift = None
        self.runner = None
        gait = sc.deck_gait(reset_observation_time(self.control.settle_s, self.control.control_dt))
        if gait is not None:
            stance = np.isin(np.arange(1, 7), sc.stance_legs)
            self.runner = GaitRunner(gait, self.control, self.legs, None, measure_steps=False,
                                     start_xy=np.zeros(2), stance=stance)
        if sc.has_cargo:
            self._check_cargo(sc)
            shift = sc.cargo_shift_duration_s > 0
            sim.set_cargo(sc.cargo_mass, (sc.cargo_x, sc.cargo_y, sc.cargo_z), sc.cargo_friction,
                          sc.cargo_half_size, lashed=sc.cargo_release_s > 0 or shift)
            self._release = sc.cargo_release_s if sc.cargo_release_s > 0 else None
            self._shift = ((sc.cargo_shift_start_s, sc.cargo_shift_duration_s, sc.cargo_shift_to_x - sc.cargo_x,
                            sc.cargo_shift_to_y - sc.cargo_y) if shift else None)
        return sim

    # ------------------------------------------------------------------ every tick
    def before_control(self, t: float, sim: HexapodSim, rd, stance: np.ndarray, controller) -> None:
        # the plate's pose at the middle of the tick: its motion over the tick is then second-order
        rot, omega = self.profile.pose(t + 0.5 * self.control.control_dt)
        sim.set_platform(rot, omega)
        if self._shift is not None:   # the anchor's place at the middle of the tick, on a quintic (rest to rest)
            t0, dur, dx, dy = self._shift
            u = min(max((t + 0.5 * self.control.control_dt - t0) / dur, 0.0), 1.0)
            s = u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u)
            sim.hold_cargo_at(s * dx, s * dy)
        if self._release is not None and t >= self._release - 1e-9:
            sim.release_cargo()       # idempotent; the lashing's state is the physics' (snapshots keep it)
        if self.runner is not None:
            self.runner.before_control(t, sim, rd, stance, controller)

    def after_control(self, t: float, rd, stance: np.ndarray, controller, motor: np.ndarray, servo: np.ndarray) -> None:
        """Holding, nothing to add (the stance legs hold their footholds on the plate); stepping, the gait's."""
        if self.runner is not None:
            self.runner.after_control(t, rd, stance, controller, motor, servo)

    def on_recovery(self, leg: int | None, t: float, controller) -> str | None:
        """Holding, nothing to stop (the stance set is the scenario's until the recovery leg lands; a plain
        stop is refused); stepping, the gait stops."""
        if self.runner is None:
            return None if leg is not None else "the robot holds its stance (job: hold): there is no gait to stop"
        self.runner.on_recovery(leg, t, controller)
        return None

    def on_resume(self, t: float, rd, stance: np.ndarray) -> str | None:
        if self.runner is None:
            return "the robot holds its stance (job: hold): there is no gait to resume"
        return self.runner.resume(t, rd, stance)

    @property
    def gait(self):
        """The robot's own gait schedule now (None when holding)."""
        return None if self.runner is None else self.runner.gait

    @property
    def gait_running(self) -> bool:
        return self.runner is not None and self.runner.state.frozen_at is None

    def job_scores(self, t_end: float, sim: HexapodSim) -> dict:
        if self.runner is None:      # holding still is the whole job: its progress is complete
            return {"job": "hold", "job_progress": 1.0}
        return {"job": "gait", **self.runner.job_scores(t_end, sim, course=False)}

    def swinging(self) -> np.ndarray:
        return self._no_legs if self.runner is None else self.runner.state.moving

    # ------------------------------------------------------------------ info, state, rendering
    def begin_step(self) -> None:
        if self.runner is not None:
            self.runner.state.events = []

    def add_info(self, info: dict, sim: HexapodSim) -> None:
        if self.runner is not None:
            info["gait_modes"] = [MODE_NAMES[m] for m in self.runner.state.mode]
            info["gait_frozen"] = self.runner.state.frozen_at is not None
        if sim.has_cargo:     # issue #13: the crate's true place (ground truth; the robot is not told it)
            info["cargo_offset_m"] = sim.cargo_offset().copy()
            info["cargo_lashed"] = bool(sim.data.eq_active[sim.lash_ids].any())

    def end_step(self, info: dict, sim: HexapodSim) -> None:
        if self.runner is not None and self.runner.state.events:
            info["gait_events"] = list(self.runner.state.events)
        if sim.has_cargo and "scores" in info:
            # how far the crate slid on the deck over the episode (m, horizontal, torso frame)
            info["scores"]["cargo_shift_m"] = float(np.hypot(*(sim.cargo_offset() - sim.cargo_start)[:2]))

    def snapshot(self):
        return None if self.runner is None else self.runner.state.copy()

    def restore(self, snap) -> None:
        if snap is not None:
            self.runner.state = snap.copy()

    def render(self, renderer, sim: HexapodSim, camera: str) -> np.ndarray:
        return render_frame(renderer, sim, self.stewart, camera)
