"""``HexapodEnv``: the 5 t hexapod's Gymnasium env, on whatever ground a *ground driver* provides.

The env owns what every ground shares: the robot's sensors and estimate, the stance controller, the
recovery command (§4.2 foothold, quintic swing, touchdown search, §4.3 stability cone), the
counterfactual no-intervention rollout, the observation, the reward terms, the info keys and the
episode scores.  The driver (:class:`GroundDriver`) owns the ground: which scenarios exist and how one
is drawn per reset, the simulator model, and what the ground and the gait do every tick.

Snapshots (:mod:`hexatip_gym.envs.snapshots`): :meth:`HexapodEnv.save_state` / :meth:`HexapodEnv.load_state`
continue an episode exactly (physics, sensors, controller, scorer, driver and the env's own bookkeeping);
``copy.deepcopy`` and ``pickle`` copy the whole env (the renderer is dropped and recreated on the next
``render()``).
"""
from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexatip_gym.commands import action_space, parse_action
from hexatip_gym.control.stance import StanceController, StanceSnapshot
from hexatip_gym.envs import counterfactual, measure
from hexatip_gym.envs.commanding import RecoveryCommandMixin
from hexatip_gym.envs.info import full_info
from hexatip_gym.envs.legs import LegGeometry
from hexatip_gym.envs.obs import observation_layout
from hexatip_gym.envs.recovery import CommandBook, SwingState, advance_posture
from hexatip_gym.envs.rendering import RenderMixin
from hexatip_gym.envs.snapshots import SnapshotMixin
from hexatip_gym.kernel import gravity, warm
from hexatip_gym.kernel.sense import build_obs
from hexatip_gym.params import FIELD_SECTION, G, NoiseParams, build_params
from hexatip_gym.scoring import EpisodeScorer, with_job
from hexatip_gym.sim.sensors import Reading, SensorSnapshot, SensorSuite
from hexatip_gym.sim.simulator import HexapodSim, SimState, SimulationDiverged

REWARD_TERMS = ("margin", "fall", "command")
#: the observation's blocks in build_obs's order (the last four: privileged only)
OBS_BLOCKS = ("imu_quat", "gyro", "acc", "q", "qd", "force", "contact", "stance", "swinging", "fasm_est", "tip_axis",
              "fasm_true", "cog", "platform_tilt", "true_contact")
_NO3, _NO6 = np.zeros(3), np.zeros(6, dtype=bool)    # build_obs's stand-ins for absent privileged blocks
INFO_LEVELS = ("full", "lean")
#: the keys of a ``info_level="lean"`` info (besides ``reward_<term>``, the step's events such as
#: ``command`` / ``touchdown``, ``sim_error`` and, on the last step, ``scores``): same meaning as in full
LEAN_INFO_KEYS = ("time", "fasm_true_deg", "fasm_est_deg", "fallen", "foot_forces", "scenario_name")


class GroundDriver(Protocol):
    """The ground under the robot: the piece that HexapodTip-v0 and HexapodWalk-v0 differ in.

    Built as ``Driver(scenario, scenario_kwargs, robot=, contact=, control=, legs=)``.  Each tick the
    env calls ``before_control`` (the ground moves, the gait changes the stance set and the stance
    references), computes the stance forces, calls ``after_control`` (feed-forwards, swing-leg servo
    targets) and then adds the recovery swing's target.
    """

    env_name: str                       # the env's id without the namespace, for messages
    scenario_fields: Collection[str]    # scenario fields accepted as env kwargs
    scenario: Any                       # the constructor's scenario (reset's default)

    def make_scenario(self, spec: Any, overrides: dict | None = None) -> Any:
        """A scenario of this ground from a name, dict or scenario object."""

    def sample_scenario(self, rng: np.random.Generator) -> Any:
        """A draw from the randomized suite named at construction (only when ``randomized``)."""

    @property
    def randomized(self) -> bool: ...

    def make_sim(self) -> HexapodSim: ...

    def begin(self, sc: Any, sim: HexapodSim) -> HexapodSim:
        """Prepare the ground for episode ``sc``; returns the simulator to use (a new one for a new model)."""

    def before_control(self, t: float, sim: HexapodSim, rd: Reading, stance: np.ndarray,
                       controller: StanceController) -> None: ...

    def after_control(self, t: float, rd: Reading, stance: np.ndarray, controller: StanceController,
                      motor: np.ndarray, servo: np.ndarray) -> None: ...

    def on_recovery(self, leg: int | None, t: float, controller: StanceController) -> None:
        """A recovery command for ``leg`` (0..5; None: a plain stop, ``gait = 1``) was accepted at ``t``."""

    @property
    def gait_running(self) -> bool:
        """The robot's gait (its job, issue #22) is running: a stop or a posture change would interrupt it."""

    def on_resume(self, t: float, rd: Reading, stance: np.ndarray) -> str | None:
        """Restart the stopped gait (None), or why it cannot restart."""

    def job_scores(self, t_end: float, sim: HexapodSim) -> dict:
        """The job's scores (``job``, ``job_progress`` in [0, 1], …) for an episode that ends at ``t_end``."""

    def swinging(self) -> np.ndarray:
        """(6,) bool: legs the driver moves through the air (the observation's ``swinging`` flags)."""

    def begin_step(self) -> None: ...

    def add_info(self, info: dict, sim: HexapodSim) -> None:
        """Add the driver's keys to every info dict (reset and step)."""

    def end_step(self, info: dict, sim: HexapodSim) -> None:
        """Add the driver's per-step keys and, on the last step, its scores to ``info["scores"]``."""

    def snapshot(self) -> Any: ...
    def restore(self, snap: Any) -> None: ...
    def render(self, renderer, sim: HexapodSim, camera: str) -> np.ndarray: ...


@dataclass(frozen=True)
class EnvState:
    """A saved tick of an episode (see :meth:`HexapodEnv.save_state`)."""

    sim: SimState
    sensors: SensorSnapshot
    controller: StanceSnapshot
    scorer: EpisodeScorer
    driver: Any
    stance: np.ndarray
    servo: np.ndarray
    swing: SwingState | None
    commanded: bool
    fallen: bool
    sim_error: str | None
    slip: measure.SlipTracker
    last: tuple[dict, dict]
    cf_pending: tuple | None = None     # (EnvState at the trigger, noise state) of a rollout not yet run
    steps: int = 0                      # steps taken this episode (the registered step limit)
    over: bool = False                  # the episode has ended (a further step() raises)
    book: CommandBook | None = None     # issue #13: commands so far, posture, cone window


def _check_env_kwargs(*, rho, post_window_s, reset_noise_scale, cone_lambda, w_margin, w_fall, w_command,
                      max_duration_s, width, height, flags) -> None:
    """The env-level kwargs: real, finite and in range, or a ValueError naming the kwarg."""
    def real(name, v):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not np.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
        return float(v)
    if not 0.0 < real("rho", rho) < 1.0:
        raise ValueError(f"rho (safety factor ϱ, §4.2) must lie in (0, 1), got {rho}")
    for name, v in (("post_window_s", post_window_s), ("cone_lambda", cone_lambda), ("max_duration_s", max_duration_s)):
        if not real(name, v) > 0:
            raise ValueError(f"{name} must be > 0, got {v!r}")
    for name, v in (("reset_noise_scale", reset_noise_scale), ("w_margin", w_margin), ("w_fall", w_fall),
                    ("w_command", w_command)):
        if real(name, v) < 0:
            raise ValueError(f"{name} must be >= 0, got {v!r}")
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    for name, v in flags.items():
        if not isinstance(v, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {v!r}")


RESET_OPTIONS = ("scenario",)


def _check_recoveries(n) -> int:
    """Issue #13's ``max_recoveries``: commands per episode (1: the paper's single adjustment, whose
    records are then field for field those from before the extension)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"max_recoveries must be an integer >= 1, got {n!r}")
    return int(n)


class HexapodEnv(RecoveryCommandMixin, SnapshotMixin, RenderMixin, gym.Env):
    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    state_type = EnvState

    def __init__(self, driver: type, scenario: Any, privileged: bool = False,
                 render_mode: str | None = None, width: int = 480, height: int = 480, camera: str = "iso",
                 reset_noise_scale: float = 0.0, rho: float = 0.9, post_window_s: float = 2.0,
                 counterfactual: bool = True, robot_config: str | None = None, stability_cone: bool = True,
                 cone_lambda: float = 0.5, cone_per_edge: bool = False, w_margin: float = 0.02,
                 w_fall: float = 10.0, w_command: float = 1.0, max_duration_s: float = 120.0,
                 info_level: str = "full", max_recoveries: int = 1, posture_action: bool = False,
                 known_payload: bool = False, gait_action: bool = False, **kwargs: Any):
        param_kw = {k: v for k, v in kwargs.items() if k in FIELD_SECTION}
        scen_kw = {k: v for k, v in kwargs.items() if k in driver.scenario_fields}
        unknown = set(kwargs) - set(param_kw) - set(scen_kw)
        if unknown:
            raise TypeError(f"{driver.env_name} got unknown kwarg(s) {sorted(unknown)}; physical constants: "
                            f"{sorted(FIELD_SECTION)}; scenario fields: {sorted(driver.scenario_fields)}")
        if info_level not in INFO_LEVELS:
            raise ValueError(f"info_level must be one of {INFO_LEVELS}, got {info_level!r}")
        self.info_level = info_level
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        _check_env_kwargs(rho=rho, post_window_s=post_window_s, reset_noise_scale=reset_noise_scale,
                          cone_lambda=cone_lambda, w_margin=w_margin, w_fall=w_fall, w_command=w_command,
                          max_duration_s=max_duration_s, width=width, height=height,
                          flags=dict(privileged=privileged, counterfactual=counterfactual, known_payload=known_payload,
                                     gait_action=gait_action,
                                     stability_cone=stability_cone, cone_per_edge=cone_per_edge))
        warm.start_helper()                 # a cold compile cache: a helper process compiles what comes later
        self.robot, self.contact, self.control = build_params(param_kw, yaml_path=robot_config)
        self.legs = LegGeometry.of(self.robot)
        self._gravity_comp = bool(self.control.stance_gravity_comp)
        self._links = gravity.link_model(self.robot)
        self.driver: GroundDriver = driver(scenario, scen_kw, robot=self.robot, contact=self.contact,
                                           control=self.control, legs=self.legs)
        self.scenario = self.driver.scenario
        self.privileged, self.render_mode = privileged, render_mode
        self.width, self.height, self.camera = width, height, camera
        self.reset_noise_scale, self.rho, self.post_window_s = reset_noise_scale, rho, post_window_s
        self.counterfactual = counterfactual
        # the robot is not told its payload: it weighs itself with its foot sensors while settling
        # (issue #11); known_payload=True gives the controller the true mass (a privileged option)
        self.known_payload = bool(known_payload)
        # planners that roll out with counterfactual=False set this so that the noise stream after the
        # first command is the one the real episode (which runs the counterfactual) sees
        self.stability_cone, self.cone_lambda, self.cone_per_edge = stability_cone, cone_lambda, cone_per_edge
        self.w_margin, self.w_fall, self.w_command = w_margin, w_fall, w_command
        self.max_duration_s = max_duration_s
        self.max_recoveries, self.posture_action = _check_recoveries(max_recoveries), bool(posture_action)
        self.extended = self.max_recoveries > 1 or self.posture_action   # issue #13's extra record fields

        self.sim = self.driver.make_sim()
        self.sensors = SensorSuite(self.sim, self.robot, NoiseParams())
        self.frame_skip = self.sim.frame_skip
        self.dt = self.control.control_dt
        self.weight = self.robot.total_mass * G
        self.gait_action = bool(gait_action)     # issue #22: the action advertises the gait key (stop / resume)
        self.action_space = action_space(posture=self.posture_action, gait=self.gait_action)
        self.layout = observation_layout(privileged)
        self.obs_names = self.layout.names
        # _obs's kernel writes the blocks at these starts (kernel/sense.py's build_obs, its block order)
        blocks = OBS_BLOCKS if privileged else OBS_BLOCKS[:11]
        self._obs_starts = np.array([self.layout[b].start for b in blocks], dtype=np.int64)
        self._obs_len = len(self.layout)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.layout),), dtype=np.float32)
        self._renderer = None
        self._viewer = None                 # render_mode="human": MuJoCo's passive viewer, opened on first render

    @property
    def reading(self) -> Reading | None:
        """The latest sensor reading (None before the first reset)."""
        return self.sensors.last

    # ============================================================================== gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset(options=...) must be a dict (keys {list(RESET_OPTIONS)}) or None, got {options!r}")
        unknown = sorted(set(options or {}) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: {list(RESET_OPTIONS)}")
        if options is not None and "scenario" in options and options["scenario"] is None:
            raise ValueError("reset(options={'scenario': ...}) needs a scenario name, dict or object, got None")
        sc = self._reset_begin(seed, options)
        # settle: the feet start just above the ground; let the stance legs take the load before the
        # first observation (the paper's "robot status adjustment stage", §5.2, shortened)
        n_settle = int(round(self.control.settle_s / self.dt))
        weighed = []
        try:
            for k in range(n_settle):
                self._advance(self.np_random, swing_active=False)
                if 2 * k >= n_settle:    # the second half, once the stance legs carry the load
                    weighed.append(np.linalg.norm(self.sensors.last.force.sum(axis=0)) / G)
        except SimulationDiverged as e:
            # an impossible configuration: a flagged episode whose first step truncates, not a crash
            # that would take a whole vector of envs down
            self.sim_error = f"during reset (settling): {e}"
        # |Σ foot forces| / g is the robot's mass at rest on any tilt (payload included); the stance
        # controller uses it from the first step on (the settle itself ran on the nominal mass)
        self.mass_est = self._m_ctrl
        self._mass_weighed = False
        if not self.known_payload and self.sim_error is None and weighed:
            self.mass_est = float(np.mean(weighed))
            if np.isfinite(self.mass_est) and self.mass_est > 0:
                self.controller.set_mass(self.mass_est)
                self._mass_weighed = True
        truth, est = self._measure()
        info = self._info(truth, est, dict.fromkeys(REWARD_TERMS, 0.0), None)
        info["scenario"] = sc.as_dict()           # what this episode runs
        info["mass_est_kg"] = self.mass_est       # the mass the controller uses (weighed while settling)
        obs = self._obs(truth, est)
        if self.sim_error:
            info["sim_error"] = self.sim_error
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)   # the state is garbage: no NaN leaks
        if self.render_mode == "human":     # Gymnasium's convention: human mode draws itself every step
            self.render()
        return obs, info

    def _reset_begin(self, seed: int | None, options: dict | None):
        """The part of :meth:`reset` before the settle: seed, scenario, simulator reset, fresh controller
        and bookkeeping, the first sensor reading. Returns the episode's scenario."""
        super().reset(seed=seed)
        sc = self._episode_scenario(options or {})
        q0 = self._begin_episode(sc)
        m_ctrl = self._m_ctrl = self.robot.total_mass + (sc.payload_mass if self.known_payload else 0.0)
        self.controller = StanceController(self.robot, self.control, m_ctrl,
                                           mu=sc.friction, cone_lambda=self.cone_lambda,
                                           cone_per_edge=self.cone_per_edge)
        self.servo = q0.copy()
        self.swing: SwingState | None = None         # the active recovery swing
        self.commanded = False
        self._cf_pending: tuple | None = None     # see _resolve_counterfactual
        self.book = CommandBook()
        self.scorer = EpisodeScorer(self.control.xi_f_deg, self.post_window_s, extended=self.extended)
        self.slip = measure.SlipTracker.new()
        self.fallen = False
        self.sim_error: str | None = None
        self._posture_done = False
        self._steps, self._over = 0, False
        self._limit = self._step_limit()     # looked up once per episode, not on every tick
        self.sensors.read(self.np_random)
        return sc

    def _episode_scenario(self, options: dict):
        if "scenario" in options:
            return self.driver.make_scenario(options["scenario"])
        if self.driver.randomized:
            return self.driver.sample_scenario(self.np_random)
        return self.scenario

    def _begin_episode(self, sc) -> np.ndarray:
        """Ground, friction, payload, noise, stance set and the simulator reset; the initial joints (6,3)."""
        sim = self.driver.begin(sc, self.sim)
        if sim is not self.sim:
            self.sim = sim
            self.sensors = SensorSuite(sim, self.robot, NoiseParams())
            self.close()               # the renderer belongs to the old model
        self.active = sc
        self.t_end = min(sc.duration_s(), self.max_duration_s)
        sim.set_friction(sc.friction)
        sim.set_payload(sc.payload_mass, sc.payload_offset)
        self.sensors.noise = NoiseParams(**sc.noise_kwargs())
        self.sensors.begin_episode(self.np_random)     # IMU bias (draws only when its level is > 0)
        self.stance = np.zeros(6, dtype=bool)
        self.stance[[i - 1 for i in sc.stance_legs]] = True
        q0 = np.where(self.stance[:, None], self.legs.q_nominal, self.legs.q_hold)
        if self.reset_noise_scale > 0:
            q0 = q0 + self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, q0.shape)
        sim.reset(q0, np.array([0.0, 0.0, self.robot.stance_height + 0.003]), np.array([1.0, 0.0, 0.0, 0.0]), self.stance)
        return q0

    def step(self, action):
        rewards, events = self._begin_step(action)
        if self.sim_error is None:
            try:
                self._advance(self.np_random, swing_active=True)
            except SimulationDiverged as e:
                self.sim_error = str(e)
        out = self._end_step(rewards, events)
        if self.render_mode == "human":
            self.render()
        return out

    def step_unobserved(self, action=None, scored: bool = False) -> tuple[bool, bool, dict]:
        """``step(action)`` (``None``: the no-op) for a rollout that reads neither the observation nor the
        robot's estimate (the decision envs' rollouts after their command): the same tick — physics, noise draws,
        controller, swing, scorer, events, rewards, termination and the last step's scores, bit for bit
        — without building the observation, the estimated FASM (a pure function of the reading, made
        on demand if the simulation then fails) or more than the lean info (``fasm_est_deg`` left out).
        ``scored=True`` (a caller that reads only the episode's scores, the foot forces and the events):
        also the true FASM is computed only on the ticks whose score reads it (:meth:`EpisodeScorer.reads_margin`);
        on the others ``fasm_true_deg`` and ``reward_margin`` are NaN.  The scores are the same.
        Returns (terminated, truncated, info)."""
        rewards, events = self._begin_step(action, parsed=action is None)
        if self.sim_error is None:
            try:
                self._advance(self.np_random, swing_active=True)
            except SimulationDiverged as e:
                self.sim_error = str(e)
        if self.sim_error is not None:
            out = self._failed_step(rewards)
        else:
            out = self._finish_step(rewards, events, observe=False, scored=scored)
        self.driver.end_step(out[-1], self.sim)
        self._over = bool(out[2] or out[3])
        return out[2], out[3], out[4]

    # the phases of step(), also driven one by one by the vector env (hexatip_gym/envs/vector.py)
    def _begin_step(self, action, parsed: bool = False) -> tuple[dict, dict]:
        """Parse the action and apply the recovery command: (reward terms, events) of the step so far.
        ``parsed``: ``action`` is already :func:`parse_action`'s result (None: the no-op)."""
        if self.sensors.last is None:
            raise RuntimeError("call reset() before step()")
        if self._over:
            raise RuntimeError("the episode has ended (terminated or truncated): call reset() before step()")
        cmd = action if parsed else parse_action(action)
        self.driver.begin_step()
        self._steps += 1
        rewards = dict.fromkeys(REWARD_TERMS, 0.0)
        events: dict[str, Any] = {}
        if cmd is not None:
            if cmd.clipped:
                events["action_clipped"] = list(cmd.clipped)      # Gymnasium's Box convention: clipped, flagged
            events.update(self._command(cmd))
            if events.get("command") == "accepted":
                rewards["command"] = -self.w_command
        return rewards, events

    def _end_step(self, rewards: dict, events: dict, measured: tuple | None = None) -> tuple:
        """After the tick: measure, score, reward, termination and info → step()'s 5-tuple.
        ``measured``: this tick's (truth, estimate), already measured by the vector env's batched call,
        which then also builds the observation of a robot whose episode goes on (None here then)."""
        if self.sim_error is not None:
            out = self._failed_step(rewards)
        else:
            out = self._finish_step(rewards, events, measured=measured)
        self.driver.end_step(out[-1], self.sim)
        self._over = bool(out[2] or out[3])
        return out

    def _failed_step(self, rewards: dict) -> tuple:
        """The simulation failed: truncate with the last good measurement."""
        self.scorer.on_sim_error(self.sim_error)
        truth, est = self._last
        if est is None:          # measured by step_unobserved: the estimate of that same reading (still
            est = self._estimate()   # sensors.last: a failed tick reads no sensors)
        info = self._info(truth, est, rewards, None)
        info["sim_error"] = self.sim_error
        info["scores"] = self.episode_scores()
        obs = np.nan_to_num(self._obs(truth, est), nan=0.0, posinf=0.0, neginf=0.0)
        return obs, float(sum(rewards.values())), False, True, info

    def _finish_step(self, rewards: dict, events: dict, observe: bool = True, scored: bool = False,
                     measured: tuple | None = None) -> tuple:
        if observe:
            if measured is None:
                truth, est = self._measure()
            else:
                truth, est = self._last = measured
            self._update_swing(events)
        elif scored:             # step_unobserved(scored=True): the true FASM only where a score reads it
            # (_update_swing first: it reads the reading and changes no simulator state that the
            # ground truth reads, so the truth is the same; the scorer then knows this tick's touchdown)
            self._update_swing(events)
            truth = measure.ground_truth(self.sim, self.control, self.slip, margin=self.scorer.reads_margin(self.sim.time))
            est = None
            self._last = (truth, None)
        else:                    # step_unobserved: no estimate, no observation, the lean info
            truth, est = measure.ground_truth(self.sim, self.control, self.slip), None
            self._last = (truth, None)
            self._update_swing(events)
        fallen_now = truth["fallen"] and not self.fallen
        self.fallen = self.fallen or truth["fallen"]
        c = self.controller
        t = self.sim.time
        self.scorer.record(t, truth["margin"], truth["peak_force"],
                           c.last_qp is not None and c.last_qp.status != "solved", c.qp_time, truth["fallen"],
                           truth["slip"])
        self.scorer.record_ground(t, truth["static"], truth["slip"], truth["torso_hit"], truth["fallen"])
        # float(np.clip(m / 45, -1, 1)) on Python floats (the same comparisons, NaN kept: ≈ 3 µs less a tick)
        rewards["margin"] = self.w_margin * min(max(truth["margin"] / 45.0, -1.0), 1.0)
        if fallen_now:
            rewards["fall"] = -self.w_fall
        reward = float(sum(rewards.values()))
        terminated = bool(self.fallen)
        # the scenario's end, or the registered step limit (so an outer TimeLimit never ends an episode
        # without its scores)
        limit = self._limit
        truncated = bool(not terminated and (t >= self.t_end - 1e-9 or (limit is not None and self._steps >= limit)))
        info = self._info(truth, est, rewards, events)
        if terminated or truncated:
            self.scorer.on_cone_drops(c.cone_drops)
            info["scores"] = self.episode_scores()
        elif measured is not None:      # the vector env builds the observations of its going robots at once
            observe = False
        return (self._obs(truth, est) if observe else None), reward, terminated, truncated, info

    def _step_limit(self) -> int | None:
        """The registered step limit of this id (gym.make's TimeLimit default)."""
        if self.spec is None:
            return None
        try:
            return gym.spec(self.spec.id).max_episode_steps
        except gym.error.Error:
            return None

    # ============================================================================== one tick
    def _advance(self, rng: np.random.Generator, swing_active: bool) -> None:
        """Ground and gait → stance control → swing targets → one control tick → new sensor reading."""
        self.sim.tick(self._control(swing_active), self.servo)
        self.sensors.read(rng)

    def _control(self, swing_active: bool) -> np.ndarray:
        """The tick's control before the physics: the ground moves, stance forces, servo targets
        (``self.servo``); returns the stance legs' joint forces (6,3)."""
        sim, rd, driver = self.sim, self.sensors.last, self.driver
        t = sim.time
        driver.before_control(t, sim, rd, self.stance, self.controller)
        motor, _ = self.controller.compute(rd, self.stance)
        if self._gravity_comp:
            # the stance legs' own links: −Jᵀf alone leaves their weight to the feet, off the QP's plan
            # (from the IMU attitude and the encoders: kernel/gravity.py)
            gravity.add_stance_gravity(motor, self.stance, rd.q, rd.quat, self._links, self.controller.force_limit)
        driver.after_control(t, rd, self.stance, self.controller, motor, self.servo)
        if swing_active and self.book.posture.moving:
            self._posture_done = advance_posture(self.book.posture, self.controller, t + self.dt)
        sw = self.swing
        if swing_active and sw is not None and sw.in_air:
            self.servo[sw.leg] = sw.joint_target(t + self.dt, self.control, self.legs, self.servo[sw.leg])
        return motor

    def _measure(self) -> tuple[dict, dict]:
        """Ground truth and the robot's estimate now; kept for a step whose simulation then fails."""
        self._last = (measure.ground_truth(self.sim, self.control, self.slip), self._estimate())
        return self._last

    def _estimate(self) -> dict:
        return measure.estimate(self.sensors.last, self.control, effective=self.info_level == "full")

    # ============================================================================== the recovery command
    def episode_scores(self) -> dict:
        """The episode's scores so far (:mod:`hexatip_gym.scoring`; ``info["scores"]`` at the end), e.g. for
        an episode cut short by an outer limit shorter than the registered one
        (``gym.make(..., max_episode_steps=N)``); runs the pending counterfactual rollout first (see
        :meth:`_resolve_counterfactual`)."""
        if self.sensors.last is None:
            raise RuntimeError("call reset() first")
        self._resolve_counterfactual()
        self.scorer.on_cone_drops(self.controller.cone_drops)
        return with_job(self.scorer.summary(fallen_at_end=self.fallen), self.driver.job_scores(self.t_end, self.sim),
                        self.book.n_commands)

    def _resolve_counterfactual(self) -> None:
        """Run the pending no-intervention rollout, if any (lazy: see :mod:`hexatip_gym.envs.counterfactual`)."""
        counterfactual.resolve(self)

    # ============================================================================== observation, info
    def _obs(self, truth: dict, est: dict) -> np.ndarray:
        """The observation (float32): the reading's IMU, joints and foot forces (in units of the robot's
        weight), the estimate's contacts, the stance and swinging flags, the estimated FASM and tipping
        axis [and the privileged ground truth], written by one kernel (kernel/sense.py's build_obs)."""
        rd = self.sensors.last
        sw = self.swing
        axis = est["axis"]
        a, b = (0, 0) if axis is None else axis
        if self.privileged:
            pt = (True, truth["margin"], truth["cog"], truth["tilt"], truth["contact"])
        else:
            pt = (False, 0.0, _NO3, 0.0, _NO6)
        return build_obs(self._obs_len, self._obs_starts, rd.quat, rd.gyro, rd.acc, rd.q, rd.qd, rd.force,
                         1.0 / self.weight, est["contact"], self.stance, self.driver.swinging(),
                         sw.leg if sw is not None and sw.in_air else -1, float(est["margin"]), a, b, *pt)

    def _info(self, truth: dict, est: dict | None, rewards: dict, events: dict | None) -> dict:
        if est is None:          # step_unobserved
            info = {"time": self.sim.time, "fasm_true_deg": truth["margin"],
                    "fasm_static_deg": truth["static"], "fallen": truth["fallen"], "foot_forces": truth["forces"], "scenario_name": self.active.name}
        elif self.info_level == "lean":
            info = {"time": self.sim.time, "fasm_true_deg": truth["margin"], "fasm_est_deg": est["margin"],
                    "fasm_static_deg": truth["static"], "fallen": truth["fallen"], "foot_forces": truth["forces"], "scenario_name": self.active.name}
        else:
            info = full_info(self, truth, est)
        for k, v in rewards.items():
            info["reward_" + k] = v
        if events:
            info.update(events)
        self.driver.add_info(info, self.sim)
        return info

    # ============================================================================== copies (rendering: RenderMixin)
    def __getstate__(self) -> dict:
        # an OpenGL context cannot be copied: the copy makes its own on its first render()
        state = self.__dict__.copy()
        state["_renderer"] = state["_viewer"] = None
        return state
