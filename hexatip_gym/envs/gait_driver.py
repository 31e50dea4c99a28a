"""The ground of HexapodWalk-v0: fixed terrain under the §5.1 tripod gait.

Every control tick the planned stance legs are force-controlled by the env's stance controller with
moving foot references (each stance foot moves backwards at the walking speed), and the swing legs
are position-servoed along the gait's swing trajectories.  At its planned touchdown a leg searches
downwards for ground and joins the stance set on contact; a foot that finds none holds (see
:mod:`hexatip_gym.envs.walk_env` for the events and scores this adds).
"""
from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from hexatip_gym.control.gait import MISSED_TOUCHDOWN_GRACE_S, TripodGait
from hexatip_gym.kernel import sense_gait as KG
from hexatip_gym.params import ContactParams, ControlParams, RobotParams
from hexatip_gym.scenarios import load_suite_file
from hexatip_gym.sim.render import render_frame
from hexatip_gym.sim.sensors import Reading, quat_to_rot
from hexatip_gym.sim.simulator import HexapodSim
from hexatip_gym.sim.terrain import Terrain
from hexatip_gym.scenarios import WALK_FIELDS, WalkScenario, make_walk_scenario, sample_walk_scenario
from hexatip_gym.envs.legs import LegGeometry

STANCE, SWING, SEARCH, HOLD, RECOVERY = KG.STANCE, KG.SWING, KG.SEARCH, KG.HOLD, KG.RECOVERY   # (the kernels')
_NO_OFFSET = np.zeros((6, 3))     # (the kernels' stand-in for an absent ref_offset / reference velocity)
_MOVING = np.array([m in (SWING, SEARCH) for m in range(5)])   # by mode: moved through the air by the gait
PARK_S = 0.5          # s; assumed: a stop raises the legs it leaves hanging to the parked pose in half a second
MODE_NAMES = ("stance", "swing", "search", "hold", "recovery")


@dataclass
class WalkState:
    """Per-leg gait bookkeeping of one episode."""

    mode: np.ndarray            # (6,) STANCE / SWING / SEARCH / HOLD / RECOVERY
    liftoff_t: np.ndarray       # (6,) planned lift-off time of the leg's current or last swing (nan: none yet)
    liftoff_feet: np.ndarray    # (6,3) foot at that lift-off, body frame (start of the swing trajectory)
    search_t0: np.ndarray       # (6,) start of the current touchdown search (nan: none yet)
    dz: np.ndarray              # (6,) ground step under each foot, relative to the mean foot height
    frozen_at: float | None = None          # when a recovery command stopped the gait
    void_steps: list = field(default_factory=list)   # [(t, leg 1..6)] touchdown searches begun over the void
    events: list = field(default_factory=list)       # [(kind, leg 1..6, t)] of the current step
    gait: TripodGait | None = None          # the schedule now (a resume restarts it: a new time origin)
    steps_done: int = 0                     # the job: swing phases whose every leg landed (a step completed)
    counted: tuple = (math.nan, math.nan)   # per group, the lift-off time of its latest counted step
    resumes: list = field(default_factory=list)      # times the gait was restarted
    ref_offset: np.ndarray | None = None    # (6,3) stance feet off the plan after a resume (until they step)
    park_from: np.ndarray | None = None     # (6,3) servo targets of the legs left hanging by a stop, at the stop

    @classmethod
    def standing(cls, nominal_feet: np.ndarray, gait: TripodGait | None = None) -> WalkState:
        return cls(mode=np.full(6, STANCE), liftoff_t=np.full(6, np.nan), liftoff_feet=nominal_feet.copy(),
                   search_t0=np.full(6, np.nan), dz=np.zeros(6), gait=gait)

    def copy(self) -> WalkState:
        return WalkState(self.mode.copy(), self.liftoff_t.copy(), self.liftoff_feet.copy(), self.search_t0.copy(),
                         self.dz.copy(), self.frozen_at, list(self.void_steps), list(self.events), self.gait,
                         self.steps_done, self.counted, list(self.resumes),
                         None if self.ref_offset is None else self.ref_offset.copy(),
                         None if self.park_from is None else self.park_from.copy())

    @property
    def moving(self) -> np.ndarray:
        """Legs the gait itself moves through the air (swinging or searching for ground)."""
        return _MOVING[self.mode]          # (one lookup: (mode == SWING) | (mode == SEARCH))


class GaitRunner:
    """The §5.1 tripod gait's part of every tick: the robot's *job* (walking a course on fixed ground, or
    stepping in place on the deck), shared by :class:`GaitDriver` and the platform's ``job: gait``.

    Every control tick the planned stance legs are force-controlled by the env's stance controller with
    the gait's foot references, and the swing legs are position-servoed along the gait's swing
    trajectories; at its planned touchdown a leg searches downwards for ground and joins the stance set
    on contact; a foot that finds none holds.  A recovery command or a stop freezes it; a resume
    restarts it (:meth:`resume`).  ``terrain``: the fixed ground (its void is checked at each touchdown
    search; None: the deck, no void); ``measure_steps``: measure ground steps under landed feet along
    gravity (fixed ground; on a tilted deck "along gravity" is not the deck's normal, and the deck is flat)."""

    def __init__(self, gait: TripodGait, control: ControlParams, legs: LegGeometry, terrain: Terrain | None,
                 measure_steps: bool, start_xy: np.ndarray, stance: np.ndarray | None = None):
        self.control, self.legs, self.terrain, self.measure_steps = control, legs, terrain, measure_steps
        self.nominal_feet = legs.nominal_feet
        # the swing servo kp (q* − q) − kv q̇ lags a moving target by kv/kp · q̇ (s, per joint); the legs'
        # constants of the after-control kernel (KG.LC_*)
        lead = np.array(control.swing_kv) / np.array(control.swing_kp)
        self._lc = KG.leg_constants(legs.coxa, legs.l1, legs.l2, lead, legs.q_lo, legs.q_hi, control.stance_kv,
                                    control.press_speed, control.press_depth)
        self._search_s = control.press_depth / control.press_speed     # a touchdown search's longest time
        self.planned = gait                  # the job as scheduled at the start (progress counts against it)
        self.start_xy = np.asarray(start_xy, dtype=float)[:2].copy()
        self.state = WalkState.standing(self.nominal_feet, gait)
        if stance is not None:               # the deck's §5.2 snapshot: the lifted legs hang until they step
            self.state.mode[:] = np.where(stance, STANCE, HOLD)

    @property
    def gait(self) -> TripodGait:
        return self.state.gait

    # ------------------------------------------------------------------ every tick
    def before_control(self, t: float, sim: HexapodSim, rd: Reading, stance: np.ndarray, controller) -> None:
        if self.state.frozen_at is None:
            self._gait_update(t, sim, rd, stance, controller)

    def after_control(self, t: float, rd: Reading, stance: np.ndarray, controller, motor: np.ndarray,
                      servo: np.ndarray) -> None:
        if self.state.frozen_at is None:
            self._gait_after(t + self.control.control_dt, rd, stance, controller, motor, servo)
        else:
            self._park(t + self.control.control_dt, servo)

    def _park(self, t: float, servo: np.ndarray) -> None:
        """After a stop, the legs it left hanging (mid-swing, maybe just above the ground) are raised to
        the parked pose ``q_hold`` along a joint-space quintic over ``PARK_S``, as a stopped gait parks its
        swing legs: held low, a posture change (lowering the body) would drive them into the ground."""
        w = self.state
        hold = np.flatnonzero(w.mode == HOLD)
        if not len(hold):
            return
        if w.park_from is None:
            w.park_from = servo.copy()
        sig = min(max((t - w.frozen_at) / PARK_S, 0.0), 1.0)
        b = sig**3 * (10 - 15 * sig + 6 * sig * sig)
        servo[hold] = w.park_from[hold] + b * (self.legs.q_hold[hold] - w.park_from[hold])

    def _gait_update(self, t: float, sim: HexapodSim, rd: Reading, stance: np.ndarray, controller) -> None:
        """Lift-offs, touchdowns and touchdown searches at time t; then the moving stance references.

        The kernel finds the legs with something to do (most ticks: none) and the references; the flagged
        legs are handled here, in leg order (their events, the stance set, the ground's void and steps)."""
        g, w = self.gait, self.state
        off = w.ref_offset
        n, flags, pos, vel = KG.gait_update(t, g._first_lo, g._kparams, self.nominal_feet, w.mode, w.liftoff_t,
                                            w.search_t0, rd.force, self.control.contact_threshold, self._search_s,
                                            w.dz, _NO_OFFSET if off is None else off, off is not None)
        if n:
            # (Python ints: the legs' numbers go into events and records, which JSON must read)
            if self._legs_events(t, sim, rd, stance, np.flatnonzero(flags).tolist()):
                sim.set_stance(stance)
            off = w.ref_offset           # the legs' steps and lift-offs change dz and the offsets
            pos, vel = KG.stance_references(t, g._first_lo, g._kparams, self.nominal_feet, w.dz,
                                            _NO_OFFSET if off is None else off, off is not None)
        controller.set_references(pos, vel)

    def _legs_events(self, t: float, sim: HexapodSim, rd: Reading, stance: np.ndarray, legs) -> bool:
        """What the legs ``legs`` (0..5, ascending; KG.gait_update's flags) do at t: a planned swing begins
        (lift off), a planned touchdown comes (search for ground), a search finds ground (touchdown) or
        runs out (hold).  Returns whether the stance set changed."""
        g, w, ctl = self.gait, self.state, self.control
        mode = w.mode
        changed = False
        for i in legs:
            m = mode[i]
            iv = g.swing_interval(i + 1, t)
            if iv is not None and iv[0] != w.liftoff_t[i]:          # a planned swing begins: lift off
                mode[i] = SWING
                w.liftoff_t[i] = iv[0]
                w.liftoff_feet[i] = rd.feet[i]
                if w.ref_offset is not None:
                    w.ref_offset[i] = 0.0
                if stance[i]:
                    stance[i] = False
                    changed = True
                w.events.append(("liftoff", i + 1, t))
            elif m == SWING and iv is None:                         # planned touchdown: search for ground
                mode[i] = SEARCH
                w.search_t0[i] = t
                p = sim.torso_pos() + sim.torso_rot() @ rd.feet[i]
                if self.terrain is not None and self.terrain.in_void(float(p[0]), float(p[1])):
                    w.void_steps.append((t, i + 1))      # withdrawn below if the foot still finds the edge
                    w.events.append(("void_step", i + 1, t))
            if mode[i] == SEARCH:
                if rd.force[i, 2] > ctl.contact_threshold:
                    mode[i] = STANCE
                    stance[i] = True
                    changed = True
                    if self.measure_steps:
                        self._measure_step(i, rd, stance)
                    w.events.append(("touchdown", i + 1, t))
                    self._check_edge(i, sim, rd, t)
                    self._count_step(i)
                elif t - w.search_t0[i] > self._search_s:
                    mode[i] = HOLD
                    w.events.append(("touchdown_failed", i + 1, t))
        return changed

    def _measure_step(self, i: int, rd: Reading, stance: np.ndarray) -> None:
        """Ground step under the landed foot ``i`` relative to the other stance feet (0 on flat ground),
        measured along gravity from the IMU attitude so that a body tilt is not taken for a step (it
        would then never be corrected)."""
        dz = self.state.dz
        others = np.flatnonzero(stance & (np.arange(6) != i))
        if len(others):
            up = quat_to_rot(rd.quat)[2]          # world z in body coordinates
            h = rd.feet @ up
            dz[i] = h[i] - float(np.mean(h[others] - dz[others]))
            dz -= dz.mean()      # the body height is set by the mean foot height

    def _check_edge(self, i: int, sim: HexapodSim, rd: Reading, t: float) -> None:
        """A foot whose search began over the void but that sits on the edge did not step into it."""
        w = self.state
        vs = w.void_steps
        if vs and vs[-1][1] == i + 1 and vs[-1][0] == w.search_t0[i]:
            tip = sim.torso_pos() + sim.torso_rot() @ rd.feet[i]
            if tip[2] > -self.control.edge_seat_tol:        # tip past the edge but the foot sits on it
                vs.pop()
                w.events.append(("edge_caught", i + 1, t))

    def _gait_after(self, t: float, rd: Reading, stance: np.ndarray, controller, motor: np.ndarray,
                    servo: np.ndarray) -> None:
        """After the stance forces, in one kernel (KG.gait_after):

        * the damping feed-forward: cancel the stance legs' drive damping (``stance_kv``, sim.set_stance)
          at the reference joint velocity J⁻¹ v_ref: the feet of a walking robot move relative to the
          body, and −kv q̇ would otherwise be a constant ≈ 1 kN drag that the posture PD only resists with
          a steady lag (which every step then bakes into the next footholds);
        * the joint targets of the gait's swing and searching legs for time t (the end of this tick): a
          searching foot keeps moving back with the stance reference and is lowered until contact; with a
          velocity feed-forward: the servo kp (q* − q) − kv q̇ tracks a moving target with a lag of
          kv/kp · q̇, and leading the target by that much removes it (otherwise every foot lands ≈ 8 mm
          off its planned point and the body loses that much per step)."""
        w, g = self.state, self.gait
        vref = controller.p_ref_vel
        KG.gait_after(t, g._first_lo, g._kparams, self.nominal_feet, w.liftoff_feet, w.mode, w.search_t0, w.dz,
                      self._lc, servo, stance, rd.jac, _NO_OFFSET if vref is None else vref, vref is not None,
                      controller.force_limit, motor)

    def on_recovery(self, leg: int | None, t: float, controller) -> None:
        """Stop the gait: stance references fixed where they are now, other swing legs hold; ``leg``
        (None: a plain stop) is the recovery command's."""
        w = self.state
        pos, _ = self.gait.foot_reference(t, self.nominal_feet)
        pos[:, 2] += w.dz
        if w.ref_offset is not None:
            pos += w.ref_offset
        controller.set_references(pos, None)
        w.frozen_at = t
        w.mode[w.moving] = HOLD
        if leg is not None:
            w.mode[leg] = RECOVERY
        w.events.append(("gait_frozen", None if leg is None else leg + 1, t))

    def _count_step(self, i: int) -> None:
        """The job's progress: a swing phase counts once every leg of its group landed from it."""
        w, g = self.state, self.gait
        grp = g.group_of(i + 1)
        lo = w.liftoff_t[i]
        if lo == w.counted[grp]:
            return
        legs = [n - 1 for n in g.groups[grp]]
        if all(w.mode[k] == STANCE and w.liftoff_t[k] == lo for k in legs):
            w.steps_done += 1
            c = list(w.counted)
            c[grp] = lo
            w.counted = tuple(c)

    def resume(self, t: float, rd: Reading, stance: np.ndarray) -> str | None:
        """Restart a stopped gait from the stance it stands in (None), or why not.

        The schedule restarts at ``t`` as a fresh start (a six-leg window, then the first group lifts off;
        walking, the body starts moving at that group's touchdown).  The group that lifts first is the one
        whose legs hang in the air (held by the stop), so the other group carries the robot meanwhile;
        legs hanging in both groups cannot restart.  Stance feet keep their references where they stand
        (off the plan after a recovery step) until they next step."""
        w = self.state
        if w.frozen_at is None:
            return "the gait is not stopped"
        hanging = [i + 1 for i in range(6) if not stance[i]]
        g = w.gait
        groups = g.groups
        if hanging:
            first = [k for k, grp in enumerate(groups) if set(hanging) <= set(grp)]
            if not first:
                return f"legs {hanging} hang in both tripods: no group can carry the robot while they step"
            groups = (groups[first[0]], groups[1 - first[0]])
        w.gait = dataclasses.replace(g, stand_s=t, groups=groups)
        w.mode[:] = np.where(stance, STANCE, HOLD)
        w.liftoff_t[:] = np.nan
        plan, _ = w.gait.foot_reference(t, self.nominal_feet)
        plan[:, 2] += w.dz
        w.ref_offset = np.where(stance[:, None], rd.feet - plan, 0.0)
        w.park_from = None
        w.counted = (math.nan, math.nan)
        w.frozen_at = None
        w.resumes.append(t)
        w.events.append(("gait_resumed", None, t))
        return None

    def job_scores(self, t_end: float, sim: HexapodSim, course: bool) -> dict:
        """The job's scores: steps completed of those the original schedule plans before ``t_end`` (a
        planned touchdown later than ``t_end`` − the touchdown search's usual loading time cannot
        complete); on a course, the distance walked along the planned direction over the distance the
        schedule covers by ``t_end``."""
        g0, w = self.planned, self.state
        n_planned = sum(1 for k in range(2) for td in _touchdowns(g0, k, t_end - MISSED_TOUCHDOWN_GRACE_S))
        out = {"job_steps_done": w.steps_done, "job_steps_planned": n_planned, "n_resumes": len(w.resumes),
               "t_resumes": list(w.resumes)}
        if course:
            length = float(np.linalg.norm(g0.body_displacement(t_end)))
            along = float((sim.torso_pos()[:2] - self.start_xy) @ g0.direction[:2])
            out.update(course_length_m=length, course_done_m=along,
                       job_progress=min(max(along / length, 0.0), 1.0) if length > 0 else 1.0)
        else:
            out["job_progress"] = min(w.steps_done / n_planned, 1.0) if n_planned else 1.0
        return out

    def swinging(self) -> np.ndarray:
        return self.state.moving


def _touchdowns(g: TripodGait, group: int, t_max: float):
    """Planned touchdown times of ``group`` (0, 1) up to ``t_max``."""
    td = g.first_liftoff_s(g.groups[group][0]) + g.swing_s
    while td <= t_max + 1e-9:
        yield td
        td += g.cycle_s


class GaitDriver:
    """Scenario resolution and sampling for walking scenarios, and the gait's part of every tick."""

    env_name = "HexapodWalk-v0"
    scenario_fields = WALK_FIELDS

    def __init__(self, scenario: WalkScenario | dict | str | None, scen_kw: dict, *, robot: RobotParams,
                 contact: ContactParams, control: ControlParams, legs: LegGeometry):
        self.robot, self.contact, self.control, self.legs = robot, contact, control, legs
        self.nominal_feet = legs.nominal_feet
        self._random: tuple | None = None     # (distribution, defaults, suite name, overrides)
        self.scenario = self._resolve(scenario, scen_kw)
        self.terrain: Terrain | None = None
        self.runner: GaitRunner | None = None

    def _resolve(self, scenario, scen_kw: dict) -> WalkScenario:
        """A walking scenario (a name, dict or WalkScenario), or a randomized walking suite's name."""
        if isinstance(scenario, str):
            try:
                spec = load_suite_file(scenario)
            except ValueError:
                spec = None
            if spec is not None and "distribution" in spec:
                if spec.get("env") != "walk":
                    raise ValueError(f"suite {scenario!r} is not a walking suite (no 'env: walk')")
                # scenario-field kwargs apply to every draw (they replace the drawn values)
                defaults = {**spec.get("defaults", {}), **scen_kw}
                self._random = (spec["distribution"], defaults, scenario, dict(scen_kw))
                return self.make_scenario(defaults, {})
        return self.make_scenario(scenario, scen_kw)

    # the calls into hexatip_gym.scenarios, one place each
    @staticmethod
    def make_scenario(spec, overrides: dict | None = None) -> WalkScenario:
        return make_walk_scenario(spec, **(overrides or {}))

    def sample_scenario(self, rng: np.random.Generator) -> WalkScenario:
        dist, defaults, name, overrides = self._random
        sc = sample_walk_scenario(dist, defaults, rng, name)
        return self.make_scenario(sc, overrides) if overrides else sc

    @property
    def randomized(self) -> bool:
        """The constructor named a randomized suite: every reset draws a scenario."""
        return self._random is not None

    # ------------------------------------------------------------------ per episode
    def make_sim(self, terrain: Terrain | None = None) -> HexapodSim:
        # the gait's swing servo holds a loaded foot (issue #11 item 2: a lifting tripod is not a soft spring)
        return HexapodSim(self.robot, self.contact, self.control, None, swing_loaded_gain=self.control.swing_loaded_gain,
                          terrain=terrain if terrain is not None else self.scenario.terrain_spec())

    def begin(self, sc: WalkScenario, sim: HexapodSim) -> HexapodSim:
        """The episode's gait and ground; a new ground needs a new model (≈ 0.1 s)."""
        self.terrain = sc.terrain_spec()
        if self.terrain != sim.terrain:
            sim = self.make_sim(self.terrain)
        self.runner = GaitRunner(sc.gait(), self.control, self.legs, self.terrain, measure_steps=True,
                                 start_xy=np.zeros(2))
        return sim

    @property
    def gait(self) -> TripodGait | None:
        """The robot's own gait schedule now (read by paper-guard's rule and the decider)."""
        return None if self.runner is None else self.runner.gait

    @property
    def state(self) -> WalkState | None:
        return None if self.runner is None else self.runner.state

    # ------------------------------------------------------------------ every tick: the gait's
    def before_control(self, t, sim, rd, stance, controller) -> None:
        self.runner.before_control(t, sim, rd, stance, controller)

    def after_control(self, t, rd, stance, controller, motor, servo) -> None:
        self.runner.after_control(t, rd, stance, controller, motor, servo)

    def on_recovery(self, leg: int | None, t: float, controller) -> str | None:
        self.runner.on_recovery(leg, t, controller)
        return None

    def on_resume(self, t: float, rd: Reading, stance: np.ndarray) -> str | None:
        return self.runner.resume(t, rd, stance)

    @property
    def gait_running(self) -> bool:
        return self.state.frozen_at is None

    def job_scores(self, t_end: float, sim: HexapodSim) -> dict:
        return {"job": "course", **self.runner.job_scores(t_end, sim, course=True)}

    def swinging(self) -> np.ndarray:
        return self.state.moving

    # ------------------------------------------------------------------ info, state, rendering
    def begin_step(self) -> None:
        self.state.events = []

    def add_info(self, info: dict, sim: HexapodSim) -> None:
        rot = sim.torso_rot()
        info["body_pos"] = sim.torso_pos().copy()
        info["heading_deg"] = math.degrees(math.atan2(rot[1, 0], rot[0, 0]))
        info["gait_modes"] = [MODE_NAMES[m] for m in self.state.mode.tolist()]
        info["gait_frozen"] = self.state.frozen_at is not None

    def end_step(self, info: dict, sim: HexapodSim) -> None:
        w = self.state
        if w.events:
            info["gait_events"] = list(w.events)
        if "scores" in info:
            vs = w.void_steps
            info["scores"]["t_void_step"] = vs[0][0] if vs else None
            info["scores"]["void_leg"] = vs[0][1] if vs else None
            info["scores"]["distance_m"] = float(np.linalg.norm(sim.torso_pos()[:2]))

    def snapshot(self) -> WalkState:
        return self.state.copy()

    def restore(self, snap: WalkState) -> None:
        self.runner.state = snap.copy()

    def render(self, renderer, sim: HexapodSim, camera: str) -> np.ndarray:
        return render_frame(renderer, sim, None, camera)      # fixed ground: no Stewart actuators to draw
