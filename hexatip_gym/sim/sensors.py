"""Sensor readout as on the real machine (§2.1) and the robot's own state estimate.

Sensors: an IMU (attitude quaternion, angular velocity, linear acceleration — body frame), joint
position/velocity encoders and a 3-D contact-force sensor at each foot.  The foot-force sensor is
reported in the body frame (the robot rotates its sensor frame through the leg kinematics; we skip
that step and add the noise in the body frame).  Noise is zero-mean Gaussian, off by default.

Realism levels (issue #12, :class:`~hexatip_gym.params.NoiseParams`, all off by default — and then no
extra random draw and the readings are unchanged): a constant IMU bias per episode (gyro rad/s and an
attitude rotation, each axis N(0, level²), drawn once by :meth:`SensorSuite.begin_episode` from the env's
generator), a foot-force delay (the force reported at tick n is the one measured at tick n − k; before
k ticks exist, the first one) and foot-force dropout (per foot and tick, with probability p the reading
is lost and the foot's last reported value is held; the episode's first reading is always valid).
Order per tick: delay → white noise → dropout (a held value is a reported one, noise included).

The *estimate* uses only these readings plus the robot's nominal mass model (it does not know the
payload): foot tips from the encoders through eq. (1), the CoG from the link masses at their
kinematic positions, and the contact wrench from the measured foot forces.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexatip_gym.kernel import sense as K
from hexatip_gym.method import kinematics
from hexatip_gym.params import G, NoiseParams, RobotParams
from hexatip_gym.sim.simulator import HexapodSim

# stand-ins for the kernel's arrays whose flag is off (never read, never written)
_E3, _E4, _E6, _E63 = np.zeros(3), np.zeros(4), np.zeros(6), np.zeros((6, 3))
# the reading's fields in the kernel's buffer (K.R_*)
_QUAT, _GYRO, _ACC = slice(K.R_QUAT, K.R_GYRO), slice(K.R_GYRO, K.R_ACC), slice(K.R_ACC, K.R_Q)
_Q, _QD, _FORCE = slice(K.R_Q, K.R_QD), slice(K.R_QD, K.R_FORCE), slice(K.R_FORCE, K.R_FEET)
_FEET, _JAC = slice(K.R_FEET, K.R_JAC), slice(K.R_JAC, K.R_COG)
_COG, _FMEAS = slice(K.R_COG, K.R_FMEAS), slice(K.R_FMEAS, K.R_LEN)
_S63, _S633 = (6, 3), (6, 3, 3)
# Reading's fields in order: their slices of the buffer and their shapes (the vector env's block views)
READING_FIELDS = ((_QUAT, (4,)), (_GYRO, (3,)), (_ACC, (3,)), (_Q, _S63), (_QD, _S63), (_FORCE, _S63),
                  (_FEET, _S63), (_COG, (3,)), (_JAC, _S633))


@dataclass
class Reading:
    quat: np.ndarray        # (4,) body attitude in world, w x y z
    gyro: np.ndarray        # (3,) body frame, rad/s
    acc: np.ndarray         # (3,) body frame, m/s² (specific force)
    q: np.ndarray           # (6,3) joints in foot-space units (θ, q_x, q_z)
    qd: np.ndarray          # (6,3)
    force: np.ndarray       # (6,3) ground reaction on each foot, body frame, N
    feet: np.ndarray | None = None   # (6,3) foot tips, body frame, from the encoders via eq. (1)
    cog: np.ndarray | None = None    # (3,) CoG estimate, body frame
    jac: np.ndarray | None = None    # (6,3,3) leg Jacobians at q


@dataclass(frozen=True)
class SensorSnapshot:
    noise: NoiseParams
    last: Reading | None
    gyro_bias: np.ndarray | None = None      # (3,) rad/s, this episode's
    att_bias: np.ndarray | None = None       # (4,) bias rotation quaternion, this episode's
    force_hist: tuple = ()                   # the last ≤ k+1 measured forces (delay buffer)
    force_held: np.ndarray | None = None     # (6,3) the last reported forces (dropout)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, v1 = a[0], a[1:]
    w2, v2 = b[0], b[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def rotvec_quat(v: np.ndarray) -> np.ndarray:
    """The unit quaternion of a rotation vector (rad)."""
    a = float(np.linalg.norm(v))
    if a == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(a / 2)], np.sin(a / 2) * np.asarray(v) / a])


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


class SensorSuite:
    """Reads the simulator's sensors, adds noise, and computes the robot's own estimate.

    ``last`` is the latest reading: what the robot knows until the next one (readings are never
    modified after they are made, so snapshots share them).
    """

    def __init__(self, sim: HexapodSim, robot: RobotParams, noise: NoiseParams):
        self.sim, self.robot = sim, robot
        self.noise = noise
        self.last: Reading | None = None
        self._clear_realism()
        self.coxa = robot.coxa_positions()
        self.l1 = robot.l1_signed()
        self.l2 = robot.l2
        m_th, m_ca, m_sh = (robot.leg_mass * f for f in robot.leg_mass_split)
        self.m_links = np.array([m_th, m_ca, m_sh])
        self.m_body = robot.body_mass          # nominal model: payload unknown to the robot
        self.m_total = robot.body_mass + 6 * robot.leg_mass
        self.body_com = np.array(robot.body_com_offset)
        m_th, m_ca, m_sh = self.m_links
        my_links = (m_th * 0.5 + m_ca + m_sh) * self.l1                  # (6,) Σ m·y of each leg (constant)
        mz_const = np.full(6, m_th * robot.thigh_com_z + m_ca * (-robot.carriage_com_frac * self.l2)
                           + m_sh * (-self.l2 + robot.shank_com_up))    # (6,) Σ m·z at q_z = 0
        # constant part: body CoM and the coxa offsets of all leg mass
        coxa_m = self.m_body * self.body_com + self.coxa.sum(0) * self.m_links.sum()
        # the estimate's constants in the kernel's layout (kernel/sense.py, G_*)
        self.geom = np.concatenate([self.coxa.ravel(), self.l1, [self.l2, m_ca, m_sh], my_links, mz_const,
                                    coxa_m, [self.m_total]])

    @property
    def noise(self) -> NoiseParams:
        return self._noise

    @noise.setter
    def noise(self, noise: NoiseParams) -> None:
        self._noise = noise
        self._any_noise = any(v > 0 for v in vars(noise).values())
        self._realism = noise.force_delay_ticks > 0 or noise.force_dropout > 0

    def _clear_realism(self) -> None:
        self.gyro_bias: np.ndarray | None = None
        self.att_bias: np.ndarray | None = None
        self.force_hist: tuple = ()
        self.force_held: np.ndarray | None = None

    def begin_episode(self, rng: np.random.Generator) -> None:
        """A new episode under the current ``noise``: empty delay buffer and held values, and this
        episode's IMU bias drawn from ``rng`` (3 draws per bias whose level is > 0; none otherwise)."""
        self._clear_realism()
        nz = self.noise
        if nz.gyro_bias > 0:
            self.gyro_bias = rng.normal(0.0, nz.gyro_bias, 3)
        if nz.attitude_bias_deg > 0:
            self.att_bias = rotvec_quat(rng.normal(0.0, np.radians(nz.attitude_bias_deg), 3))

    def snapshot(self) -> SensorSnapshot:
        # arrays here are never modified in place after they are made: the snapshot shares them
        return SensorSnapshot(self.noise, self.last, self.gyro_bias, self.att_bias, self.force_hist, self.force_held)

    def restore(self, snap: SensorSnapshot) -> None:
        self.noise, self.last = snap.noise, snap.last
        self.gyro_bias, self.att_bias = snap.gyro_bias, snap.att_bias
        self.force_hist, self.force_held = snap.force_hist, snap.force_held

    def read(self, rng: np.random.Generator) -> Reading:
        """A new reading (also ``last``): the random draws here (:meth:`draw`), the rest in one kernel
        (kernel/sense.py's ``sensor_read``: the sensors, the foot forces world → body, biases, noise,
        the delay's and dropout's choice, and the estimate — feet by eq. (1), Jacobians, CoG)."""
        sim = self.sim
        d = sim.data
        buf = K.sensor_read(d.sensordata, sim.sensor_adr, d.xmat[sim.torso_id], *self.draw(rng), self.geom)
        return self.take(buf)

    def draw(self, rng: np.random.Generator) -> tuple:
        """This tick's draws and noise state, the reading kernel's arguments after the sensor block:
        (flags, gyro bias, attitude bias, attitude, gyro, accel, joint and force noise, dropout uniforms,
        dropout probability, held forces, delayed forces).  Arrays whose flag is off are stand-ins that
        the kernel does not read.  (The vector env draws every robot's with this, then reads all of
        them in one kernel call: kernel/batch.py.)"""
        nz = self._noise
        flags = 0
        gb, ab = self.gyro_bias, self.att_bias
        if gb is None:
            gb = _E3
        else:
            flags |= K.F_GYRO_BIAS
        if ab is None:
            ab = _E4
        else:
            flags |= K.F_ATT_BIAS
        delayed, held = _E63, _E63
        if self._realism and nz.force_delay_ticks > 0:
            # the force reported now is the oldest of the last k + 1 measured (this tick's included)
            hist = self.force_hist
            j = len(hist) - nz.force_delay_ticks
            if hist:
                delayed = hist[j if j > 0 else 0]
                flags |= K.F_DELAY
        # this tick's draws, in the fixed order attitude, gyro, accel, joints, forces, dropout (a level of
        # 0 draws nothing): numpy Generator draws, so the same seed gives the same noise in any numerics
        dv = ng = na = _E3
        nq = nf = _E63
        u = _E6
        if self._any_noise:
            if nz.attitude_deg > 0:
                dv = rng.normal(0.0, np.radians(nz.attitude_deg), 3)
                flags |= K.F_ATT_NOISE
            if nz.gyro > 0:
                ng = rng.normal(0.0, nz.gyro, 3)
                flags |= K.F_GYRO_NOISE
            if nz.accel > 0:
                na = rng.normal(0.0, nz.accel, 3)
                flags |= K.F_ACC_NOISE
            if nz.joint > 0:
                nq = rng.normal(0.0, nz.joint, (6, 3))
                flags |= K.F_JOINT_NOISE
            if nz.force_frac > 0:
                nf = rng.normal(0.0, nz.force_frac * self.m_total * G / 6.0, (6, 3))
                flags |= K.F_FORCE_NOISE
        if self._realism and nz.force_dropout > 0 and self.force_held is not None:
            u = rng.random(6)             # (the episode's first reading is always valid)
            held = self.force_held
            flags |= K.F_DROPOUT
        return flags, gb, ab, dv, ng, na, nq, nf, u, float(nz.force_dropout), held, delayed

    def take(self, buf: np.ndarray, rd: Reading | None = None) -> Reading:
        """The reading whose kernel buffer is ``buf`` (R_LEN,), made ``last``, and the delay's and
        dropout's state after it.  The reading's arrays are views of ``buf`` (``rd``: already made, as
        views of the same memory): it belongs to this reading alone (a single env's new buffer, or a row
        of the vector env's buffer of this tick)."""
        if rd is None:
            rd = Reading(buf[_QUAT], buf[_GYRO], buf[_ACC], buf[_Q].reshape(_S63), buf[_QD].reshape(_S63),
                         buf[_FORCE].reshape(_S63), buf[_FEET].reshape(_S63), buf[_COG], buf[_JAC].reshape(_S633))
        if self._realism:
            nz = self._noise
            if nz.force_delay_ticks > 0:      # the measured (pre-delay, noise-free) force joins the buffer
                self.force_hist = (self.force_hist + (buf[_FMEAS].reshape(_S63),))[-(nz.force_delay_ticks + 1):]
            if nz.force_dropout > 0:
                self.force_held = rd.force
        self.last = rd
        return rd

    # ---------------------------------------------------------------- estimate (body frame)
    def feet_body(self, q: np.ndarray) -> np.ndarray:
        """(6,3) foot tips in the body frame from the encoders, eq. (1)."""
        return self.coxa + kinematics.foot_from_q(q, self.l1, self.l2)

    def cog_body(self, q: np.ndarray, c: np.ndarray | None = None, s: np.ndarray | None = None) -> np.ndarray:
        """Whole-robot CoG in the body frame from the nominal mass model and the joint readings.

        Link CoMs (model.py's layout) in the thigh frame before the swing rotation θ about x:
        thigh (0, L1/2, thigh_com_z), carriage (q_x, L1, −carriage_com_frac·L2), shank
        (q_x, L1, −L2 − q_z + shank_com_up); then rotated by θ and offset by the coxa
        (kernel/sense.py's ``_cog_into``; a reading's ``cog`` is the same computation).  ``q`` of another
        dtype (an observation's float32 slice) has its cos θ, sin θ taken in that dtype, as numpy would.
        """
        q = np.asarray(q)
        if c is None and q.dtype != np.float64:
            th = q[:, 0]
            c, s = np.cos(th), np.sin(th)
        have = c is not None
        f64 = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
        return K.cog_from_q(f64(q), f64(c) if have else _E6, f64(s) if have else _E6, have, self.geom)
