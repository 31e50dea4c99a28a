"""Leg kinematics of the pantograph leg, paper §2.1, eqs. (1)–(2).

Frames: the coxa frame {B_i} of leg i has the orientation of the body frame {C} (x forward, y left,
z up) and its origin at ``l_i`` in {C}.  The leg has three joints J_i = (J_x, J_z, J_θ):

* ``J_x``: horizontal pantograph actuator, the foot moves ``K_x·J_x`` along x;
* ``J_z``: vertical pantograph actuator, the leg "length" in its plane is ``K_z·J_z + L2``;
* ``J_θ``: swing joint, a rotation about the coxa x axis.

Eq. (1), foot position in {B_i}::

    P_x = K_x J_x
    P_y = L1 cos J_θ + (K_z J_z + L2) sin J_θ
    P_z = L1 sin J_θ − (K_z J_z + L2) cos J_θ

Eq. (1) is the *definition* here.  The printed inverse, eq. (2), is not its inverse (ERRATA E3: the
J_z expression subtracts L2² inside the root and the J_θ expression is not dimensionless).  From (1):
``P_y² + P_z² = L1² + R²`` with ``R = K_z J_z + L2``, so ``R = √(P_y² + P_z² − L1²)``, and rotating
(P_y, P_z) back by −J_θ gives ``J_θ = atan2(P_z L1 + P_y R, P_y L1 − P_z R)``.

MuJoCo joints are kept in *foot-space* units so that the simulated chain reproduces (1) exactly:
``q = (J_θ, K_x J_x, K_z J_z)`` — hinge about x, slide along x, slide along the rotated −z.  Forces on
the real actuators follow from the pantograph ratios: ``F_Jx = K_x F_qx`` and ``F_Jz = K_z F_qz``.
"""
from __future__ import annotations

import math

import numpy as np


def foot_position(jx: float, jz: float, jtheta: float, kx: float, kz: float, l1: float, l2: float) -> np.ndarray:
    """Eq. (1): foot position in the coxa frame from the paper's joint values (m, m, rad)."""
    r = kz * jz + l2
    c, s = math.cos(jtheta), math.sin(jtheta)
    return np.array([kx * jx, l1 * c + r * s, l1 * s - r * c])


def inverse_kinematics(p: np.ndarray, kx: float, kz: float, l1: float, l2: float) -> np.ndarray:
    """Exact inverse of eq. (1) (ERRATA E3), returns (J_x, J_z, J_θ).

    Raises ``ValueError`` when the point is closer to the swing axis than |L1| (no real solution).
    """
    px, py, pz = float(p[0]), float(p[1]), float(p[2])
    rho2 = py * py + pz * pz - l1 * l1
    if not rho2 >= 0.0:
        raise ValueError(f"foot point {p} is within |L1|={abs(l1)} of the swing axis: unreachable")
    r = math.sqrt(rho2)
    jtheta = math.atan2(pz * l1 + py * r, py * l1 - pz * r)
    return np.array([px / kx, (r - l2) / kz, jtheta])


# ---- foot-space form used by the simulator: q = (J_θ, P_x, R − L2) -------------------------------

def foot_from_q(q: np.ndarray, l1: np.ndarray, l2: float, c: np.ndarray | None = None,
                s: np.ndarray | None = None) -> np.ndarray:
    """Vectorised eq. (1) in foot-space joint units. ``q`` is (n,3) = (θ, q_x, q_z), ``l1`` (n,).

    Returns (n,3) foot positions in the coxa frames.  ``c, s`` = cos θ, sin θ when already known.
    """
    qx, qz = q[:, 1], q[:, 2]
    if c is None:
        c, s = np.cos(q[:, 0]), np.sin(q[:, 0])
    r = qz + l2
    out = np.empty((q.shape[0], 3))        # the columns written in place: np.stack costs more than the maths
    out[:, 0] = qx
    out[:, 1] = l1 * c + r * s
    out[:, 2] = l1 * s - r * c
    return out


def jacobian_from_q(q: np.ndarray, l1: np.ndarray, l2: float, c: np.ndarray | None = None,
                    s: np.ndarray | None = None) -> np.ndarray:
    """d foot / d q for each leg, (n,3,3); columns ordered (θ, q_x, q_z) like the MuJoCo joints."""
    qz = q[:, 2]
    if c is None:
        c, s = np.cos(q[:, 0]), np.sin(q[:, 0])
    r = qz + l2
    n = q.shape[0]
    jac = np.zeros((n, 3, 3))
    jac[:, 1, 0] = -l1 * s + r * c
    jac[:, 2, 0] = l1 * c + r * s
    jac[:, 0, 1] = 1.0
    jac[:, 1, 2] = s
    jac[:, 2, 2] = -c
    return jac


def q_from_foot(p: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Inverse of :func:`foot_from_q` for one leg (θ, q_x, q_z)."""
    j = inverse_kinematics(p, 1.0, 1.0, l1, l2)
    return np.array([j[2], j[0], j[1]])
