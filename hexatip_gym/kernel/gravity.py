"""The stance legs' own weight in their joint forces, from what the robot itself knows.

−Jᵀf (eq. 18's forces mapped to the joints) makes a foot push with f only if the leg's own links weigh
nothing; a 5 t hexapod's legs carry ≈ 1/10 of its mass, so without a gravity term each stance foot also
carries its leg's weight, off the QP's plan. The term here is the generalized gravity force of each
leg's three links (thigh on the hinge θ about x, carriage on the x slide, shank on the −z slide; the
layout of :mod:`hexatip_gym.sim.model` and of the nominal mass model in
:meth:`hexatip_gym.sim.sensors.SensorSuite.cog_body`), with gravity in the body frame from the IMU's
(estimated) attitude and the joints from the encoders — not MuJoCo's ``qfrc_bias``, which reads the true
state and model (privileged).

For a link of mass m at r = R_x(θ)·r₀ from its coxa (r₀ in the unrotated thigh frame) and gravity g_b:
  Q_θ = Σ m (r × g_b)_x = g_z Σ m r_y − g_y Σ m r_z,   Q_x = (m_ca + m_sh) g_x,
  Q_z = m_sh g_b · R_x(0, 0, −1) = m_sh (sin θ g_y − cos θ g_z);
the motors cancel it with −Q (MuJoCo's sign: qfrc_bias = −Q for gravity).
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym.kernel._jit import njit
from hexatip_gym.params import G, RobotParams


def link_model(robot: RobotParams) -> np.ndarray:
    """(6, 6) per leg: Σ m·y₀ (thigh + carriage + shank, unrotated), Σ m·z₀ at q_z = 0, m_ca + m_sh, m_sh,
    and two zeros — the constants :func:`add_stance_gravity` needs (nominal masses: a payload is unknown
    to the robot)."""
    m_th, m_ca, m_sh = (robot.leg_mass * f for f in robot.leg_mass_split)
    l1, l2 = robot.l1_signed(), robot.l2
    out = np.zeros((6, 6))
    out[:, 0] = (0.5 * m_th + m_ca + m_sh) * l1
    out[:, 1] = m_th * robot.thigh_com_z - m_ca * robot.carriage_com_frac * l2 + m_sh * (-l2 + robot.shank_com_up)
    out[:, 2] = m_ca + m_sh
    out[:, 3] = m_sh
    return out


@njit
def add_stance_gravity(motor, stance, q, quat, links, force_limit):
    """``motor`` (6,3) += −Q for the stance legs (``stance`` (6,) bool), then clipped to ±``force_limit``
    (3,); ``q`` (6,3) joint readings, ``quat`` (4,) the IMU attitude (w, x, y, z), ``links``
    :func:`link_model`. In place."""
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    # third row of R (world←body) = body-frame components of world z; g_b = −G · that row
    gx = -G * (2.0 * (qx * qz - qy * qw))
    gy = -G * (2.0 * (qy * qz + qx * qw))
    gz = -G * (1.0 - 2.0 * (qx * qx + qy * qy))
    for i in range(6):
        if not stance[i]:
            continue
        c = math.cos(q[i, 0])
        s = math.sin(q[i, 0])
        my = links[i, 0]
        mz = links[i, 1] - links[i, 3] * q[i, 2]
        sy = my * c - mz * s          # Σ m r_y, rotated by θ
        sz = my * s + mz * c          # Σ m r_z
        tau = (-(gz * sy - gy * sz), -(links[i, 2] * gx), -(links[i, 3] * (s * gy - c * gz)))
        for j in range(3):
            v = motor[i, j] + tau[j]
            lim = force_limit[j]
            motor[i, j] = lim if v > lim else (-lim if v < -lim else v)
