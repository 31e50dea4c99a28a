"""Tests of the adjustment-leg choice (§2.2, §4.1 Table II, ERRATA E8) and the optimal foothold (§4.2,
eq. (14)).  Expected answers are derived by hand in the comments, not taken from the code under test."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hexatip_gym.params import RobotParams
from hexatip_gym.method.foothold import (DEFAULT_ANGLE_THRESHOLD_DEG, optimal_foothold,
                                           segment_axis_angles_deg, side_of_axis,
                                           signed_distance_beyond_axis)
from hexatip_gym.method.ground import fit_plane
from hexatip_gym.method.leg_choice import (TABLE_II, choose_leg, geometric_leg, table_ii_leg,
                                             tipping_axis_from_support)
from hexatip_gym.method.reachable import NoReachableGround, ReachableRegion, reachable_region_for_leg

RP = RobotParams()
FEET = RP.nominal_feet_body()          # (6, 3), legs 1..6
Z = np.array([0.0, 0.0, 1.0])
TRIPODS = {"135": (1, 3, 5), "246": (2, 4, 6)}


def _feet(legs):
    return {leg: FEET[leg - 1] for leg in legs}


def _plane(feet):
    return fit_plane(np.stack(list(feet.values())))


def _square_region(half=1.0) -> ReachableRegion:
    """A hand-made region: square of side 2·half centred on H = 0 in the level plane z = 0."""
    h = half
    return ReachableRegion(H=np.zeros(3), L=np.array([0.0, h, 0.0]), R=np.array([0.0, -h, 0.0]),
                           A=np.array([h, h, 0.0]), B=np.array([-h, h, 0.0]), C=np.array([-h, -h, 0.0]),
                           D=np.array([h, -h, 0.0]), normal=Z, x_dir=np.array([1.0, 0.0, 0.0]),
                           y_dir=np.array([0.0, 1.0, 0.0]))


# ------------------------------------------------------------------------- Table II, §2.2 -----
def test_table_ii_lookups_unordered_and_missing():
    # Table II verbatim: a13→2, a35→6, a51→4, a24→1, a46→5, a62→3.
    assert {tuple(sorted(k)): v for k, v in TABLE_II.items()} == {
        (1, 3): 2, (3, 5): 6, (1, 5): 4, (2, 4): 1, (4, 6): 5, (2, 6): 3}
    for (i, j), leg in [((1, 3), 2), ((3, 5), 6), ((5, 1), 4), ((2, 4), 1), ((4, 6), 5), ((6, 2), 3)]:
        assert table_ii_leg((i, j)) == leg
        assert table_ii_leg((j, i)) == leg          # ERRATA E8: an axis is an unordered pair
    assert table_ii_leg((1, 2)) is None             # not a tripod edge
    assert table_ii_leg((3, 6)) is None
    with pytest.raises(ValueError):
        table_ii_leg((1, 1))
    with pytest.raises(ValueError):
        table_ii_leg((0, 3))
    with pytest.raises(ValueError):
        table_ii_leg((1, 2, 3))


def test_tipping_axis_from_support():
    assert tipping_axis_from_support((5, 3), (1, 3, 5)) == (3, 5)
    # From z forces: legs 3 and 5 carry the most (§5.2 climbing case).
    assert tipping_axis_from_support({1: 300.0, 3: 21e3, 5: 18e3}, (1, 3, 5)) == (3, 5)
    assert tipping_axis_from_support({2: 5.0, 4: 9.0, 6: 9.0}, (2, 4, 6)) == (4, 6)
    with pytest.raises(ValueError):
        tipping_axis_from_support((2, 3), (1, 3, 5))     # leg 2 is not a stance leg
    with pytest.raises(ValueError):
        tipping_axis_from_support({2: 9e3, 3: 8e3, 1: 1.0}, (1, 3, 5))
    with pytest.raises(ValueError):
        tipping_axis_from_support((3, 3), (1, 3, 5))


# -------------------------------------------------------------- geometric rule vs Table II -----
@pytest.mark.parametrize("axis", [(1, 3), (3, 5), (5, 1), (2, 4), (4, 6), (6, 2)])
@pytest.mark.parametrize("reverse", [False, True])
def test_geometric_rule_reproduces_table_ii_level_ground(axis, reverse):
    stance = TRIPODS["135"] if axis[0] % 2 else TRIPODS["246"]
    feet = _feet(stance)
    n, q = _plane(feet)
    swing = [leg for leg in range(1, 7) if leg not in stance]
    ax = axis[::-1] if reverse else axis
    leg, score = geometric_leg(feet, swing, ax, RP, n, q, 0.9)
    assert leg == TABLE_II[frozenset(axis)]
    # Side axes: the region of the middle leg reaches beyond the edge y = ±1.91 up to |y| = 2.4636
    # (reachable.py, level ground, ϱ = 0.9), so the score is ≈ 0.554 m; the fore/aft axes give > 2 m.
    if frozenset(axis) in (frozenset({1, 3}), frozenset({4, 6})):
        assert 0.0 < score < 0.7
    else:
        assert score > 2.0
    assert choose_leg("table", feet, ax, RP, n, q, 0.9).leg == leg
    assert choose_leg("geometric", feet, ax, RP, n, q, 0.9).leg == leg


def test_geometric_rule_four_leg_stance_and_table_fallback():
    # Stance 1-2-5-6: hull 5 → 1 → 2 → 6 (CCW). Diagonal edge a26 (from (0, 1.894) to (−2.39, −1.91)):
    # the rear-left leg 3 lies outside it, the front-right leg 4 deep inside → leg 3.
    feet = _feet((1, 2, 5, 6))
    n, q = _plane(feet)
    assert geometric_leg(feet, [3, 4], (2, 6), RP, n, q, 0.9)[0] == 3
    assert geometric_leg(feet, [3, 4], (5, 1), RP, n, q, 0.9)[0] == 4
    # Front-left edge a12 (y ≈ 1.9): leg 3's region reaches y = 2.46 beyond its line; leg 4 is on the
    # right → leg 3.  a12 is not in Table II, so "table" falls back to "geometric".
    c = choose_leg("table", feet, (1, 2), RP, n, q, 0.9)
    assert (c.leg, c.rule) == (3, "geometric") and c.score > 0.4
    c = choose_leg("table", feet, (5, 1), RP, n, q, 0.9)
    assert (c.leg, c.rule, c.score) == (4, "table", None)
    # Stance 1-3-4-6: side edges a13 → leg 2, a46 → leg 5 (same as Table II's side rows).
    feet = _feet((1, 3, 4, 6))
    n, q = _plane(feet)
    assert geometric_leg(feet, [2, 5], (1, 3), RP, n, q, 0.9)[0] == 2
    assert geometric_leg(feet, [2, 5], (6, 4), RP, n, q, 0.9)[0] == 5
    # Table II's leg in stance (stance 1-2-3-5, a13 → 2 is a stance leg): fall back to geometric.
    feet = _feet((1, 2, 3, 5))
    n, q = _plane(feet)
    c = choose_leg("table", feet, (1, 3), RP, n, q, 0.9)
    assert c.rule == "geometric" and c.leg in (4, 6)


def test_geometric_rule_input_errors_and_no_reachable_ground():
    feet = _feet((1, 3, 5))
    n, q = _plane(feet)
    with pytest.raises(ValueError):
        geometric_leg(feet, [2, 4], (1, 2), RP, n, q, 0.9)       # axis leg not in stance
    with pytest.raises(ValueError):
        geometric_leg(feet, [1, 4], (1, 3), RP, n, q, 0.9)       # candidate in stance
    with pytest.raises(ValueError):
        choose_leg("nearest", feet, (1, 3), RP, n, q, 0.9)
    # Ground 3 m below the coxae: ‖B_i H‖ = 3 > L_max = √(0.66² + 2.3²) ≈ 2.39 for every leg.
    with pytest.raises(NoReachableGround):
        geometric_leg(feet, [2, 4, 6], (1, 3), RP, Z, np.array([0.0, 0.0, -3.0]), 0.9)


# ------------------------------------------------------------------------ eq. (14) side test -----
def test_side_of_axis_hand_cases():
    o, ex = np.zeros(3), np.array([1.0, 0.0, 0.0])
    # Facing +x, the right is −y: ((0,−1,0) × (1,0,0))·z = 0·0 − (−1)·1 = +1.
    assert side_of_axis([0.0, -1.0, 0.0], o, ex) == pytest.approx(1.0)
    assert side_of_axis([0.5, 2.0, 0.0], o, ex) == pytest.approx(-2.0)     # left: −(2·1)
    assert side_of_axis([7.0, 0.0, 0.0], o, ex) == pytest.approx(0.0)      # on the line
    assert side_of_axis([3.0, -1.0, 5.0], o, ex) == pytest.approx(1.0)     # height does not matter
    assert side_of_axis([0.0, -1.0, 0.0], o, 2 * ex) == pytest.approx(2.0)  # scales with ‖P_j − P_i‖
    assert side_of_axis([0.0, -1.0, 0.0], ex, o) == pytest.approx(-1.0)    # reversed axis: left
    # Tripod 1-3-5 ordered CCW (seen from +z): 1 → 3 → 5.  Leg 2's nominal foot (0, 1.894) is 16 mm
    # INSIDE a13 (ERRATA, other facts) → left of 1→3 (Θ < 0); a point at y = 2 is right (outside).
    assert side_of_axis(FEET[1], FEET[0], FEET[2]) < 0
    assert side_of_axis([0.0, 2.0, -1.75], FEET[0], FEET[2]) > 0
    # Θ = ‖P_j − P_i‖ · d:  ‖P3 − P1‖ = 4.88, d = 2 − 1.91 = 0.09 → 0.4392.
    assert side_of_axis([0.0, 2.0, -1.75], FEET[0], FEET[2]) == pytest.approx(4.88 * 0.09)


def test_signed_distance_beyond_axis_hand_cases():
    # a13 of the tripod 1-3-5: the line y = 1.91; interior = the centroid (0.033, 0.642).
    g = FEET[[0, 2, 4]].mean(axis=0)
    for p_i, p_j in ((FEET[0], FEET[2]), (FEET[2], FEET[0])):
        d = signed_distance_beyond_axis(FEET[1], p_i, p_j, g, Z, FEET[0])
        assert d == pytest.approx(1.894 - 1.91)                           # −16 mm: inside
        assert signed_distance_beyond_axis([0, 2.4, -1.75], p_i, p_j, g, Z, FEET[0]) == pytest.approx(0.49)
    with pytest.raises(ValueError):
        signed_distance_beyond_axis(FEET[1], FEET[0], FEET[2], [0.0, 1.91, -1.75], Z, FEET[0])


# --------------------------------------------------------------- optimal foothold, hand cases -----
def test_foothold_axis_parallel_to_a_side_picks_l():
    reg = _square_region()
    # Axis y = −0.5 (any direction), interior y = −3: beyond is +y.  Distances: A, B, L: 1.5; C, D, R:
    # −0.5.  Relevant segment AB (midpoint 1.5), angle 0 < 45 → "R or L" → L (1.5 > −0.5).
    ch = optimal_foothold(reg, [5.0, -0.5, 0.0], [-5.0, -0.5, 0.0], [0.0, -3.0, 0.0], [0.9, 0.9, 0.5])
    assert (ch.label, ch.branch, ch.segment) == ("L", "LR", "AB")
    assert ch.segment_angle_deg == pytest.approx(0.0)
    assert ch.distance_beyond_axis == pytest.approx(1.5)
    np.testing.assert_allclose(ch.point, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(ch.uv, [0.0, 1.0], atol=1e-12)
    assert ch.theta > 0                                      # beyond = right of the CCW axis
    # Threshold 0: never "R or L"; A, B, L tie at 1.5, all right of the axis → the shorter swing from
    # the current foot (0.9, 0.9, 0.5): A (0.52 m) beats L (1.04 m) and B (2.0 m).
    ch = optimal_foothold(reg, [5.0, -0.5, 0.0], [-5.0, -0.5, 0.0], [0.0, -3.0, 0.0], [0.9, 0.9, 0.5],
                          angle_threshold_deg=0.0)
    assert (ch.label, ch.branch) == ("A", "boundary")
    ch = optimal_foothold(reg, [5.0, -0.5, 0.0], [-5.0, -0.5, 0.0], [0.0, -3.0, 0.0], [-0.9, 0.9, 0.5],
                          angle_threshold_deg=0.0)
    assert ch.label == "B"


def test_foothold_oblique_axis_threshold_switches_between_l_and_corner():
    reg = _square_region()
    c30, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))
    p_i, p_j = np.array([0.0, -2.0, 0.0]), np.array([c30, -2.0 + s30, 0.0])
    interior = [0.0, -10.0, 0.0]
    # Outward normal (−sin30, cos30) = (−0.5, 0.866); distances from (0, −2):
    # A 2.098, B 3.098, C 1.366, D 0.366, L 2.598, R 0.866.  Segment midpoints: AB 2.598 (30°),
    # BC 2.232 (60°), CD 0.866 (30°), DA 1.232 (60°) → relevant AB at 30°.
    exp = {"A": -0.5 + 3 * c30, "B": 0.5 + 3 * c30, "C": 0.5 + c30, "D": -0.5 + c30, "L": 3 * c30, "R": c30}
    angles = segment_axis_angles_deg(reg, p_i, p_j)
    for k, v in {"AB": 30.0, "BC": 60.0, "CD": 30.0, "DA": 60.0}.items():
        assert angles[k] == pytest.approx(v)
    ch = optimal_foothold(reg, p_i, p_j, interior, [0, 0, 0.5], angle_threshold_deg=45.0)
    for k, v in exp.items():
        assert ch.distances[k] == pytest.approx(v)
    assert (ch.label, ch.branch, ch.segment) == ("L", "LR", "AB")
    assert ch.distance_beyond_axis == pytest.approx(3 * c30)
    ch = optimal_foothold(reg, p_i, p_j, interior, [0, 0, 0.5], angle_threshold_deg=20.0)
    assert (ch.label, ch.branch) == ("B", "boundary")
    assert ch.distance_beyond_axis == pytest.approx(0.5 + 3 * c30)


def test_foothold_symmetric_h_on_axis_prefers_right_side():
    reg = _square_region()
    # Axis through H along (1, 1); interior (−2, 2) on its left → (−1,−1) → (1,1) is CCW.  Unsigned
    # distances pair up as the paper says: |B| = |D| = √2, |A| = |C| = 0, |L| = |R| = 1/√2.
    # Eq. (14): Θ(D) = ((1,−1) × (2,2))·z = 1·2 − (−1)·2 = 4 > 0 → D is right; Θ(B) = −4; Θ(R) = +2.
    p_i, p_j, interior = [-1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-2.0, 2.0, 0.0]
    assert side_of_axis(reg.D, p_i, p_j) == pytest.approx(4.0)
    assert side_of_axis(reg.B, p_i, p_j) == pytest.approx(-4.0)
    near_b = [-1.0, 1.0, 0.1]          # current foot next to B: swing distance must NOT decide
    for order in ((p_i, p_j), (p_j, p_i)):
        for metric in ("signed", "unsigned"):
            # All four sides make 45° with the axis: not below 45° → boundary points.
            ch = optimal_foothold(reg, *order, interior, near_b, 45.0, metric=metric)
            assert ch.label == "D" and ch.theta > 0, (order, metric)
            assert ch.distance_beyond_axis == pytest.approx(math.sqrt(2))
            # Below threshold → "R or L": L and R tie in the unsigned metric → the right one, R.
            ch = optimal_foothold(reg, *order, interior, [0.0, 1.0, 0.1], 60.0, metric=metric)
            assert (ch.label, ch.branch) == ("R", "LR") and ch.theta > 0, (order, metric)
            assert ch.distance_beyond_axis == pytest.approx(1 / math.sqrt(2))


def test_foothold_rejects_bad_input():
    reg = _square_region()
    with pytest.raises(ValueError):
        optimal_foothold(reg, [0, 0, 0], [0, 0, 0], [1, 1, 0], [0, 0, 0])          # zero-length axis
    with pytest.raises(ValueError):
        optimal_foothold(reg, [0, 0, 0], [1, 0, 0], [3, 0, 0], [0, 0, 0])          # interior on axis
    with pytest.raises(ValueError):
        optimal_foothold(reg, [0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 0, 0], 100.0)
    with pytest.raises(ValueError):
        optimal_foothold(reg, [0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 0, 0], metric="abs")


# ------------------------------------------------------------------ the six §5.2 recovery cases -----
# (name, stance, tipping axis, paper's leg, paper's foothold [m]) — §5.2; leg 4's x sign per ERRATA E7.
PAPER_CASES = [
    ("climb-135", (1, 3, 5), (3, 5), 6, (-2.390, -1.908, -1.741)),
    ("descend-135", (1, 3, 5), (5, 1), 4, (2.490, -1.908, -1.741)),
    ("lateral-135", (1, 3, 5), (1, 3), 2, (0.000, 1.894, -1.783)),
    ("climb-246", (2, 4, 6), (6, 2), 3, (-2.390, 1.908, -1.741)),
    ("descend-246", (2, 4, 6), (2, 4), 1, (2.490, 1.913, -1.728)),
    ("lateral-246", (2, 4, 6), (4, 6), 5, (0.000, -1.894, -1.782)),
]


def _paper_case(stance, axis, rho):
    feet = _feet(stance)
    n, q = _plane(feet)
    choice = choose_leg("geometric", feet, axis, RP, n, q, rho)
    region = reachable_region_for_leg(RP, choice.leg, n, q, rho)
    interior = np.mean(np.stack(list(feet.values())), axis=0)
    current = FEET[choice.leg - 1] + np.array([0.0, 0.0, RP.swing_lift])   # lifted swing foot
    fh = optimal_foothold(region, feet[axis[0]], feet[axis[1]], interior, current)
    return choice, region, fh


@pytest.mark.parametrize("rho", [0.9, 0.5])
@pytest.mark.parametrize("name,stance,axis,leg,paper", PAPER_CASES, ids=[c[0] for c in PAPER_CASES])
def test_paper_section_5_2_cases_level_ground(name, stance, axis, leg, paper, rho):
    choice, region, fh = _paper_case(stance, axis, rho)
    assert choice.leg == leg == table_ii_leg(axis)
    paper = np.array(paper)
    gap = fh.point - paper
    print(f"\n{name:12s} rho={rho}: leg {choice.leg} {fh.label} ({fh.branch}, {fh.segment} "
          f"{fh.segment_angle_deg:.1f}°) ours {np.round(fh.point * 1e3)} mm, paper "
          f"{np.round(paper * 1e3)} mm, gap {np.round(gap * 1e3)} mm |{np.linalg.norm(gap) * 1e3:.0f}| mm, "
          f"beyond axis {fh.distance_beyond_axis * 1e3:.0f} mm")
    # Every paper foothold sits at the coxa's x, i.e. on the L–R line through H: the "R or L" branch
    # (relevant side at 0° for a13/a46, 32.1°–33.2° for the others, all < 45°).  We pick the same
    # point kind, on the same side of the body, beyond the axis.
    assert fh.label in ("L", "R") and fh.branch == "LR"
    assert gap[0] == pytest.approx(0.0, abs=1e-9)
    assert np.sign(fh.point[1]) == np.sign(paper[1])
    assert fh.distance_beyond_axis > 0.0
    assert region.contains(fh.point)
    # Loose: the lateral reach of reachable.py (exact J_θ clip, ϱ from the nearest reachable point) is
    # larger than the paper's; at ϱ = 0.9 the gap is ≈ 0.55–0.57 m, purely in y; at ϱ = 0.5 < 0.07 m.
    assert np.linalg.norm(gap) < (0.6 if rho == 0.9 else 0.1)


# ------------------------------------------------------------------------------ properties -----
def _tilted_normal(tilt_deg: float, azimuth: float) -> np.ndarray:
    t = math.radians(tilt_deg)
    return np.array([math.sin(t) * math.cos(azimuth), math.sin(t) * math.sin(azimuth), math.cos(t)])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(leg=st.integers(1, 6), tilt=st.floats(0.0, 15.0), az=st.floats(0.0, 2 * math.pi),
       height=st.floats(1.5, 1.9), rho=st.floats(0.3, 0.95),
       axis=st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4),
       interior=st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2),
       cur=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
       thr=st.floats(0.0, 90.0), metric=st.sampled_from(["signed", "unsigned"]))
def test_foothold_lies_in_region_and_on_plane(leg, tilt, az, height, rho, axis, interior, cur, thr, metric):
    n = _tilted_normal(tilt, az)
    q = np.array([0.0, 0.0, -height])
    try:
        region = reachable_region_for_leg(RP, leg, n, q, rho)
    except NoReachableGround:
        assume(False)
    p_i = np.array([axis[0], axis[1], 0.0])
    p_j = np.array([axis[2], axis[3], 0.0])
    g = np.array([interior[0], interior[1], 0.0])
    d = p_j[:2] - p_i[:2]
    assume(np.linalg.norm(d) > 0.1)
    assume(abs(d[0] * (g[1] - p_i[1]) - d[1] * (g[0] - p_i[0])) / np.linalg.norm(d) > 0.05)
    ch = optimal_foothold(region, p_i, p_j, g, np.array(cur), thr, metric=metric)
    assert ch.label in "ABCDLR"
    assert region.contains(ch.point, tol=1e-7)
    assert abs(float(n @ (ch.point - q))) < 1e-9                   # on the fitted plane
    assert np.all(np.abs(ch.uv) <= 1.0 + 1e-7)
    np.testing.assert_allclose(region.map(*np.clip(ch.uv, -1, 1)), ch.point, atol=1e-7)
    if metric == "signed":
        # Optimality: no point of the region (grid) lies farther beyond the axis than a boundary
        # choice, and an "R or L" choice is the better of the two.
        uu, vv = np.meshgrid(np.linspace(-1, 1, 9), np.linspace(-1, 1, 9))
        grid = region.map(uu, vv).reshape(-1, 3)
        sd = np.array([signed_distance_beyond_axis(p, p_i, p_j, g, n, q) for p in grid])
        if ch.branch == "boundary":
            assert ch.distance_beyond_axis >= sd.max() - 1e-9
        else:
            assert ch.distance_beyond_axis >= max(ch.distances["L"], ch.distances["R"]) - 1e-12
        assert ch.distance_beyond_axis == pytest.approx(
            signed_distance_beyond_axis(ch.point, p_i, p_j, g, n, q), abs=1e-12)


def test_default_threshold_documented_value():
    assert DEFAULT_ANGLE_THRESHOLD_DEG == 45.0


def test_no_leg_helps_is_flagged():
    """Stance {1, 2, 3, 6} tipping about a13 (the left side): the swing legs 4 and 5 stand on the right,
    their reachable ground lies inside the edge — the choice says so instead of pretending."""
    from hexatip_gym.method.ground import fit_plane
    robot = RobotParams()
    nom = robot.nominal_feet_body()
    feet = {leg: nom[leg - 1] for leg in (1, 2, 3, 6)}
    normal, point = fit_plane(np.array(list(feet.values())))
    c = choose_leg("table", feet, (1, 3), robot, normal, point, 0.46)
    assert c.rule == "geometric" and c.leg in (4, 5) and not c.helps and c.score < 0
    tripod = {leg: nom[leg - 1] for leg in (1, 3, 5)}
    n2, p2 = fit_plane(np.array(list(tripod.values())))
    assert choose_leg("table", tripod, (1, 3), robot, n2, p2, 0.46).helps
