"""The one owner of MjModel/MjData: builds the model, runs one control tick, reads the raw truth.

Everything inside :meth:`HexapodSim.tick` is MuJoCo-native (``mj_step`` with ``nstep``): stance legs get
constant joint forces (force control, held over the 0.02 s control period of §5.1) and swing legs are
tracked by MuJoCo position servos evaluated at every physics substep (the drive's inner loop).  Name
lookups happen once in ``__init__``; the hot path only slices preallocated arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hexatip_gym._np import ALL, MAX
from hexatip_gym.sim.model import build_mjcf, solver_tolerance_without_plate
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


def quat_from_rotmat(r: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).ravel())
    return q


def _as_slice(ids: np.ndarray):
    """``ids`` (any shape, C order) as a slice of a flat array when they are consecutive, else flattened:
    ``a[_as_slice(ids)] = v.reshape(-1)`` then writes what ``a[ids] = v`` writes."""
    flat = ids.reshape(-1)
    if flat.size and np.array_equal(flat, np.arange(flat[0], flat[0] + flat.size)):
        return slice(int(flat[0]), int(flat[0]) + flat.size)
    return flat


class HexapodSim:
    # MuJoCo warnings after which it has reset the state itself (or zeroed a control): never a normal score
    _RESET_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                       mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)
    _RESET_WARNING_IDS = tuple(int(w) for w in _RESET_WARNINGS)   # (check(): no enum conversion per tick)

    MAX_QVEL = 50.0   # m/s or rad/s — anything faster is a numerical blow-up for a 5 t machine

    def __init__(self, robot: RobotParams, contact: ContactParams, control: ControlParams,
                 stewart: StewartGeometry | None, terrain=None):
        """``terrain=None``: on the Stewart plate; a :class:`~hexatip_gym.sim.terrain.Terrain`: on fixed
        ground (no platform joint; :meth:`set_platform` is then refused, the "platform" is the static
        terrain body, so its pose is the identity)."""
        self.robot, self.contact, self.control, self.stewart = robot, contact, control, stewart
        self.terrain = terrain
        ratio = control.control_dt / contact.timestep
        self.frame_skip = int(round(ratio))
        if self.frame_skip < 1 or abs(ratio - self.frame_skip) > 1e-6:
            raise ValueError(f"control_dt {control.control_dt} must be a whole multiple of timestep {contact.timestep}")
        self.xml = build_mjcf(robot, contact, stewart, terrain)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        solver_tolerance_without_plate(self.model)   # solver tolerance at the robot's scale, not the plate's
        self.data = mujoco.MjData(self.model)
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
        # the controls as slices of ctrl when the actuators are contiguous (they are, in leg-joint order):
        # a slice assignment every tick instead of a fancy-index one
        self._motor_ctrl = _as_slice(self.motor_ids)
        self._servo_ctrl = _as_slice(self.servo_ids)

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
        self.kp = np.array(control.swing_kp)
        self.kv = np.array(control.swing_kv)
        self.kv_stance = np.array(control.stance_kv)
        self.stance = np.zeros(6, dtype=bool)
        self.servo_target = np.zeros((6, 3))
        self.motor = np.zeros((6, 3))
        self._base_friction = float(m.geom_friction[self.plate_geom, 0])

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

    def set_stance(self, stance: np.ndarray) -> None:
        """Stance legs: force control plus joint damping only (servo kp = 0, kv = stance_kv), so that a
        stance foot that loses contact cannot run away; swing legs: PD servo (gainprm/biasprm)."""
        self.stance = np.asarray(stance, dtype=bool).copy()
        m = self.model
        swing = ~self.stance
        ids = self.servo_ids
        kp = np.where(swing[:, None], self.kp[None, :], 0.0)
        kv = np.where(swing[:, None], self.kv[None, :], self.kv_stance[None, :])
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
        self.set_stance(stance)
        self.servo_target[:] = q_legs
        self.motor[:] = 0.0
        mujoco.mj_forward(self.model, d)

    # ------------------------------------------------------------------ hot path
    def set_platform(self, rot: np.ndarray, omega_world: np.ndarray) -> None:
        """Prescribe the plate's attitude and angular velocity (ball-joint ω is in the local frame)."""
        if self.pl_qadr is None:
            raise RuntimeError("this simulation stands on fixed terrain: there is no platform to move")
        d = self.data
        d.qpos[self.pl_qadr:self.pl_qadr + 4] = quat_from_rotmat(rot)
        d.qvel[self.pl_vadr:self.pl_vadr + 3] = rot.T @ omega_world

    def tick(self, motor: np.ndarray, servo_target: np.ndarray) -> None:
        """Run one control period. ``motor`` (6,3) joint forces, ``servo_target`` (6,3) joint targets."""
        self.apply(motor, servo_target)
        self.physics()
        self.check()

    # tick() in three parts, for the vector env that runs the physics of many robots in threads
    def apply(self, motor: np.ndarray, servo_target: np.ndarray) -> None:
        """Set the controls of the next tick (the part of :meth:`tick` before ``mj_step``)."""
        d = self.data
        if not (ALL(np.isfinite(motor), None) and ALL(np.isfinite(servo_target), None)):
            # MuJoCo would zero a NaN control silently (mjWARN_BADCTRL) and go on with a wrong force
            raise SimulationDiverged(f"non-finite joint command at t={d.time:.3f}s")
        self.motor[:] = motor
        self.servo_target[:] = servo_target
        d.ctrl[self._motor_ctrl] = self.motor.reshape(-1)
        d.ctrl[self._servo_ctrl] = self.servo_target.reshape(-1)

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
        d = self.data
        counts = d.warning.number.tolist()     # one read of the counters, not one struct per warning
        for w in self._RESET_WARNING_IDS:
            if counts[w] > 0:
                # MuJoCo resets the state itself (time jumps back) after these: the episode cannot go on
                raise SimulationDiverged(f"physics diverged: MuJoCo warning {mujoco.mjtWarning(w).name} "
                                         f"(it resets the state itself) near t={d.time:.3f}s")
        qv = d.qvel
        # max |qvel| < MAX_QVEL is False for a NaN or inf as well: no separate finiteness test of qvel
        if not (ALL(np.isfinite(d.qpos)) and MAX(np.abs(qv)) < self.MAX_QVEL):
            raise SimulationDiverged(f"physics diverged at t={d.time:.3f}s (max |qvel|={np.nanmax(np.abs(qv)):.3g})")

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
        return SimState(buf, self.stance.copy(), self.servo_target.copy(), self.motor.copy())

    def restore(self, s: SimState) -> None:
        mujoco.mj_setState(self.model, self.data, s.physics, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.set_stance(s.stance)
        self.servo_target[:] = s.servo_target
        self.motor[:] = s.motor
        mujoco.mj_forward(self.model, self.data)
