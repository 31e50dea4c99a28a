"""Tests of the §4.2 recovery geometry: ground fit, reachable region (eqs. 10–13), eq. (15) (ERRATA E4),
quintic trajectory.  Expected numbers are derived by hand in the tests from eq. (1), not taken from the
code under test."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from hexatip_gym.method.kinematics import q_from_foot
from hexatip_gym.params import RobotParams
from hexatip_gym.method import (NoReachableGround, Quintic, adjustment_time, fit_plane, printed_eq15,
                                  project_to_plane, reachable_region, reachable_region_for_leg,
                                  time_to_zero_margin)

RP = RobotParams()
Z = np.array([0.0, 0.0, 1.0])
LEVEL_N = Z
LEVEL_P = np.array([0.0, 0.0, -1.75])


def _tilted_normal(tilt_deg: float, azimuth: float) -> np.ndarray:
    t = math.radians(tilt_deg)
    return np.array([math.sin(t) * math.cos(azimuth), math.sin(t) * math.sin(azimuth), math.cos(t)])


def _in_ranges(q, robot=RP, tol=1e-9) -> bool:
    return (robot.theta_range[0] - tol <= q[0] <= robot.theta_range[1] + tol
            and robot.qx_range[0] - tol <= q[1] <= robot.qx_range[1] + tol
            and robot.qz_range[0] - tol <= q[2] <= robot.qz_range[1] + tol)


# ---------------------------------------------------------------- ground.py (§4.2, ref. [34]) -----
def test_fit_plane_recovers_known_plane_exactly():
    a, b, c = 0.1, -0.2, -1.7
    rng = np.random.default_rng(3)
    xy = rng.uniform(-3, 3, size=(7, 2))
    pts = np.column_stack([xy, a * xy[:, 0] + b * xy[:, 1] + c])
    n, p = fit_plane(pts)
    expected = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    np.testing.assert_allclose(n, expected, atol=1e-12)
    assert n[2] > 0 and abs(np.linalg.norm(n) - 1) < 1e-12
    np.testing.assert_allclose(p[2], a * p[0] + b * p[1] + c, atol=1e-12)
    np.testing.assert_allclose((pts - p) @ n, 0.0, atol=1e-12)


def test_fit_plane_exactly_three_points_and_order_invariance():
    pts = np.array([[2.49, 1.9, -1.7], [-2.39, 1.9, -1.8], [0.0, -1.9, -1.75]])
    n, p = fit_plane(pts)
    np.testing.assert_allclose((pts - p) @ n, 0.0, atol=1e-12)   # 3 points: the plane through them
    rng = np.random.default_rng(0)
    noisy = np.column_stack([rng.uniform(-2, 2, (9, 2)), rng.normal(-1.75, 0.05, 9)])
    n0, p0 = fit_plane(noisy)
    for _ in range(5):
        perm = rng.permutation(9)
        n1, p1 = fit_plane(noisy[perm])
        np.testing.assert_allclose(n1, n0, atol=1e-12)
        np.testing.assert_allclose(p1, p0, atol=1e-12)


def test_fit_plane_is_the_least_squares_graph_fit():
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-2, 2, (12, 2)), rng.normal(-1.75, 0.1, 12)])
    m = np.column_stack([pts[:, :2], np.ones(12)])
    (a, b, c), *_ = np.linalg.lstsq(m, pts[:, 2], rcond=None)
    n, p = fit_plane(pts)
    np.testing.assert_allclose(n, np.array([-a, -b, 1]) / math.sqrt(a * a + b * b + 1), atol=1e-12)
    np.testing.assert_allclose(p[2], a * p[0] + b * p[1] + c, atol=1e-12)


def test_fit_plane_two_points_gives_plane_level_across_the_line():
    p1, p2 = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, -0.5])
    n, p = fit_plane(np.stack([p1, p2]))
    # Contains both points; the normal closest to +z among such planes is ⊥ to the line and has no
    # component across it (here: along y): slope 0.5 along x → n ∝ (−0.5, 0, 1).
    np.testing.assert_allclose(n, np.array([-0.5, 0.0, 1.0]) / math.sqrt(1.25), atol=1e-12)
    np.testing.assert_allclose([(p1 - p) @ n, (p2 - p) @ n], 0.0, atol=1e-12)


def test_fit_plane_collinear_xy_fallback_and_errors():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 0.5]])
    n, p = fit_plane(pts)
    across = np.array([-1.0, 1.0, 0.0]) / math.sqrt(2)
    assert abs(n @ across) < 1e-12 and n[2] > 0           # level across the (x, y) line
    t = pts[:, :2] @ np.array([1, 1]) / math.sqrt(2)
    slope = np.polyfit(t, pts[:, 2], 1)[0]                   # LS line in the vertical plane
    np.testing.assert_allclose(-n[0] / n[2], slope / math.sqrt(2), atol=1e-12)
    with pytest.raises(ValueError):
        fit_plane(np.array([[0.0, 0.0, 0.0]]))
    with pytest.raises(ValueError):
        fit_plane(np.array([[1.0, 2.0, 0.0], [1.0, 2.0, 1.0], [1.0, 2.0, 3.0]]))   # one (x, y)


def test_project_to_plane_along_body_z_and_other_directions():
    n = _tilted_normal(20, 0.7)
    pt = np.array([0.3, -0.2, -1.6])
    b = np.array([2.49, 1.25, 0.0])
    h = project_to_plane(b, n, pt)
    np.testing.assert_allclose(h[:2], b[:2], atol=1e-15)    # along z: only z changes
    assert abs(n @ (h - pt)) < 1e-12
    hn = project_to_plane(b, n, pt, along=n)                 # orthogonal projection
    np.testing.assert_allclose(hn, b - ((b - pt) @ n) * n, atol=1e-12)
    batch = project_to_plane(np.stack([b, -b]), n, pt)
    np.testing.assert_allclose(batch[0], h, atol=1e-15)
    with pytest.raises(ValueError):
        project_to_plane(b, Z, pt, along=np.array([1.0, 0.0, 0.0]))


# ---------------------------------------------------------- reachable.py (eqs. 10–13, Fig. 3) -----
# Hand derivation, leg 2, level ground at z = −1.75 (depth d below the coxa, coxa frame):
# eq. (1) with P_z = −d gives R(θ) = (d + L1 sin θ)/cos θ and P_y(θ) = (L1 + d sin θ)/cos θ.
D_DEPTH, L1, L2 = 1.75, 0.66, 1.0


def _py(theta):
    return (L1 + D_DEPTH * math.sin(theta)) / math.cos(theta)


def _r(theta):
    return (D_DEPTH + L1 * math.sin(theta)) / math.cos(theta)


def test_leg2_level_ground_hand_derived():
    rho = 0.9
    reg = reachable_region_for_leg(RP, 2, LEVEL_N, LEVEL_P, rho)
    np.testing.assert_allclose(reg.H, [0.0, 1.25, -1.75], atol=1e-15)
    # L_max = √(L1² + R_max²) = √(0.66² + 2.3²) = 2.39282; eq. (10) on level ground (β = 90°):
    # ‖HR‖ = ‖HL‖ = √(L_max² − d²) = 1.63190 — the L_max chord, wider than the joint limits below.
    l_max = math.hypot(0.66, 2.3)
    chord = math.sqrt(l_max**2 - D_DEPTH**2)
    assert abs(l_max - 2.392823) < 1e-6 and abs(chord - 1.631901) < 1e-6
    # Joint limit J_θ ∈ [−0.35, 0.35]: P_y ∈ [0.063796, 1.341397] (R = 1.62203 … 2.10386 ⊂ [1.15, 2.3]).
    y_lo, y_hi = _py(-0.35), _py(0.35)
    assert abs(y_lo - 0.063796) < 1e-6 and abs(y_hi - 1.341397) < 1e-6
    assert 1.15 < _r(-0.35) < _r(0.35) < 2.3 and y_hi < chord
    # H itself needs J_θ = −atan(L1/√(d² − L1²)) = −0.38671 < −0.35: not reachable (the L1 offset the
    # paper's law-of-sines test ignores), so the ϱ scaling is centred on the nearest reachable point.
    theta_h = -math.atan(L1 / math.sqrt(D_DEPTH**2 - L1**2))
    assert abs(theta_h + 0.386709) < 1e-6
    assert abs(q_from_foot(reg.H - RP.coxa_positions()[1], L1, L2)[0] - theta_h) < 1e-12
    c = y_lo
    y_r, y_l = c, c + rho * (y_hi - c)                      # 0.063796, 1.213637 (coxa frame)
    np.testing.assert_allclose(reg.R, [0.0, 1.25 + y_r, -1.75], atol=1e-9)    # y = 1.313796
    np.testing.assert_allclose(reg.L, [0.0, 1.25 + y_l, -1.75], atol=1e-9)    # y = 2.463637
    assert abs(reg.L[1] - 2.463637) < 1e-6 and abs(reg.R[1] - 1.313796) < 1e-6
    # Eq. (13), level ground: r_LA = ϱ(0.6, 0, 0), r_LB = ϱ(−0.6, 0, 0).
    dx = rho * 0.6
    np.testing.assert_allclose(reg.A, reg.L + [dx, 0, 0], atol=1e-12)
    np.testing.assert_allclose(reg.B, reg.L - [dx, 0, 0], atol=1e-12)
    np.testing.assert_allclose(reg.C, reg.R - [dx, 0, 0], atol=1e-12)
    np.testing.assert_allclose(reg.D, reg.R + [dx, 0, 0], atol=1e-12)
    # R sits on the J_θ,min limit.
    assert abs(q_from_foot(reg.R - RP.coxa_positions()[1], L1, L2)[0] + 0.35) < 1e-9


def test_right_leg_is_the_mirror_image():
    r2 = reachable_region_for_leg(RP, 2, LEVEL_N, LEVEL_P, 0.8)
    r5 = reachable_region_for_leg(RP, 5, LEVEL_N, LEVEL_P, 0.8)
    m = np.array([1.0, -1.0, 1.0])
    # y → −y swaps the sides: L ↔ R, A (front-L) ↔ D (front-R), B (rear-L) ↔ C (rear-R).
    for a, b in (("L", "R"), ("R", "L"), ("A", "D"), ("B", "C"), ("H", "H")):
        np.testing.assert_allclose(getattr(r5, a), m * getattr(r2, b), atol=1e-9)
    assert r5.L[1] > r5.R[1]                                # L is still the +y side


def test_eqs_10_to_12_verbatim_when_only_l_max_binds():
    # Widen J_θ so that only L_max binds; H is reachable → eqs. (11)–(12) scale from H exactly.
    rho, phi = 0.7, math.radians(15)
    kw = dict(coxa=[0.0, 1.25, 0.0], l1=0.66, l2=1.0, theta_range=(-1.5, 1.5), qx_range=(-0.6, 0.6),
              qz_range=(0.0, 1.3), rho=rho)
    l_max = math.hypot(0.66, 2.3)
    reg = reachable_region(normal=Z, point=LEVEL_P, **kw)
    chord = math.sqrt(l_max**2 - D_DEPTH**2)
    np.testing.assert_allclose(reg.R, reg.H - rho * chord * np.array([0, 1, 0]), atol=1e-9)
    np.testing.assert_allclose(reg.L, reg.H + rho * chord * np.array([0, 1, 0]), atol=1e-9)
    # Ground rolled by φ, rising toward +y, through H = (0, 1.25, −1.75): ŷ = (0, cos φ, sin φ),
    # B_i − H = (0, 0, d); β_R = ∠(−ŷ, z) so cos β_R = −sin φ, cos β_L = +sin φ.  Eq. (10):
    # ‖HR‖ = −d sin φ + √(L_max² − d² cos² φ),  ‖HL‖ = d sin φ + √(L_max² − d² cos² φ).
    n = np.array([0.0, -math.sin(phi), math.cos(phi)])
    reg = reachable_region(normal=n, point=[0.0, 1.25, -1.75], **kw)
    yhat = np.array([0.0, math.cos(phi), math.sin(phi)])
    root = math.sqrt(l_max**2 - (D_DEPTH * math.cos(phi))**2)
    hr, hl = -D_DEPTH * math.sin(phi) + root, D_DEPTH * math.sin(phi) + root
    np.testing.assert_allclose(reg.H, [0.0, 1.25, -1.75], atol=1e-12)
    np.testing.assert_allclose(reg.y_dir, yhat, atol=1e-12)
    np.testing.assert_allclose(reg.R, reg.H - rho * hr * yhat, atol=1e-9)
    np.testing.assert_allclose(reg.L, reg.H + rho * hl * yhat, atol=1e-9)
    # …and the unscaled chord ends are exactly at L_max from B_i.
    b = np.array([0.0, 1.25, 0.0])
    assert abs(np.linalg.norm(reg.H - hr * yhat - b) - l_max) < 1e-12
    assert abs(np.linalg.norm(reg.H + hl * yhat - b) - l_max) < 1e-12


def test_directions_follow_the_papers_text():
    n = _tilted_normal(25, 1.0)                              # n_x n_y ≠ 0
    reg = reachable_region_for_leg(RP, 1, n, RP.coxa_positions()[0] + [0, 0.4, -1.8], 0.9)
    ex, ey = np.eye(3)[0], np.eye(3)[1]
    for v in (reg.x_dir, reg.y_dir):
        assert abs(np.linalg.norm(v) - 1) < 1e-12 and abs(v @ reg.normal) < 1e-12
    assert abs(reg.y_dir @ ex) < 1e-12                       # r_HR ⊥ x_C
    proj_y = ey - (ey @ reg.normal) * reg.normal
    assert (-reg.y_dir) @ proj_y < 0                         # projection of y_C "opposite to r_HR"
    assert abs(abs((-reg.y_dir) @ proj_y) / np.linalg.norm(proj_y) - 1) > 1e-3   # …but not exactly
    np.testing.assert_allclose(reg.x_dir, (ex - n[0] * n) / np.linalg.norm(ex - n[0] * n), atol=1e-12)
    assert (reg.L - reg.R) @ reg.y_dir > 0 and (reg.A - reg.B) @ reg.x_dir > 0
    np.testing.assert_allclose(reg.A - reg.B, reg.D - reg.C, atol=1e-12)      # parallelogram
    np.testing.assert_allclose(reg.A - reg.D, reg.L - reg.R, atol=1e-12)


def test_pitched_ground_keeps_every_corner_reachable():
    # 10° pitch (n_x > 0). The paper's recipe — clip the line at the joint limit, then shift by eq. (13)
    # — puts C (= R + r_LB) beyond J_θ,min, because the shift also moves the foot in the leg's y–z plane.
    a, rho = math.radians(10), 0.9
    n = np.array([math.sin(a), 0.0, math.cos(a)])
    b = RP.coxa_positions()[1]
    reg = reachable_region_for_leg(RP, 2, n, b + [0, 0, -1.75], rho)
    yhat = reg.y_dir
    s_lim = brentq(lambda s: q_from_foot(reg.H - b + s * yhat, L1, L2)[0] + 0.35, 0.0, 1.0)
    r_line = reg.H + s_lim * yhat                            # line point at J_θ = −0.35 (nearest to H)
    r_lb = rho * (np.eye(3) - np.outer(n, n)) @ np.array([RP.qx_range[0], 0, 0])
    c_paper = r_line + r_lb
    assert q_from_foot(c_paper - b, L1, L2)[0] < -0.36      # out of range (≈ −0.371)
    for p in reg.corners():
        assert _in_ranges(q_from_foot(p - b, L1, L2))
    assert abs(q_from_foot(reg.C - b, L1, L2)[0] + 0.35) < 1e-9   # C now sits on the limit


def test_map_corners_edges_and_contains():
    reg = reachable_region_for_leg(RP, 3, _tilted_normal(12, 2.0), RP.coxa_positions()[2] + [0, 0, -1.7], 0.85)
    np.testing.assert_allclose(reg.map(1, 1), reg.A, atol=1e-12)
    np.testing.assert_allclose(reg.map(-1, 1), reg.B, atol=1e-12)
    np.testing.assert_allclose(reg.map(-1, -1), reg.C, atol=1e-12)
    np.testing.assert_allclose(reg.map(1, -1), reg.D, atol=1e-12)
    np.testing.assert_allclose(reg.map(0, 1), reg.L, atol=1e-12)     # L and R are the edge midpoints
    np.testing.assert_allclose(reg.map(0, -1), reg.R, atol=1e-12)    # (P_x,min = −P_x,max here)
    np.testing.assert_allclose(reg.corners(), np.stack([reg.A, reg.B, reg.C, reg.D]))
    uu, vv = np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 4))
    pts = reg.map(uu, vv)
    assert pts.shape == (4, 5, 3)
    for p, u, v in zip(pts.reshape(-1, 3), uu.ravel(), vv.ravel()):
        assert reg.contains(p)
        uu1, vv1, res = reg.uv(p)
        assert abs(uu1 - u) < 1e-9 and abs(vv1 - v) < 1e-9 and res < 1e-9
    assert not reg.contains(reg.map(0.2, 0.3) + 1e-3 * reg.normal)   # off the plane
    assert not reg.contains(reg.A + 1e-3 * (reg.A - reg.B))          # beyond the front edge
    assert not reg.contains(reg.R + 1e-3 * (reg.R - reg.L))          # beyond the R side
    with pytest.raises(ValueError):
        reg.map(1.5, 0.0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tilt=st.floats(0.0, 30.0), azimuth=st.floats(0.0, 2 * math.pi), leg=st.integers(1, 6),
       depth=st.floats(1.4, 2.1), dx=st.floats(-0.5, 0.5), dy=st.floats(-0.5, 0.5),
       rho=st.floats(0.05, 0.99),
       uv=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=8))
def test_every_mapped_point_is_on_the_plane_and_reachable(tilt, azimuth, leg, depth, dx, dy, rho, uv):
    n = _tilted_normal(tilt, azimuth)
    b = RP.coxa_positions()[leg - 1]
    point = b + np.array([dx, dy, -depth])
    try:
        reg = reachable_region_for_leg(RP, leg, n, point, rho)
    except NoReachableGround:
        assume(False)
    l1 = float(RP.l1_signed()[leg - 1])
    for p in list(reg.corners()) + [reg.L, reg.R] + [reg.map(u, v) for u, v in uv]:
        assert abs(n @ (p - point)) < 1e-9
        assert _in_ranges(q_from_foot(p - b, l1, RP.l2))


def test_no_reachable_ground_and_validation():
    with pytest.raises(NoReachableGround):                   # ‖B_i H‖ = 3 > L_max = 2.393
        reachable_region_for_leg(RP, 2, Z, [0, 0, -3.0], 0.9)
    with pytest.raises(NoReachableGround):                   # ground above the coxa: J_θ out of range
        reachable_region_for_leg(RP, 2, Z, [0, 0, 0.5], 0.9)
    for rho in (0.0, 1.0, -0.1, 1.5):
        with pytest.raises(ValueError):
            reachable_region_for_leg(RP, 2, Z, LEVEL_P, rho)
    for leg in (0, 7, 2.0):
        with pytest.raises(ValueError):
            reachable_region_for_leg(RP, leg, Z, LEVEL_P, 0.9)
    with pytest.raises(ValueError):
        reachable_region_for_leg(RP, 2, [1.0, 0.0, 0.0], LEVEL_P, 0.9)   # vertical "ground"
    with pytest.raises(ValueError):
        reachable_region([0, 1.25, 0], 0.66, 1.0, (-0.35, 0.35), (0.1, 0.6), (0.15, 1.3), Z, LEVEL_P, 0.9)


# ---------------------------------------------------------------- timing.py (eq. 15, ERRATA E4) ----
def test_eq15_errata_example():
    # ξ = 20°, Ṡ = −20°/s, S̈ = −10°/s²:  20 − 20 t − 5 t² = 0 → t = −2 + √8 = 0.828 s.
    t = time_to_zero_margin(20.0, -20.0, -10.0)
    assert abs(t - (-2 + math.sqrt(8))) < 1e-12 and round(t, 2) == 0.83
    # Printed eq. (15): (20 + √(400 + 800)) / (−20) = −2.732 s (negative: E4).
    assert abs(printed_eq15(20.0, -20.0, -10.0) - (-(20 + math.sqrt(1200)) / 20)) < 1e-12
    assert round(printed_eq15(20.0, -20.0, -10.0), 2) == -2.73


def test_eq15_linear_no_root_rising_and_two_roots():
    assert time_to_zero_margin(20.0, -20.0, 0.0) == pytest.approx(1.0)          # −ξ/Ṡ
    assert time_to_zero_margin(20.0, -20.0, 1e-12) == pytest.approx(1.0)
    assert time_to_zero_margin(20.0, 0.0, 0.0) == math.inf
    # Fall decelerates and stops before zero: Ṡ² − 2 S̈ ξ = 400 − 4000 < 0 → ∞ (printed: NaN).
    assert time_to_zero_margin(20.0, -20.0, 100.0) == math.inf
    assert math.isnan(printed_eq15(20.0, -20.0, 100.0))
    # Margin rising and accelerating upward: never zero.
    assert time_to_zero_margin(20.0, 5.0, 1.0) == math.inf
    # Rising now but decelerating: 20 + 5t − t²/2 = 0 → t = 5 + √65.
    assert time_to_zero_margin(20.0, 5.0, -1.0) == pytest.approx(5 + math.sqrt(65))
    # Two positive roots (S̈ > 0): the first crossing, 4 − √8, not the later one.
    assert time_to_zero_margin(20.0, -20.0, 5.0) == pytest.approx(4 - math.sqrt(8))
    # Margin already gone.
    assert time_to_zero_margin(0.0, -5.0, 0.0) == 0.0 and time_to_zero_margin(-1.0, 5.0, 1.0) == 0.0
    for xi, v, a in ((20, -20, -10), (5, -3, 0.5), (12, 3, -7)):
        t = time_to_zero_margin(xi, v, a)
        assert math.isfinite(t) and abs(xi + v * t + 0.5 * a * t * t) < 1e-9
    assert time_to_zero_margin(5.0, -3.0, 0.5) == pytest.approx(2.0)             # roots 2 and 10


def test_adjustment_time_scales_clips_and_validates():
    assert adjustment_time(20, -20, -10, 0.9, 0.1, 5.0) == pytest.approx(0.9 * (-2 + math.sqrt(8)))
    assert adjustment_time(20, -20, -10, 0.5, 0.6, 5.0) == 0.6            # clipped below
    assert adjustment_time(20, 5, 1, 0.5, 0.2, 3.0) == 3.0                # ∞ → t_max
    assert adjustment_time(20, -2, 0, 0.5, 0.2, 3.0) == 3.0               # 5 s → 3 s
    for k in (0.0, 1.0, 1.2, -0.3):
        with pytest.raises(ValueError):
            adjustment_time(20, -20, -10, k, 0.1, 5.0)
    with pytest.raises(ValueError):
        adjustment_time(20, -20, -10, 0.5, 2.0, 1.0)


# ---------------------------------------------------------------- quintic.py (§4.2) ---------------
def test_quintic_boundary_conditions_exact():
    rng = np.random.default_rng(5)
    p0, v0, a0, p1, v1, a1 = rng.normal(size=(6, 3))
    T = 0.74
    q = Quintic(p0, v0, a0, p1, v1, a1, T)
    for t, exp in ((0.0, (p0, v0, a0)), (T, (p1, v1, a1))):
        for got, want in zip(q.eval(t), exp):
            np.testing.assert_allclose(got, want, atol=1e-12)
    # Clamped outside [0, T].
    for got, want in zip(q.eval(-1.0), (p0, v0, a0)):
        np.testing.assert_allclose(got, want, atol=1e-12)
    for got, want in zip(q.eval(T + 2.0), (p1, v1, a1)):
        np.testing.assert_allclose(got, want, atol=1e-12)
    # v and a are the derivatives of p (central differences).
    h, tm = 1e-6, 0.3
    pp, vm, am = q.eval(tm)
    np.testing.assert_allclose((q.eval(tm + h)[0] - q.eval(tm - h)[0]) / (2 * h), vm, atol=1e-6)
    np.testing.assert_allclose((q.eval(tm + h)[1] - q.eval(tm - h)[1]) / (2 * h), am, atol=1e-5)


def test_quintic_rest_to_rest_peak_speed():
    p0, p1, T = np.array([0.0, 1.25, -1.5]), np.array([0.3, 2.0, -1.75]), 2.0
    zero = np.zeros(3)
    q = Quintic(p0, zero, zero, p1, zero, zero, T)
    dist = np.linalg.norm(p1 - p0)
    # p = p0 + Δ(10τ³ − 15τ⁴ + 6τ⁵): v(T/2) = (Δ/T)(30/4 − 60/8 + 30/16) = 15/8 · Δ/T, the maximum.
    _, v_mid, a_mid = q.eval(T / 2)
    assert np.linalg.norm(v_mid) == pytest.approx(15 / 8 * dist / T, rel=1e-12)
    np.testing.assert_allclose(a_mid, 0.0, atol=1e-12)
    speeds = [np.linalg.norm(q.eval(t)[1]) for t in np.linspace(0, T, 201)]
    assert max(speeds) == pytest.approx(15 / 8 * dist / T, rel=1e-12)
    np.testing.assert_allclose(q.eval(T / 2)[0], (p0 + p1) / 2, atol=1e-12)   # symmetric profile


def test_quintic_scalar_and_validation():
    q = Quintic(1.0, 0.0, 0.0, 3.0, 0.0, 0.0, 1.0)
    p, v, a = q.eval(0.5)
    assert np.shape(p) == () and p == pytest.approx(2.0) and v == pytest.approx(15 / 8 * 2.0)
    for T in (0.0, -1.0, math.inf):
        with pytest.raises(ValueError):
            Quintic(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, T)


def test_a_command_whose_leg_cannot_reach_the_ground_is_rejected_not_raised():
    """A ground plane (fitted through the stance feet) whose line through H lies outside the leg's joint
    ranges — e.g. a body rolled 30° relative to it, as over hard's walking cliff — rejects the command
    with the reason (the env then reports ``action_rejected``); it raised NoReachableGround out of step()."""
    import numpy as np

    from hexatip_gym.envs.recovery import plan_foothold
    from hexatip_gym.params import RobotParams
    robot = RobotParams()
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    feet = robot.nominal_feet_body() @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]).T
    stance = np.array([True, False, True, False, True, False])
    out = plan_foothold(robot, feet, stance, 1, np.zeros(2), 0.9)
    assert isinstance(out, str) and out.startswith("leg 2:") and "joint ranges" in out
    assert not isinstance(plan_foothold(robot, robot.nominal_feet_body(), stance, 1, np.zeros(2), 0.9), str)
