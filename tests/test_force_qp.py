"""Tests of hexatip_gym.method.force_qp: the foot-force QP of eqs. (17)-(18), ERRATA E5.

The reference optimum is computed here independently of the module: the dense
QP is built from the paper's definitions in kN and metres (the module works in
units of m g and a per-call length scale), solved by DAQP's dense active-set
method and certified by its own KKT conditions.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexatip_gym.method.force_qp import ForceQP, QPResult, QPWeights, tangent_basis

M = 5000.0
G0 = 9.81
MG = M * G0
LEG_ANGLES = np.deg2rad([60.0, 120.0, 180.0, 240.0, 300.0, 0.0])  # an arbitrary hexagonal test layout


# ----------------------------------------------------------------------------- reference
def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def A_matrix(r):
    """eq. (17): A = [[E … E], [skew(r_1) … skew(r_k)]], r_i = P_i − P_G (ERRATA E5)."""
    return np.hstack([np.vstack([np.eye(3), skew(ri)]) for ri in r])


def basis(n):
    """The documented pyramid orientation: t1 = body x (or y if |n_x| > 0.9) projected."""
    a = np.array([0.0, 1.0, 0.0]) if abs(n[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = a - (a @ n) * n
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def constraint_rows(normals, mu, fz_min, fz_max):
    """Rows/bounds (N) of the unilateral limits and the inscribed pyramid |t·f| ≤ (μ/√2) n·f."""
    k = len(normals)
    c = mu / math.sqrt(2.0)
    rows, lo, hi = [], [], []
    for i, n in enumerate(normals):
        t1, t2 = basis(n)
        for v, l_, u_ in ((n, fz_min, fz_max), (t1 - c * n, -np.inf, 0.0), (-t1 - c * n, -np.inf, 0.0),
                          (t2 - c * n, -np.inf, 0.0), (-t2 - c * n, -np.inf, 0.0)):
            row = np.zeros(3 * k)
            row[3 * i:3 * i + 3] = v
            rows.append(row)
            lo.append(l_)
            hi.append(u_)
    return np.array(rows), np.array(lo), np.array(hi)


def reference(r, b, normals, mu=0.8, fz_min_frac=0.0, fz_max_frac=1.0, w=QPWeights(), G=None, h=None):
    """Exact optimum of eq. (17) in kN (independent dense build + DAQP + KKT certificate)."""
    import daqp

    k = len(r)
    normals = np.broadcast_to(np.asarray(normals, float), (k, 3))
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    A = A_matrix(r)
    S = np.diag(w.S)
    W = np.diag(np.tile(w.W_diag, k))
    bk = np.asarray(b, float) / 1e3
    H = 2 * A.T @ S @ A + 2 * w.kappa * W          # eq. (18), in kN
    f = -2 * A.T @ S @ bk
    C, lo, hi = constraint_rows(normals, mu, fz_min_frac * MG / 1e3, fz_max_frac * MG / 1e3)
    if G is not None:
        C = np.vstack([C, G])
        lo = np.concatenate([lo, np.full(len(h), -np.inf)])
        hi = np.concatenate([hi, np.asarray(h) / 1e3])
    x, _, flag, info = daqp.solve(H, f, C, hi, lo, np.zeros(len(hi), dtype=np.intc), primal_tol=1e-10)
    assert flag == 1, f"reference solve failed ({flag})"
    lam = info["lam"]
    # KKT certificate: stationarity, primal feasibility, multiplier signs / complementarity
    assert np.max(np.abs(H @ x + f + C.T @ lam)) < 1e-8 * max(1.0, np.max(np.abs(f)))
    z = C @ x
    assert np.all(z <= hi + 1e-7) and np.all(z >= lo - 1e-7)
    assert np.all((lam <= 1e-9) | (np.abs(z - hi) < 1e-6))
    assert np.all((lam >= -1e-9) | (np.abs(z - lo) < 1e-6))
    return x.reshape(k, 3) * 1e3


def violation(forces, normals, mu, fz_min, fz_max, G=None, h=None):
    k = len(forces)
    normals = np.broadcast_to(np.asarray(normals, float), (k, 3))
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    C, lo, hi = constraint_rows(normals, mu, fz_min, fz_max)
    z = C @ forces.ravel()
    v = max(0.0, np.max(z - hi), np.max(lo - z))
    if G is not None:
        Gn = G / np.linalg.norm(G, axis=1, keepdims=True)
        hn = h / np.linalg.norm(G, axis=1)
        v = max(v, np.max(Gn @ forces.ravel() - hn))
    return v


def obj17(r, b, forces, w=QPWeights()):
    A = A_matrix(r)
    x = forces.ravel()
    res = A @ x - b
    return res @ np.diag(w.S) @ res + w.kappa * x @ np.diag(np.tile(w.W_diag, len(r))) @ x


def random_problem(rng, k, per_foot_normals=False, kind="near_gravity"):
    feet = np.sort(rng.choice(6, k, replace=False))
    ang = LEG_ANGLES[feet] + rng.normal(0, 0.1, k)
    R = rng.uniform(2.0, 3.0, k)
    r = np.c_[R * np.cos(ang), R * np.sin(ang), rng.uniform(-1.9, -1.5, k)]
    r[:, :2] += rng.normal(0, 0.2, 2)                     # CoG off the centroid
    tilt = rng.normal(0, 0.15, 2)
    n = np.array([tilt[0], tilt[1], 1.0])
    n /= np.linalg.norm(n)
    normals = n
    if per_foot_normals:
        normals = n + rng.normal(0, 0.15, (k, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    b = np.r_[MG * n + rng.normal(0, 0.05, 3) * MG, rng.normal(0, 0.05, 3) * MG]
    if kind == "sliding":
        b[:2] += rng.normal(0, 0.5, 2) * MG
    elif kind == "tipping":
        b[3:] += rng.normal(0, 0.3, 3) * MG
    return feet, r, b, normals


@pytest.fixture(scope="module")
def qp():
    return ForceQP(M)


@pytest.fixture(scope="module")
def qpd():
    return ForceQP(M, solver="daqp")


def tripod(R=2.4, z=-1.7, offset=(0.0, 0.0)):
    ang = LEG_ANGLES[[0, 2, 4]]          # legs 1, 3, 5 at 60°, 180°, 300°: 120° apart
    r = np.c_[R * np.cos(ang) - offset[0], R * np.sin(ang) - offset[1], np.full(3, z)]
    return np.array([0, 2, 4]), r


# ----------------------------------------------------------------------------- 1. hand-derived
@pytest.mark.parametrize("solver", ["osqp", "daqp"])
@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.35, -0.2)])
def test_tripod_static_balance(solver, offset):
    feet, r = tripod(offset=offset)
    b = np.array([0.0, 0.0, MG, 0.0, 0.0, 0.0])
    # Static balance of vertical loads: Σ fz = mg, Σ y_i fz_i = 0 (T_x), Σ x_i fz_i = 0 (T_y).
    fz = np.linalg.solve(np.vstack([np.ones(3), r[:, 1], r[:, 0]]), [MG, 0.0, 0.0])
    assert np.all(fz > 0)
    # (a) κ → 0: the QP reproduces the static solution (κ = 1e-7 shrinks loads by ~3e-8)
    tiny = ForceQP(M, solver=solver, weights=QPWeights(kappa=1e-7))
    res = tiny.solve(feet, r, b, np.array([0.0, 0.0, 1.0]))
    assert res.status == "solved"
    assert np.allclose(res.forces[:, :2], 0.0, atol=0.1)
    np.testing.assert_allclose(res.forces[:, 2], fz, rtol=1e-6)
    # (b) default κ: the exact regularised optimum (no constraint active), closed form
    #     x = (AᵀSA + κW)⁻¹AᵀSb, which shrinks the static loads by O(κ/S).
    w = QPWeights()
    A = A_matrix(r)
    S = np.diag(w.S)
    x = np.linalg.solve(A.T @ S @ A + w.kappa * np.eye(9), A.T @ S @ b).reshape(3, 3)
    res = ForceQP(M, solver=solver).solve(feet, r, b, np.array([0.0, 0.0, 1.0]))
    assert res.status == "solved"
    np.testing.assert_allclose(res.forces, x, rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(res.forces[:, 2], fz, rtol=2e-3)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_six_feet_symmetric(solver):
    feet = np.arange(6)
    r = np.c_[2.4 * np.cos(LEG_ANGLES), 2.4 * np.sin(LEG_ANGLES), np.full(6, -1.7)]
    b = np.array([0.0, 0.0, MG, 0.0, 0.0, 0.0])
    res = ForceQP(M, solver=solver, weights=QPWeights(kappa=1e-7)).solve(feet, r, b, [0, 0, 1.0])
    np.testing.assert_allclose(res.forces[:, 2], MG / 6, rtol=1e-6)
    assert np.allclose(res.forces[:, :2], 0.0, atol=0.1)
    # default κ: S_F(6s − mg)² + 6κ s² is minimal at s = (mg/6)/(1 + κ/(6 S_F))
    res = ForceQP(M, solver=solver).solve(feet, r, b, [0, 0, 1.0])
    np.testing.assert_allclose(res.forces[:, 2], MG / 6 / (1 + 1e-3 / 6), rtol=1e-7)


def test_feet_order_and_per_foot_normals(qp):
    feet, r = tripod(offset=(0.2, 0.1))
    b = np.array([0.03 * MG, -0.02 * MG, MG, 0.01 * MG, 0.0, 0.02 * MG])
    normals = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, -0.1, 1.0]])
    res = qp.solve(feet, r, b, normals)
    perm = np.array([2, 0, 1])
    res_p = qp.solve(feet[perm], r[perm], b, normals[perm])
    np.testing.assert_allclose(res_p.forces, res.forces[perm], rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(res.forces, reference(r, b, normals), rtol=1e-6, atol=1e-3)


def test_tangent_basis_orthonormal():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(200, 3))
    n[:5] = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1]]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t1, t2 = tangent_basis(n)
    for u, v in ((t1, t1), (t2, t2)):
        np.testing.assert_allclose(np.sum(u * v, axis=1), 1.0, atol=1e-12)
    for u, v in ((t1, t2), (t1, n), (t2, n)):
        np.testing.assert_allclose(np.sum(u * v, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-12)   # right-handed (t1, t2, n)


# ----------------------------------------------------------------------------- 2. vs exact dense
@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_matches_exact_dense_solve(solver):
    rng = np.random.default_rng(2024)
    q = ForceQP(M, solver=solver)
    worst_err = worst_viol = 0.0
    kinds = ["near_gravity", "sliding", "tipping"]
    routes = []
    for i in range(120):
        k = int(rng.integers(3, 7))
        feet, r, b, n = random_problem(rng, k, per_foot_normals=(i % 4 == 3), kind=kinds[i % 3])
        x_ref = reference(r, b, n)
        res = q.solve(feet, r, b, n)
        assert res.status == "solved", res.solver_status
        assert res.forces.shape == (k, 3)
        err = np.linalg.norm(res.forces - x_ref) / np.linalg.norm(x_ref)
        viol = violation(res.forces, n, 0.8, 0.0, MG)
        worst_err, worst_viol = max(worst_err, err), max(worst_viol, viol)
        assert abs(res.violation_N - viol) < 1e-3
        routes.append(q.last_polish)
    assert worst_viol < 1.0, worst_viol
    assert worst_err < 1e-3, worst_err
    if solver == "osqp":
        # the exact answers come from OSQP (+ certified polish), not from the DAQP safety net
        assert routes.count("daqp") + routes.count("admm") <= 3, routes


def test_osqp_fast_path_matches_public_api(capfd):
    rng = np.random.default_rng(9)
    fast, slow = ForceQP(M), ForceQP(M)
    slow.fast_osqp = False
    slow._setup_osqp()
    assert fast._ext is not None and slow._ext is None
    for i in range(30):
        feet, r, b, n = random_problem(rng, int(rng.integers(3, 7)), kind=("near_gravity", "sliding")[i % 2])
        a, c = fast.solve(feet, r, b, n), slow.solve(feet, r, b, n)
        assert a.status == c.status == "solved"
        np.testing.assert_allclose(a.forces, c.forces, rtol=1e-6, atol=1e-2)
    # no-active-constraint problems: the anchor keeps OSQP from printing (osqp/osqp#785)
    feet, r = tripod()
    for q in (fast, slow):
        q.solve(feet, r, np.r_[0, 0, MG, 0, 0, 0], [0, 0, 1.0])
    assert "Polishing" not in capfd.readouterr().out


def test_fz_limits_and_mu_override():
    rng = np.random.default_rng(5)
    q = ForceQP(M, mu=0.8, fz_min_frac=0.05, fz_max_frac=0.3)
    for _ in range(20):
        feet, r, b, n = random_problem(rng, int(rng.integers(4, 7)), kind="tipping")
        for mu in (None, 0.4):
            m_ = 0.8 if mu is None else mu
            x_ref = reference(r, b, n, mu=m_, fz_min_frac=0.05, fz_max_frac=0.3)
            res = q.solve(feet, r, b, n, mu=mu)
            assert res.status == "solved"
            assert violation(res.forces, n, m_, 0.05 * MG, 0.3 * MG) < 1.0
            assert np.linalg.norm(res.forces - x_ref) / np.linalg.norm(x_ref) < 1e-3


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_fixed_normal_loads(solver):
    """fz_min = fz_max: every stance foot carries exactly that normal load (equality rows)."""
    rng = np.random.default_rng(12)
    q = ForceQP(M, fz_min_frac=0.25, fz_max_frac=0.25, solver=solver)
    for _ in range(10):
        feet, r, b, n = random_problem(rng, 4, kind="sliding")
        res = q.solve(feet, r, b, n)
        assert res.status == "solved"
        np.testing.assert_allclose(res.forces @ n, 0.25 * MG, atol=1.0)
        x_ref = reference(r, b, n, fz_min_frac=0.25, fz_max_frac=0.25)
        assert np.linalg.norm(res.forces - x_ref) / np.linalg.norm(x_ref) < 1e-3


# ----------------------------------------------------------------------------- 3. friction
@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_friction_pyramid_saturates(solver):
    mu = 0.5
    q = ForceQP(M, mu=mu, solver=solver)
    feet = np.arange(6)
    r = np.c_[2.4 * np.cos(LEG_ANGLES), 2.4 * np.sin(LEG_ANGLES), np.full(6, -1.7)]
    b = np.array([0.6 * MG, 0.0, MG, 0.0, 0.0, 0.0])   # asks for fx = 0.6 mg > (μ/√2)·mg
    res = q.solve(feet, r, b, [0.0, 0.0, 1.0])
    assert res.status == "solved"
    f = res.forces
    c = mu / math.sqrt(2.0)
    assert np.all(np.abs(f[:, 0]) <= c * f[:, 2] + 1.0)          # |t1·f| ≤ (μ/√2) n·f
    assert np.all(np.abs(f[:, 1]) <= c * f[:, 2] + 1.0)          # |t2·f| ≤ (μ/√2) n·f
    assert np.all(np.hypot(f[:, 0], f[:, 1]) <= mu * f[:, 2] + 1.0)   # inside the true cone
    np.testing.assert_allclose(f[:, 0], c * f[:, 2], atol=1.0)    # every foot on its facet
    assert f[:, 0].sum() < 0.6 * MG - 0.2 * MG                    # b is NOT tracked
    assert res.violation_N < 1.0
    np.testing.assert_allclose(f, reference(r, b, [0, 0, 1.0], mu=mu), rtol=1e-6, atol=1e-2)


def test_friction_tilted_ground():
    """On a slope the pyramid is in the ground frame: gravity's downhill part is carried."""
    mu = 0.3
    q = ForceQP(M, mu=mu)
    th = np.deg2rad(25.0)                                       # tan 25° > μ/√2: must slide
    n = np.array([np.sin(th), 0.0, np.cos(th)])
    feet = np.arange(6)
    r = np.c_[2.4 * np.cos(LEG_ANGLES), 2.4 * np.sin(LEG_ANGLES), np.full(6, -1.7)]
    b = np.r_[MG * np.array([0.0, 0.0, 1.0]), np.zeros(3)]     # world-vertical support asked
    res = q.solve(feet, r, b, n)
    assert res.status == "solved"
    t1, t2 = tangent_basis(np.tile(n, (6, 1)))
    fn = res.forces @ n
    assert np.all(np.abs(np.sum(res.forces * t1, 1)) <= mu / math.sqrt(2) * fn + 1.0)
    assert np.all(np.abs(np.sum(res.forces * t2, 1)) <= mu / math.sqrt(2) * fn + 1.0)
    np.testing.assert_allclose(res.forces, reference(r, b, n, mu=mu), rtol=1e-5, atol=1e-2)


# ----------------------------------------------------------------------------- 4. warm start
def test_warm_start_equals_cold():
    rng = np.random.default_rng(7)
    warm = ForceQP(M)
    feet6 = np.arange(6)
    r0 = np.c_[2.4 * np.cos(LEG_ANGLES), 2.4 * np.sin(LEG_ANGLES), np.full(6, -1.7)]
    for t in range(60):
        s = t * 0.02
        roll, pitch = 0.25 * math.sin(1.3 * s), 0.15 * math.sin(0.7 * s)
        g_body = np.array([-math.sin(pitch), math.sin(roll), math.cos(roll) * math.cos(pitch)])
        n = g_body + 0.05 * rng.normal(size=3)
        n /= np.linalg.norm(n)
        b = np.r_[MG * g_body, 0.1 * MG * np.array([math.sin(s), math.cos(s), 0.1])]
        r = r0 + np.array([0.1 * math.sin(s), 0.05 * s, 0.0])
        feet = feet6 if (t // 15) % 2 == 0 else np.array([0, 2, 4, 1])   # stance set changes
        idx = feet
        res_w = warm.solve(feet, r[idx], b, n)
        res_c = ForceQP(M).solve(feet, r[idx], b, n)
        assert res_w.status == res_c.status == "solved"
        np.testing.assert_allclose(res_w.forces, res_c.forces, rtol=1e-6, atol=1e-2)


# ----------------------------------------------------------------------------- 5. extra rows
@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_extra_rows_active_and_unused_inactive(solver):
    q = ForceQP(M, solver=solver, n_extra_max=24)
    feet, r = tripod(offset=(0.1, 0.0))
    b = np.array([0.05 * MG, 0.0, MG, 0.0, 0.02 * MG, 0.0])
    n = [0.0, 0.0, 1.0]
    free = q.solve(feet, r, b, n)
    # Cut: limit leg 1's normal force below its unconstrained value (a row on x, in N).
    g = np.zeros(9)
    g[2] = 2.0                                     # row norm 2: h is scaled accordingly
    h_cut = 2.0 * (free.forces[0, 2] - 0.05 * MG)
    rng = np.random.default_rng(3)
    G_unused = rng.normal(size=(23, 9))
    h_unused = G_unused @ free.forces.ravel() + MG * np.linalg.norm(G_unused, axis=1)
    G = np.vstack([g, G_unused])
    h = np.r_[h_cut, h_unused]
    res = q.solve(feet, r, b, n, G=G, h=h)
    assert res.status == "solved"
    x = res.forces.ravel()
    assert abs(g @ x - h_cut) < 1.0                          # the cutting row is active
    assert np.all(G_unused @ x < h_unused - 1.0)             # the others are not
    assert res.violation_N < 1.0
    np.testing.assert_allclose(res.forces, reference(r, b, n, G=G, h=h), rtol=1e-6, atol=1e-2)
    assert np.linalg.norm(res.forces - free.forces) > 0.01 * MG
    # Only the cutting row gives the same answer; rows never leak into the next solve.
    only = q.solve(feet, r, b, n, G=g[None], h=np.array([h_cut]))
    np.testing.assert_allclose(only.forces, res.forces, rtol=1e-6, atol=1e-2)
    again = q.solve(feet, r, b, n)
    np.testing.assert_allclose(again.forces, free.forces, rtol=1e-6, atol=1e-2)


def test_extra_rows_random_cuts():
    rng = np.random.default_rng(11)
    q = ForceQP(M)
    for _ in range(40):
        k = int(rng.integers(3, 7))
        feet, r, b, n = random_problem(rng, k)
        x0 = reference(r, b, n).ravel()                       # optimum without extra rows
        xf = np.outer(np.full(k, MG / k), n).ravel()          # strictly feasible point
        m = int(rng.integers(1, 25))
        G = rng.normal(size=(m, 3 * k))
        gx0, gxf = G @ x0, G @ xf
        # rows that cut x0 off but keep xf feasible; rows that x0 violates not are unused
        h = np.where(gx0 > gxf, gxf + rng.uniform(0.2, 0.8, m) * (gx0 - gxf), gx0 + MG)
        h[m // 2:] = gx0[m // 2:] + MG * np.linalg.norm(G[m // 2:], axis=1)
        res = q.solve(feet, r, b, n, G=G, h=h)
        x_ref = reference(r, b, n, G=G, h=h)
        assert res.status == "solved"
        assert res.violation_N < 1.0
        assert np.linalg.norm(res.forces - x_ref) / np.linalg.norm(x_ref) < 1e-3


# ----------------------------------------------------------------------------- 6. failures
def _check_fallback(res, k):
    assert isinstance(res, QPResult)
    assert res.status == "fallback"
    assert res.forces.shape == (k, 3)
    assert np.all(np.isfinite(res.forces))


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_infeasible_and_nan_fall_back(solver):
    q = ForceQP(M, solver=solver, fz_min_frac=0.2)
    feet, r = tripod()
    b = np.array([0.0, 0.0, MG, 0.0, 0.0, 0.0])
    n = np.array([0.0, 0.0, 1.0])
    # contradictory extra rows: g·x ≤ −1 and −g·x ≤ −1
    g = np.zeros(9)
    g[2] = 1.0
    _check_fallback(q.solve(feet, r, b, n, G=np.vstack([g, -g]), h=np.array([-1.0, -1.0])), 3)
    # Σ n·f ≤ 0.1 mg contradicts n·f_i ≥ 0.2 mg
    G = np.tile([0.0, 0.0, 1.0], 3)[None]
    res = q.solve(feet, r, b, n, G=G, h=np.array([0.1 * MG]))
    _check_fallback(res, 3)
    assert np.all(res.forces @ n >= 0.0)                      # clipped: no pulling feet
    assert res.violation_N > 1.0
    # non-finite data
    for bad in (dict(b=np.r_[np.nan, 0, MG, 0, 0, 0]), dict(b=np.r_[0, 0, np.inf, 0, 0, 0]),
                dict(r=np.where(np.eye(3, dtype=bool), np.nan, r)), dict(n=np.array([0.0, 0.0, 0.0])),
                dict(n=np.array([np.nan, 0.0, 1.0])), dict(G=np.full((1, 9), np.nan), h=np.array([1.0]))):
        args = dict(b=b, r=r, n=n, G=None, h=None) | bad
        _check_fallback(q.solve(feet, args["r"], args["b"], args["n"], G=args["G"], h=args["h"]), 3)
    _check_fallback(q.solve(feet, r, b, n, mu=float("nan")), 3)
    # the solver recovers: the next ordinary problem is solved exactly
    res = q.solve(feet, r, b, n)
    assert res.status == "solved"
    np.testing.assert_allclose(res.forces, reference(r, b, n, fz_min_frac=0.2), rtol=1e-6, atol=1e-2)


def test_fallback_is_regularised_least_squares():
    q = ForceQP(M)
    feet, r = tripod()
    b = np.array([0.02 * MG, 0.0, MG, 0.0, 0.01 * MG, 0.0])
    n = np.array([0.0, 0.0, 1.0])
    g = np.zeros(9)
    g[0] = 1.0
    res = q.solve(feet, r, b, n, G=np.vstack([g, -g]), h=np.array([-1.0, -1.0]))
    assert res.status == "fallback"
    w = QPWeights()
    A = A_matrix(r)
    S = np.diag(w.S)
    x_ls = np.linalg.solve(A.T @ S @ A + w.kappa * np.eye(9), A.T @ S @ b).reshape(3, 3)
    assert np.all(x_ls[:, 2] > 0)                   # nothing to clip in this case
    np.testing.assert_allclose(res.forces, x_ls, rtol=1e-6, atol=1e-3)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from([0.0, np.nan, np.inf, -np.inf, 1e12, -3.0]), min_size=6, max_size=6),
       st.integers(min_value=1, max_value=6))
def test_never_raises_on_numeric_trouble(bvals, k):
    q = _shared_qp()
    rng = np.random.default_rng(k)
    feet, r, b, n = random_problem(rng, k) if k >= 3 else (np.arange(k), rng.normal(size=(k, 3)),
                                                           np.r_[0, 0, MG, 0, 0, 0], np.array([0, 0, 1.0]))
    b = b + np.asarray(bvals)
    res = q.solve(feet, r, b, n)
    assert res.status in ("solved", "fallback")
    assert res.forces.shape == (k, 3) and np.all(np.isfinite(res.forces))
    assert np.all(res.forces @ n > -1.0)                     # no foot pulls on the ground


_QP_CACHE: list = []


def _shared_qp():
    if not _QP_CACHE:
        _QP_CACHE.append(ForceQP(M))
    return _QP_CACHE[0]


def test_no_feet_and_misuse():
    q = _shared_qp()
    res = q.solve(np.array([], dtype=int), np.zeros((0, 3)), np.r_[0, 0, MG, 0, 0, 0], [0, 0, 1.0])
    assert res.status == "fallback" and res.forces.shape == (0, 3)
    feet, r = tripod()
    b = np.r_[0, 0, MG, 0, 0, 0]
    with pytest.raises(ValueError, match="duplicate"):
        q.solve(np.array([0, 0, 2]), r, b, [0, 0, 1.0])
    with pytest.raises(ValueError, match="0..5"):
        q.solve(np.array([0, 2, 6]), r, b, [0, 0, 1.0])
    with pytest.raises(ValueError, match="r must have shape"):
        q.solve(feet, r[:2], b, [0, 0, 1.0])
    with pytest.raises(ValueError, match="normal"):
        q.solve(feet, r, b, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="n_extra_max"):
        q.solve(feet, r, b, [0, 0, 1.0], G=np.zeros((25, 9)), h=np.zeros(25))
    with pytest.raises(ValueError, match="together"):
        q.solve(feet, r, b, [0, 0, 1.0], G=np.zeros((1, 9)))


# ----------------------------------------------------------------------------- 7. constructor
@pytest.mark.parametrize("kwargs, match", [
    (dict(mu=0.0), "mu must be > 0"),
    (dict(mu=-0.5), "mu must be > 0"),
    (dict(mu=float("nan")), "mu must be finite"),
    (dict(fz_min_frac=0.6, fz_max_frac=0.5), "fz_min_frac .* must be <= fz_max_frac"),
    (dict(fz_min_frac=-0.1), "fz_min_frac must be >= 0"),
    (dict(fz_max_frac=0.0), "fz_max_frac must be > 0"),
    (dict(total_mass=-1.0), "total_mass must be > 0"),
    (dict(total_mass=float("nan")), "total_mass must be finite"),
    (dict(g=0.0), "g must be > 0"),
    (dict(weights=QPWeights(S=(1, 1, -1, 10, 10, 10))), "weights.S must be >= 0"),
    (dict(weights=QPWeights(S=(1, 1, 1))), "weights.S must have 6 entries"),
    (dict(weights=QPWeights(kappa=0.0)), "kappa and weights.W_diag must be > 0"),
    (dict(weights=QPWeights(kappa=-1e-3)), "kappa and weights.W_diag must be > 0"),
    (dict(weights=QPWeights(W_diag=(1, -1, 1))), "kappa and weights.W_diag must be > 0"),
    (dict(weights=QPWeights(kappa=float("nan"))), "must be finite"),
    (dict(solver="quadprog"), "solver must be 'osqp' or 'daqp'"),
    (dict(n_extra_max=-1), "n_extra_max must be a non-negative int"),
])
def test_bad_parameters_raise(kwargs, match):
    args = dict(total_mass=M) | kwargs
    with pytest.raises(ValueError, match=match):
        ForceQP(**args)


# ----------------------------------------------------------------------------- 8. eq. 17 == eq. 18
def test_objective_17_equals_18(qp):
    rng = np.random.default_rng(8)
    w = QPWeights()
    for _ in range(20):
        k = int(rng.integers(3, 7))
        feet, r, b, n = random_problem(rng, k, kind="sliding")
        res = qp.solve(feet, r, b, n)
        x = res.forces.ravel()
        A = A_matrix(r)
        S = np.diag(w.S)
        U = 2 * A.T @ S @ A + 2 * w.kappa * np.eye(3 * k)        # eq. (18)
        f = -2 * A.T @ S @ b
        j18 = 0.5 * x @ U @ x + f @ x + b @ S @ b
        j17 = obj17(r, b, res.forces)
        assert j17 == pytest.approx(j18, rel=1e-9, abs=1e-6 * (b @ S @ b))
        assert res.objective == pytest.approx(j17, rel=1e-9)
        assert qp.objective17(r, b, res.forces) == pytest.approx(j17, rel=1e-12)
        # and it is the minimum: the reference optimum has the same value
        assert obj17(r, b, reference(r, b, n)) == pytest.approx(j17, rel=1e-8)


# ----------------------------------------------------------------------------- 9. fast path
def _reference_path(q, feet, r, b, n, mu=None, G=None, h=None, tangent=None):
    """The straightforward (pre-fast-path) construction: _geometry + _dense + DAQP, and the
    violation / objective from _violation_s / _objective_s.  Returns (forces, violation_N, objective)."""
    mu = q.mu if mu is None else mu
    r, b, n = np.asarray(r, float), np.asarray(b, float), np.asarray(n, float)
    L, C, A, S = q._geometry(r, n, mu, tangent)
    b_s = b / q.mg
    b_s[3:] /= L
    Gn = hn = None
    if G is not None:
        Gn, hn = q._normalise_rows(np.asarray(G, float), np.asarray(h, float), q.mg)
    x, st, _ = q._solve_daqp_dense(*q._dense(C, A, S, b_s, Gn, hn))
    assert st == "solved"
    k = len(feet)
    return (x.reshape(k, 3) * q.mg, q._violation_s(C, x.reshape(k, 3), Gn, hn) * q.mg,
            q._objective_s(A, S, b_s, x))


def _fast_path_cases(rng, n_cases):
    for i in range(n_cases):
        k = int(rng.integers(3, 7))
        feet, r, b, n = random_problem(rng, k, per_foot_normals=(i % 4 == 3),
                                       kind=("near_gravity", "sliding", "tipping")[i % 3])
        kw = {}
        if i % 2:
            kw["tangent"] = b[:3] + rng.normal(0, 0.1, 3) * MG
        if i % 7 == 0:
            kw["tangent"] = np.atleast_2d(n)[0].copy()          # degenerate: default basis
        if i % 5 == 1:
            kw["mu"] = 0.5
        if i % 3 == 2:
            m = int(rng.integers(1, 25))
            phi = 2 * np.pi * np.arange(m) / m
            d = np.c_[np.cos(phi), np.sin(phi), np.full(m, -math.tan(math.radians(12.0)))]
            kw["G"], kw["h"] = np.tile(d, (1, k)), np.zeros(m)  # net-force cone, often active
            if i % 4 == 0:
                kw["G"][0], kw["h"][0] = 0.0, 1.0               # a zero row (left unscaled)
        if i % 11 == 5:
            n = n * 3.7                                         # not unit: normalised inside
        yield feet, r, b, n, kw


@pytest.mark.parametrize("cfg", [dict(), dict(fz_min_frac=0.05, fz_max_frac=0.3),
                                 dict(fz_min_frac=0.25, fz_max_frac=0.25)])
def test_fast_path_matches_reference_path(cfg):
    """The preallocated fast path == the straightforward construction to round-off (DAQP, exact)."""
    rng = np.random.default_rng(21)
    q = ForceQP(M, solver="daqp", **cfg)
    for feet, r, b, n, kw in _fast_path_cases(rng, 120):
        for _ in range(2):                                     # 1st: general path, 2nd: fast path
            res = q.solve(feet, r, b, n, **kw)
            assert res.status == "solved"
            x_ref, v_ref, o_ref = _reference_path(q, feet, r, b, n, **kw)
            scale = max(np.linalg.norm(x_ref), 1e-6 * MG)
            assert np.linalg.norm(res.forces - x_ref) <= 1e-9 * scale
            assert abs(res.violation_N - v_ref) < 1e-6
            assert res.objective == pytest.approx(o_ref, rel=1e-9)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_fast_path_is_taken_and_equals_general_path(solver, monkeypatch):
    """A known stance set with plain data skips _solve_general; inputs in other forms (lists,
    tuples, float32, non-contiguous) give the same answer."""
    rng = np.random.default_rng(4)
    q = ForceQP(M, solver=solver)
    feet, r, b, n = random_problem(rng, 4, kind="sliding")
    first = q.solve(feet, r, b, n, tangent=b[:3])
    calls = []
    orig = q._solve_general
    monkeypatch.setattr(q, "_solve_general", lambda *a: calls.append(1) or orig(*a))
    r_nc = np.asfortranarray(r)
    for args in [(feet, r, b, n), (list(feet), r.tolist(), b.tolist(), n.tolist()),
                 (tuple(feet), r_nc, b, n), (feet.astype(np.int32), r, b, n)]:
        res = q.solve(*args, tangent=b[:3])
        assert res.status == "solved"
        np.testing.assert_allclose(res.forces, first.forces, rtol=1e-9, atol=1e-6)
    assert calls == []
    # still validated and still falls back: misuse raises, non-finite data fall back
    with pytest.raises(ValueError, match="r must have shape"):
        q.solve(feet, r[:3], b, n)
    assert q.solve(feet, r, np.r_[np.nan, b[1:]], n).status == "fallback"
    assert len(calls) == 2
    # non-finite tangent: ignored (default pyramid orientation), as documented
    plain = q.solve(feet, r, b, n)
    nan_t = q.solve(feet, r, b, n, tangent=np.array([np.nan, 0.0, 0.0]))
    np.testing.assert_allclose(nan_t.forces, plain.forces, rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_no_state_leaks_between_calls(solver):
    """Buffers are reused per k: changing k, stance sets and the number of extra rows from call
    to call gives the answers of a fresh instance, and results do not alias the buffers."""
    rng = np.random.default_rng(13)
    q = ForceQP(M, solver=solver)
    cases = list(_fast_path_cases(rng, 40))
    out = []
    for feet, r, b, n, kw in cases + cases[::-1]:
        res = q.solve(feet, r, b, n, **kw)
        out.append((res.forces.copy(), res))
    for (x_copy, res), (feet, r, b, n, kw) in zip(out, cases + cases[::-1]):
        np.testing.assert_array_equal(res.forces, x_copy)               # not overwritten later
        fresh = ForceQP(M, solver=solver).solve(feet, r, b, n, **kw)
        assert res.status == fresh.status == "solved"
        if solver == "daqp":                  # stateless: bit-identical (the env's exact replay)
            np.testing.assert_array_equal(res.forces, fresh.forces)
            assert (res.violation_N, res.objective) == (fresh.violation_N, fresh.objective)
        np.testing.assert_allclose(res.forces, fresh.forces, rtol=1e-6, atol=1e-2)   # OSQP: warm start
        assert res.objective == pytest.approx(fresh.objective, rel=1e-7)


def test_kkt_certificate_fast_equals_reference():
    """_kkt_viol (≤ 0 form, used on every OSQP solve) == _kkt_ok, on exact and perturbed (x, y)."""
    import daqp

    rng = np.random.default_rng(17)
    q = ForceQP(M, solver="daqp", fz_min_frac=0.02)
    verdicts = []
    for feet, r, b, n, kw in _fast_path_cases(rng, 60):
        kw.pop("mu", None)
        q.solve(feet, r, b, n, **kw)                            # fills the buffers of k
        kd = q._kdata[len(feet)]
        m = 0 if kw.get("G") is None else len(kw["h"])
        nc = kd.nf + m
        H, f, Acon, bl, bu = kd.H, kd.f, kd.Acon[:nc], kd.bl[:nc], kd.bu[:nc]
        x, _, flag, info = daqp.solve(H, f, Acon, bu, bl, np.zeros(nc, dtype=np.intc), primal_tol=1e-12)
        assert flag == 1
        y = info["lam"]
        for dx, dy in [(0.0, 0.0), (1e-7, 0.0), (0.0, 1e-6), (1e-10, 1e-10)]:
            xp = x + dx * rng.normal(size=x.size)
            yp = y + dy * rng.normal(size=y.size)
            ok = q._kkt_ok(H, f, Acon, bl, bu, xp, yp)
            v = q._kkt_viol(kd, nc, xp, yp)
            assert ok == (v is not None)
            verdicts.append(ok)
            if v is not None:
                z = Acon @ xp
                assert v == pytest.approx(max(0.0, np.max(z - bu), np.max(bl - z)), abs=1e-15)
    assert any(verdicts) and not all(verdicts)


def test_osqp_warm_start_across_stance_sets():
    """Switching stance sets / k re-uses the previous solution per leg: no cold restarts."""
    q, qd = ForceQP(M), ForceQP(M, solver="daqp")
    sets = [np.array([0, 2, 4]), np.array([1, 3, 5]), np.array([0, 2, 3, 5]), np.arange(6)]
    r0 = np.c_[2.4 * np.cos(LEG_ANGLES), 2.4 * np.sin(LEG_ANGLES), np.full(6, -1.7)]
    iters = []
    for t in range(200):
        s = 0.02 * t
        feet = sets[(t // 10) % 4]
        g = np.array([0.1 * math.sin(s), 0.05 * math.cos(s), 1.0])
        g /= np.linalg.norm(g)
        b = np.r_[MG * g, 0.05 * MG * np.array([math.sin(s), math.cos(s), 0.1])]
        res = q.solve(feet, r0[feet], b, g, tangent=b[:3])
        assert res.status == "solved"
        exact = qd.solve(feet, r0[feet], b, g, tangent=b[:3])
        np.testing.assert_allclose(res.forces, exact.forces, rtol=1e-6, atol=1e-2)
        iters.append(res.iterations)
    assert max(iters[10:]) <= 90, iters          # cold restarts need ~110 here


def test_polish_rejects_spurious_active_rows():
    """_polish_kkt on an iterate that wrongly flags an inactive row (slack s at the optimum) as
    active: the forced face needs a wrong-sign multiplier ~ s·λ_min(H); with the certificate's
    tolerance it is dropped again (or, for tiny s, the error stays ~ tol/λ_min)."""
    import daqp

    rng = np.random.default_rng(5)
    q = ForceQP(M, solver="daqp")
    worst = 0.0
    for i in range(20):
        k = int(rng.integers(3, 7))
        feet, r, b, n = random_problem(rng, k, kind=("near_gravity", "sliding", "tipping")[i % 3])
        q.solve(feet, r, b, n)
        kd = q._kdata[k]
        nc = kd.nf
        H, f, Acon, bl, bu = kd.H.copy(), kd.f.copy(), kd.Acon[:nc].copy(), kd.bl[:nc].copy(), kd.bu[:nc].copy()
        x, _, flag, info = daqp.solve(H, f, Acon, bu, bl, np.zeros(nc, dtype=np.intc), primal_tol=1e-12)
        assert flag == 1
        lam, z = info["lam"], Acon @ x
        C = q._C_rows(kd, [tuple(n / np.linalg.norm(n))], q.mu, None)
        for j in np.flatnonzero((lam == 0) & (bu - z > 1e-6)):
            for s in (1e-6, 1e-5, 1e-4):
                bu2 = bu.copy()
                bu2[j] = z[j] + s                     # still inactive: x stays the optimum
                y = lam.copy()
                y[j] = 2 * s                          # ... but the guess says "upper-active"
                xp = q._polish_kkt(H, f, Acon, bl, bu2, C, x, y)
                if xp is not None:
                    worst = max(worst, np.linalg.norm(xp - x) / np.linalg.norm(x))
    assert worst < 1e-4, worst                        # 6e-4 with the former tolerance 1e-7
