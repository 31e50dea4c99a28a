"""Tests of hexatip_gym.method.force_qp: the foot-force QP of eqs. (17)-(18), ERRATA E5.

Everything goes through the public API.  The reference optimum is computed here independently of
the module: the dense QP is built from the paper's definitions in kN and metres (the module works in
units of m g), solved by DAQP's dense active-set method and certified by its own KKT conditions.
"""
from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexatip_gym.method.force_qp import RELAX_MARGIN, ForceQP, QPResult, QPWeights, tangent_basis
from hexatip_gym.params import G as G0

M = 5000.0
MG = M * G0
LEG_ANGLES = np.deg2rad([60.0, 120.0, 180.0, 240.0, 300.0, 0.0])  # an arbitrary hexagonal test layout
SOLVERS = ["daqp", "osqp"]
# the exact eq. (18) problem with the pyramid at μ always (no widening toward the true μ, issue #11)
STRICT = dict(friction_safety=None)
# Elementwise agreement with an exact answer, N.  DAQP is exact; OSQP's ADMM stops at eps = 1e-9
# (in m g) on a problem with λ_max/λ_min ~ 1e5, which leaves up to ~0.1 N in the weakly held
# internal-force directions (module docstring).
ATOL = {"daqp": 1e-2, "osqp": 0.2}


# ----------------------------------------------------------------------------- reference
def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def A_matrix(r):
    """eq. (17): A = [[E … E], [skew(r_1) … skew(r_k)]], r_i = P_i − P_G (ERRATA E5)."""
    return np.hstack([np.vstack([np.eye(3), skew(ri)]) for ri in r])


def bases(normals, d=None):
    """The documented pyramid orientation: t1 = body x (or y if |n_x| > 0.9) projected; with a
    direction d, turned so that d's projection bisects t1 and t2 (unless d is normal to a foot)."""
    if d is not None:
        e = [np.asarray(d, float) - (np.asarray(d, float) @ n) * n for n in normals]
        if all(np.linalg.norm(ei) > 1e-9 for ei in e):
            out = []
            for n, ei in zip(normals, e):
                ei = ei / np.linalg.norm(ei)
                t1 = (ei - np.cross(n, ei)) / math.sqrt(2.0)
                out.append((t1, np.cross(n, t1)))
            return out
    out = []
    for n in normals:
        a = np.array([0.0, 1.0, 0.0]) if abs(n[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
        t1 = a - (a @ n) * n
        t1 /= np.linalg.norm(t1)
        out.append((t1, np.cross(n, t1)))
    return out


def unit_normals(normals, k):
    n = np.broadcast_to(np.asarray(normals, float), (k, 3))
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def constraint_rows(normals, mu, fz_min, fz_max, d=None):
    """Rows/bounds (N) of the unilateral limits and the inscribed pyramid |t·f| ≤ (μ/√2) n·f."""
    k = len(normals)
    c = mu / math.sqrt(2.0)
    rows, lo, hi = [], [], []
    for i, (n, (t1, t2)) in enumerate(zip(normals, bases(normals, d))):
        for v, l_, u_ in ((n, fz_min, fz_max), (t1 - c * n, -np.inf, 0.0), (-t1 - c * n, -np.inf, 0.0),
                          (t2 - c * n, -np.inf, 0.0), (-t2 - c * n, -np.inf, 0.0)):
            row = np.zeros(3 * k)
            row[3 * i:3 * i + 3] = v
            rows.append(row)
            lo.append(l_)
            hi.append(u_)
    return np.array(rows), np.array(lo), np.array(hi)


def reference(r, b, normals, mu=0.8, fz_min_frac=0.0, fz_max_frac=1.0, w=QPWeights(), G=None, h=None,
              tangent=None):
    """Exact optimum of eq. (17) in kN (independent dense build + DAQP + KKT certificate)."""
    import daqp

    k = len(r)
    normals = unit_normals(normals, k)
    A = A_matrix(r)
    S = np.diag(w.S)
    W = np.diag(np.tile(w.W_diag, k))
    bk = np.asarray(b, float) / 1e3
    H = 2 * A.T @ S @ A + 2 * w.kappa * W          # eq. (18), in kN
    f = -2 * A.T @ S @ bk
    C, lo, hi = constraint_rows(normals, mu, fz_min_frac * MG / 1e3, fz_max_frac * MG / 1e3, tangent)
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


def violation(forces, normals, mu, fz_min, fz_max, G=None, h=None, tangent=None):
    """Largest violation (N); extra rows normalised to unit norm (zero rows left as they are)."""
    k = len(forces)
    C, lo, hi = constraint_rows(unit_normals(normals, k), mu, fz_min, fz_max, tangent)
    z = C @ forces.ravel()
    v = max(0.0, np.max(z - hi), np.max(lo - z))
    if G is not None:
        nrm = np.linalg.norm(G, axis=1)
        nrm = np.where(nrm > 1e-12, nrm, 1.0)
        v = max(v, np.max((G @ forces.ravel() - h) / nrm))
    return v


def obj17(r, b, forces, w=QPWeights()):
    A = A_matrix(r)
    x = forces.ravel()
    res = A @ x - b
    return res @ np.diag(w.S) @ res + w.kappa * x @ np.diag(np.tile(w.W_diag, len(r))) @ x


def rel_err(x, x_ref):
    """‖x − x*‖/‖x*‖, with ‖x*‖ floored at 1 N (a cone of extra rows can unload every foot)."""
    return np.linalg.norm(x - x_ref) / max(np.linalg.norm(x_ref), 1.0)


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


def mixed_cases(rng, n_cases):
    """Random problems with every optional input: tangent (also a degenerate one), μ override,
    a net-force cone of extra rows (often active, sometimes with a zero row), non-unit normals."""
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


def tripod(R=2.4, z=-1.7, offset=(0.0, 0.0)):
    ang = LEG_ANGLES[[0, 2, 4]]          # legs 1, 3, 5 at 60°, 180°, 300°: 120° apart
    r = np.c_[R * np.cos(ang) - offset[0], R * np.sin(ang) - offset[1], np.full(3, z)]
    return np.array([0, 2, 4]), r


HEX_R = np.c_[2.4 * np.cos(LEG_ANGLES), 2.4 * np.sin(LEG_ANGLES), np.full(6, -1.7)]


# ----------------------------------------------------------------------------- 1. hand-derived
@pytest.mark.parametrize("solver", SOLVERS)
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
    np.testing.assert_allclose(res.forces, x, rtol=1e-6, atol=ATOL[solver] / 10)
    np.testing.assert_allclose(res.forces[:, 2], fz, rtol=2e-3)
    # force balance: A x tracks b up to the κ-shrinkage
    np.testing.assert_allclose(A @ res.forces.ravel(), b, atol=2e-3 * MG)


@pytest.mark.parametrize("solver", SOLVERS)
def test_six_feet_symmetric(solver):
    feet = np.arange(6)
    b = np.array([0.0, 0.0, MG, 0.0, 0.0, 0.0])
    res = ForceQP(M, solver=solver, weights=QPWeights(kappa=1e-7)).solve(feet, HEX_R, b, [0, 0, 1.0])
    # κ = 1e-7 makes λ_max/λ_min ~ 1e9: OSQP's ADMM gets the loads to 1e-3 only
    np.testing.assert_allclose(res.forces[:, 2], MG / 6, rtol=1e-6 if solver == "daqp" else 1e-3)
    assert np.allclose(res.forces[:, :2], 0.0, atol=0.1)
    # default κ: S_F(6s − mg)² + 6κ s² is minimal at s = (mg/6)/(1 + κ/(6 S_F))
    res = ForceQP(M, solver=solver).solve(feet, HEX_R, b, [0, 0, 1.0])
    np.testing.assert_allclose(res.forces[:, 2], MG / 6 / (1 + 1e-3 / 6), rtol=1e-7 if solver == "daqp" else 1e-5)


def test_feet_order_and_per_foot_normals():
    q = ForceQP(M)
    feet, r = tripod(offset=(0.2, 0.1))
    b = np.array([0.03 * MG, -0.02 * MG, MG, 0.01 * MG, 0.0, 0.02 * MG])
    normals = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, -0.1, 1.0]])
    res = q.solve(feet, r, b, normals)
    perm = np.array([2, 0, 1])
    res_p = q.solve(feet[perm], r[perm], b, normals[perm])
    np.testing.assert_allclose(res_p.forces, res.forces[perm], rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(res.forces, reference(r, b, normals), rtol=1e-6, atol=1e-3)


def test_tangent_basis_orthonormal():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(200, 3))
    n[:5] = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1]]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    for d in (None, np.array([0.3, -1.0, 0.2])):
        t1, t2 = tangent_basis(n, d)
        for u, v in ((t1, t1), (t2, t2)):
            np.testing.assert_allclose(np.sum(u * v, axis=1), 1.0, atol=1e-12)
        for u, v in ((t1, t2), (t1, n), (t2, n)):
            np.testing.assert_allclose(np.sum(u * v, axis=1), 0.0, atol=1e-12)
        np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-12)   # right-handed (t1, t2, n)
        for (a1, a2), c1, c2 in zip(bases(n, d), t1, t2):             # the documented orientation
            np.testing.assert_allclose(np.r_[c1, c2], np.r_[a1, a2], atol=1e-12)
    # with a direction: its projection lies on the bisector of t1 and t2 (a pyramid edge)
    d = np.array([0.3, -1.0, 0.2])
    t1, t2 = tangent_basis(n, d)
    e = d - (n @ d)[:, None] * n
    np.testing.assert_allclose((t1 + t2) / math.sqrt(2.0), e / np.linalg.norm(e, axis=1)[:, None], atol=1e-12)


# ----------------------------------------------------------------------------- 2. vs exact dense
@pytest.mark.parametrize("solver", SOLVERS)
def test_matches_exact_dense_solve(solver):
    rng = np.random.default_rng(2024)
    q = ForceQP(M, solver=solver, **STRICT)
    worst_err = worst_viol = 0.0
    kinds = ["near_gravity", "sliding", "tipping"]
    for i in range(120):
        k = int(rng.integers(3, 7))
        feet, r, b, n = random_problem(rng, k, per_foot_normals=(i % 4 == 3), kind=kinds[i % 3])
        x_ref = reference(r, b, n)
        res = q.solve(feet, r, b, n)
        assert res.status == "solved", res.solver_status
        assert res.forces.shape == (k, 3)
        viol = violation(res.forces, n, 0.8, 0.0, MG)
        worst_err, worst_viol = max(worst_err, rel_err(res.forces, x_ref)), max(worst_viol, viol)
        assert abs(res.violation_N - viol) < 1e-3
    assert worst_viol < 1.0, worst_viol
    assert worst_err < 1e-3, worst_err


@pytest.mark.parametrize("cfg", [dict(), dict(fz_min_frac=0.05, fz_max_frac=0.3),
                                 dict(fz_min_frac=0.25, fz_max_frac=0.25)])
def test_every_input_matches_independent_reference(cfg):
    """Tangent, μ override, extra rows (incl. a zero row), non-unit and per-foot normals: forces,
    violation_N and objective against the independent reference; a repeated call is bit-identical."""
    rng = np.random.default_rng(21)
    q = ForceQP(M, **cfg, **STRICT)
    fz_min, fz_max = cfg.get("fz_min_frac", 0.0), cfg.get("fz_max_frac", 1.0)
    for feet, r, b, n, kw in mixed_cases(rng, 120):
        res = q.solve(feet, r, b, n, **kw)
        assert res.status == "solved", res.solver_status
        mu = kw.get("mu", 0.8)
        x_ref = reference(r, b, n, mu=mu, fz_min_frac=fz_min, fz_max_frac=fz_max, G=kw.get("G"),
                          h=kw.get("h"), tangent=kw.get("tangent"))
        assert rel_err(res.forces, x_ref) < 1e-6
        v = violation(res.forces, n, mu, fz_min * MG, fz_max * MG, kw.get("G"), kw.get("h"), kw.get("tangent"))
        assert abs(res.violation_N - v) < 1e-6 and res.violation_N < 1.0
        assert res.objective == pytest.approx(obj17(r, b, res.forces), rel=1e-9)
        again = q.solve(feet, r, b, n, **kw)
        np.testing.assert_array_equal(again.forces, res.forces)
        assert (again.violation_N, again.objective) == (res.violation_N, res.objective)


def test_input_forms_give_identical_results():
    """Lists, tuples, int32 legs and Fortran-ordered arrays are the same problem, bit for bit; a
    non-finite tangent is ignored (default pyramid orientation), as documented."""
    rng = np.random.default_rng(4)
    q = ForceQP(M)
    feet, r, b, n = random_problem(rng, 4, kind="sliding")
    first = q.solve(feet, r, b, n, tangent=b[:3])
    for args in [(list(feet), r.tolist(), b.tolist(), n.tolist()), (tuple(feet), np.asfortranarray(r), b, n),
                 (feet.astype(np.int32), r, b, n)]:
        res = q.solve(*args, tangent=list(b[:3]))
        assert res.status == "solved"
        np.testing.assert_array_equal(res.forces, first.forces)
    plain = q.solve(feet, r, b, n)
    nan_t = q.solve(feet, r, b, n, tangent=np.array([np.nan, 0.0, 0.0]))
    np.testing.assert_array_equal(nan_t.forces, plain.forces)
    assert q.solve(feet, r, np.r_[np.nan, b[1:]], n).status == "fallback"
    with pytest.raises(ValueError, match="r must have shape"):
        q.solve(feet, r[:3], b, n)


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
            fn = res.forces @ n
            assert np.all(fn >= 0.05 * MG - 1.0) and np.all(fn <= 0.3 * MG + 1.0)
            assert rel_err(res.forces, x_ref) < 1e-6


@pytest.mark.parametrize("solver", SOLVERS)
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
        assert rel_err(res.forces, x_ref) < 1e-3


# ----------------------------------------------------------------------------- 3. friction
@pytest.mark.parametrize("solver", SOLVERS)
def test_friction_pyramid_saturates(solver):
    mu = 0.5
    q = ForceQP(M, mu=mu, solver=solver, **STRICT)
    b = np.array([0.6 * MG, 0.0, MG, 0.0, 0.0, 0.0])   # asks for fx = 0.6 mg > (μ/√2)·mg
    res = q.solve(np.arange(6), HEX_R, b, [0.0, 0.0, 1.0])
    assert res.status == "solved"
    f = res.forces
    c = mu / math.sqrt(2.0)
    assert np.all(np.abs(f[:, 0]) <= c * f[:, 2] + 1.0)          # |t1·f| ≤ (μ/√2) n·f
    assert np.all(np.abs(f[:, 1]) <= c * f[:, 2] + 1.0)          # |t2·f| ≤ (μ/√2) n·f
    assert np.all(np.hypot(f[:, 0], f[:, 1]) <= mu * f[:, 2] + 1.0)   # inside the true cone
    np.testing.assert_allclose(f[:, 0], c * f[:, 2], atol=1.0)    # every foot on its facet
    assert f[:, 0].sum() < 0.6 * MG - 0.2 * MG                    # b is NOT tracked
    assert res.violation_N < 1.0
    np.testing.assert_allclose(f, reference(HEX_R, b, [0, 0, 1.0], mu=mu), rtol=1e-6, atol=ATOL[solver])


def test_friction_tilted_ground():
    """On a slope the pyramid is in the ground frame: gravity's downhill part is carried."""
    mu = 0.3
    q = ForceQP(M, mu=mu, **STRICT)
    th = np.deg2rad(25.0)                                       # tan 25° > μ/√2: must slide
    n = np.array([np.sin(th), 0.0, np.cos(th)])
    b = np.r_[MG * np.array([0.0, 0.0, 1.0]), np.zeros(3)]     # world-vertical support asked
    res = q.solve(np.arange(6), HEX_R, b, n)
    assert res.status == "solved"
    t1, t2 = tangent_basis(np.tile(n, (6, 1)))
    fn = res.forces @ n
    assert np.all(np.abs(np.sum(res.forces * t1, 1)) <= mu / math.sqrt(2) * fn + 1.0)
    assert np.all(np.abs(np.sum(res.forces * t2, 1)) <= mu / math.sqrt(2) * fn + 1.0)
    np.testing.assert_allclose(res.forces, reference(HEX_R, b, n, mu=mu), rtol=1e-5, atol=1e-2)


def test_tangent_direction_gets_full_mu():
    """With tangent = the demanded force, the pyramid edge lies along it: up to μ (not μ/√2) of the
    normal load is carried in that direction, and the result is still inside the true cone."""
    mu = 0.5
    d = np.array([1.0, 0.0, 0.0])           # along t1 of the default pyramid: μ/√2 there
    b = np.r_[0.45 * MG * d + np.array([0, 0, MG]), np.zeros(3)]  # |F_t| = 0.45 mg: μ/√2 < 0.45 < μ
    q = ForceQP(M, mu=mu)
    plain = q.solve(np.arange(6), HEX_R, b, [0, 0, 1.0])
    turned = q.solve(np.arange(6), HEX_R, b, [0, 0, 1.0], tangent=b[:3])
    ratio = lambda res: float(res.forces.sum(axis=0) @ d / res.forces[:, 2].sum())  # noqa: E731
    assert ratio(plain) < mu / math.sqrt(2.0) + 1e-9 < 0.44 < ratio(turned)
    f = turned.forces
    assert np.all(np.hypot(f[:, 0], f[:, 1]) <= mu * f[:, 2] + 1.0)


# ----------------------------------------------------------------------------- 4. warm start, copies
def _control_sequence(n_steps=60, seed=7):
    """A slowly varying control-loop sequence; the stance set changes every 15 ticks."""
    rng = np.random.default_rng(seed)
    for t in range(n_steps):
        s = t * 0.02
        roll, pitch = 0.25 * math.sin(1.3 * s), 0.15 * math.sin(0.7 * s)
        g_body = np.array([-math.sin(pitch), math.sin(roll), math.cos(roll) * math.cos(pitch)])
        n = g_body + 0.05 * rng.normal(size=3)
        n /= np.linalg.norm(n)
        b = np.r_[MG * g_body, 0.1 * MG * np.array([math.sin(s), math.cos(s), 0.1])]
        r = HEX_R + np.array([0.1 * math.sin(s), 0.05 * s, 0.0])
        feet = np.arange(6) if (t // 15) % 2 == 0 else np.array([0, 2, 4, 1])
        kw = {"tangent": b[:3]}
        if t % 3 == 2:                                                 # extra rows now and then
            phi = 2 * np.pi * np.arange(8) / 8
            d = np.c_[np.cos(phi), np.sin(phi), np.full(8, -math.tan(math.radians(12.0)))]
            kw["G"], kw["h"] = np.tile(d, (1, len(feet))), np.zeros(8)
        yield feet, r[feet], b, n, kw


@pytest.mark.parametrize("solver", SOLVERS)
def test_warm_start_equals_cold(solver):
    """One instance through a control sequence == a fresh instance per tick (DAQP: bit for bit)."""
    warm = ForceQP(M, solver=solver)
    iters_warm = iters_cold = 0
    for feet, r, b, n, kw in _control_sequence():
        res_w = warm.solve(feet, r, b, n, **kw)
        res_c = ForceQP(M, solver=solver).solve(feet, r, b, n, **kw)
        assert res_w.status == res_c.status == "solved"
        if solver == "daqp":
            np.testing.assert_array_equal(res_w.forces, res_c.forces)
        np.testing.assert_allclose(res_w.forces, res_c.forces, rtol=1e-6, atol=ATOL[solver])
        iters_warm += res_w.iterations
        iters_cold += res_c.iterations
    if solver == "osqp":
        assert iters_warm < iters_cold                  # the warm start is used


@pytest.mark.parametrize("solver", SOLVERS)
def test_copy_and_pickle_continue_bit_identical(solver):
    """A deep copy or a pickle round trip taken mid-sequence gives exactly the original's next
    solves (forces, status, violation, objective, iterations) — the env's snapshot/replay relies
    on it."""
    seq = list(_control_sequence(40, seed=3))
    q = ForceQP(M, solver=solver)
    for feet, r, b, n, kw in seq[:17]:
        q.solve(feet, r, b, n, **kw)
    copies = [copy.deepcopy(q), pickle.loads(pickle.dumps(q))]
    for feet, r, b, n, kw in seq[17:]:
        ref = q.solve(feet, r, b, n, **kw)
        for c in copies:
            res = c.solve(feet, r, b, n, **kw)
            np.testing.assert_array_equal(res.forces, ref.forces)
            assert ((res.status, res.violation_N, res.objective, res.iterations, res.solver_status)
                    == (ref.status, ref.violation_N, ref.objective, ref.iterations, ref.solver_status))


# ----------------------------------------------------------------------------- 5. extra rows
@pytest.mark.parametrize("solver", SOLVERS)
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
    np.testing.assert_allclose(res.forces, reference(r, b, n, G=G, h=h), rtol=1e-6, atol=ATOL[solver])
    assert np.linalg.norm(res.forces - free.forces) > 0.01 * MG
    # Only the cutting row gives the same answer; rows never leak into the next solve.
    only = q.solve(feet, r, b, n, G=g[None], h=np.array([h_cut]))
    np.testing.assert_allclose(only.forces, res.forces, rtol=1e-6, atol=ATOL[solver])
    again = q.solve(feet, r, b, n)
    np.testing.assert_allclose(again.forces, free.forces, rtol=1e-6, atol=ATOL[solver])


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
        assert res.status == "solved"
        assert res.violation_N < 1.0
        assert rel_err(res.forces, reference(r, b, n, G=G, h=h)) < 1e-6


# ----------------------------------------------------------------------------- 6. failures
def _check_fallback(res, k):
    assert isinstance(res, QPResult)
    assert res.status == "fallback"
    assert res.forces.shape == (k, 3)
    assert np.all(np.isfinite(res.forces))


@pytest.mark.parametrize("solver", SOLVERS)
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
    assert res.violation_N == pytest.approx(violation(res.forces, n, 0.8, 0.2 * MG, MG, G, [0.1 * MG]))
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
    np.testing.assert_allclose(res.forces, reference(r, b, n, fz_min_frac=0.2), rtol=1e-6, atol=ATOL[solver])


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
    assert res.objective == pytest.approx(obj17(r, b, res.forces), rel=1e-9)


def test_fallback_clips_into_the_pyramid():
    """A fallback whose least-squares forces pull and slide: clipped per foot, in the documented
    basis, normal load into [0, fz_max]."""
    mu = 0.3
    q = ForceQP(M, mu=mu, fz_max_frac=0.5, **STRICT)
    feet, r = tripod()
    b = np.array([0.5 * MG, 0.2 * MG, MG, 2.0 * MG, 0.0, 0.0])   # sliding and a large roll moment
    g = np.zeros(9)
    g[0] = 1.0
    res = q.solve(feet, r, b, [0, 0, 1.0], G=np.vstack([g, -g]), h=np.array([-1.0, -1.0]))
    assert res.status == "fallback"
    f = res.forces
    assert np.all(f[:, 2] >= 0.0) and np.all(f[:, 2] <= 0.5 * MG + 1e-6)
    assert np.any(f[:, 2] == 0.0)                                # one foot would pull: unloaded
    c = mu / math.sqrt(2.0)
    assert np.all(np.abs(f[:, :2]) <= c * f[:, 2:] * (1 + 1e-12) + 1e-9)


class _Scripted:
    """A QPBackend returning a fixed answer (to test how ForceQP treats backend results)."""

    name = "scripted"

    def __init__(self, x, status):
        self.x, self.status = x, status

    def solve(self, H, f, A, l, u):
        return self.x, self.status, 7


def test_backend_interface_inaccurate_results():
    """A backend's non-"solved" x is accepted only if feasible to 1 N, else the flagged fallback."""
    feet, r = tripod()
    b = np.array([0.0, 0.0, MG, 0.0, 0.0, 0.0])
    exact = ForceQP(M).solve(feet, r, b, [0, 0, 1.0])
    q = ForceQP(M)
    q.backend = _Scripted(exact.forces.ravel() / q.mg, "solved inaccurate")
    res = q.solve(feet, r, b, [0, 0, 1.0])
    assert (res.status, res.iterations, res.solver_status) == ("solved", 7, "solved inaccurate")
    np.testing.assert_allclose(res.forces, exact.forces, rtol=1e-12)
    pull = exact.forces.copy()
    pull[0, 2] = -10.0                                           # a foot pulling with 10 N
    q.backend = _Scripted(pull.ravel() / q.mg, "solved inaccurate")
    res = q.solve(feet, r, b, [0, 0, 1.0])
    assert res.status == "fallback" and res.solver_status == "solved inaccurate"
    q.backend = _Scripted(None, "primal infeasible")
    assert q.solve(feet, r, b, [0, 0, 1.0]).status == "fallback"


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
    with pytest.raises(ValueError, match="integer"):
        q.solve(np.array([0.0, 2.0, 4.0]), r, b, [0, 0, 1.0])
    with pytest.raises(ValueError, match="r must have shape"):
        q.solve(feet, r[:2], b, [0, 0, 1.0])
    with pytest.raises(ValueError, match="normal"):
        q.solve(feet, r, b, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="n_extra_max"):
        q.solve(feet, r, b, [0, 0, 1.0], G=np.zeros((25, 9)), h=np.zeros(25))
    with pytest.raises(ValueError, match="together"):
        q.solve(feet, r, b, [0, 0, 1.0], G=np.zeros((1, 9)))
    with pytest.raises(ValueError, match="tangent"):
        q.solve(feet, r, b, [0, 0, 1.0], tangent=np.zeros(2))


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


def test_defaults():
    q = ForceQP(M)
    assert q.solver == "daqp" and q.backend.name == "daqp"       # the env's solver
    assert q.g == G0 and q.mg == M * G0


def test_import_does_not_load_osqp_or_scipy():
    """scipy.sparse / osqp are loaded only by the OSQP backend (≈ 0.1 s of import time).  (numba, which
    compiles the QP's kernels, imports scipy's top-level package for its version check: not sparse.)"""
    code = ("import sys, hexatip_gym.method.force_qp as m; m.ForceQP(5000.0).solve([0, 2, 4], "
            "[[1, 2, -1], [-2, 0, -1], [1, -2, -1]], [0, 0, 5e4, 0, 0, 0], [0, 0, 1]); "
            "print(sorted({'scipy.sparse', 'osqp'} & {'.'.join(n.split('.')[:2]) for n in sys.modules}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_osqp_is_quiet(capfd):
    """No constraint active: OSQP must not print (it does with polishing on, osqp/osqp#785)."""
    feet, r = tripod()
    res = ForceQP(M, solver="osqp").solve(feet, r, np.r_[0, 0, MG, 0, 0, 0], [0, 0, 1.0])
    assert res.status == "solved"
    assert capfd.readouterr().out == ""


# ----------------------------------------------------------------------------- 8. eq. 17 == eq. 18
def test_objective_17_equals_18():
    q = ForceQP(M, **STRICT)
    rng = np.random.default_rng(8)
    w = QPWeights()
    for _ in range(20):
        k = int(rng.integers(3, 7))
        feet, r, b, n = random_problem(rng, k, kind="sliding")
        res = q.solve(feet, r, b, n)
        x = res.forces.ravel()
        A = A_matrix(r)
        S = np.diag(w.S)
        U = 2 * A.T @ S @ A + 2 * w.kappa * np.eye(3 * k)        # eq. (18)
        f = -2 * A.T @ S @ b
        j18 = 0.5 * x @ U @ x + f @ x + b @ S @ b
        j17 = obj17(r, b, res.forces)
        assert j17 == pytest.approx(j18, rel=1e-9, abs=1e-6 * (b @ S @ b))
        assert res.objective == pytest.approx(j17, rel=1e-9)
        assert q.objective17(r, b, res.forces) == pytest.approx(j17, rel=1e-12)
        # and it is the minimum: the reference optimum has the same value
        assert obj17(r, b, reference(r, b, n)) == pytest.approx(j17, rel=1e-8)


# ----------------------------------------------------------------------------- 9. buffers
@pytest.mark.parametrize("solver", SOLVERS)
def test_no_state_leaks_between_calls(solver):
    """Buffers are reused per k: changing k, stance sets and the number of extra rows from call
    to call gives the answers of a fresh instance, and results do not alias the buffers."""
    rng = np.random.default_rng(13)
    q = ForceQP(M, solver=solver)
    cases = list(mixed_cases(rng, 40))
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
        np.testing.assert_allclose(res.forces, fresh.forces, rtol=1e-6, atol=ATOL[solver])   # OSQP: warm start
        assert res.objective == pytest.approx(fresh.objective, rel=1e-7)


def test_osqp_matches_exact_solve_on_hard_problems():
    """The OSQP adapter against DAQP's exact solve, 600 hard random problems (tangent, μ, extra
    rows, load limits): where it reports "solved" the violation is < 1 N and the relative error
    < 1e-3; the few that reach OSQP's iteration limit are flagged fallbacks."""
    rng = np.random.default_rng(2025)
    worst_err = worst_viol = 0.0
    n_fallback = n = 0
    for cfg in (dict(), dict(fz_min_frac=0.05, fz_max_frac=0.3)):
        qo, qd = ForceQP(M, solver="osqp", **cfg), ForceQP(M, **cfg)
        for feet, r, b, nrm, kw in mixed_cases(rng, 300):
            exact = qd.solve(feet, r, b, nrm, **kw)
            res = qo.solve(feet, r, b, nrm, **kw)
            assert exact.status == "solved"
            n += 1
            if res.status != "solved":
                n_fallback += 1
                continue
            worst_err = max(worst_err, rel_err(res.forces, exact.forces))
            worst_viol = max(worst_viol, res.violation_N)
    assert worst_viol < 1.0, worst_viol
    assert worst_err < 1e-3, worst_err
    assert n_fallback <= 0.01 * n, n_fallback



# ----------------------------------------------------------------------------- friction where needed (#11)
def _plate_problem(tilt_deg, mu_design=0.64):
    """Tripod 1-3-5-like stance on a plate rolled by tilt about x; the demand is the weight (at rest)."""
    th = math.radians(tilt_deg)
    n = np.array([0.0, -math.sin(th), math.cos(th)])            # plate normal, body frame = world here
    feet = np.array([0, 2, 4])
    r = np.array([[2.49, 1.91, -1.75], [-2.39, 1.91, -1.75], [0.0, -1.894, -1.75]])
    rot = np.array([[1, 0, 0], [0, math.cos(th), -math.sin(th)], [0, math.sin(th), math.cos(th)]])
    r = r @ rot.T
    b = np.r_[0.0, 0.0, MG, 0.0, 0.0, 0.0]
    return feet, r, b, n


def _ratios(forces, n):
    fn = forces @ n
    return np.linalg.norm(forces - fn[:, None] * n, axis=1) / fn


def test_default_path_below_the_design_pyramid_is_the_exact_problem():
    """While the demand's own friction ratio is below μ/(1 + margin) nothing changes: bit-identical to
    the strict problem, mu_used = μ."""
    feet, r, b, n = _plate_problem(25.0)                          # tan 25° = 0.47 < 0.64
    strict = ForceQP(M, mu=0.64, **STRICT).solve(feet, r, b, n, tangent=b[:3])
    res = ForceQP(M, mu=0.64).solve(feet, r, b, n, tangent=b[:3])
    np.testing.assert_array_equal(res.forces, strict.forces)
    assert res.mu_used == 0.64 == strict.mu_used


@pytest.mark.parametrize("tilt", [34.5, 36.0, 37.5])
def test_demand_beyond_the_design_pyramid_widens_it_toward_the_true_mu(tilt):
    """tan(tilt) > 0.64 = 0.8 × 0.8: the strict QP cannot carry the weight (it cuts the demand and
    puts the least-loaded foot on its pyramid); the widened one tracks it with every foot's ratio within
    RELAX_MARGIN of the least possible largest ratio tan(tilt) -- and never above the true μ = 0.8."""
    feet, r, b, n = _plate_problem(tilt)
    rho = math.tan(math.radians(tilt))
    strict = ForceQP(M, mu=0.64, **STRICT).solve(feet, r, b, n, tangent=b[:3])
    res = ForceQP(M, mu=0.64, friction_safety=0.8).solve(feet, r, b, n, tangent=b[:3])
    assert res.status == "solved" and res.violation_N < 1.0
    assert res.mu_used == pytest.approx(min(rho * (1 + RELAX_MARGIN), 0.8), rel=1e-12)
    assert np.linalg.norm(strict.forces.sum(0) - b[:3]) > 0.02 * MG          # strict: not tracked
    assert np.linalg.norm(res.forces.sum(0) - b[:3]) < 1e-3 * MG              # widened: tracked
    ratios = _ratios(res.forces, n)
    assert ratios.max() <= rho * (1 + RELAX_MARGIN) + 1e-6 and ratios.max() <= 0.8 + 1e-9
    assert ratios.max() >= rho - 1e-6                                          # no distribution does better


def test_widening_is_capped_at_the_true_mu_and_continuous():
    q = ForceQP(M, mu=0.64, friction_safety=0.8)
    feet, r, b, n = _plate_problem(45.0)                          # tan 45° = 1 > μ: cannot be held
    res = q.solve(feet, r, b, n, tangent=b[:3])
    assert res.mu_used == pytest.approx(0.8) and _ratios(res.forces, n).max() <= 0.8 + 1e-9
    # c(ρ) is continuous: just below and above the threshold ρ (1 + margin) = μ it is μ
    edge = math.degrees(math.atan(0.64 / (1 + RELAX_MARGIN)))
    for t in (edge - 1e-6, edge + 1e-6):
        assert q.solve(*_plate_problem(t), tangent=b[:3]).mu_used == pytest.approx(0.64, abs=1e-6)
    # no tangent given: the widened pyramid is turned to the demand itself
    res = q.solve(*_plate_problem(36.0))
    assert np.linalg.norm(res.forces.sum(0) - b[:3]) < 1e-3 * MG


def test_friction_safety_is_checked():
    for bad in (0.0, -0.5, 1.5, float("nan")):
        with pytest.raises(ValueError, match="friction_safety"):
            ForceQP(M, friction_safety=bad)
    assert ForceQP(M, friction_safety=1.0).solve(*_plate_problem(45.0)).mu_used == pytest.approx(0.8)


def _fields(res):
    return (res.forces.tobytes(), res.status, res.violation_N, res.objective, res.iterations, res.solver_status,
            res.mu_used)


@pytest.mark.parametrize("solver", SOLVERS)
def test_solve_without_rows_after_rows_equals_a_fresh_solve(solver):
    """The stability cone's fallback (§4.3) solves the same inputs again without the extra rows: that solve
    (which reuses the build of the one with rows) gives bit for bit what a fresh ForceQP gives, for every
    optional input, also after the rows' solve failed, with other inputs (-0.0 for 0.0) and after a solve
    with another stance of the same size in between."""
    rng = np.random.default_rng(5)
    q = ForceQP(M, solver=solver)
    for i, (feet, r, b, n, kw) in enumerate(mixed_cases(rng, 60)):
        G, h = kw.pop("G", None), kw.pop("h", None)
        if G is None:
            m = 8
            G = rng.normal(size=(m, 3 * len(feet)))
            h = np.zeros(m) if i % 2 else -np.abs(rng.normal(size=m)) * MG     # some infeasible
        q.solve(feet, r, b, n, G=G, h=h, **kw)
        if i % 5 == 4:                                   # another problem of the same size in between
            q.solve(np.sort(rng.choice(6, len(feet), replace=False)), r + 0.1, b, n)
        b2 = b.copy()
        if i % 6 == 3:
            b2[5] = -0.0 if b2[5] == 0.0 else b2[5] * (1 + 1e-15)   # other inputs: no reuse
        if solver == "osqp":
            q.backend._warm = None                       # a fresh solver's warm start (OSQP's only state)
        got = q.solve(feet, r.copy(), b2, np.array(n, dtype=float), **kw)
        assert _fields(got) == _fields(ForceQP(M, solver=solver).solve(feet, r, b2, n, **kw)), i
