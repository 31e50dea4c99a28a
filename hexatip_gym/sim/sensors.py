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

import math
from dataclasses import dataclass

import numpy as np

from hexatip_gym._np import SUM
from hexatip_gym.method import kinematics
from hexatip_gym.params import G, NoiseParams, RobotParams
from hexatip_gym.sim.simulator import HexapodSim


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
        l1, l2 = self.l1, self.l2
        self._my_links = (m_th * 0.5 + m_ca + m_sh) * l1
        self._mz_const = np.full(6, m_th * robot.thigh_com_z + m_ca * (-robot.carriage_com_frac * l2) + m_sh * (-l2 + robot.shank_com_up))
        # constant part: body CoM and the coxa offsets of all leg mass
        self._coxa_m = self.m_body * self.body_com + self.coxa.sum(0) * self.m_links.sum()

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
        sim = self.sim
        # one copy of the sensor block, the reading's arrays are views of it (one allocation, not five;
        # the copy belongs to this reading alone, so the in-place noise below touches nothing else)
        sd = sim.data.sensordata.copy()
        quat = sd[sim.s_quat]
        gyro = sd[sim.s_gyro]
        acc = sd[sim.s_acc]
        q = sd[sim.s_q].reshape(6, 3)
        qd = sd[sim.s_qd].reshape(6, 3)
        _, f_world, _ = sim.grf()
        rot = sim.torso_rot()
        force = f_world @ rot            # rows: Rᵀ f  (world → body)
        if self._realism and self.noise.force_delay_ticks > 0:
            self.force_hist = (self.force_hist + (force,))[-(self.noise.force_delay_ticks + 1):]
            force = self.force_hist[0].copy()
        if self.gyro_bias is not None:
            gyro += self.gyro_bias
        if self.att_bias is not None:
            quat = quat_mul(quat, self.att_bias)
            quat /= np.linalg.norm(quat)
        if self._any_noise:
            nz = self.noise
            if nz.attitude_deg > 0:
                dv = rng.normal(0.0, np.radians(nz.attitude_deg), 3)
                # quat ⊗ (1, dv/2): the quaternion product written out on floats (np.cross and
                # np.concatenate cost more than the arithmetic; np.cross's own formula, term for term)
                w1, v1 = quat[0], quat[1:]
                v2 = 0.5 * dv
                a0, a1, a2 = v1.tolist()
                b0, b1, b2 = v2.tolist()
                w = float(w1)
                quat = np.array([w * 1.0 - v1 @ v2,
                                 w * b0 + 1.0 * a0 + (a1 * b2 - a2 * b1),
                                 w * b1 + 1.0 * a1 + (a2 * b0 - a0 * b2),
                                 w * b2 + 1.0 * a2 + (a0 * b1 - a1 * b0)])
                quat /= math.sqrt(quat.dot(quat))          # = np.linalg.norm(quat), its own formula
            if nz.gyro > 0:
                gyro += rng.normal(0.0, nz.gyro, 3)
            if nz.accel > 0:
                acc += rng.normal(0.0, nz.accel, 3)
            if nz.joint > 0:
                q += rng.normal(0.0, nz.joint, (6, 3))
            if nz.force_frac > 0:
                scale = nz.force_frac * self.m_total * G / 6.0
                force = force + rng.normal(0.0, scale, (6, 3))
        if self._realism and self.noise.force_dropout > 0:
            if self.force_held is not None:
                lost = rng.random(6) < self.noise.force_dropout
                if lost.any():
                    force = np.where(lost[:, None], self.force_held, force)
            self.force_held = force
        rd = Reading(quat, gyro, acc, q, qd, force)
        # the kinematic estimate is needed by the controller, the FASM estimate and the policy's
        # observation: compute it once per reading
        c, s = np.cos(q[:, 0]), np.sin(q[:, 0])          # shared by eq. (1), the CoG and the Jacobian
        foot, rd.jac = kinematics.foot_and_jacobian_from_q(q, self.l1, self.l2, c, s)
        rd.feet = self.coxa + foot
        rd.cog = self.cog_body(q, c, s)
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
        (q_x, L1, −L2 − q_z + shank_com_up); then rotated by θ and offset by the coxa.
        """
        qx, qz = q[:, 1], q[:, 2]
        if c is None:
            c, s = np.cos(q[:, 0]), np.sin(q[:, 0])
        m_th, m_ca, m_sh = self.m_links
        # mass-weighted sums over the three links of each leg, in the unrotated thigh frame
        my = self._my_links                                     # (6,) Σ m·y (constant)
        mz = self._mz_const + m_sh * (-qz)                      # (6,) Σ m·z
        mx = (m_ca + m_sh) * qx
        y_r = my * c - mz * s
        z_r = my * s + mz * c
        tot_x = SUM(mx) + self._coxa_m[0]
        tot_y = SUM(y_r) + self._coxa_m[1]
        tot_z = SUM(z_r) + self._coxa_m[2]
        return np.array([tot_x, tot_y, tot_z]) / self.m_total
