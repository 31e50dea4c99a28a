"""The one owner of MjModel/MjData: builds the model, runs one control tick, reads the raw truth.

Everything inside :meth:`HexapodSim.tick` is MuJoCo-native (``mj_step`` with ``nstep``): stance legs get
constant joint forces (force control, held over the 0.02 s control period of §5.1) and swing legs are
tracked by MuJoCo position servos evaluated at every physics substep (the drive's inner loop).  Name
lookups happen once in ``__init__``; the hot path only slices preallocated arrays.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from hexatip_gym.kernel import sense as K
from hexatip_gym.sim.model import CARGO_CONTACT_RADIUS, box_inertia, build_mjcf, solver_tolerance_without_plate
from hexatip_gym.params import ContactParams, ControlParams, RobotParams
from hexatip_gym.sim.stewart import StewartGeometry


_DSBL_SENSOR = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


class SimulationDiverged(RuntimeError):
    """The physics produced NaN/inf or runaway velocities; the env truncates and flags the episode."""


@dataclass
class SimState:
    """A snapshot for counterfactual rollouts: full physics state + the actuation mode."""

    physics: np.ndarray
    stance: np.ndarray
    servo_target: np.ndarray
    motor: np.ndarray
    loaded: np.ndarray | None = None      # swing legs whose servo is stiffened by the foot's load


def check_cargo(body_size, mass: float, start, friction: float, half_size: float,
                what: str = "cargo start") -> tuple[float, ...]:
    """The loose crate's geometry against the deck (the torso's top face, ``body_size`` m): raises
    ValueError for one that does not fit; returns (x, y, z, rim x, rim y, crate half height)."""
    x, y, z = (float(v) for v in start)
    hx, hy, top = (0.5 * float(v) for v in body_size)
    if not (np.isfinite([mass, x, y, z, friction, half_size]).all() and mass > 0 and friction > 0):
        raise ValueError(f"cargo: mass and friction must be finite and > 0, got {mass}, {friction}")
    if not 0 < half_size < min(hx, hy):
        raise ValueError(f"cargo_half_size must lie in (0, {min(hx, hy)}) m (the deck's half width), got {half_size}")
    rx, ry = hx - half_size, hy - half_size
    if abs(x) > rx or abs(y) > ry:
        raise ValueError(f"{what} ({x}, {y}) lies outside the deck's rim (|x| <= {rx:.3f}, |y| <= {ry:.3f} m "
                         f"for cargo_half_size {half_size})")
    hz = z - top
    if not hz > CARGO_CONTACT_RADIUS:
        raise ValueError(f"cargo_z (the crate's CoM height, torso frame) must exceed the deck top {top} m by more "
                         f"than {CARGO_CONTACT_RADIUS} m, got {z}")
    return x, y, z, rx, ry, hz


class HexapodSim:
    # MuJoCo warnings after which it has reset the state itself (or zeroed a control): never a normal score
    _RESET_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                       mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)
    _RESET_WARNING_IDS = tuple(int(w) for w in _RESET_WARNINGS)   # (check(): no enum conversion per tick)
    _RESET_WARNING_ARR = np.array(_RESET_WARNING_IDS, dtype=np.int64)  # (the same, for the check kernel)

    MAX_QVEL = 50.0   # m/s or rad/s — anything faster is a numerical blow-up for a 5 t machine

    def __init__(self, robot: RobotParams, contact: ContactParams, control: ControlParams,
                 stewart: StewartGeometry | None, terrain=None, swing_loaded_gain: float = 1.0,
                 cargo: bool = False):
        """``terrain=None``: on the Stewart plate; a :class:`~hexatip_gym.sim.terrain.Terrain`: on fixed
        ground (no platform joint; :meth:`set_platform` is then refused, the "platform" is the static
        terrain body, so its pose is the identity).  ``swing_loaded_gain`` > 1: swing servos stiffen while
        their foot carries load (:meth:`set_swing_load`; the walking gait's servo); 1: the bare PD.
        ``cargo``: the model with issue #13's loose crate (:meth:`set_cargo`); without it the model is the
        one it always was."""
        self.robot, self.contact, self.control, self.stewart = robot, contact, control, stewart
        self.terrain = terrain
        ratio = control.control_dt / contact.timestep
        self.frame_skip = int(round(ratio))
        if self.frame_skip < 1 or abs(ratio - self.frame_skip) > 1e-6:
            raise ValueError(f"control_dt {control.control_dt} must be a whole multiple of timestep {contact.timestep}")
        self.has_cargo = bool(cargo)
        self.xml = build_mjcf(robot, contact, stewart, terrain, cargo=self.has_cargo)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        solver_tolerance_without_plate(self.model)   # solver tolerance at the robot's scale, not the plate's
        self.data = mujoco.MjData(self.model)
        self._bind_views()
        m = self.model
        name = lambda t, n: mujoco.mj_name2id(m, t, n)  # noqa: E731
        OBJ = mujoco.mjtObj
        self.torso_id = name(OBJ.mjOBJ_BODY, "torso")
        self.payload_id = name(OBJ.mjOBJ_BODY, "payload")
        self.foot_geoms = np.array([name(OBJ.mjOBJ_GEOM, f"foot{n}") for n in range(1, 7)])
        if terrain is None:
            self.platform_id = name(OBJ.mjOBJ_BODY, "platform")
            self.plate_geom = name(OBJ.mjOBJ_GEOM, "plate")
            self.ground_geoms = np.array([self.plate_geom])
            pj = m.joint("platform")
            self.pl_qadr, self.pl_vadr = int(pj.qposadr[0]), int(pj.dofadr[0])
        else:
            self.platform_id = name(OBJ.mjOBJ_BODY, "terrain")
            self.ground_geoms = np.flatnonzero(m.geom_bodyid == self.platform_id)
            self.plate_geom = int(self.ground_geoms[0])
            self.pl_qadr = self.pl_vadr = None
        rj = m.joint("root")
        self.root_qadr, self.root_vadr = int(rj.qposadr[0]), int(rj.dofadr[0])
        jn = ("theta", "x", "z")
        self.leg_qadr = np.array([[m.joint(f"{j}{n}").qposadr[0] for j in jn] for n in range(1, 7)])
        self.leg_vadr = np.array([[m.joint(f"{j}{n}").dofadr[0] for j in jn] for n in range(1, 7)])
        self.motor_ids = np.array([[name(OBJ.mjOBJ_ACTUATOR, f"m_{j}{n}") for j in jn] for n in range(1, 7)])
        self.servo_ids = np.array([[name(OBJ.mjOBJ_ACTUATOR, f"s_{j}{n}") for j in jn] for n in range(1, 7)])
        # the actuator ids in leg-joint order, int64 (apply's kernel writes ctrl through them)
        self._motor_flat = self.motor_ids.reshape(-1).astype(np.int64)
        self._servo_flat = self.servo_ids.reshape(-1).astype(np.int64)

        def sadr(n):
            s = m.sensor(n)
            return int(s.adr[0]), int(s.dim[0])
        self.s_quat = slice(*(lambda a, d: (a, a + d))(*sadr("imu_quat")))
        self.s_gyro = slice(*(lambda a, d: (a, a + d))(*sadr("imu_gyro")))
        self.s_acc = slice(*(lambda a, d: (a, a + d))(*sadr("imu_acc")))
        a0, _ = sadr("q_theta1")
        self.s_q = slice(a0, a0 + 18)
        a0, _ = sadr("qd_theta1")
        self.s_qd = slice(a0, a0 + 18)
        a0, _ = sadr("grf1")
        self.s_grf = slice(a0, a0 + 42)   # 6 × (found, force 3, pos 3)
        self.s_torso_hit = sadr("torso_hit")[0]
        # the reading kernel's offsets (kernel/sense.py's sensor_read: quat, gyro, acc, q, qd, foot forces)
        self.sensor_adr = np.array([self.s_quat.start, self.s_gyro.start, self.s_acc.start, self.s_q.start,
                                    self.s_qd.start, self.s_grf.start], dtype=np.int64)
        self.kp = np.array(control.swing_kp)
        self.kv = np.array(control.swing_kv)
        self.kv_stance = np.array(control.stance_kv)
        # a swing leg's servo holds a loaded foot stiffly (the drive's integral action): kp × gain, kv × √gain
        self.loaded_servo = swing_loaded_gain != 1.0
        self.kp_loaded = self.kp * swing_loaded_gain
        self.kv_loaded = self.kv * math.sqrt(swing_loaded_gain)
        self._load_thr2 = control.contact_threshold ** 2
        self.stance = np.zeros(6, dtype=bool)
        self.loaded = np.zeros(6, dtype=bool)
        self.servo_target = np.zeros((6, 3))
        self.motor = np.zeros((6, 3))
        self._base_friction = float(m.geom_friction[self.plate_geom, 0])
        if self.has_cargo:
            self.cargo_id = name(OBJ.mjOBJ_BODY, "cargo")
            self.cargo_qadr = np.array([m.joint(f"cargo_{a}").qposadr[0] for a in "xyz"])
            self.cargo_jnt = np.array([m.joint(f"cargo_{a}").id for a in "xyz"])
            self.cargo_geom, self.cargo_box = name(OBJ.mjOBJ_GEOM, "cargo"), name(OBJ.mjOBJ_GEOM, "cargo_box")
            self.cargo_pair = m.pair("cargo_deck").id
            self.lash_ids = np.array([m.equality("lash_x").id, m.equality("lash_y").id])
            self.cargo_start = np.zeros(3)

    # ------------------------------------------------------------------ configuration per episode
    def set_friction(self, mu: float) -> None:
        self.model.geom_friction[self.ground_geoms, 0] = mu
        self.model.geom_friction[self.foot_geoms, 0] = mu

    def set_payload(self, mass: float, offset) -> None:
        m = self.model
        m.body_mass[self.payload_id] = max(mass, 1e-6)
        m.body_inertia[self.payload_id] = max(mass, 1e-6) * 0.1
        m.body_pos[self.payload_id] = offset
        mujoco.mj_setConst(m, self.data)

    def set_cargo(self, mass: float, start, friction: float, half_size: float, lashed: bool) -> None:
        """Issue #13's loose crate (a model built with ``cargo=True``): ``mass`` kg, its CoM starting at
        ``start`` (torso frame, m; z is the CoM's height, the crate reaching down to the deck's top face,
        so it is 2·(z − deck top) tall), a box of half-extent ``half_size`` m in x and y, crate–deck
        friction ``friction``; the deck's rim stops its CoM ``half_size`` inside the deck's edge;
        ``lashed``: held in x and y (the lashing) until :meth:`release_cargo`.  Raises ValueError for a
        crate that does not fit the deck."""
        if not self.has_cargo:
            raise ValueError("set_cargo: this simulator's model has no cargo (build it with cargo=True)")
        x, y, z, rx, ry, hz = check_cargo(self.robot.body_size, mass, start, friction, half_size)
        m = self.model
        self.cargo_start = np.array([x, y, z])
        m.body_pos[self.cargo_id] = self.cargo_start
        m.body_mass[self.cargo_id] = mass
        m.body_inertia[self.cargo_id] = box_inertia(mass, (2 * half_size, 2 * half_size, 2 * hz))
        m.jnt_range[self.cargo_jnt[0]] = (-rx - x, rx - x)
        m.jnt_range[self.cargo_jnt[1]] = (-ry - y, ry - y)
        m.geom_pos[self.cargo_geom] = (0.0, 0.0, CARGO_CONTACT_RADIUS - hz)    # touching the deck's top face
        m.geom_size[self.cargo_box] = (half_size, half_size, hz)
        m.pair_friction[self.cargo_pair, :2] = friction
        m.eq_active0[self.lash_ids] = bool(lashed)
        m.eq_data[self.lash_ids, 0] = 0.0          # the lashing holds the crate where it starts
        mujoco.mj_setConst(m, self.data)

    def hold_cargo_at(self, dx: float, dy: float) -> None:
        """Move the lashing's anchor: it holds the crate (dx, dy) m from its start (torso frame) — a
        prescribed shift, the crate carried by a crane or arm; the reaction forces act on the robot."""
        self.model.eq_data[self.lash_ids, 0] = (dx, dy)

    def release_cargo(self) -> None:
        """The lashing gives way: the crate is free to slide (state: MjData.eq_active, in snapshots)."""
        self.data.eq_active[self.lash_ids] = 0

    def cargo_offset(self) -> np.ndarray:
        """(3,) the crate's CoM in the torso frame (m): its start plus its slide."""
        return self.cargo_start + self.data.qpos[self.cargo_qadr]

    def set_stance(self, stance: np.ndarray) -> None:
        """Stance legs: force control plus joint damping only (servo kp = 0, kv = stance_kv), so that a
        stance foot that loses contact cannot run away; swing legs: PD servo (gainprm/biasprm)."""
        self.stance = np.asarray(stance, dtype=bool).copy()
        self.loaded &= ~self.stance
        self._write_gains()

    def set_swing_load(self, loaded: np.ndarray) -> None:
        """Swing legs whose foot carries load (``loaded``, (6,) bool: the true contact force above the contact
        threshold; :meth:`check` sets it after every tick — the drive's own behaviour, not the robot's noisy
        sensor) hold it with the stiff servo (``swing_loaded_gain``): a position drive's integral action
        does not let a loaded foot sink as the bare PD would (4e4 N/m in z: 0.3 m under a tripod foot's
        load).  Gains are rewritten only when the set changes."""
        new = loaded & ~self.stance
        if not np.array_equal(new, self.loaded):
            self.loaded = new
            self._write_gains()

    def _write_gains(self) -> None:
        m = self.model
        swing, ld = ~self.stance, self.loaded[:, None]
        ids = self.servo_ids
        kp = np.where(swing[:, None], np.where(ld, self.kp_loaded[None, :], self.kp[None, :]), 0.0)
        kv = np.where(swing[:, None], np.where(ld, self.kv_loaded[None, :], self.kv[None, :]), self.kv_stance[None, :])
        m.actuator_gainprm[ids, 0] = kp
        m.actuator_biasprm[ids, 1] = -kp
        m.actuator_biasprm[ids, 2] = -kv

    def reset(self, q_legs: np.ndarray, torso_pos: np.ndarray, torso_quat: np.ndarray,
              stance: np.ndarray) -> None:
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self.root_qadr:self.root_qadr + 3] = torso_pos
        d.qpos[self.root_qadr + 3:self.root_qadr + 7] = torso_quat
        d.qpos[self.leg_qadr] = q_legs
        if self.pl_qadr is not None:
            d.qpos[self.pl_qadr:self.pl_qadr + 4] = (1.0, 0.0, 0.0, 0.0)
        self.loaded = np.zeros(6, dtype=bool)
        self.set_stance(stance)
        self.servo_target[:] = q_legs
        self.motor[:] = 0.0
        mujoco.mj_forward(self.model, d)

    # ------------------------------------------------------------------ hot path
    def set_platform(self, rot: np.ndarray, omega_world: np.ndarray) -> None:
        """Prescribe the plate's attitude and angular velocity (ball-joint ω is in the local frame)."""
        if self.pl_qadr is None:
            raise RuntimeError("this simulation stands on fixed terrain: there is no platform to move")
        # the quaternion of rot (as mju_mat2Quat) and Rᵀ ω, written into qpos / qvel
        f64 = np.ascontiguousarray
        K.set_platform_state(self._qpos, self._qvel, self.pl_qadr, self.pl_vadr, f64(rot, dtype=np.float64),
                             f64(omega_world, dtype=np.float64))

    def tick(self, motor: np.ndarray, servo_target: np.ndarray) -> None:
        """Run one control period. ``motor`` (6,3) joint forces, ``servo_target`` (6,3) joint targets."""
        self.apply(motor, servo_target)
        self.physics()
        self.check()

    # tick() in three parts, for the vector env that runs the physics of many robots in threads
    def apply(self, motor: np.ndarray, servo_target: np.ndarray) -> None:
        """Set the controls of the next tick (the part of :meth:`tick` before ``mj_step``)."""
        # the kernel takes (6,3) float64 C arrays; anything that broadcasts to (6,3) is accepted as before
        motor = np.ascontiguousarray(motor, dtype=np.float64)
        servo_target = np.ascontiguousarray(servo_target, dtype=np.float64)
        if motor.shape != (6, 3):
            motor = np.ascontiguousarray(np.broadcast_to(motor, (6, 3)))
        if servo_target.shape != (6, 3):
            servo_target = np.ascontiguousarray(np.broadcast_to(servo_target, (6, 3)))
        if not K.apply_controls(motor, servo_target, self.motor, self.servo_target, self._ctrl, self._motor_flat,
                                self._servo_flat):
            # MuJoCo would zero a NaN control silently (mjWARN_BADCTRL) and go on with a wrong force
            raise SimulationDiverged(f"non-finite joint command at t={self.data.time:.3f}s")

    def physics(self) -> None:
        """The tick's ``frame_skip`` physics steps (``mj_step`` releases the GIL).

        The sensors are computed on the last substep only: nothing reads them in between, and they are
        outputs of a step, never inputs of the next (``mjDSBL_SENSOR`` skips ``mj_sensor*`` and the
        ``mj_rnePostConstraint`` that the accelerometer asks for), so the state and the final
        ``sensordata`` are those of ``mj_step(nstep=frame_skip)`` bit for bit (tests/test_speed.py).
        """
        m, d, n = self.model, self.data, self.frame_skip
        opt = m.opt
        flags = opt.disableflags
        if n > 1 and not flags & _DSBL_SENSOR:
            opt.disableflags = flags | _DSBL_SENSOR
            try:
                mujoco.mj_step(m, d, nstep=n - 1)
            finally:
                opt.disableflags = flags
            n = 1
        mujoco.mj_step(m, d, nstep=n)

    def check(self) -> None:
        """Raise :class:`SimulationDiverged` if the tick blew up (the part of :meth:`tick` after ``mj_step``)."""
        # the warnings, finiteness and |qvel| checks and (loaded_servo) the swing servos' load for the next
        # tick (kept in snapshots with the gains) in one kernel: max |qvel| < MAX_QVEL is False for a NaN or
        # inf as well, so there is no separate finiteness test of qvel
        code = K.post_step(self._warn, self._RESET_WARNING_ARR, self._qpos, self._qvel, self.MAX_QVEL, self._sd,
                           self.s_grf.start, self._load_thr2, self.stance, self.loaded, self.loaded_servo)
        self.after_check(code)

    def after_check(self, code: int) -> None:
        """What :meth:`check` does with its kernel's code: new gains (1), or SimulationDiverged (< 0).
        (Also for the vector env, whose one kernel call checks all its robots: kernel/batch.py.)"""
        if code == 1:
            self._write_gains()
        elif code <= -1000:
            d = self.data
            raise SimulationDiverged(f"physics diverged at t={d.time:.3f}s (max |qvel|={np.nanmax(np.abs(d.qvel)):.3g})")
        elif code < 0:
            # MuJoCo resets the state itself (time jumps back) after these: the episode cannot go on
            w = -1 - code
            raise SimulationDiverged(f"physics diverged: MuJoCo warning {mujoco.mjtWarning(w).name} "
                                     f"(it resets the state itself) near t={self.data.time:.3f}s")

    # ------------------------------------------------------------------ raw truth (world frame)
    @property
    def time(self) -> float:
        return float(self.data.time)

    def grf(self):
        """(found (6,), force (6,3) on the feet, world, N; pos (6,3) force-weighted contact points)."""
        s = self.data.sensordata[self.s_grf].reshape(6, 7)
        return s[:, 0] > 0, s[:, 1:4], s[:, 4:7]

    def cog(self) -> np.ndarray:
        return self.data.subtree_com[self.torso_id]

    def torso_rot(self) -> np.ndarray:
        return self.data.xmat[self.torso_id].reshape(3, 3)

    def torso_pos(self) -> np.ndarray:
        return self.data.xpos[self.torso_id]

    def platform_rot(self) -> np.ndarray:
        return self.data.xmat[self.platform_id].reshape(3, 3)

    def body_platform_contact(self) -> bool:
        """True when the torso touches the plate (a fall by definition)."""
        return self.data.sensordata[self.s_torso_hit] > 0

    def total_mass(self) -> float:
        return float(self.model.body_subtreemass[self.torso_id])

    # ------------------------------------------------------------------ copies
    def __setstate__(self, state: dict) -> None:
        # a copied or unpickled MjData carries its own copy of the model: re-seat the data on this sim's
        # model, the one that the per-episode edits (friction, payload, stance gains) change
        self.__dict__.update(state)
        data = mujoco.MjData(self.model)
        mujoco.mj_copyData(data, self.model, state["data"])
        self.data = data
        self._bind_views()

    def _bind_views(self) -> None:
        """numpy views of the MjData buffers that the per-tick kernels read and write (views stay valid for
        the MjData's lifetime; rebound whenever ``data`` is replaced): a property access less per use."""
        d = self.data
        self._qpos, self._qvel, self._ctrl, self._sd, self._warn = d.qpos, d.qvel, d.ctrl, d.sensordata, d.warning.number

    # ------------------------------------------------------------------ snapshots
    def copy_data(self) -> mujoco.MjData:
        """A copy of every MjData field (derived quantities and sensors too, unlike :meth:`snapshot`)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_copyData(data, self.model, self.data)
        return data

    def paste_data(self, data: mujoco.MjData) -> None:
        """Put back a :meth:`copy_data` copy (same model)."""
        mujoco.mj_copyData(self.data, self.model, data)

    def snapshot(self) -> SimState:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, buf, spec)
        return SimState(buf, self.stance.copy(), self.servo_target.copy(), self.motor.copy(), self.loaded.copy())

    def restore(self, s: SimState) -> None:
        mujoco.mj_setState(self.model, self.data, s.physics, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.loaded = np.zeros(6, dtype=bool) if s.loaded is None else s.loaded.copy()
        self.set_stance(s.stance)
        self.servo_target[:] = s.servo_target
        self.motor[:] = s.motor
        mujoco.mj_forward(self.model, self.data)
