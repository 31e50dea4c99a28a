"""Stance force control and swing position control (§4.3, eqs. 16–18).

One control tick (0.02 s, §5.1):

1. Posture error of the body relative to its stance feet, from the encoders only: a ground-fixed
   foot at reference ``p_ref`` appears at ``p ≈ p_ref − d + p_ref × φ`` after a small body motion
   (d, φ); the least-squares fit over the stance feet uses a pseudo-inverse that depends only on the
   references, so it is cached per stance set.
2. Posture PD → desired body acceleration; eq. (16) with ERRATA E6 gives the desired wrench about the
   CoG: ``F = m (a_des − g_b)``, ``T = I α_des + ω × I ω`` (g_b: gravity in the body frame from the IMU).
3. :class:`~hexatip_gym.method.force_qp.ForceQP` distributes the wrench over the stance feet (eqs. 17–18, friction
   pyramid, unilateral), OSQP set up once and warm-started.
4. Joint forces ``τ_i = −J_iᵀ f_i`` (the leg pushes on the ground with −f_i).  Swing legs are tracked by
   the simulator's position servos (targets set here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexatip_gym._np import EINSUM
from hexatip_gym.method import kinematics
from hexatip_gym.method.force_qp import ForceQP, QPResult
from hexatip_gym.params import G, ControlParams, RobotParams
from hexatip_gym.method.ground import fit_plane
from hexatip_gym.sim.sensors import Reading
from hexatip_gym.method.stability_cone import solve_with_cone


_Z_UP = np.array([0.0, 0.0, 1.0])


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class StanceSnapshot:
    """What :meth:`StanceController.restore` needs to continue from a saved tick."""

    p_ref: np.ndarray
    p_ref_vel: np.ndarray | None
    cone_active: bool
    cone_status: str
    cone_drops: int
    qp_failures: int
    qp_time: float
    last_qp: QPResult | None


class StanceController:
    def __init__(self, robot: RobotParams, control: ControlParams, total_mass: float,
                 mu: float = 0.8, cone_lambda: float = 0.5, cone_per_edge: bool = False):
        self.robot, self.control = robot, control
        self.m = total_mass
        w = 2 * math.pi * control.posture_freq_hz
        self.kp, self.kd = w * w, 2 * control.posture_damping * w
        # nominal inertia about the CoG: body box + legs as point masses at the nominal feet/coxae (assumed)
        sx, sy, sz = robot.body_size
        mb = robot.body_mass
        inertia = mb / 12 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
        mid = 0.5 * (robot.coxa_positions() + robot.nominal_feet_body())
        inertia += robot.leg_mass * np.array([(mid[:, 1]**2 + mid[:, 2]**2).sum(),
                                              (mid[:, 0]**2 + mid[:, 2]**2).sum(),
                                              (mid[:, 0]**2 + mid[:, 1]**2).sum()])
        self.inertia_diag = inertia
        self._inertia = tuple(inertia.tolist())   # the same, as floats for compute()
        self.force_limit = np.array(robot.force_limit)
        qp_mu = control.qp_mu if control.qp_mu is not None else control.qp_mu_scale * mu
        self._qp_args = dict(total_mass=total_mass, mu=qp_mu, fz_min_frac=0.0, fz_max_frac=control.qp_fz_max_frac,
                             solver=control.qp_solver)
        self.qp = ForceQP(**self._qp_args)
        self.l1 = robot.l1_signed()
        self.p_ref = robot.nominal_feet_body().copy()
        self.p_ref_vel: np.ndarray | None = None   # (6,3) reference foot velocities (walking), None = at rest
        self._pinv_key: tuple | None = None
        self._pinv = np.zeros((6, 18))
        self.last_qp: QPResult | None = None
        # §4.3 stability cone, switched on after a recovery leg lands (eqs. 19–24, see stability_cone.py)
        if not cone_lambda > 0:
            raise ValueError(f"cone_lambda (λ, §4.3) must be > 0, got {cone_lambda}")
        self.cone_active = False
        self.cone_lambda, self.cone_per_edge = cone_lambda, cone_per_edge
        self.cone_status = "off"
        self.cone_drops = 0
        self.qp_failures = 0
        self.qp_time = 0.0

    def set_mass(self, total_mass: float) -> None:
        """Use ``total_mass`` (kg) for the body wrench and the QP's force unit from now on — e.g. the mass
        the robot weighed with its own foot sensors after settling (the payload is not told to it)."""
        self.m = float(total_mass)
        self._qp_args["total_mass"] = self.m
        self.qp = ForceQP(**self._qp_args)

    # ------------------------------------------------------------------ state
    def snapshot(self) -> StanceSnapshot:
        return StanceSnapshot(self.p_ref.copy(), None if self.p_ref_vel is None else self.p_ref_vel.copy(),
                              self.cone_active, self.cone_status, self.cone_drops, self.qp_failures, self.qp_time,
                              self.last_qp)

    def restore(self, snap: StanceSnapshot) -> None:
        """Continue from ``snap``.  The posture fit's pseudo-inverse is rebuilt from the restored references
        on the next tick (it is otherwise kept from the last stance-set change, see set_references).
        The QP solver's own state is not restored: "daqp" has none; OSQP's warm start then differs."""
        self.p_ref[:] = snap.p_ref
        self.p_ref_vel = None if snap.p_ref_vel is None else snap.p_ref_vel.copy()
        self.cone_active, self.cone_status, self.cone_drops = snap.cone_active, snap.cone_status, snap.cone_drops
        self.qp_failures, self.qp_time, self.last_qp = snap.qp_failures, snap.qp_time, snap.last_qp
        self._pinv_key = None

    # ------------------------------------------------------------------ references and the cone
    def set_cone(self, active: bool) -> None:
        """Switch the §4.3 stability cone on (after a recovery leg lands) or off."""
        self.cone_active = active

    def set_reference(self, leg_idx: int, p_body: np.ndarray) -> None:
        self.p_ref[leg_idx] = p_body
        self._pinv_key = None

    def set_references(self, p_ref: np.ndarray, p_ref_vel: np.ndarray | None) -> None:
        """Moving stance-foot references for walking (body frame): the posture PD then drives the body
        so that the feet follow ``p_ref`` and their velocities ``p_ref_vel`` (velocity feedforward).

        The posture fit's pseudo-inverse is *not* refreshed here (it is refreshed when the stance set
        changes): its lever arms then lag the moving references by at most one stroke, which only
        changes the PD's coupling, not its set point (feet on their references ⇒ zero error).
        """
        self.p_ref[:] = p_ref
        self.p_ref_vel = p_ref_vel

    def _posture_pinv(self, idx: np.ndarray) -> np.ndarray:
        key = tuple(idx)
        if key != self._pinv_key:
            a = np.zeros((3 * len(idx), 6))
            for r, i in enumerate(idx):
                a[3 * r:3 * r + 3, :3] = -np.eye(3)
                a[3 * r:3 * r + 3, 3:] = skew(self.p_ref[i])
            self._pinv = np.linalg.pinv(a)
            self._pinv_key = key
        return self._pinv

    def compute(self, rd: Reading, stance: np.ndarray) -> tuple[np.ndarray, dict]:
        """Joint forces (6,3) for the stance legs (zeros for swing legs) and diagnostics."""
        idx = stance.nonzero()[0]
        motor = np.zeros((6, 3))
        if len(idx) < 2:
            return motor, {"qp_status": "no-stance"}
        feet = rd.feet[idx]
        pinv = self._posture_pinv(idx)
        disp = pinv @ (feet - self.p_ref[idx]).ravel()
        jac = rd.jac[idx]
        fvel = EINSUM("nij,nj->ni", jac, rd.qd[idx])
        if self.p_ref_vel is not None:
            fvel -= self.p_ref_vel[idx]
        rate = pinv @ fvel.ravel()
        acc = -self.kp * disp - self.kd * rate           # desired (linear, angular) body acceleration
        # the 3-vector algebra on Python floats (numpy scalars cost ~5× more per operation; same IEEE ops)
        qw, qx, qy, qz = rd.quat.tolist()
        # third row of R (world←body) = body-frame components of world z; g_b = −g · that row
        g_body = np.array([-G * (2 * (qx * qz - qy * qw)), -G * (2 * (qy * qz + qx * qw)),
                           -G * (1 - 2 * (qx * qx + qy * qy))])
        w0, w1, w2 = rd.gyro.tolist()
        i0, i1, i2 = self._inertia
        iw0, iw1, iw2 = i0 * w0, i1 * w1, i2 * w2
        wrench = np.empty(6)
        wrench[:3] = self.m * (acc[:3] - g_body)
        # eq. (16) with ERRATA E6: T = I ω̇ + ω × I ω
        wrench[3:] = self.inertia_diag * acc[3:] + (w1 * iw2 - w2 * iw1, w2 * iw0 - w0 * iw2, w0 * iw1 - w1 * iw0)
        normal = fit_plane(feet)[0] if len(idx) >= 3 else _Z_UP   # §4.2 least-squares ground
        if self.cone_active and len(idx) >= 3:
            res, self.cone_status = solve_with_cone(self.qp, idx, feet - rd.cog, wrench, normal, feet, rd.cog,
                                                    self.cone_lambda, tangent=wrench[:3],
                                                    per_edge=self.cone_per_edge, plane_normal=normal)
            if self.cone_status == "active":
                # the cone only redistributes forces; if it keeps the QP from balancing the body (e.g. a
                # steep plate tilts gravity out of the cone) it would topple the robot: drop it this tick
                err = np.add.reduce(res.forces, axis=0) - wrench[:3]     # (= forces.sum(axis=0) − F)
                ftrack = math.sqrt(err.dot(err)) / self.qp.mg            # (= np.linalg.norm, its own formula)
                if ftrack > self.control.cone_max_force_error:
                    res = self.qp.solve(idx, feet - rd.cog, wrench, normal, tangent=wrench[:3])
                    self.cone_status = "untrackable-dropped"
            if self.cone_status != "active":
                self.cone_drops += 1         # infeasible/degenerate/untrackable: solved without the cone
        else:
            res = self.qp.solve(idx, feet - rd.cog, wrench, normal, tangent=wrench[:3])
        self.last_qp = res
        self.qp_time = res.solve_time_s
        if res.status != "solved":
            self.qp_failures += 1
        motor[idx] = -EINSUM("nji,nj->ni", jac, res.forces)   # τ = −Jᵀ f
        np.minimum(motor, self.force_limit, out=motor)
        np.maximum(motor, -self.force_limit, out=motor)
        return motor, {"qp_status": res.status, "qp_forces": res.forces, "wrench_des": wrench, "posture_disp": disp}


def swing_hold_target(robot: RobotParams, leg_idx: int) -> np.ndarray:
    """Joint target that holds a swing leg above its nominal foothold, raised by ``swing_lift``."""
    p = robot.nominal_feet_body()[leg_idx] - robot.coxa_positions()[leg_idx]
    p = p + np.array([0.0, 0.0, robot.swing_lift])
    return kinematics.q_from_foot(p, robot.l1_signed()[leg_idx], robot.l2)
