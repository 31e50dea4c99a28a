"""Tests for hexatip_gym.sim.stewart (6-UPS Stewart platform, paper §5.2)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from hexatip_gym.sim.stewart import (
    PlatformPoseError,
    StewartGeometry,
    TiltProfile,
    actuator_lengths,
    check_pose,
    max_tilt_deg,
    tilt_reach_over_azimuth,
    tilt_rotation,
)

G = StewartGeometry()
I3 = np.eye(3)


def hand_home_length(g=G):
    # actuator 1: b_s1 at azimuth -beta_b/2 on the base circle, a_s1 at -60 + beta_p/2
    tb = math.radians(-g.base_pair_angle_deg / 2)
    ta = math.radians(-60 + g.platform_pair_angle_deg / 2)
    dx = g.platform_radius * math.cos(ta) - g.base_radius * math.cos(tb)
    dy = g.platform_radius * math.sin(ta) - g.base_radius * math.sin(tb)
    dz = -g.platform_hinge_depth + g.home_height
    return math.sqrt(dx * dx + dy * dy + dz * dz)


# ---------------------------------------------------------------- geometry


def test_defaults_from_paper():
    assert (G.base_radius, G.platform_radius, G.l_min, G.l_max) == (5.5, 3.5, 9.0, 14.0)
    b, a = G.base_points(), G.platform_points()
    assert b.shape == a.shape == (6, 3)
    np.testing.assert_allclose(np.hypot(b[:, 0], b[:, 1]), 5.5)
    np.testing.assert_allclose(np.hypot(a[:, 0], a[:, 1]), 3.5)
    np.testing.assert_allclose(b[:, 2], -G.home_height)
    np.testing.assert_allclose(a[:, 2], -G.platform_hinge_depth)
    # numbering: b1 at -8 deg, a1 at -52 deg (for beta = 16 deg)
    assert math.degrees(math.atan2(b[0, 1], b[0, 0])) == pytest.approx(-8.0)
    assert math.degrees(math.atan2(a[0, 1], a[0, 0])) == pytest.approx(-52.0)
    assert math.degrees(math.atan2(a[1, 1], a[1, 0])) == pytest.approx(52.0)


def test_home_lengths_equal_and_hand_value():
    L = actuator_lengths(G, I3)
    assert L.shape == (6,)
    np.testing.assert_allclose(L, L[0], rtol=0, atol=1e-12)
    # by hand, beta=16: horizontal gap 44 deg -> d^2 = 5.5^2+3.5^2-2*5.5*3.5*cos44
    d2 = 5.5**2 + 3.5**2 - 2 * 5.5 * 3.5 * math.cos(math.radians(44))
    assert L[0] == pytest.approx(math.sqrt(d2 + (10.825 - 0.2) ** 2), abs=1e-12)
    assert L[0] == pytest.approx(hand_home_length(), abs=1e-12)
    assert L[0] == pytest.approx(11.3003, abs=1e-4)
    assert 9.0 < L[0] < 14.0


def test_pure_z_translation():
    L0 = hand_home_length()
    horiz2 = L0**2 - (G.home_height - G.platform_hinge_depth) ** 2
    for dz in (-1.5, -0.3, 0.7, 2.0):
        L = actuator_lengths(G, I3, np.array([0.0, 0.0, dz]))
        expect = math.sqrt(horiz2 + (G.home_height - G.platform_hinge_depth + dz) ** 2)
        np.testing.assert_allclose(L, expect, atol=1e-12)


def test_small_tilt_one_actuator_independent_formula():
    # tilt by alpha about +y (azimuth 90 deg): x' = x cos a + z sin a, z' = -x sin a + z cos a
    alpha = math.radians(10.0)
    L = actuator_lengths(G, tilt_rotation(math.pi / 2, alpha))
    g = G
    ta = math.radians(-60 + g.platform_pair_angle_deg / 2)
    tb = math.radians(-g.base_pair_angle_deg / 2)
    x, y, z = g.platform_radius * math.cos(ta), g.platform_radius * math.sin(ta), -g.platform_hinge_depth
    xw = x * math.cos(alpha) + z * math.sin(alpha)
    zw = -x * math.sin(alpha) + z * math.cos(alpha)
    bx, by, bz = g.base_radius * math.cos(tb), g.base_radius * math.sin(tb), -g.home_height
    expect = math.sqrt((xw - bx) ** 2 + (y - by) ** 2 + (zw - bz) ** 2)
    assert L[0] == pytest.approx(expect, abs=1e-12)
    # positive tilt about +y lowers the +x side: actuators 1,2 (near +x) shorten
    assert L[0] < hand_home_length() and L[1] < hand_home_length()


def test_yaw_rotation_about_z_matches_formula():
    # yaw by gamma about z: horizontal gap becomes 44 deg - gamma for actuator 1
    gam = math.radians(20)
    c, s = math.cos(gam), math.sin(gam)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    L = actuator_lengths(G, Rz)
    gap1 = math.radians(44 - 20)   # a1 at -52+20=-32 deg, b1 at -8 deg
    gap2 = math.radians(44 + 20)   # a2 at 52+20=72 deg, b2 at 8 deg
    v = G.home_height - G.platform_hinge_depth
    for i, gap in ((0, gap1), (1, gap2)):
        d2 = 5.5**2 + 3.5**2 - 2 * 5.5 * 3.5 * math.cos(gap)
        assert L[i] == pytest.approx(math.sqrt(d2 + v * v), abs=1e-12)


def test_tilt_rotation_is_rotation_and_right_handed():
    for az in (0.0, 0.4, 2.0, -1.0):
        R = tilt_rotation(az, 0.7)
        np.testing.assert_allclose(R @ R.T, I3, atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0)
        u = np.array([math.cos(az), math.sin(az), 0.0])
        np.testing.assert_allclose(R @ u, u, atol=1e-14)
    # +90 deg about +x: y -> z
    np.testing.assert_allclose(tilt_rotation(0.0, math.pi / 2) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    # about +y: x -> -z
    np.testing.assert_allclose(tilt_rotation(math.pi / 2, math.pi / 2) @ [1, 0, 0], [0, 0, -1], atol=1e-15)


def test_batched_lengths_match_single():
    Rs = np.stack([tilt_rotation(a, b) for a, b in ((0.1, 0.2), (1.0, -0.3), (3.0, 0.5))])
    ps = np.array([[0, 0, 0.1], [0.2, 0, 0], [0, -0.1, 0]])
    Lb = actuator_lengths(G, Rs, ps)
    for k in range(3):
        np.testing.assert_allclose(Lb[k], actuator_lengths(G, Rs[k], ps[k]), atol=1e-14)


@pytest.mark.parametrize("az_deg", [0.0, 17.0, 45.0, 76.0, 100.0])
@pytest.mark.parametrize("alpha_deg", [-40.0, 12.0, 33.0])
def test_three_fold_symmetry(az_deg, alpha_deg):
    a = math.radians(alpha_deg)
    L1 = actuator_lengths(G, tilt_rotation(math.radians(az_deg), a))
    L2 = actuator_lengths(G, tilt_rotation(math.radians(az_deg + 120), a))
    L3 = actuator_lengths(G, tilt_rotation(math.radians(az_deg + 240), a))
    np.testing.assert_allclose(np.sort(L1), np.sort(L2), atol=1e-12)
    np.testing.assert_allclose(np.sort(L1), np.sort(L3), atol=1e-12)
    # and actuator i maps to actuator i+2 (one pair on)
    np.testing.assert_allclose(np.roll(L1, 2), L2, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(az=st.floats(-2 * math.pi, 2 * math.pi), frac=st.floats(-1.0, 1.0))
def test_hypothesis_opposite_axis_opposite_angle(az, frac):
    alpha = math.radians(45.0) * frac   # within reach everywhere
    L1 = check_pose(G, tilt_rotation(az, alpha))
    L2 = check_pose(G, tilt_rotation(az + math.pi, -alpha))
    np.testing.assert_allclose(L1, L2, atol=1e-12)
    assert np.all((L1 >= 9.0) & (L1 <= 14.0))


@settings(max_examples=40, deadline=None)
@given(az=st.floats(0, 2 * math.pi), alpha=st.floats(-0.8, 0.8))
def test_hypothesis_mirror_symmetry(az, alpha):
    # mirror y -> -y maps hinge i to its pair partner; the axis (c, s) -> (c, -s)
    # and the rotation sense flips (rotations are axial vectors)
    L1 = actuator_lengths(G, tilt_rotation(az, alpha))
    L2 = actuator_lengths(G, tilt_rotation(-az, -alpha))
    perm = [1, 0, 5, 4, 3, 2]   # b1<->b2, b3<->b6, b4<->b5
    np.testing.assert_allclose(L1[perm], L2, atol=1e-12)


# ---------------------------------------------------------------- reach


def test_reach_all_azimuths():
    az, mt = tilt_reach_over_azimuth(G, n=360, tol=1e-3)
    print(f"tilt reach over azimuth: min {mt.min():.2f} deg at {az[mt.argmin()]:.0f} deg, "
          f"max {mt.max():.2f} deg at {az[mt.argmax()]:.0f} deg")
    assert mt.min() >= 49.5        # documented: min ~49.67 deg
    assert mt.max() <= 55.0        # documented: max ~54.4 deg
    assert mt.min() == pytest.approx(49.67, abs=0.05)
    assert mt.max() == pytest.approx(54.38, abs=0.05)
    # 3-fold symmetry of the reach
    np.testing.assert_allclose(mt[:120], mt[120:240], atol=2e-3)


def test_max_tilt_is_boundary():
    for az in (0.0, math.radians(76), math.radians(200)):
        m = max_tilt_deg(G, az, tol=1e-4)
        check_pose(G, tilt_rotation(az, math.radians(m)))
        with pytest.raises(PlatformPoseError):
            check_pose(G, tilt_rotation(az, math.radians(m + 0.01)))
        # negative sense == opposite azimuth
        assert max_tilt_deg(G, az + math.pi, tol=1e-4) >= 49.5


def test_60_degree_tilt_raises_with_actuator_and_length():
    R = tilt_rotation(0.0, math.radians(60))
    L = actuator_lengths(G, R)
    with pytest.raises(PlatformPoseError) as ei:
        check_pose(G, R)
    e = ei.value
    assert isinstance(e, ValueError)
    assert 1 <= e.actuator <= 6
    assert e.length == pytest.approx(L[e.actuator - 1])
    msg = str(e)
    assert f"actuator {e.actuator}" in msg
    assert f"{e.length:.4f}" in msg
    assert "[9, 14]" in msg
    # 60 deg is infeasible in every direction
    for az_deg in range(0, 360, 15):
        with pytest.raises(PlatformPoseError):
            check_pose(G, tilt_rotation(math.radians(az_deg), math.radians(60)))


# ---------------------------------------------------------------- geometry validation


@pytest.mark.parametrize("kw", [
    dict(base_radius=-1.0), dict(platform_radius=0.0), dict(l_min=14.0, l_max=9.0),
    dict(l_min=float("nan")), dict(home_height=30.0), dict(home_height=5.0),
    dict(base_pair_angle_deg=0.0), dict(platform_pair_angle_deg=130.0),
    dict(platform_hinge_depth=-0.1),
])
def test_geometry_validation(kw):
    with pytest.raises(ValueError):
        StewartGeometry(**kw)


# ---------------------------------------------------------------- TiltProfile


def num_diff(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2 * h)


def test_profile_basic_shape():
    p = TiltProfile(azimuth_deg=90.0, rate_deg_s=5.0, peak_deg=30.0, start_s=7.0, ramp_s=0.5)
    # T=0.5, cruise 30/5-0.5 = 5.5 s -> end at 7 + 6.5
    assert p.end_time() == pytest.approx(13.5)
    for t in (0.0, 3.0, 7.0):
        assert p.angle_deg(t) == 0.0 and p.rate_deg_s_at(t) == 0.0
    assert p.angle_deg(13.5) == pytest.approx(30.0, abs=1e-12)
    assert p.angle_deg(100.0) == 30.0
    assert p.rate_deg_s_at(10.0) == 5.0
    # ramp covers w*T/2 = 1.25 deg; mid-ramp rate w/2
    assert p.angle_deg(7.5) == pytest.approx(1.25)
    assert p.rate_deg_s_at(7.25) == pytest.approx(2.5)
    ts = np.linspace(0, 15, 15001)
    a = np.array([p.angle_deg(t) for t in ts])
    r = np.array([p.rate_deg_s_at(t) for t in ts])
    assert np.all(np.diff(a) >= -1e-12)
    assert r.max() <= 5.0 + 1e-12 and r.min() >= 0.0


@pytest.mark.parametrize("prof", [
    TiltProfile(90.0, 5.0, 30.0, 7.0, 0.5),
    TiltProfile(0.0, 4.0, -25.0, 1.0, 1.0),
    TiltProfile(33.0, 10.0, 2.0, 0.3, 0.5),     # overlapping ramps
    TiltProfile(200.0, 3.0, 12.0, 0.0, 0.0),    # no ramp
])
def test_profile_derivatives_and_omega(prof):
    ts = np.linspace(0.0, prof.end_time() + 1.0, 997)
    h = 1e-6
    knots = (prof.start_s, prof.end_time())
    for t in ts:
        # without ramps the rate jumps at start and end: skip FD checks there
        near_jump = prof.ramp_s == 0.0 and min(abs(t - k) for k in knots) < 2 * h
        if not near_jump:
            assert num_diff(prof.angle_deg, t, h) == pytest.approx(prof.rate_deg_s_at(t), abs=1e-5)
        R, w = prof.pose(t)
        assert R.shape == (3, 3) and w.shape == (3,)
        np.testing.assert_allclose(
            R, tilt_rotation(math.radians(prof.azimuth_deg), math.radians(prof.angle_deg(t))), atol=1e-15)
        Rd = (prof.pose(t + h)[0] - prof.pose(t - h)[0]) / (2 * h)
        W = Rd @ R.T                       # = [omega]x
        np.testing.assert_allclose(W + W.T, 0.0, atol=1e-7)
        if not near_jump:
            np.testing.assert_allclose(w, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)
        assert w[2] == 0.0
        np.testing.assert_allclose(
            w, math.radians(prof.rate_deg_s_at(t)) * np.array(
                [math.cos(math.radians(prof.azimuth_deg)), math.sin(math.radians(prof.azimuth_deg)), 0.0]),
            atol=1e-15)


def test_profile_smoothness():
    p = TiltProfile(45.0, 6.0, -20.0, 2.0, 0.8)
    knots = [p.start_s, p.start_s + 0.8, p.end_time() - 0.8, p.end_time()]
    e = 1e-7
    for k in knots:
        # angle and rate continuous, and rate's slope continuous (-> angle C^2)
        assert p.angle_deg(k - e) == pytest.approx(p.angle_deg(k + e), abs=1e-5)  # |rate|*2e = 1.2e-6
        assert p.rate_deg_s_at(k - e) == pytest.approx(p.rate_deg_s_at(k + e), abs=1e-5)
        acc_l = (p.rate_deg_s_at(k - e) - p.rate_deg_s_at(k - 1e-4)) / (1e-4 - e)
        acc_r = (p.rate_deg_s_at(k + 1e-4) - p.rate_deg_s_at(k + e)) / (1e-4 - e)
        assert acc_l == pytest.approx(acc_r, abs=1e-2)   # vs peak accel w*pi/(2T) = 11.8
    assert p.angle_deg(100) == -20.0
    assert min(p.rate_deg_s_at(t) for t in np.linspace(0, 10, 2001)) >= -6.0 - 1e-12


def test_profile_overlapping_ramps():
    # peak 2 deg < rate*ramp = 5 deg: cruise rate lowered to 2/0.5 = 4 deg/s, no cruise
    p = TiltProfile(10.0, 10.0, 2.0, start_s=1.0, ramp_s=0.5)
    assert p.end_time() == pytest.approx(2.0)
    assert p.angle_deg(2.0) == pytest.approx(2.0, abs=1e-12)
    assert p.angle_deg(5.0) == 2.0
    assert p.angle_deg(1.5) == pytest.approx(1.0)          # symmetric bell: half way at mid
    assert p.rate_deg_s_at(1.5) == pytest.approx(4.0)      # peak rate of the bell
    ts = np.linspace(0.5, 2.5, 4001)
    a = np.array([p.angle_deg(t) for t in ts])
    r = np.array([p.rate_deg_s_at(t) for t in ts])
    assert np.all(np.diff(a) >= -1e-12)
    assert r.max() <= 10.0 and r.max() == pytest.approx(4.0, abs=1e-4)
    np.testing.assert_allclose(np.diff(r), 0.0, atol=2e-2)   # no jumps


def test_profile_zero_peak():
    p = TiltProfile(0.0, 5.0, 0.0, start_s=1.0)
    assert p.end_time() == 1.0
    assert p.angle_deg(3.0) == 0.0 and p.rate_deg_s_at(3.0) == 0.0
    R, w = p.pose(2.0)
    np.testing.assert_allclose(R, I3)
    p.validate(G)


# ---------------------------------------------------------------- profile validation


@pytest.mark.parametrize("kw", [
    dict(rate_deg_s=float("nan")), dict(rate_deg_s=-1.0), dict(rate_deg_s=0.0),
    dict(ramp_s=-0.1), dict(peak_deg=float("inf")), dict(azimuth_deg=float("nan")),
    dict(start_s=-1.0),
])
def test_profile_bad_scalars(kw):
    args = dict(azimuth_deg=0.0, rate_deg_s=5.0, peak_deg=20.0)
    args.update(kw)
    with pytest.raises(ValueError) as ei:
        TiltProfile(**args).validate(G)
    assert not isinstance(ei.value, PlatformPoseError)
    assert list(kw)[0] in str(ei.value)


def test_profile_beyond_reach():
    TiltProfile(90.0, 5.0, 45.0).validate(G)
    TiltProfile(90.0, 5.0, -45.0).validate(G)
    with pytest.raises(PlatformPoseError) as ei:
        TiltProfile(90.0, 5.0, -58.0).validate(G)
    msg = str(ei.value)
    assert "actuator" in msg and "limits [9, 14]" in msg and "azimuth 90" in msg
    # exactly at reach is fine, just beyond is not
    m = max_tilt_deg(G, math.radians(30.0), tol=1e-5)
    TiltProfile(30.0, 5.0, m - 1e-4).validate(G)
    with pytest.raises(PlatformPoseError):
        TiltProfile(30.0, 5.0, m + 0.05).validate(G)


def test_nan_time_rejected():
    p = TiltProfile(0.0, 5.0, 10.0)
    with pytest.raises(ValueError):
        p.pose(float("nan"))
