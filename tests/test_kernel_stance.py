"""The stance kernels (hexatip_gym.kernel.stance, .stance_cone) against the numpy code they replaced
(tests/reference_stance.py, numerics 1) and against answers derived by hand.

Tolerance: the kernels repeat numerics 1's plain float arithmetic in its order (tangent frames, the
widening, the cone's geometry, the hull) — compared bit for bit — and sum sequentially where numerics 1
called BLAS (posture fit, H = A″ᵀA″, f, the violation and objective, the cone's W·A, the plane's sums),
so those agree to rounding: TOL = 1e-9 relative to the quantity's scale (forces: m g; matrices: their
largest entry) and 1e-9 absolute on O(1) numbers. In practice the differences are ~1e-15.
"""
from __future__ import annotations

import copy
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import reference_stance as ref  # noqa: E402

from hexatip_gym.control.stance import StanceController  # noqa: E402
from hexatip_gym.kernel import stance as K  # noqa: E402
from hexatip_gym.kernel import stance_cone as KC  # noqa: E402
from hexatip_gym.method import fasm, force_qp, ground, stability_cone  # noqa: E402
from hexatip_gym.method.force_qp import ForceQP  # noqa: E402
from hexatip_gym.params import G, ControlParams, RobotParams  # noqa: E402
from hexatip_gym.sim.sensors import Reading  # noqa: E402

TOL = 1e-9
M = 5000.0
MG = M * G
ANG = np.deg2rad([60.0, 120.0, 180.0, 240.0, 300.0, 0.0])
R0 = np.c_[2.4 * np.cos(ANG), 2.4 * np.sin(ANG), np.full(6, -1.7)]


def close(a, b, scale=1.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    fin = np.isfinite(a)
    assert np.all(np.abs(a[fin] - b[fin]) <= TOL * max(scale, 1.0)), np.max(np.abs(a[fin] - b[fin]))


def random_problem(rng, k):
    """A QP problem like bench_qp's ``random`` ones: tilted ground, wrenches near gravity, some asking
    for more friction or larger moments than the feet can give."""
    feet = np.sort(rng.choice(6, k, replace=False))
    r = R0[feet] + np.c_[rng.normal(0, 0.2, (k, 2)), rng.normal(0, 0.1, k)]
    n = np.array([*rng.normal(0, 0.15, 2), 1.0])
    n /= np.linalg.norm(n)
    b = np.r_[MG * n + rng.normal(0, 0.05, 3) * MG, rng.normal(0, 0.05, 3) * MG]
    kind = rng.integers(3)
    if kind == 1:
        b[:2] += rng.normal(0, 0.4, 2) * MG
    elif kind == 2:
        b[3:] += rng.normal(0, 0.3, 3) * MG
    if rng.random() < 0.3:                           # per-foot normals
        n = n + rng.normal(0, 0.05, (k, 3))
    return feet, r, b, n


# ---------------------------------------------------------------------------------------- pieces
def test_tangent_frames_are_numerics_1s_bit_for_bit():
    rng = np.random.default_rng(1)
    for _ in range(300):
        k = int(rng.integers(1, 7))
        n = rng.normal(0, 0.3, (k, 3)) + [0.0, 0.0, 1.0]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        if rng.random() < 0.2:
            n[0] = [0.95, 0.1, math.sqrt(1 - 0.95**2 - 0.01)]          # |n_x| > 0.9: body y projected
        d = [None, rng.normal(size=3), n[0] * 3.0, np.zeros(3), [np.nan, 0, 1]][int(rng.integers(5))]
        new, old = force_qp.tangent_basis(n, d), ref.tangent_basis(n, d)
        for a, b in zip(new, old):
            assert np.array_equal(a, b, equal_nan=True)
    # body x along a (non-unit) normal: t = 0 gives NaN, in both
    for a, b in zip(force_qp.tangent_basis([[0.9, 0.0, 0.0]]), ref.tangent_basis([[0.9, 0.0, 0.0]])):
        assert np.array_equal(a, b, equal_nan=True)


def test_widening_is_numerics_1s_bit_for_bit():
    rng = np.random.default_rng(2)
    q, r = ForceQP(M), ref.ForceQP(M)
    for _ in range(500):
        ns = [force_qp._unit(*v) for v in (rng.normal(0, 0.2, (int(rng.integers(1, 4)), 3)) + [0, 0, 1]).tolist()]
        b = np.r_[MG * rng.normal(0, 0.6, 3) + [0, 0, MG * rng.random()], np.zeros(3)]
        d = None if rng.random() < 0.5 else rng.normal(size=3).tolist()
        assert q._widened(b, ns, 0.64, d) == r._widened(b.tolist(), ns, 0.64, d)


def test_qp_build_matches_numerics_1():
    """The scaled problem in the workspace: foot rows bit for bit, H, f, nsb, G rows to rounding."""
    rng = np.random.default_rng(3)
    for it in range(200):
        k = int(rng.integers(1, 7))
        feet, r, b, n = random_problem(rng, k)
        q, o = ForceQP(M), ref.ForceQP(M)
        G_ = h = None
        if it % 3 == 0:
            G_ = rng.normal(size=(int(rng.integers(1, 25)), 3 * k))
            h = rng.normal(size=G_.shape[0]) * MG
            G_[0] = 0.0                                                 # a zero row: left unscaled
        fe, fo = q._stance(feet), o._stance(feet)
        ns = [force_qp._unit(*v) for v in np.asarray(n).reshape(-1, 3).tolist()]
        d = b[:3].tolist() if it % 2 else None
        m1 = q._build(fe[2], r, b, ns, 0.7, d, G_, h)
        m2 = o._build(fo[2], r, b, ns, 0.7, d, G_, h)
        assert m1 == m2
        a, c = fe[2], fo[2]
        for x, y in ((a.A, c.A), (a.H, c.H), (a.f, c.f), (a.nsb, c.nsb)):
            close(x, y, np.abs(y).max())
        for j in range(5):
            close(a.view(m1)[j], c.view(m2)[j])
        nf = 5 * k
        assert np.array_equal(a.B[:k + nf], c.B[:k + nf])                # foot rows: the same floats


def test_solves_match_numerics_1():
    """ForceQP.solve (kernel build + DAQP + kernel post) against numerics 1's class: status, forces to
    1e-9 m g, violation, objective and the pyramid's μ."""
    rng = np.random.default_rng(4)
    for it in range(400):
        k = int(rng.integers(2, 7))
        feet, r, b, n = random_problem(rng, k)
        kw = dict(tangent=b[:3]) if it % 4 else {}
        if it % 5 == 0:
            kw.update(G=rng.normal(size=(4, 3 * k)) * np.tile([1.0, 1.0, -0.2], k), h=np.zeros(4))
        q, o = ForceQP(M), ref.ForceQP(M)
        a, c = q.solve(feet, r, b, n, **kw), o.solve(feet, r, b, n, **kw)
        assert (a.status, a.iterations, a.solver_status, a.mu_used) == (c.status, c.iterations, c.solver_status,
                                                                        c.mu_used)
        close(a.forces, c.forces, MG)
        close(a.violation_N, c.violation_N, MG)
        close(a.objective, c.objective, MG * MG)
        assert type(a.violation_N) is float and type(a.objective) is float


def test_fallback_and_non_finite_match_numerics_1():
    rng = np.random.default_rng(5)
    feet, r, b, n = random_problem(rng, 4)
    for bad in ("b", "r", "n"):
        rr, bb, nn = r.copy(), b.copy(), np.array(n, float).copy()
        {"b": bb, "r": rr, "n": nn}[bad].flat[1] = np.nan
        a, c = ForceQP(M).solve(feet, rr, bb, nn), ref.ForceQP(M).solve(feet, rr, bb, nn)
        assert a.status == c.status == "fallback" and a.solver_status == c.solver_status
        close(a.forces, c.forces, MG)
    # an infeasible problem (a row Σ f_z ≤ −m g against n·f ≥ 0): the flagged fallback
    kw = dict(G=np.tile([0.0, 0.0, 1.0], (1, 4)), h=np.array([-MG]))
    a, c = ForceQP(M).solve(feet, r, b, n, **kw), ref.ForceQP(M).solve(feet, r, b, n, **kw)
    assert a.status == c.status == "fallback" and a.solver_status == c.solver_status
    close(a.forces, c.forces, MG)
    close(a.violation_N, c.violation_N, MG)


def test_zero_wrench_gives_zero_forces():
    """b = 0: x = 0 is feasible and minimises eq. (17) (both terms vanish only there)."""
    feet, r = np.array([0, 2, 4]), R0[[0, 2, 4]]
    res = ForceQP(M).solve(feet, r, np.zeros(6), [0.0, 0.0, 1.0])
    assert res.status == "solved" and np.abs(res.forces).max() < 1e-9 * MG and res.objective < 1e-6


def test_symmetric_stance_by_hand():
    """Four feet at (±a, ±b, −h), level ground, b = (0, 0, F, 0, 0, 0): by symmetry f_i = (0, 0, c);
    eq. (17) in units of m g is S_z (4c − F)² + 4 κ W_z c², minimal at c = S_z F / (4 S_z + κ W_z)."""
    r = np.array([[1.5, 1.0, -1.7], [-1.5, 1.0, -1.7], [-1.5, -1.0, -1.7], [1.5, -1.0, -1.7]])
    res = ForceQP(M).solve(np.arange(4), r, np.array([0.0, 0.0, MG, 0.0, 0.0, 0.0]), [0.0, 0.0, 1.0])
    c = 1.0 * MG / (4.0 + 1e-3)
    close(res.forces, np.tile([0.0, 0.0, c], (4, 1)), MG)


def test_fit_plane_matches_numerics_1():
    rng = np.random.default_rng(6)
    for it in range(400):
        k = int(rng.integers(2, 7))
        p = R0[:k] + rng.normal(0, 0.3, (k, 3))
        if it % 7 == 0:                                  # collinear (x, y): numpy's general fit
            p[:, :2] = np.outer(rng.normal(size=k), [1.0, 0.5])
        if it % 11 == 0:
            p[:, :2] = np.outer(rng.normal(size=k), [1.0, 0.5]) + rng.normal(0, 1e-5, (k, 2))
        a, b = ground.fit_plane(p), ref.fit_plane(p)
        close(a[0], b[0])
        close(a[1], b[1], np.abs(b[1]).max())
    for bad in (np.full((3, 3), np.nan), np.zeros((1, 3)), np.zeros((3, 3))):
        with pytest.raises(ValueError):
            ground.fit_plane(bad)
        with pytest.raises(ValueError):
            ref.fit_plane(bad)
    # by hand: the plane z = 0.1 x − 0.2 y + 3 through four points has normal (−0.1, 0.2, 1)/‖·‖
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    n, c = ground.fit_plane(np.c_[xy, 0.1 * xy[:, 0] - 0.2 * xy[:, 1] + 3.0])
    close(n, np.array([-0.1, 0.2, 1.0]) / math.sqrt(1.05))
    close(c, [0.5, 0.5, 2.95])


# ---------------------------------------------------------------------------------------- the cone
def cone_cases(rng, n_cases):
    for it in range(n_cases):
        k = int(rng.integers(3, 7))
        legs = np.sort(rng.choice(6, k, replace=False))
        P = R0[legs] + np.c_[rng.normal(0, 0.3, (k, 2)), rng.normal(0, 0.1, k)]
        cog = np.r_[rng.normal(0, 0.4, 2), 0.0]
        if it % 13 == 0:
            P[1] = P[0]                                  # coincident feet: the Python geometry decides
        if it % 17 == 0:
            cog[2] = -3.0                                # the CoG below the support plane: degenerate
        if it % 19 == 0:
            P[:, :2] = np.outer(np.arange(k), [1.0, 0.3])  # collinear feet: no support area
        pn = None if it % 3 == 0 else ground.fit_plane(P)[0]
        yield P, cog, pn, bool(it % 2), float(rng.uniform(0.2, 1.2))


def test_hull_is_fasms():
    rng = np.random.default_rng(7)
    for it in range(600):
        k = int(rng.integers(3, 7))
        P = rng.normal(size=(k, 3)) if it % 3 else np.round(rng.normal(size=(k, 3)), 0)   # ties, duplicates
        out = np.empty(2 * k + 2, np.int64)
        m = KC.hull(P, out)
        if m == K.DEGENERATE:                            # every point at one (x, y)
            with pytest.raises(ValueError):
                fasm._support_polygon(P.tolist(), fasm._Z_UP, True)
            continue
        want = fasm._support_polygon(P.tolist(), fasm._Z_UP, True)
        if m >= 3:
            assert out[:m].tolist() == want
        else:                                            # fasm's degenerate-hull handling decides
            assert m == K.GENERAL


def test_cone_rows_match_numerics_1():
    rng = np.random.default_rng(8)
    n_rows = 0
    for P, cog, pn, per_edge, lam in cone_cases(rng, 400):
        try:
            want = ref.cone_rows(P, cog, lam, per_edge=per_edge, plane_normal=pn)
        except stability_cone.DegenerateConeError:
            with pytest.raises(stability_cone.DegenerateConeError):
                stability_cone.cone_rows(P, cog, lam, per_edge=per_edge, plane_normal=pn)
            continue
        got = stability_cone.cone_rows(P, cog, lam, per_edge=per_edge, plane_normal=pn)
        close(got[0], want[0])
        assert np.array_equal(got[1], want[1])
        n_rows += 1
    assert n_rows > 200
    # the square form and misuse stay on the Python path
    P, cog = R0[[0, 2, 4]], np.zeros(3)
    close(stability_cone.cone_rows(P, cog, 0.5, form="square")[0], ref.cone_rows(P, cog, 0.5, form="square")[0])
    with pytest.raises(ValueError, match="lam"):
        stability_cone.cone_rows(P, cog, 0.0)
    with pytest.raises(ValueError, match="plane_normal"):
        stability_cone.cone_rows(P, cog, 0.5, plane_normal=[1.0, 0.0, 0.0])


def test_solve_with_cone_matches_numerics_1():
    rng = np.random.default_rng(9)
    statuses = set()
    for P, cog, pn, per_edge, lam in cone_cases(rng, 200):
        k = len(P)
        feet = np.arange(k)
        b = np.r_[MG * rng.normal(0, 0.2, 3) + [0, 0, MG], rng.normal(0, 0.05, 3) * MG]
        n = ground.fit_plane(P)[0] if pn is None else pn
        kw = dict(tangent=b[:3], per_edge=per_edge, plane_normal=pn)
        a, sa = stability_cone.solve_with_cone(ForceQP(M), feet, P - cog, b, n, P, cog, lam, **kw)
        c, sc = ref.solve_with_cone(ref.ForceQP(M), feet, P - cog, b, n, P, cog, lam, **kw)
        assert same_status(sa, sc) and a.status == c.status
        close(a.forces, c.forces, MG)
        statuses.add(sa)
    assert {"active", "degenerate-dropped"} <= statuses


def same_status(a, b):
    """Cone statuses agree; where the rows leave only x = 0 feasible, DAQP's verdict (infeasible, or
    solved at x ≈ 0, then dropped as collapsed) turns on the last bits of H: both drop the cone."""
    dropped = {"infeasible-dropped", "collapsed-dropped"}
    return a == b or {a, b} <= dropped


# ---------------------------------------------------------------------------------------- the tick
def controller(**kw):
    return StanceController(RobotParams(), ControlParams(), M, **kw)


def reading(rng, c, tilt=0.1):
    """A Reading near standing: feet near their references, joint rates, a tilted attitude."""
    q = np.r_[1.0, rng.normal(0, tilt, 3)]
    q /= np.linalg.norm(q)
    return Reading(quat=q, gyro=rng.normal(0, 0.05, 3), acc=np.zeros(3), q=np.zeros((6, 3)),
                   qd=rng.normal(0, 0.05, (6, 3)), force=np.zeros((6, 3)),
                   feet=c.p_ref + rng.normal(0, 0.03, (6, 3)), cog=rng.normal(0, 0.05, 3),
                   jac=np.eye(3) + rng.normal(0, 0.2, (6, 3, 3)))


def compare_tick(c, o, rd, stance):
    m1, i1 = c.compute(rd, stance)
    m2, i2 = o.compute(rd, stance)
    assert i1["qp_status"] == i2["qp_status"]
    assert same_status(c.cone_status, o.cone_status)
    assert (c.cone_drops, c.qp_failures) == (o.cone_drops, o.qp_failures)
    close(m1, m2, np.abs(m2).max())
    if "qp_forces" in i2:
        close(i1["qp_forces"], i2["qp_forces"], MG)
        close(i1["wrench_des"], i2["wrench_des"], MG)
        close(i1["posture_disp"], i2["posture_disp"])
        close(c.last_qp.mu_used, o.last_qp.mu_used)
        close(c.last_qp.objective, o.last_qp.objective, MG * MG)
    return i1


@pytest.mark.parametrize("cone,per_edge", [(False, False), (True, False), (True, True)])
def test_compute_matches_numerics_1(cone, per_edge):
    rng = np.random.default_rng(10)
    c = controller(cone_per_edge=per_edge)
    o = ref.StanceReference(c)
    c.set_cone(cone)
    o.cone_active = cone
    seen = set()
    for it in range(300):
        stance = rng.random(6) < 0.7
        if it % 10 == 0:
            stance[:] = [True, False, True, False, True, False]
        if it % 25 == 1:                                 # walking: moving references
            pv = rng.normal(0, 0.05, (6, 3))
            c.set_references(c.p_ref, pv)
            o.p_ref_vel = pv.copy()
        rd = reading(rng, c, tilt=0.3 if it % 7 == 0 else 0.1)
        if it % 23 == 0:
            rd.feet[:, :2] = np.outer(np.arange(6) - 2.5, [1.0, 0.2])   # collinear feet: numpy's plane fit
        compare_tick(c, o, rd, stance)
        seen.add(c.cone_status if cone else int(stance.sum()))
    if cone:
        assert "active" in seen and len(seen) >= 2, seen


def test_compute_edge_cases():
    rng = np.random.default_rng(11)
    c = controller()
    o = ref.StanceReference(c)
    rd = reading(rng, c)
    for stance in ([False] * 6, [True] + [False] * 5, [True, False, False, True, False, False]):
        info = compare_tick(c, o, rd, np.array(stance))
    assert info["qp_status"] == "solved"                  # two feet: the ground is +z
    m, info = c.compute(rd, np.zeros(6, bool))
    assert info == {"qp_status": "no-stance"} and not m.any()
    # non-finite joint rates: ForceQP's flagged fallback, as numerics 1
    rd.qd[0, 0] = np.nan
    compare_tick(c, o, rd, np.ones(6, bool))
    rd.feet[0, 0] = np.nan                                 # non-finite feet: fit_plane's error
    with pytest.raises(ValueError, match="finite"):
        c.compute(rd, np.ones(6, bool))


def test_standing_still_by_hand():
    """Feet on their references, no motion, level: the wrench is the weight, F = (0, 0, m g), T = 0,
    and with J = E the joint forces are −f (within the limits)."""
    c = controller()
    z = np.zeros((6, 3))
    rd = Reading(quat=np.array([1.0, 0.0, 0.0, 0.0]), gyro=np.zeros(3), acc=np.zeros(3), q=z, qd=z, force=z,
                 feet=c.p_ref.copy(), cog=np.zeros(3), jac=np.tile(np.eye(3), (6, 1, 1)))
    motor, info = c.compute(rd, np.ones(6, bool))
    assert np.array_equal(info["wrench_des"], [0.0, 0.0, M * G, 0.0, 0.0, 0.0])
    assert np.array_equal(info["posture_disp"], np.zeros(6))
    f = info["qp_forces"]
    assert np.abs(f.sum(axis=0) - [0.0, 0.0, M * G]).max() < 1e-3 * MG   # (eq. 17's κ: just below m g)
    assert np.array_equal(motor, np.clip(-f, -c.force_limit, c.force_limit))


def test_the_tick_is_forceqp_solve_bit_for_bit():
    """The controller's kernel path and ForceQP.solve on the same inputs give the same bits."""
    rng = np.random.default_rng(12)
    c = controller()
    for _ in range(50):
        rd = reading(rng, c)
        stance = rng.random(6) < 0.8
        _, info = c.compute(rd, stance)
        if info["qp_status"] == "no-stance":
            continue
        idx = np.flatnonzero(stance)
        w = info["wrench_des"]
        n = ground.fit_plane(rd.feet[idx])[0] if len(idx) >= 3 else np.array([0.0, 0.0, 1.0])
        res = ForceQP(**c._qp_args).solve(idx, rd.feet[idx] - rd.cog, w, n, tangent=w[:3])
        assert np.array_equal(res.forces, info["qp_forces"])
        assert (res.violation_N, res.objective, res.mu_used) == (c.last_qp.violation_N, c.last_qp.objective,
                                                               c.last_qp.mu_used)


def test_copies_continue_bit_for_bit():
    rng = np.random.default_rng(13)
    c = controller()
    rds = [reading(rng, c) for _ in range(6)]
    stance = np.ones(6, bool)
    c.compute(rds[0], stance)
    for twin in (copy.deepcopy(c), __import__("pickle").loads(__import__("pickle").dumps(c))):
        for rd in rds[1:]:
            m1, _ = twin.compute(rd, stance)
            m2, _ = c.compute(rd, stance)
            assert np.array_equal(m1, m2)
        assert twin.qp.__dict__["_kdata"][6] is not c.qp._kdata[6]


def test_osqp_controller_still_works():
    c = StanceController(RobotParams(), ControlParams(qp_solver="osqp"), M)
    rd = reading(np.random.default_rng(14), c)
    motor, info = c.compute(rd, np.ones(6, bool))
    assert info["qp_status"] == "solved" and np.isfinite(motor).all()
    o = ref.StanceReference(c)
    _, i2 = o.compute(rd, np.ones(6, bool))
    assert np.abs(info["qp_forces"] - i2["qp_forces"]).max() < 0.2          # ADMM's own accuracy (N)


def test_kernel_constants_are_the_modules():
    assert K.RELAX_MARGIN == force_qp.RELAX_MARGIN
    assert K._INV_SQRT2 == force_qp._INV_SQRT2
