"""Stance force control and swing position control (§4.3, eqs. 16–18).

One control tick (0.02 s, §5.1):

1. Posture error of the body relative to its stance feet, from the encoders only: a ground-fixed
   foot at reference ``p_ref`` appears at ``p ≈ p_ref − d + p_ref × φ`` after a small body motion
   (d, φ); the least-squares fit over the stance feet uses a pseudo-inverse that depends only on the
   references, so it is cached per stance set.
2. Posture PD → desired body acceleration; eq. (16) with ERRATA E6 gives the desired wrench about the
   CoG: ``F = m (a_des − g_b)``, ``T = I α_des + ω × I ω`` (g_b: gravity in the body frame from the IMU).
3. :class:`~hexatip_gym.method.force_qp.ForceQP`'s problem distributes the wrench over the stance feet
   (eqs. 17–18, friction pyramid, unilateral; with the §4.3 stability cone, eqs. 19–24, after a
   recovery leg lands), solved by its backend (DAQP by default).
4. Joint forces ``τ_i = −J_iᵀ f_i`` (the leg pushes on the ground with −f_i).  Swing legs are tracked by
   the simulator's position servos (targets set here).

Numerics 2: steps 1–3's matrices are one compiled kernel (hexatip_gym.kernel.stance.stance_pre, into
the ForceQP's workspace), the solver is called on that workspace, and one kernel takes its answer to
the joint forces (``stance_post``); the pseudo-inverse stays numpy's (cached, not per tick).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from daqp import solve as _daqp_solve

from hexatip_gym.kernel import stance as _kernel
from hexatip_gym.kernel.stance_cone import cone_rows
from hexatip_gym.method import kinematics
from hexatip_gym.method.force_qp import DaqpBackend, ForceQP, QPResult
from hexatip_gym.params import G, ControlParams, RobotParams
from hexatip_gym.method.ground import fit_plane
from hexatip_gym.sim.sensors import Reading
from hexatip_gym.method.stability_cone import solve_with_cone

_NO_VEL = np.zeros((6, 3))          # p_ref_vel = None (at rest), for the kernel
_H0 = np.zeros(24)                  # the cone rows' right-hand side (h = 0)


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
    # the posture fit's pseudo-inverse and the stance mask it is for: while a gait moves the references it
    # lags them (set_references), so a restore must bring back this one, not one rebuilt from the
    # restored references, for the continuation to be the episode's own, bit for bit
    pinv: np.ndarray | None = None
    pinv_key: bytes | None = None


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
        self._pinv_key: bytes | None = None        # the stance mask the posture fit's pseudo-inverse is for
        self._pinv = np.zeros((6, 18))
        self._sets: dict = {}                      # stance mask bytes -> (k, legs, ForceQP's entry, cone rows)
        self._out = np.zeros(_kernel.O_LEN)        # the tick's numbers (kernel.stance's O_* layout)
        self._why = ""                             # the last failed solve's solver status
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
        self._par = self._params()

    def _params(self) -> np.ndarray:
        """The kernel's constants (kernel.stance's P_* layout): posture PD, mass, inertia, the QP's."""
        qp, K = self.qp, _kernel
        par = np.zeros(K.P_LEN)
        par[K.P_KP], par[K.P_KD], par[K.P_M], par[K.P_G] = self.kp, self.kd, self.m, G
        par[K.P_I:K.P_I + 3] = self._inertia
        par[K.P_MU], par[K.P_MG] = qp.mu, qp.mg
        par[K.P_FS] = 0.0 if qp.friction_safety is None else qp.friction_safety
        par[K.P_COEF:K.P_COEF + 12] = qp._qc
        return par

    def __getstate__(self) -> dict:
        # the stance-set cache holds ForceQP's buffers, which a copy of the QP rebuilds (force_qp)
        state = self.__dict__.copy()
        state["_sets"] = {}
        return state

    def set_mass(self, total_mass: float) -> None:
        """Use ``total_mass`` (kg) for the body wrench and the QP's force unit from now on — e.g. the mass
        the robot weighed with its own foot sensors after settling (the payload is not told to it)."""
        self.m = float(total_mass)
        self._qp_args["total_mass"] = self.m
        self.qp = ForceQP(**self._qp_args)
        self._sets = {}
        self._par = self._params()

    # ------------------------------------------------------------------ state
    def snapshot(self) -> StanceSnapshot:
        return StanceSnapshot(self.p_ref.copy(), None if self.p_ref_vel is None else self.p_ref_vel.copy(),
                              self.cone_active, self.cone_status, self.cone_drops, self.qp_failures, self.qp_time,
                              self.last_qp, self._pinv.copy(), self._pinv_key)

    def restore(self, snap: StanceSnapshot) -> None:
        """Continue from ``snap``, the posture fit's pseudo-inverse included (it is kept from the last
        stance-set change, see set_references, so rebuilding it from the restored references would change
        a walking episode's continuation). The QP solver's own state is not restored: "daqp" has none;
        OSQP's warm start then differs."""
        self.p_ref[:] = snap.p_ref
        self.p_ref_vel = None if snap.p_ref_vel is None else snap.p_ref_vel.copy()
        self.cone_active, self.cone_status, self.cone_drops = snap.cone_active, snap.cone_status, snap.cone_drops
        self.qp_failures, self.qp_time, self.last_qp = snap.qp_failures, snap.qp_time, snap.last_qp
        if snap.pinv is None:
            self._pinv_key = None
        else:
            self._pinv, self._pinv_key = snap.pinv.copy(), snap.pinv_key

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

    def _posture_pinv(self, idx: np.ndarray, key: bytes) -> np.ndarray:
        """The posture fit's pseudo-inverse (6, 3k) for the stance feet idx, cached by the stance set."""
        a = np.zeros((3 * len(idx), 6))
        for r, i in enumerate(idx):
            a[3 * r:3 * r + 3, :3] = -np.eye(3)
            a[3 * r:3 * r + 3, 3:] = skew(self.p_ref[i])
        self._pinv = np.linalg.pinv(a)
        self._pinv_key = key
        return self._pinv

    def _stance_set(self, stance: np.ndarray, key: bytes) -> tuple:
        """(k, leg indices, ForceQP's entry of the set, the cone rows' buffer) of a stance mask, cached
        by its bytes."""
        idx = stance.nonzero()[0]
        fe = self.qp._stance(idx) if len(idx) >= 2 else None
        st = self._sets[key] = (len(idx), idx, fe, np.empty((24, 3 * len(idx))))
        return st

    def compute(self, rd: Reading, stance: np.ndarray) -> tuple[np.ndarray, dict]:
        """Joint forces (6,3) for the stance legs (zeros for swing legs) and diagnostics.

        One kernel builds the tick up to the QP's matrices (posture fit → PD → eq. 16 wrench → §4.2
        ground → eqs. 17–18 in the QP's workspace), [one the stability cone's rows], the solver runs on
        the workspace, one kernel takes the forces to τ = −Jᵀf (hexatip_gym.kernel.stance). Cases the
        kernels leave to Python (collinear feet, non-finite data, a cone hull with coincident feet)
        take ForceQP.solve / solve_with_cone with the kernel's wrench.
        """
        key = stance.tobytes()
        st = self._sets.get(key)
        if st is None:
            st = self._stance_set(stance, key)
        k, idx, fe, rows = st
        if k < 2:
            return np.zeros((6, 3)), {"qp_status": "no-stance"}
        if key != self._pinv_key:
            self._posture_pinv(idx, key)
        out, kd, pv = self._out, fe[2], self.p_ref_vel
        t0 = time.perf_counter()
        args = (rd.feet, rd.jac, rd.qd, rd.quat, rd.gyro, rd.cog, self.p_ref, _NO_VEL if pv is None else pv,
                pv is not None, idx, self._pinv, self._par)
        code = _kernel.stance_pre(*args, False, kd.ws, kd.ne, out)
        if code == _kernel.PLANE:                      # numpy's general fit (collinear feet), or its error
            out[_kernel.O_NORMAL:_kernel.O_NORMAL + 3] = fit_plane(rd.feet[idx])[0]
            code = _kernel.stance_pre(*args, True, kd.ws, kd.ne, out)
        kd.owner = None                                # kd now holds this tick's problem, not ForceQP's memo
        motor = np.zeros((6, 3))
        lam = self.cone_lambda
        cone = self.cone_active and k >= 3
        m = 0
        if cone and code == 0 and type(lam) is float:    # §4.3: the cone's rows, plane = the fitted ground
            m = cone_rows(rd.feet, idx, rd.cog, lam, bool(self.cone_per_edge), True,
                          out[_kernel.O_NORMAL:_kernel.O_NORMAL + 3], rows)
            if m > kd.ne:
                m = _kernel.GENERAL                    # (more than ForceQP's n_extra_max: it raises)
            elif m > 0:
                _kernel.put_rows(kd.ws, k, kd.ne, rows, _H0, m, self.qp.mg)
        if code != 0 or m == _kernel.GENERAL or (cone and type(lam) is not float):
            res = self._general(rd, idx, cone, motor)
        else:
            res = self._solve_built(rd, idx, kd, max(m, 0), t0, motor)
            if cone:
                res = self._cone_rules(rd, idx, fe, m, res, motor)
            if res is None:
                res = self._fallback(rd, idx, fe, t0, motor)
        self.last_qp = res
        self.qp_time = res.solve_time_s
        if res.status != "solved":
            self.qp_failures += 1
        return motor, {"qp_status": res.status, "qp_forces": res.forces, "wrench_des": out[:6].copy(),
                       "posture_disp": out[6:12].copy()}

    def _solve_built(self, rd, idx, kd, m, t0, motor) -> QPResult | None:
        """Solve the workspace's problem with m extra rows; its QPResult and motor, or None (failed:
        the reason in self._why)."""
        qp = self.qp
        Acon, bl, bu, _, _ = kd.view(m)
        backend = qp.backend
        if type(backend) is DaqpBackend:               # DaqpBackend.solve, called directly
            sense = backend._sense
            if sense.size < bu.size:
                sense = backend._sense = np.zeros(bu.size, dtype=np.intc)
            x, _, flag, info = _daqp_solve(kd.H, kd.f, Acon, bu, bl, sense[:bu.size], **backend.settings)
            sstat, iters = ("solved" if flag == 1 else f"daqp exitflag {flag}"), int(info["iterations"])
            if flag != 1:
                x = None
        else:
            x, sstat, iters = backend.solve(kd.H, kd.f, Acon, bl, bu)
        if x is not None:
            forces = np.empty((len(idx), 3))
            ok, viol, obj = _kernel.stance_post(x, kd.ws, kd.ne, m, qp.mg, forces, self._out, rd.jac, idx,
                                                self.force_limit, motor)
            if ok and (sstat == "solved" or viol <= 1.0):   # "solved inaccurate": only if feasible to 1 N
                return QPResult(forces, "solved", time.perf_counter() - t0, viol, obj, iters, sstat,
                                float(self._out[_kernel.O_MU]))
        self._why = sstat
        return None

    def _cone_rules(self, rd, idx, fe, m, res, motor) -> QPResult | None:
        """§4.3's cone with its dropping rules (solve_with_cone, then the force-tracking check): the
        result to keep (None: the plain QP failed too) and cone_status / cone_drops."""
        out = self._out
        if m == _kernel.DEGENERATE:
            status = "degenerate-dropped"              # (res: the plain QP, m = 0)
        elif res is None:
            status = "infeasible-dropped"
        elif out[_kernel.O_DEMAND] > 0.0 and out[_kernel.O_LOAD] < 0.5 * out[_kernel.O_DEMAND]:
            status = "collapsed-dropped"               # homogeneous rows held by unloading the feet
        elif out[_kernel.O_FTRACK] > self.control.cone_max_force_error:
            # the cone only redistributes forces; if it keeps the QP from balancing the body (e.g. a
            # steep plate tilts gravity out of the cone) it would topple the robot: drop it this tick
            status = "untrackable-dropped"
        else:
            status = "active"
        self.cone_status = status
        if status != "active":
            self.cone_drops += 1           # infeasible/degenerate/untrackable: solved without the cone
            if m > 0:
                res = self._solve_built(rd, idx, fe[2], 0, time.perf_counter(), motor)
        return res

    def _fallback(self, rd, idx, fe, t0, motor) -> QPResult:
        """ForceQP's flagged fallback on the workspace's problem (the solver failed), and its motor."""
        out, k = self._out, len(idx)
        O = _kernel
        d = out[O.O_D:O.O_D + 3].tolist() if out[O.O_HASD] else None
        res = self.qp._fallback(t0, fe, out[O.O_R:O.O_R + 3 * k].reshape(k, 3).copy(), out[:6].copy(),
                                [tuple(out[O.O_NS:O.O_NS + 3].tolist())], float(out[O.O_MU]), d, None, None,
                                self._why, built=True)
        _kernel.joint_forces(rd.jac, idx, res.forces, self.force_limit, motor)
        return res

    def _general(self, rd, idx, cone, motor) -> QPResult:
        """The tick through ForceQP.solve / solve_with_cone, on the kernel's wrench, r and normal."""
        out, k = self._out, len(idx)
        r = out[_kernel.O_R:_kernel.O_R + 3 * k].reshape(k, 3).copy()
        wrench, normal = out[:6].copy(), out[_kernel.O_NORMAL:_kernel.O_NORMAL + 3].copy()
        if cone:
            res, self.cone_status = solve_with_cone(self.qp, idx, r, wrench, normal, rd.feet[idx], rd.cog,
                                                    self.cone_lambda, tangent=wrench[:3],
                                                    per_edge=self.cone_per_edge, plane_normal=normal)
            if self.cone_status == "active":
                err = np.add.reduce(res.forces, axis=0) - wrench[:3]     # (= forces.sum(axis=0) − F)
                if math.sqrt(err.dot(err)) / self.qp.mg > self.control.cone_max_force_error:
                    res = self.qp.solve(idx, r, wrench, normal, tangent=wrench[:3])
                    self.cone_status = "untrackable-dropped"
            if self.cone_status != "active":
                self.cone_drops += 1
        else:
            res = self.qp.solve(idx, r, wrench, normal, tangent=wrench[:3])
        _kernel.joint_forces(rd.jac, idx, res.forces, self.force_limit, motor)
        return res


def swing_hold_target(robot: RobotParams, leg_idx: int) -> np.ndarray:
    """Joint target that holds a swing leg above its nominal foothold, raised by ``swing_lift``."""
    p = robot.nominal_feet_body()[leg_idx] - robot.coxa_positions()[leg_idx]
    p = p + np.array([0.0, 0.0, robot.swing_lift])
    return kinematics.q_from_foot(p, robot.l1_signed()[leg_idx], robot.l2)
