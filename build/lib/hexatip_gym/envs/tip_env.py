"""``hexatip_gym/HexapodTip-v0``: the 5 t hexapod on the tilting Stewart platform (§5.2).

One ``step`` is one control tick (0.02 s, §5.1).  The robot holds its stance set while the plate tilts
per the scenario.  The action is a *recovery command* so that a policy can both judge and recover:

``Dict(recover=Discrete(2), leg=Discrete(6), foothold=Box(-1, 1, (2,)), swing_time=Box(0.2, 4.0, (1,)))``

* ``recover = 0``: do nothing (the other fields are ignored);
* ``recover = 1``: swing leg ``leg + 1`` (1..6) to the foothold ``(u, v)`` of its reachable region on
  the fitted ground (§4.2, eqs. 10–13: u along body x, −1 rear … +1 front; v across, −1 the −y side …
  +1 the +y side) along a quintic in ``swing_time`` seconds, then lower it until contact; it then
  joins the stance set.  One recovery per episode; later commands are ignored (``info["command"]``).
  Choosing a stance leg is rejected without effect and flagged in ``info["action_rejected"]``.
  A malformed action (wrong keys, NaN, out of the space) raises ``ValueError``.

Observation: a flat float32 vector whose layout is ``env.unwrapped.obs_names`` — the robot's own
sensors (IMU quaternion, gyro, accelerometer; 18 joint positions and velocities; 6 foot forces in the
body frame in units of the nominal weight m·g), estimated contact flags, stance and swing flags, the
estimated FASM margin (deg) and the estimated tipping axis as a 6-vector of leg indicators.  With
``privileged=True`` the true margin, CoG (world), platform tilt (deg) and per-leg true contact flags
are appended.  Ground truth is always in ``info`` (world frame, SI, degrees).

Reward (Gymnasium MuJoCo convention: the terms are ``info["reward_<name>"]`` and sum to the reward):
``margin = w_margin · clip(S_true/45°, −1, 1)`` every tick, ``fall = −w_fall`` on the tick the robot
falls, ``command = −w_command`` on the tick a recovery is commanded.

``terminated`` when the robot has fallen (body tilted past ``fall_tilt_deg`` relative to the plate, or
torso–plate contact); ``truncated`` at the scenario's end or on a simulation failure
(``info["sim_error"]``).  Episode scores (see :mod:`hexatip_gym.scoring`) are in ``info["scores"]`` on
the last step.
"""
from __future__ import annotations

import copy
import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from hexatip_gym.method import fasm as fasm_mod
from hexatip_gym.method import kinematics
from hexatip_gym.control.stance import StanceController, swing_hold_target
from hexatip_gym.commands import SWING_TIME_RANGE, action_space, parse_action  # noqa: F401
from hexatip_gym.params import FIELD_SECTION, G, NoiseParams, build_params
from hexatip_gym.method import Quintic, fit_plane, reachable_region_for_leg
from hexatip_gym.scenarios import SCENARIO_FIELDS, Scenario, load_suite_file, make_scenario, sample_scenario
from hexatip_gym.scoring import EpisodeScorer
from hexatip_gym.sim.sensors import Reading, SensorSuite
from hexatip_gym.sim.simulator import HexapodSim, SimulationDiverged
from hexatip_gym.sim.stewart import StewartGeometry

_Z_UP = np.array([0.0, 0.0, 1.0])
NO_SUPPORT_DEG = -90.0  # reported margin when fewer than two feet touch


class HexapodTipEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, scenario: Scenario | dict | str | None = "climb-135", privileged: bool = False,
                 render_mode: str | None = None, width: int = 480, height: int = 480, camera: str = "iso",
                 reset_noise_scale: float = 0.0, rho: float = 0.9, post_window_s: float = 2.0,
                 counterfactual: bool = True, robot_config: str | None = None, stability_cone: bool = True, cone_lambda: float = 0.5,
                 cone_per_edge: bool = False, w_margin: float = 0.02, w_fall: float = 10.0,
                 w_command: float = 1.0, max_duration_s: float = 120.0, **kwargs: Any):
        param_kw = {k: v for k, v in kwargs.items() if k in FIELD_SECTION}
        scen_kw = {k: v for k, v in kwargs.items() if k in self._scenario_fields}
        unknown = set(kwargs) - set(param_kw) - set(scen_kw)
        if unknown:
            raise TypeError(f"{self._env_name} got unknown kwarg(s) {sorted(unknown)}; physical constants: "
                            f"{sorted(FIELD_SECTION)}; scenario fields: {sorted(self._scenario_fields)}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not 0.0 < rho < 1.0:
            raise ValueError(f"rho (safety factor ϱ, §4.2) must lie in (0, 1), got {rho}")
        self.robot, self.contact, self.control = build_params(param_kw, yaml_path=robot_config)
        self._setup_scenarios(scenario, scen_kw)
        self.privileged, self.render_mode = privileged, render_mode
        self.width, self.height, self.camera = width, height, camera
        self.reset_noise_scale, self.rho, self.post_window_s = reset_noise_scale, rho, post_window_s
        self.counterfactual = counterfactual
        if not cone_lambda > 0:
            raise ValueError(f"cone_lambda (λ, §4.3) must be > 0, got {cone_lambda}")
        self.stability_cone, self.cone_lambda, self.cone_per_edge = stability_cone, cone_lambda, cone_per_edge
        self.w_margin, self.w_fall, self.w_command = w_margin, w_fall, w_command
        self.max_duration_s = max_duration_s

        self.sim = self._make_sim()
        self.sensors = SensorSuite(self.sim, self.robot, NoiseParams())
        self.frame_skip = self.sim.frame_skip
        self.dt = self.control.control_dt
        self.coxa = self.robot.coxa_positions()
        self.l1 = self.robot.l1_signed()
        nom = self.robot.nominal_feet_body()
        self.q_nominal = np.array([kinematics.q_from_foot(nom[i] - self.coxa[i], self.l1[i], self.robot.l2) for i in range(6)])
        self.q_hold = np.array([swing_hold_target(self.robot, i) for i in range(6)])
        self.q_lo = np.array([self.robot.theta_range[0], self.robot.qx_range[0], self.robot.qz_range[0]])
        self.q_hi = np.array([self.robot.theta_range[1], self.robot.qx_range[1], self.robot.qz_range[1]])
        self.weight = self.robot.total_mass * G

        self.action_space = action_space()
        names = (["imu_qw", "imu_qx", "imu_qy", "imu_qz", "gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"]
                 + [f"q_{j}{n}" for n in range(1, 7) for j in ("theta", "x", "z")]
                 + [f"qd_{j}{n}" for n in range(1, 7) for j in ("theta", "x", "z")]
                 + [f"force_{a}{n}" for n in range(1, 7) for a in "xyz"]
                 + [f"contact{n}" for n in range(1, 7)] + [f"stance{n}" for n in range(1, 7)]
                 + [f"swinging{n}" for n in range(1, 7)] + ["fasm_est_deg"] + [f"tip_axis{n}" for n in range(1, 7)])
        if privileged:
            names += ["fasm_true_deg", "cog_x", "cog_y", "cog_z", "platform_tilt_deg"] + [f"true_contact{n}" for n in range(1, 7)]
        self.obs_names = names
        # _obs() fills fixed slices: keep the layout and the names in step
        assert names.index("q_theta1") == 10 and names.index("force_x1") == 46 and names.index("contact1") == 64
        assert names.index("fasm_est_deg") == 82 and names.index("tip_axis1") == 83 and len(names) == (100 if privileged else 89)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(names),), dtype=np.float32)
        self._renderer = None
        self._rd: Reading | None = None

    # ------------------------------------------------------------------ hooks (the walking env overrides them)
    _env_name = "HexapodTip-v0"
    _scenario_fields = SCENARIO_FIELDS

    def _setup_scenarios(self, scenario, scen_kw: dict) -> None:
        """Resolve the constructor's scenario (a name, dict, Scenario or a randomized suite)."""
        self.stewart = StewartGeometry()
        self._random_dist = None
        if isinstance(scenario, str) and scenario.startswith("random"):
            spec = load_suite_file(scenario)
            self._random_dist, self._random_name = spec["distribution"], scenario
            self.scenario = make_scenario(None, **scen_kw)
        else:
            self.scenario = make_scenario(scenario, **scen_kw)
            self.scenario.profile().validate(self.stewart)

    def _make_sim(self) -> HexapodSim:
        return HexapodSim(self.robot, self.contact, self.control, self.stewart)

    def _pick_scenario(self, options: dict):
        if "scenario" in options:
            return make_scenario(options["scenario"])
        if self._random_dist is not None:
            return sample_scenario(self._random_dist, self.np_random, name=self._random_name)
        return self.scenario

    def _begin_episode(self, sc) -> np.ndarray:
        """Scenario-specific part of reset(): platform profile, friction, payload, noise, stance set,
        and the simulator reset.  Returns the initial joint positions (6,3)."""
        self.profile = sc.profile()
        self.profile.validate(self.stewart)
        self.active = sc
        self.t_end = min(sc.duration_s(), self.max_duration_s)
        sim = self.sim
        sim.set_friction(sc.friction)
        sim.set_payload(sc.payload_mass, sc.payload_offset)
        self.sensors.noise = NoiseParams(**sc.noise_kwargs())
        self.stance = np.zeros(6, dtype=bool)
        self.stance[[i - 1 for i in sc.stance_legs]] = True
        q0 = np.where(self.stance[:, None], self.q_nominal, self.q_hold)
        if self.reset_noise_scale > 0:
            q0 = q0 + self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, q0.shape)
        sim.reset(q0, np.array([0.0, 0.0, self.robot.stance_height + 0.003]), np.array([1.0, 0.0, 0.0, 0.0]), self.stance)
        return q0

    # ============================================================================== gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        sc = self._pick_scenario(options or {})
        q0 = self._begin_episode(sc)
        self.controller = StanceController(self.robot, self.control, self.robot.total_mass + sc.payload_mass,
                                           mu=sc.friction,
                                           cone_lambda=self.cone_lambda, cone_per_edge=self.cone_per_edge)
        self.servo = q0.copy()
        self.swing: dict | None = None         # active recovery swing
        self.commanded = False
        self.scorer = EpisodeScorer(self.control.xi_f_deg, self.post_window_s)
        self._slip_ref = np.zeros((6, 3))
        self._slip_on = np.zeros(6, dtype=bool)
        self.fallen = False
        self.sim_error: str | None = None
        self._rd = self.sensors.read(self.np_random)
        # settle: the feet start just above the plate; let the stance legs take the load before the
        # first observation (the paper's "robot status adjustment stage", §5.2, shortened)
        for _ in range(int(round(self.control.settle_s / self.dt))):
            self._advance(self.np_random, swing_active=False)
        truth = self._truth()
        est = self._estimate(self._rd)
        self._last_truth, self._last_est = truth, est
        return self._obs(self._rd, est, truth), self._info(truth, est, {}, None)

    def step(self, action):
        if self._rd is None:
            raise RuntimeError("call reset() before step()")
        cmd = parse_action(action)
        rewards = {"margin": 0.0, "fall": 0.0, "command": 0.0}
        events: dict[str, Any] = {}
        if cmd is not None:
            events.update(self._command(cmd.leg, cmd.foothold, cmd.swing_time))
            if events.get("command") == "accepted":
                rewards["command"] = -self.w_command
        try:
            self._advance(self.np_random, swing_active=True)
        except SimulationDiverged as e:
            self.sim_error = str(e)
        if self.sim_error is not None:
            self.scorer.sim_error = self.sim_error
            truth, est = self._last_truth, self._last_est
            info = self._info(truth, est, rewards, None)
            info["sim_error"] = self.sim_error
            info["scores"] = self.scorer.summary(fallen_at_end=self.fallen)
            info.update({f"reward_{k}": v for k, v in rewards.items()})
            return self._obs(self._rd, est, truth), 0.0, False, True, info
        rd = self._rd
        truth = self._truth()
        est = self._estimate(rd)
        self._last_truth, self._last_est = truth, est
        self._update_swing(rd, est, events)
        fallen_now = truth["fallen"] and not self.fallen
        self.fallen = self.fallen or truth["fallen"]
        self.scorer.record(self.sim.time, truth["margin"], truth["peak_force"],
                           self.controller.last_qp is not None and self.controller.last_qp.status != "solved",
                           self.controller.qp_time, truth["fallen"], truth["slip"])
        rewards["margin"] = self.w_margin * float(np.clip(truth["margin"] / 45.0, -1.0, 1.0))
        if fallen_now:
            rewards["fall"] = -self.w_fall
        reward = float(sum(rewards.values()))
        terminated = bool(self.fallen)
        truncated = bool(not terminated and self.sim.time >= self.t_end - 1e-9)
        info = self._info(truth, est, rewards, events)
        if terminated or truncated:
            self.scorer.cone_drops = self.controller.cone_drops
            info["scores"] = self.scorer.summary(fallen_at_end=self.fallen)
        return self._obs(rd, est, truth), reward, terminated, truncated, info

    # ============================================================================== internals
    def _command(self, leg: int, uv: np.ndarray, ts: float) -> dict:
        if self.commanded:
            return {"command": "ignored: a recovery was already commanded this episode"}
        if self.stance[leg]:
            return {"command": "rejected", "action_rejected": f"leg {leg + 1} is a stance leg"}
        rd = self._rd
        feet = rd.feet
        idx = np.flatnonzero(self.stance)
        normal, point = fit_plane(feet[idx])        # §4.2 ground fitting (body frame)
        try:
            region = reachable_region_for_leg(self.robot, leg + 1, normal, point, self.rho)
        except ValueError as e:
            return {"command": "rejected", "action_rejected": f"leg {leg + 1}: {e}"}
        if region is None:
            return {"command": "rejected", "action_rejected": f"leg {leg + 1}: no reachable ground"}
        target = region.map(float(uv[0]), float(uv[1]))
        self.commanded = True
        t = self.sim.time
        self.scorer.on_trigger(t, leg + 1, target, ts)
        if self.counterfactual:
            self._run_counterfactual()
        start = feet[leg].copy()
        self.swing = {"leg": leg, "t0": t, "T": ts, "target": target, "normal": normal,
                      "traj": Quintic(start, np.zeros(3), np.zeros(3), target, np.zeros(3), np.zeros(3), ts),
                      "touchdown": False}
        return {"command": "accepted", "target_foothold_body": target.tolist()}

    # ------------------------------------------------------------------ state snapshots
    def save_state(self) -> dict:
        """Everything needed to continue this episode exactly: physics, control and bookkeeping.

        Used for the exact counterfactual rollouts and by planners (e.g. the oracle baseline) that try
        several commands from the same state.  The random generator is not included: callers that
        roll out use their own generator so that the main episode's noise stream is untouched.
        """
        c = self.controller
        return {"sim": self.sim.snapshot(), "p_ref": c.p_ref.copy(), "qp_failures": c.qp_failures,
                "cone": (c.cone_active, c.cone_drops, c.cone_status),
                "rd": self._rd, "stance": self.stance.copy(), "servo": self.servo.copy(),
                "slip": (self._slip_ref.copy(), self._slip_on.copy()), "swing": copy.deepcopy(self.swing),
                "commanded": self.commanded, "scorer": copy.deepcopy(self.scorer), "fallen": self.fallen,
                "last": (self._last_truth, self._last_est), "sim_error": self.sim_error}

    def load_state(self, st: dict) -> None:
        self.sim.restore(st["sim"])
        c = self.controller
        c.p_ref[:] = st["p_ref"]
        c.qp_failures = st["qp_failures"]
        c.cone_active, c.cone_drops, c.cone_status = st["cone"]
        c._pinv_key = None
        self._rd, self.stance, self.servo = st["rd"], st["stance"].copy(), st["servo"].copy()
        self._slip_ref, self._slip_on = st["slip"][0].copy(), st["slip"][1].copy()
        self.swing, self.commanded = copy.deepcopy(st["swing"]), st["commanded"]
        self.scorer, self.fallen = copy.deepcopy(st["scorer"]), st["fallen"]
        self._last_truth, self._last_est = st["last"]
        self.sim_error = st["sim_error"]

    def _run_counterfactual(self) -> None:
        """Exact no-intervention rollout from the current state (for t_fall, lead time, false alarm)."""
        st = self.save_state()
        rng = np.random.default_rng(int(self.np_random.integers(2**31 - 1)))
        t_onset = t_fall = None
        try:
            while self.sim.time < self.t_end - 1e-9:
                self._advance(rng, swing_active=False)
                tr = self._truth()
                if t_onset is None and tr["margin"] < self.control.xi_f_deg:
                    t_onset = self.sim.time
                if tr["fallen"]:
                    t_fall = self.sim.time
                    break
        except SimulationDiverged:
            t_fall = self.sim.time      # a blown-up no-intervention rollout counts as a fall (documented)
        self.load_state(st)
        self.scorer.on_counterfactual(t_onset, t_fall)

    def _advance(self, rng, swing_active: bool) -> None:
        """Platform pose → stance control → swing targets → one control tick → new sensor reading."""
        sim = self.sim
        rot, omega = self.profile.pose(sim.time + 0.5 * self.dt)
        sim.set_platform(rot, omega)
        motor, _ = self.controller.compute(self._rd, self.stance)
        servo = self.servo
        if swing_active and self.swing is not None and not self.swing["touchdown"]:
            servo[self.swing["leg"]] = self._swing_target(sim.time + self.dt)
        sim.tick(motor, servo)
        self._rd = self.sensors.read(rng)

    def _swing_target(self, t: float) -> np.ndarray:
        sw = self.swing
        leg = sw["leg"]
        tau = t - sw["t0"]
        p, _, _ = sw["traj"].eval(min(tau, sw["T"]))
        if tau > sw["T"]:   # lower along the fitted normal until contact (touchdown search)
            p = p - sw["normal"] * min(self.control.press_speed * (tau - sw["T"]), self.control.press_depth)
        try:
            q = kinematics.q_from_foot(p - self.coxa[leg], self.l1[leg], self.robot.l2)
        except ValueError:
            return self.servo[leg]
        return np.clip(q, self.q_lo, self.q_hi)

    def _update_swing(self, rd: Reading, est: dict, events: dict) -> None:
        sw = self.swing
        if sw is None:
            return
        if sw["touchdown"]:
            # §4.3: the cone shapes the force distribution right after the adjustment leg lands
            if self.controller.cone_active and self.sim.time - self.scorer.t_touchdown > self.post_window_s:
                self.controller.cone_active = False
            return
        leg = sw["leg"]
        if rd.force[leg] @ sw["normal"] > self.control.contact_threshold:
            sw["touchdown"] = True
            self.stance[leg] = True
            self.sim.set_stance(self.stance)
            self.controller.set_reference(leg, rd.feet[leg])
            self.controller.cone_active = self.stability_cone      # §4.3: QP with the stability cone
            self.scorer.t_touchdown = self.sim.time
            events["touchdown"] = leg + 1
        elif self.sim.time - sw["t0"] > sw["T"] + self.control.press_depth / self.control.press_speed + 0.5:
            events["touchdown_failed"] = leg + 1

    def _truth(self) -> dict:
        sim = self.sim
        found, f, pos = sim.grf()
        fn2 = np.einsum("ij,ij->i", f, f)
        on = found & (fn2 > self.control.contact_threshold ** 2)
        idx = np.flatnonzero(on)
        cog = sim.cog().copy()
        rot = sim.torso_rot()
        up = rot[:, 2].copy()
        fr, nr = fasm_mod.net_wrench_from_contacts(pos[idx], f[idx], cog)
        if len(idx) >= 2:
            res = fasm_mod.fasm(pos[idx], cog, fr, nr, up=up)
            order = idx[res.order]
            margin, edges = res.margin_deg, res.edges_deg
            axis = (int(idx[res.min_edge[0]]) + 1, int(idx[res.min_edge[1]]) + 1)
        else:
            order, margin, edges, axis = idx, NO_SUPPORT_DEG, np.zeros(0), None
        prot = sim.platform_rot()
        pz = prot[:, 2]
        rel = math.degrees(math.acos(max(-1.0, min(1.0, float(up @ pz)))))
        fallen = rel > self.control.fall_tilt_deg or sim.body_platform_contact()
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(pz[2])))))
        # foot slip: horizontal drift (plate frame) of each contact point since it first touched
        local = (pos - sim.data.xpos[sim.platform_id]) @ prot
        new = on & ~self._slip_on
        self._slip_ref[new] = local[new]
        self._slip_on = on
        slip = 0.0
        if len(idx):
            dxy = local[idx, :2] - self._slip_ref[idx, :2]
            slip = math.sqrt(float(np.einsum("ij,ij->i", dxy, dxy).max()))
        return {"margin": float(margin), "edges": edges, "support": pos[order], "support_legs": order + 1,
                "cog": cog, "net_force": fr, "net_moment": nr, "axis": axis, "fallen": bool(fallen),
                "tilt": tilt, "body_rel_tilt": rel, "forces": f.copy(), "contact": on,
                "peak_force": math.sqrt(float(fn2.max())), "slip": slip}

    def _estimate(self, rd: Reading) -> dict:
        on = rd.force[:, 2] > self.control.contact_threshold
        idx = np.flatnonzero(on)
        if len(idx) >= 2:
            feet, fb = rd.feet[idx], rd.force[idx]
            fr, nr = fasm_mod.net_wrench_from_contacts(feet, fb, rd.cog)
            res = fasm_mod.fasm(feet, rd.cog, fr, nr)
            axis = (int(idx[res.min_edge[0]]) + 1, int(idx[res.min_edge[1]]) + 1)
            margin = res.margin_deg
            eff = fasm_mod.effective_support_legs(fb, _Z_UP, tuple(int(i) + 1 for i in idx))   # §2.2
        else:
            margin, axis, eff = NO_SUPPORT_DEG, None, None
        return {"margin": float(margin), "axis": axis, "contact": on, "effective_support_legs": eff}

    def _obs(self, rd: Reading, est: dict, truth: dict) -> np.ndarray:
        o = np.empty(self.observation_space.shape[0])
        o[0:4], o[4:7], o[7:10] = rd.quat, rd.gyro, rd.acc
        o[10:28] = rd.q.ravel()
        o[28:46] = rd.qd.ravel()
        o[46:64] = rd.force.ravel()
        o[46:64] *= 1.0 / self.weight
        o[64:70] = est["contact"]
        o[70:76] = self.stance
        o[76:82] = 0.0
        if self.swing is not None and not self.swing["touchdown"]:
            o[76 + self.swing["leg"]] = 1.0
        o[82] = est["margin"]
        o[83:89] = 0.0
        if est["axis"] is not None:
            o[82 + est["axis"][0]] = o[82 + est["axis"][1]] = 1.0
        if self.privileged:
            o[89] = truth["margin"]
            o[90:93] = truth["cog"]
            o[93] = truth["tilt"]
            o[94:100] = truth["contact"]
        return o.astype(np.float32)

    def _info(self, truth: dict, est: dict, rewards: dict, events: dict | None) -> dict:
        info = {
            "time": self.sim.time,
            "fasm_true_deg": truth["margin"],
            "fasm_est_deg": est["margin"],
            "fasm_true_edges_deg": np.asarray(truth["edges"]).copy(),
            "support_points": np.asarray(truth["support"]).copy(),
            "support_legs": [int(x) for x in truth["support_legs"]],
            "cog": truth["cog"].copy(),
            "net_force": truth["net_force"].copy(),
            "net_moment": truth["net_moment"].copy(),
            "stance_legs": [int(i) + 1 for i in np.flatnonzero(self.stance)],
            "tipping_axis": truth["axis"],
            "tipping_axis_est": est["axis"],
            "effective_support_legs_est": est["effective_support_legs"],
            "platform_tilt_deg": truth["tilt"],
            "body_tilt_rel_platform_deg": truth["body_rel_tilt"],
            "foot_forces": truth["forces"].copy(),
            "fallen": truth["fallen"],
            "qp_status": self.controller.last_qp.status if self.controller.last_qp else "none",
            "cone_status": self.controller.cone_status,
            "scenario": self.active.name,
        }
        info.update({f"reward_{k}": v for k, v in rewards.items()} if rewards else
                    {"reward_margin": 0.0, "reward_fall": 0.0, "reward_command": 0.0})
        if events:
            info.update(events)
        return info

    # ============================================================================== rendering
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from hexatip_gym.sim.render import make_renderer
            self._renderer = make_renderer(self.sim.model, self.height, self.width)
        from hexatip_gym.sim.render import render_frame
        return render_frame(self._renderer, self.sim, self.stewart, self.camera)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
