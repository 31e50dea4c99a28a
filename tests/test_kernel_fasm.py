"""The compiled FASM (hexatip_gym.kernel.fasm, numerics v2) against numerics 1 (tests/reference_fasm.py).

Tolerance: polygon orders, tipping axes, support legs, contact flags and error cases must be identical;
angles (degrees) agree to 1e-9 absolute, the other floats (forces, moments, points, N and m) to 1e-9
relative (1e-9 absolute below 1). The kernels repeat numerics 1's operations in their order, so in
practice the results are bit-identical except the peak force and the slip, where numerics 1 used
numpy's einsum / BLAS matmul orders (about 1 ulp); the tests do not rely on that.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import reference_fasm as ref
from hexatip_gym.envs import measure
from hexatip_gym.kernel import fasm as K
from hexatip_gym.method import fasm
from hexatip_gym.method.stability_cone import _support_polygon  # noqa: F401  (its import must hold)

ANG_TOL = 1e-9
REL_TOL = 1e-9
MG = 5000.0 * 9.81
HEX = np.array([[2.44, 1.91, -1.75], [0.0, 1.894, -1.75], [-2.44, 1.91, -1.75],
                [2.44, -1.91, -1.75], [0.0, -1.894, -1.75], [-2.44, -1.91, -1.75]])


def _close(a, b, tol=REL_TOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(b)
    assert np.all(np.abs(a[ok] - b[ok]) <= tol * np.maximum(1.0, np.abs(b[ok]))), (a, b)


def _same_result(res, r):
    assert isinstance(res, fasm.FasmResult) and isinstance(res.margin_deg, float)
    assert res.order.dtype == np.intp and np.array_equal(res.order, r.order)
    assert res.min_edge == r.min_edge and all(type(i) is int for i in res.min_edge)
    _close(res.edges_deg, r.edges_deg, ANG_TOL)
    _close(res.margin_deg, r.margin_deg, ANG_TOL)


def _both(fn_new, fn_ref, *args, **kw):
    """Both results, or both ValueErrors (then None)."""
    try:
        want = fn_ref(*args, **kw)
    except ValueError:
        with pytest.raises(ValueError):
            fn_new(*args, **kw)
        return None, None
    return fn_new(*args, **kw), want


def _points(rng, kind: str, k: int) -> np.ndarray:
    if kind == "normal":
        return rng.normal(size=(k, 3)) * rng.uniform(0.1, 5.0)
    if kind == "grid":  # ties, collinear and coincident points, in every combination
        return rng.integers(-2, 3, size=(k, 3)) * 0.5
    if kind == "line":  # all collinear (a line support), sometimes vertical in the plane
        d = rng.normal(size=3) if rng.random() < 0.7 else np.array([1e-13, 1.0, 0.0])
        return np.outer(rng.normal(size=k), d) + rng.normal(size=3)
    if kind == "near":  # a near-coincident pair (merged) among stance-like feet
        P = HEX[rng.choice(6, size=min(k, 6), replace=False)] + rng.normal(0.0, 0.01, (min(k, 6), 3))
        P[-1] = P[0] + rng.normal(size=3) * 10.0 ** rng.uniform(-14, -8)
        return P
    raise ValueError(kind)


def _up(rng):
    r = rng.random()
    if r < 0.3:
        return fasm._Z_UP
    if r < 0.4:
        return np.array([0.0, 0.0, 1.0])       # +z, but not the default object: no projection either
    if r < 0.5:
        return [0.0, 0.0, -2.0]                 # seen from below
    if r < 0.6:
        return np.array([1.0, 0.2, -0.1])       # the |u_x| >= 0.9 branch of the plane basis
    return Rotation.from_rotvec(rng.normal(0.0, 0.5, 3)).as_matrix()[:, 2]   # a strided view, as the env's


@pytest.mark.parametrize("kind", ["normal", "grid", "line", "near"])
@pytest.mark.parametrize("hull", [True, False])
def test_fasm_matches_numerics_1(kind, hull):
    rng = np.random.default_rng(["normal", "grid", "line", "near"].index(kind) + 10 * hull)
    n_ok = 0
    for _ in range(400):
        k = int(rng.integers(2, 9))
        P, G = _points(rng, kind, k), rng.normal(size=3)
        f, n = rng.normal(size=3) * MG, rng.normal(size=3) * MG * (rng.random() < 0.7)
        up = _up(rng)
        res, want = _both(fasm.fasm, ref.fasm, P, G, f, n, up=up, hull=hull)
        if want is not None:
            _same_result(res, want)
            n_ok += 1
        sp, sp_ref = _both(fasm.support_polygon, ref.support_polygon, P, up=up, hull=hull)
        if sp_ref is not None:
            assert sp.dtype == np.intp and np.array_equal(sp, sp_ref)
    assert n_ok > 300


def test_static_margin_and_stance_feet_match_numerics_1():
    rng = np.random.default_rng(3)
    for _ in range(300):
        legs = rng.choice(6, size=int(rng.integers(2, 7)), replace=False)
        R = Rotation.from_rotvec(rng.normal(0.0, 0.3, 3)).as_matrix()
        P = (HEX[legs] + rng.normal(0.0, 0.02, (len(legs), 3))) @ R.T
        cog = R @ rng.normal(0.0, 0.3, 3)
        _same_result(fasm.static_margin(P, cog, 5000.0, up=R[:, 2]), ref.static_margin(P, cog, 5000.0, up=R[:, 2]))
        F = np.zeros((len(legs), 3))
        F[:, 2] = MG / len(legs) * rng.uniform(0.5, 1.5, len(legs))
        fr, nr = fasm.net_wrench_from_contacts(P, F, cog)
        fr0, nr0 = ref.net_wrench_from_contacts(P, F, cog)
        _close(fr, fr0)
        _close(nr, nr0)
        _same_result(fasm.fasm(P, cog, fr, nr), ref.fasm(P, cog, fr0, nr0))
        labels = tuple(int(i) + 1 for i in legs)
        assert fasm.effective_support_legs(F, R[:, 2], labels) == ref.effective_support_legs(F, R[:, 2], labels)
        # stability_cone's list interface
        assert fasm._support_polygon(P.tolist(), fasm._Z_UP, True) == ref._support_polygon(P.tolist(), ref._Z_UP, True)


def test_known_answers():
    """Hand-derived: square ±1 under a CoG at height h gives atan(1/h) on every edge; beyond an edge
    the margin goes negative; a line support whose force passes through it is critical (0); no load
    at all is critical on every edge (the ‖f*‖ ≈ 0 guard)."""
    sq = np.array([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0]])
    res = fasm.fasm(sq, [0.0, 0.0, 2.0], [0.0, 0.0, -MG], [0.0, 0.0, 0.0])
    assert np.allclose(res.edges_deg, math.degrees(math.atan(0.5)), atol=1e-12)
    assert list(res.order) == [2, 3, 0, 1]                     # CCW from the lexicographic first
    out = fasm.fasm(sq, [1.5, 0.0, 1.0], [0.0, 0.0, -MG], [0.0, 0.0, 0.0])
    assert out.margin_deg == pytest.approx(-math.degrees(math.atan(0.5)), abs=1e-12)
    assert set(out.min_edge) == {0, 3}
    line = fasm.fasm(sq[:2], [0.0, 1.0, 1.0], [0.0, 0.0, -MG], [0.0, 0.0, 0.0])
    assert list(line.order) == [1, 0] and np.array_equal(line.edges_deg, [0.0, 0.0])
    none = fasm.fasm(sq, [0.2, 0.1, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert np.array_equal(none.edges_deg, np.zeros(4))
    # f ⟂ the CoG → edge (y = -1) perpendicular l and ⟂ the edge, with a moment about the edge that
    # cancels it (|l| f·b̂ = â·n): f* = 0 up to rounding once rotated, critical (without the guard,
    # atan2 of the rounding noise)
    R = Rotation.from_rotvec([1.0, 2.0, 3.0]).as_matrix()
    lv, s = np.array([0.0, -1.0, -2.0]), 100.0
    f, n = s * np.array([0.0, 2.0, -1.0]), s * (lv @ lv) * np.array([1.0, 0.0, 0.0])
    res = fasm.fasm(sq @ R.T, R @ [0.0, 0.0, 2.0], R @ f, R @ n, up=R[:, 2])
    e = [i for i in range(4) if {int(res.order[i]), int(res.order[(i + 1) % 4])} == {2, 3}][0]
    assert res.edges_deg[e] == 0.0 and np.count_nonzero(res.edges_deg) == 3
    # an interior foot and a collinear one are dropped (ERRATA E2); a duplicate is one contact
    P = np.vstack([sq, [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]])
    h = fasm.support_polygon(P).tolist()
    assert len(h) == 4 and {1, 2, 3} < set(h) and len({0, 6} & set(h)) == 1
    assert h == ref.support_polygon(P).tolist()


def test_errors():
    Z = np.zeros(3)
    for P in (np.zeros((3, 3)), np.zeros((1, 3)), np.array([[0.0, 0, 0], [np.nan, 0, 0]]),
              np.array([[0.0, 0, 0], [1, 0.5, np.inf], [2, 0, 0], [1, 1, 0]])):
        with pytest.raises(ValueError):
            fasm.fasm(P, Z, [0, 0, -1.0], Z)
    for up in ([0.0, 0.0, 0.0], [np.nan, 0.0, 1.0]):
        with pytest.raises(ValueError, match="up must be"):
            fasm.fasm(HEX, Z, [0, 0, -1.0], Z, up=up)
    # stacked along up: two distinct points, but one seen from +z
    with pytest.raises(ValueError, match="distinct"):
        fasm.support_polygon(np.array([[0.0, 0, 0], [0.0, 0, 1.0]]))
    with pytest.raises(ValueError):
        fasm.static_margin(HEX, Z, 0.0)


def test_edge_angles_with_repeated_vertices():
    rng = np.random.default_rng(5)
    for _ in range(200):
        V = HEX[rng.choice(6, size=5)] + (rng.random() < 0.5) * rng.normal(0.0, 0.01, (5, 3))
        G, f, n = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        _close(fasm.edge_angles(V, G, f, n), ref.edge_angles(V, G, f, n), ANG_TOL)


def test_net_wrench_and_effective_legs_edge_cases():
    for k in (0, 1):
        f, n = fasm.net_wrench_from_contacts(np.ones((k, 3)), np.ones((k, 3)), np.zeros(3))
        f0, n0 = ref.net_wrench_from_contacts(np.ones((k, 3)), np.ones((k, 3)), np.zeros(3))
        assert np.array_equal(f, f0) and np.array_equal(n, n0)
        assert np.array_equal(np.signbit(f), np.signbit(f0))       # -0.0 as before
    F = np.array([[0, 0, np.nan], [0, 0, 1.0], [0, 0, np.nan], [0, 0, 2.0], [0, 0, 2.0], [0, 0, 1.0]])
    for up in ([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.0, -1.0]):
        for rows in ([0, 1, 2, 3, 4, 5], [0, 2], [1, 5], [3, 4, 0]):
            labels = "abcdef"[: len(rows)]
            assert fasm.effective_support_legs(F[rows], up, labels) == ref.effective_support_legs(F[rows], up, labels)


# --------------------------------------------------------------------------------------------------
# measure.ground_truth / measure.estimate on a stand-in simulator (the accessors the env's sim has)
# --------------------------------------------------------------------------------------------------


class _Sim:
    """The simulator accessors ground_truth reads, over arrays laid out as MuJoCo's (grf: strided views
    of one (6, 7) sensor block)."""

    def __init__(self, rng, n_on: int, tilt: float, mass: float = 5600.0):
        self.s = np.zeros((6, 7))
        legs = rng.choice(6, size=n_on, replace=False)
        self.s[legs, 0] = 1.0
        self.s[:, 1:4] = rng.normal(0.0, 2000.0, (6, 3))
        self.s[legs, 3] += MG / max(n_on, 1)
        Rp = Rotation.from_rotvec(rng.normal(0.0, tilt, 3)).as_matrix()
        self.s[:, 4:7] = (HEX + rng.normal(0.0, 0.02, (6, 3))) @ Rp.T + np.array([0.0, 0.0, 1.75])
        self.xmat = np.stack([Rotation.from_rotvec(rng.normal(0.0, tilt, 3)).as_matrix().ravel(), Rp.ravel()])
        self.com = rng.normal(0.0, 0.2, 3) + np.array([0.0, 0.0, 1.75])
        self.data = SimpleNamespace(xpos=rng.normal(0.0, 0.1, (3, 3)))
        self.platform_id = 2
        self.mass = mass

    def grf(self):
        s = self.s
        return s[:, 0] > 0, s[:, 1:4], s[:, 4:7]

    def cog(self):
        return self.com

    def torso_rot(self):
        return self.xmat[0].reshape(3, 3)

    def platform_rot(self):
        return self.xmat[1].reshape(3, 3)

    def total_mass(self):
        return self.mass

    def body_platform_contact(self):
        return np.bool_(self.s[0, 0] > 0 and self.mass > 5599.0)


def _same_dict(a: dict, b: dict):
    assert list(a) == list(b)
    for key, want in b.items():
        got = a[key]
        if want is None or isinstance(want, (bool, tuple)):
            assert got == want and type(got) is type(want), key
        elif isinstance(want, np.ndarray) and want.dtype != float:
            assert got.dtype == want.dtype and np.array_equal(got, want), key
        else:
            assert isinstance(got, float) or isinstance(got, np.ndarray), key
            _close(got, want, ANG_TOL if key in ("margin", "static", "edges", "tilt", "body_rel_tilt") else REL_TOL)


@pytest.mark.parametrize("flags", [{}, {"static": False}, {"margin": False}])
def test_ground_truth_matches_numerics_1(flags):
    rng = np.random.default_rng(len(flags) + 7 * ("margin" in flags))
    control = SimpleNamespace(contact_threshold=800.0, fall_tilt_deg=20.0)
    slip, slip0 = measure.SlipTracker.new(), measure.SlipTracker.new()
    for tick in range(300):
        sim = _Sim(rng, int(rng.integers(0, 7)), tilt=0.2 if tick % 3 else 0.02)
        if tick % 50 == 49:
            sim.s[:, 1:4] = 0.0                                  # airborne: no contacts, peak 0
        got = measure.ground_truth(sim, control, slip, **flags)
        want = ref.ground_truth(sim, control, slip0, **flags)
        _same_dict(got, want)
        assert np.array_equal(slip.on, slip0.on)
        _close(slip.ref, slip0.ref)
        assert slip.on is got["contact"]                         # as numerics 1: the tick's contact array


def test_ground_truth_errors_and_outputs_are_new():
    rng = np.random.default_rng(1)
    control = SimpleNamespace(contact_threshold=800.0, fall_tilt_deg=20.0)
    sim = _Sim(rng, 6, 0.1)
    a = measure.ground_truth(sim, control, measure.SlipTracker.new())
    b = measure.ground_truth(sim, control, measure.SlipTracker.new())
    for key in ("support", "cog", "forces", "edges", "net_force"):
        assert not np.shares_memory(a[key], b[key]) and not np.shares_memory(a[key], sim.s)
    sim.s[:, 4:7] = sim.s[0, 4:7]                               # every foot at one point
    for fn in (measure.ground_truth, ref.ground_truth):
        with pytest.raises(ValueError, match="distinct"):
            fn(sim, control, measure.SlipTracker.new())
    sim = _Sim(rng, 6, 0.1, mass=float("nan"))
    for fn in (measure.ground_truth, ref.ground_truth):
        with pytest.raises(ValueError, match="total_mass"):
            fn(sim, control, measure.SlipTracker.new())
    assert measure.ground_truth(sim, control, measure.SlipTracker.new(), static=False)["static"] == -90.0
    sim = _Sim(rng, 6, 0.1)
    sim.xmat[1] = np.nan                                        # the plate normal: the static margin's up
    for fn in (measure.ground_truth, ref.ground_truth):
        with pytest.raises(ValueError, match="up must be"):
            fn(sim, control, measure.SlipTracker.new())


def test_estimate_matches_numerics_1():
    rng = np.random.default_rng(2)
    control = SimpleNamespace(contact_threshold=800.0)
    for _ in range(500):
        n_on = int(rng.integers(0, 7))
        force = rng.normal(0.0, 300.0, (6, 3))
        legs = rng.choice(6, size=n_on, replace=False)
        force[legs, 2] = MG / max(n_on, 1) * rng.uniform(0.2, 1.8, n_on)
        if rng.random() < 0.2:
            force[legs, 2] = 1e4                                 # tied normal forces
        rd = SimpleNamespace(force=force, feet=HEX + rng.normal(0.0, 0.05, (6, 3)), cog=rng.normal(0.0, 0.3, 3))
        for eff in (True, False):
            got, want = measure.estimate(rd, control, effective=eff), ref.estimate(rd, control, effective=eff)
            _same_dict(got, want)


def test_env_ticks_match_numerics_1():
    """The real env: every tick's ground truth and estimate against numerics 1 on the same state."""
    import gymnasium as gym

    from hexatip_gym.commands import NOOP
    scen = dict(name="t", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-20.0, tilt_rate_deg_s=8.0,
                tilt_start_s=0.2, hold_s=10.0)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=scen, counterfactual=False)
    u = env.unwrapped
    env.reset(seed=0)
    for _ in range(150):
        env.step(NOOP)
        s1, s0 = u.slip.copy(), u.slip.copy()
        _same_dict(measure.ground_truth(u.sim, u.control, s1), ref.ground_truth(u.sim, u.control, s0))
        _same_dict(measure.estimate(u.sensors.last, u.control), ref.estimate(u.sensors.last, u.control))
    env.close()


def test_hull_kernel_is_callable_from_python_and_other_kernels():
    """``K.hull`` (rows [e1, e2, height]) is the support polygon seen along +z; other kernels may call it."""
    rng = np.random.default_rng(4)
    for _ in range(100):
        P = np.ascontiguousarray(_points(rng, "grid", 7))
        try:
            want = ref.support_polygon(P).tolist()
        except ValueError:
            continue
        out = np.empty(2 * len(P), np.int64)
        st, m = K.hull(P, out)
        assert st == K.OK and out[:m].tolist() == want
