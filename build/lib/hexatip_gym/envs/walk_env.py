"""``hexatip_gym/HexapodWalk-v0``: the 5 t hexapod walking with the §5.1 tripod gait on fixed ground.

Same action (the recovery command), observation layout (``obs_names``), info keys, reward terms and
episode scores as :class:`~hexatip_gym.envs.tip_env.HexapodTipEnv` (it is a subclass), so that every
``baselines`` policy runs on it unchanged.  What differs:

* **Ground**: fixed boxes instead of the Stewart plate (:mod:`hexatip_gym.sim.terrain`): flat, or the
  unilateral cliff of §5.1 (the ground of one side ends at ``cliff_x`` and continues ``cliff_depth``
  lower).  ``info["platform_tilt_deg"]`` is then the ground tilt, 0; "fallen" is the body tilted past
  ``fall_tilt_deg`` from vertical, or torso–ground contact.
* **Gait** (:class:`~hexatip_gym.control.gait.TripodGait`, the paper's β = 14/24, 500 mm, T = 6 s, 3 s standing):
  every control tick the planned stance legs are force-controlled through the same
  :class:`~hexatip_gym.control.stance.StanceController` as standing (posture PD → eq. 16 wrench → QP →
  −Jᵀf), with moving foot references: each stance foot's reference moves backwards at the walking
  speed (velocity feed-forward), so the posture PD carries the body forward.  Swing legs are
  position-servoed along the gait's swing trajectory (inverse kinematics, eq. 1).
* **Touchdown**: at its planned touchdown a leg joins the stance set once its foot force exceeds
  ``contact_threshold``; until then it keeps lowering at ``press_speed`` for at most ``press_depth``
  (the tip env's touchdown search), then holds — a foot over the void never becomes a stance leg
  (``info["gait_events"]``: ``void_step`` when the search starts with the foot tip over the void,
  ``edge_caught`` when such a foot still lands seated on the edge (tip within ``edge_seat_tol`` of the
  top level) — the void step is then withdrawn; a foot that only grazes the edge corner further down
  joins the stance set on that contact but keeps its void step —,
  ``touchdown_failed``).
  The schedule is time-driven: the other tripod lifts off at its planned time whether or not the
  landing legs found ground (the robot has no terrain perception, like the paper's).
* **Recovery command**: accepted as in the tip env (a leg that is not in stance, foothold (u, v) on its
  reachable region of the fitted ground, quintic swing, touchdown search, stability cone); it *freezes*
  the gait: stance feet stop moving (the body stops), the other swing legs hold where they are.  The
  counterfactual no-intervention rollout (scores' ``t_fall``, lead time, false alarm) keeps walking.

Scenarios (:mod:`hexatip_gym.scenarios`): a :class:`WalkScenario`, a dict of its fields, a named
one (``walk-straight``, ``walk-diagonal``, ``walk-payload``, ``cliff-paper``) or the randomized suite
``"cliff"`` (drawn per reset from the env's generator, like ``"random"`` in the tip env).

Extra info keys: ``body_pos`` (torso origin, world), ``heading_deg`` (body yaw), ``gait_modes``
(per leg: stance / swing / search / hold / recovery), ``gait_frozen``; extra scores:
``t_void_step`` / ``void_leg`` (first planned touchdown over the void) and ``distance_m``.
"""
from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from hexatip_gym.method import kinematics
from hexatip_gym.params import NoiseParams
from hexatip_gym.scenarios import load_suite_file
from hexatip_gym.sim.sensors import SensorSuite, quat_to_rot
from hexatip_gym.sim.simulator import HexapodSim
from hexatip_gym.scenarios import WALK_FIELDS, WalkScenario, make_walk_scenario, sample_walk_scenario
from hexatip_gym.envs.tip_env import HexapodTipEnv

STANCE, SWING, SEARCH, HOLD, RECOVERY = range(5)
MODE_NAMES = ("stance", "swing", "search", "hold", "recovery")


class HexapodWalkEnv(HexapodTipEnv):
    _env_name = "HexapodWalk-v0"
    _scenario_fields = WALK_FIELDS

    def __init__(self, scenario: WalkScenario | dict | str | None = "walk-straight", **kwargs: Any):
        super().__init__(scenario=scenario, **kwargs)
        self.nominal_feet = self.robot.nominal_feet_body()
        self._servo_lead = np.array(self.control.swing_kv) / np.array(self.control.swing_kp)   # s, per joint
        self._kv_stance = np.array(self.control.stance_kv)

    # ------------------------------------------------------------------ hooks of HexapodTipEnv
    def _setup_scenarios(self, scenario, scen_kw: dict) -> None:
        self.stewart = None
        self._random_dist = None
        if isinstance(scenario, str):
            try:
                spec = load_suite_file(scenario)
            except ValueError:
                spec = None
            if spec is not None and "distribution" in spec:
                if spec.get("env") != "walk":
                    raise ValueError(f"suite {scenario!r} is not a walking suite (no 'env: walk')")
                self._random_dist, self._random_name = spec["distribution"], scenario
                self._random_defaults = {**spec.get("defaults", {}), **scen_kw}
                self.scenario = make_walk_scenario(self._random_defaults)
                return
        self.scenario = make_walk_scenario(scenario, **scen_kw)

    def _make_sim(self) -> HexapodSim:
        return HexapodSim(self.robot, self.contact, self.control, None, terrain=self.scenario.terrain_spec())

    def _pick_scenario(self, options: dict) -> WalkScenario:
        if "scenario" in options:
            return make_walk_scenario(options["scenario"])
        if self._random_dist is not None:
            return sample_walk_scenario(self._random_dist, self._random_defaults, self.np_random, self._random_name)
        return self.scenario

    def _begin_episode(self, sc: WalkScenario) -> np.ndarray:
        self.active = sc
        self.gait = sc.gait()
        self.terrain = sc.terrain_spec()
        self.t_end = min(sc.duration_s(), self.max_duration_s)
        if self.terrain != self.sim.terrain:        # a new ground: rebuild the model (≈ 0.1 s)
            self.sim = HexapodSim(self.robot, self.contact, self.control, None, terrain=self.terrain)
            self.sensors = SensorSuite(self.sim, self.robot, NoiseParams())
            self.close()
        sim = self.sim
        sim.set_friction(sc.friction)
        sim.set_payload(sc.payload_mass, sc.payload_offset)
        self.sensors.noise = NoiseParams(**sc.noise_kwargs())
        self.stance = np.ones(6, dtype=bool)
        q0 = self.q_nominal.copy()
        if self.reset_noise_scale > 0:
            q0 = q0 + self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, q0.shape)
        sim.reset(q0, np.array([0.0, 0.0, self.robot.stance_height + 0.003]), np.array([1.0, 0.0, 0.0, 0.0]), self.stance)
        self.walk = {"mode": np.full(6, STANCE), "lo_t": np.full(6, np.nan), "lo_feet": self.nominal_feet.copy(),
                     "search_t0": np.full(6, np.nan), "dz": np.zeros(6), "frozen_at": None,
                     "void_steps": [], "events": []}
        return q0

    # ------------------------------------------------------------------ walking control
    def _advance(self, rng, swing_active: bool) -> None:
        sim = self.sim
        t = sim.time
        w = self.walk
        if w["frozen_at"] is None:
            self._gait_update(t, self._rd)
        motor, _ = self.controller.compute(self._rd, self.stance)
        servo = self.servo
        if w["frozen_at"] is None:
            self._damping_feedforward(motor)
            self._gait_servo(t + self.dt)
        if swing_active and self.swing is not None and not self.swing["touchdown"]:
            servo[self.swing["leg"]] = self._swing_target(t + self.dt)
        sim.tick(motor, servo)
        self._rd = self.sensors.read(rng)

    def _gait_update(self, t: float, rd) -> None:
        """Lift-offs, touchdowns and touchdown searches at time t; then the moving stance references."""
        g, w = self.gait, self.walk
        mode = w["mode"]
        changed = False
        for i in range(6):
            m = mode[i]
            if m == RECOVERY:
                continue
            iv = g.swing_interval(i + 1, t)
            if iv is not None and iv[0] != w["lo_t"][i]:          # a planned swing begins: lift off
                mode[i] = SWING
                w["lo_t"][i] = iv[0]
                w["lo_feet"][i] = rd.feet[i]
                if self.stance[i]:
                    self.stance[i] = False
                    changed = True
                w["events"].append(("liftoff", i + 1, t))
            elif m == SWING and iv is None:                       # planned touchdown: search for ground
                mode[i] = SEARCH
                w["search_t0"][i] = t
                p = self.sim.torso_pos() + self.sim.torso_rot() @ rd.feet[i]
                if self.terrain.in_void(float(p[0]), float(p[1])):
                    w["void_steps"].append((t, i + 1))     # withdrawn below if the foot still finds the edge
                    w["events"].append(("void_step", i + 1, t))
            if mode[i] == SEARCH:
                if rd.force[i, 2] > self.control.contact_threshold:
                    mode[i] = STANCE
                    self.stance[i] = True
                    changed = True
                    # ground step under this foot relative to the other stance feet (0 on flat ground),
                    # measured along gravity from the IMU attitude so that a body tilt is not taken
                    # for a step (it would then never be corrected)
                    others = np.flatnonzero(self.stance & (np.arange(6) != i))
                    if len(others):
                        up = quat_to_rot(rd.quat)[2]          # world z in body coordinates
                        h = rd.feet @ up
                        w["dz"][i] = h[i] - float(np.mean(h[others] - w["dz"][others]))
                        w["dz"] -= w["dz"].mean()      # the body height is set by the mean foot height
                    w["events"].append(("touchdown", i + 1, t))
                    vs = w["void_steps"]
                    if vs and vs[-1][1] == i + 1 and vs[-1][0] == w["search_t0"][i]:
                        tip = self.sim.torso_pos() + self.sim.torso_rot() @ rd.feet[i]
                        if tip[2] > -self.control.edge_seat_tol:        # tip past the edge but the foot sits on it
                            vs.pop()
                            w["events"].append(("edge_caught", i + 1, t))
                elif t - w["search_t0"][i] > self.control.press_depth / self.control.press_speed:
                    mode[i] = HOLD
                    w["events"].append(("touchdown_failed", i + 1, t))
        if changed:
            self.sim.set_stance(self.stance)
        pos, vel = g.foot_reference(t, self.nominal_feet)
        pos[:, 2] += w["dz"]
        self.controller.set_references(pos, vel)

    def _damping_feedforward(self, motor: np.ndarray) -> None:
        """Cancel the stance legs' drive damping (``stance_kv``, sim.set_stance) at the reference joint
        velocity: the feet of a walking robot move relative to the body, and −kv q̇ would otherwise be a
        constant ≈ 1 kN drag that the posture PD only resists with a steady lag (which every step
        then bakes into the next footholds)."""
        idx = np.flatnonzero(self.stance)
        vref = self.controller.p_ref_vel
        if not len(idx) or vref is None:
            return
        try:
            qd_ref = np.linalg.solve(self._rd.jac[idx], vref[idx][..., None])[..., 0]
        except np.linalg.LinAlgError:
            return
        motor[idx] += self._kv_stance * qd_ref
        np.clip(motor, -self.controller.force_limit, self.controller.force_limit, out=motor)

    def _gait_servo(self, t: float) -> None:
        """Joint targets of the gait's swing and searching legs for time t (the end of this tick)."""
        w = self.walk
        mode = w["mode"]
        legs = np.flatnonzero((mode == SWING) | (mode == SEARCH))
        if not len(legs):
            return
        pos, vel = self.gait.foot_reference(t, self.nominal_feet, w["lo_feet"])
        for i in legs:
            p, v = pos[i].copy(), vel[i].copy()
            if mode[i] == SEARCH:   # keep moving back with the stance reference, lower until contact
                lower = self.control.press_speed * (t - w["search_t0"][i])
                p[2] = self.nominal_feet[i, 2] + w["dz"][i] - min(lower, self.control.press_depth)
                v[2] = -self.control.press_speed if lower < self.control.press_depth else 0.0
            try:
                q = kinematics.q_from_foot(p - self.coxa[i], self.l1[i], self.robot.l2)
            except ValueError:
                continue
            # velocity feed-forward: the servo kp (q* − q) − kv q̇ tracks a moving target with a lag of
            # kv/kp · q̇; leading the target by that much removes it (otherwise every foot lands
            # ≈ 8 mm off its planned point and the body loses that much per step)
            # q̇ = J⁻¹ v in closed form (kinematics.jacobian_from_q: x row (0, 1, 0); y, z rows (a, 0, s), (b, 0, −c))
            c, sn = math.cos(q[0]), math.sin(q[0])
            r = q[2] + self.robot.l2
            a, b = -self.l1[i] * sn + r * c, self.l1[i] * c + r * sn
            det = -a * c - sn * b
            if abs(det) > 1e-9:
                qd = np.array([(-c * v[1] - sn * v[2]) / det, v[0], (a * v[2] - b * v[1]) / det])
                q = q + self._servo_lead * qd
            self.servo[i] = np.clip(q, self.q_lo, self.q_hi)

    def _command(self, leg: int, uv: np.ndarray, ts: float) -> dict:
        ev = super()._command(leg, uv, ts)       # runs the (walking) counterfactual before returning
        if ev.get("command") == "accepted":
            self._freeze(leg)
        return ev

    def _freeze(self, leg: int) -> None:
        """Stop the gait: stance references fixed where they are now, other swing legs hold."""
        w = self.walk
        t = self.sim.time
        pos, _ = self.gait.foot_reference(t, self.nominal_feet)
        pos[:, 2] += w["dz"]
        self.controller.set_references(pos, None)
        w["frozen_at"] = t
        moving = (w["mode"] == SWING) | (w["mode"] == SEARCH)
        w["mode"][moving] = HOLD
        w["mode"][leg] = RECOVERY
        w["events"].append(("gait_frozen", leg + 1, t))

    # ------------------------------------------------------------------ state, observation, info
    def save_state(self) -> dict:
        st = super().save_state()
        st["walk"] = copy.deepcopy(self.walk)
        st["p_ref_vel"] = None if self.controller.p_ref_vel is None else self.controller.p_ref_vel.copy()
        return st

    def load_state(self, st: dict) -> None:
        super().load_state(st)
        self.walk = copy.deepcopy(st["walk"])
        self.controller.p_ref_vel = None if st["p_ref_vel"] is None else st["p_ref_vel"].copy()

    def step(self, action):
        if self._rd is None:
            raise RuntimeError("call reset() before step()")
        self.walk["events"] = []
        obs, reward, terminated, truncated, info = super().step(action)
        if self.walk["events"]:
            info["gait_events"] = list(self.walk["events"])
        if "scores" in info:
            vs = self.walk["void_steps"]
            info["scores"]["t_void_step"] = vs[0][0] if vs else None
            info["scores"]["void_leg"] = vs[0][1] if vs else None
            info["scores"]["distance_m"] = float(np.linalg.norm(self.sim.torso_pos()[:2]))
        return obs, reward, terminated, truncated, info

    def _obs(self, rd, est, truth):
        o = super()._obs(rd, est, truth)
        mode = self.walk["mode"]
        o[76:82] = (mode == SWING) | (mode == SEARCH)
        if self.swing is not None and not self.swing["touchdown"]:
            o[76 + self.swing["leg"]] = 1.0
        return o

    def _info(self, truth, est, rewards, events):
        info = super()._info(truth, est, rewards, events)
        rot = self.sim.torso_rot()
        info["body_pos"] = self.sim.torso_pos().copy()
        info["heading_deg"] = math.degrees(math.atan2(rot[1, 0], rot[0, 0]))
        info["gait_modes"] = [MODE_NAMES[m] for m in self.walk["mode"]]
        info["gait_frozen"] = self.walk["frozen_at"] is not None
        return info
