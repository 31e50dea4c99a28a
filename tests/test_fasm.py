"""Tests for hexatip_gym.method.fasm — FASM, Zhang et al. 2024 §3 eqs. (4)–(9), ERRATA E1 (sign) and E2 (hull).

Expected values are derived by hand in each test (plane geometry), not taken from the module. A literal,
loop-based reference of eqs. (5)–(8) (3×3 projectors, arccos with the ERRATA E1 sign rule) is used to
check the vectorised implementation on random inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hexatip_gym.method.fasm import (
    FasmResult,
    edge_angles,
    effective_support_legs,
    fasm,
    net_wrench_from_contacts,
    static_margin,
    support_polygon,
)

MG = 5000.0 * 9.81  # the 5 t robot
Z = np.array([0.0, 0.0, 1.0])
GRAV = np.array([0.0, 0.0, -MG])
ZERO = np.zeros(3)

# Hexapod level stance (body frame, metres); legs 1-3 left (front, middle, rear), 4-6 right.
HEX = np.array(
    [
        [2.44, 1.91, -1.75],  # 1 left front
        [0.0, 1.894, -1.75],  # 2 left middle
        [-2.44, 1.91, -1.75],  # 3 left rear
        [2.44, -1.91, -1.75],  # 4 right front
        [0.0, -1.894, -1.75],  # 5 right middle
        [-2.44, -1.91, -1.75],  # 6 right rear
    ]
)
HEX_COG = np.array([0.05, 0.0, 0.0])

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------


def rect(w: float, L: float, z: float = 0.0) -> np.ndarray:
    """Feet at (±L, ±w, z): front-left, rear-left, rear-right, front-right."""
    return np.array([[L, w, z], [-L, w, z], [-L, -w, z], [L, -w, z]], dtype=float)


def edge_map(res: FasmResult) -> dict[frozenset, float]:
    """{frozenset({i, j}): angle} for each edge of a result (k >= 3)."""
    m = len(res.order)
    return {
        frozenset((int(res.order[e]), int(res.order[(e + 1) % m]))): float(res.edges_deg[e]) for e in range(m)
    }


def directed_edge_map(res: FasmResult) -> dict[tuple[int, int], float]:
    m = len(res.order)
    return {(int(res.order[e]), int(res.order[(e + 1) % m])): float(res.edges_deg[e]) for e in range(m)}


def reference_edge_angles(V, G, f, n, printed_rule: bool = False) -> np.ndarray:
    """Literal eqs. (5)–(8), one edge at a time. printed_rule=True: the paper's eq. (8) sign read as
    (l̂ × f*)·â < 0 → positive (Papadopoulos & Rey's clockwise rule); False: ERRATA E1."""
    V = np.asarray(V, float)
    E = np.eye(3)
    out = []
    m = len(V)
    for i in range(m):
        a = V[(i + 1) % m] - V[i]
        ah = a / np.linalg.norm(a)
        Pa = E - np.outer(ah, ah)
        f_ri = Pa @ f  # eq. 5
        n_ri = np.outer(ah, ah) @ n  # eq. 5
        l = Pa @ (V[(i + 1) % m] - G)  # eq. 6
        lh = l / np.linalg.norm(l)
        f_ni = np.cross(lh, n_ri) / np.linalg.norm(l)  # eq. 6
        fs = f_ri + f_ni  # eq. 7
        fsh = fs / np.linalg.norm(fs)  # ERRATA E1: normalise f*
        ang = math.degrees(math.acos(float(np.clip(fsh @ lh, -1.0, 1.0))))
        s = float(np.cross(lh, fsh) @ ah)
        positive = (s < 0) if printed_rule else (s > 0)
        out.append(ang if positive else -ang)
    return np.array(out)


def balanced_vertical_forces(points: np.ndarray, cog: np.ndarray, weight: float = MG) -> np.ndarray:
    """Vertical ground reactions (k×3) that statically balance `weight` at `cog` (min-norm solution):
    Σ f_z = W, Σ (x_i - G_x) f_z = 0, Σ (y_i - G_y) f_z = 0."""
    P = np.asarray(points, float)
    M = np.vstack([np.ones(len(P)), P[:, 0] - cog[0], P[:, 1] - cog[1]])
    fz = np.linalg.lstsq(M, np.array([weight, 0.0, 0.0]), rcond=None)[0]
    F = np.zeros_like(P)
    F[:, 2] = fz
    return F


@st.composite
def convex_feet(draw, min_k=3, max_k=7, z_spread=0.3):
    """k feet in convex position around the origin (angles with a minimum gap), slightly uneven heights."""
    k = draw(st.integers(min_k, max_k))
    gaps = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=k, max_size=k)))
    ang = np.cumsum(gaps / gaps.sum() * 2 * np.pi)
    ang += draw(st.floats(0.0, 2 * np.pi))
    r = np.array(draw(st.lists(st.floats(0.9, 1.1), min_size=k, max_size=k)))
    scale = draw(st.floats(0.5, 3.0))
    z = np.array(draw(st.lists(st.floats(-z_spread, z_spread), min_size=k, max_size=k)))
    pts = np.column_stack([scale * r * np.cos(ang), scale * r * np.sin(ang), z])
    return pts


@st.composite
def load_case(draw):
    """(points, cog, f_r, n_r): CoG above the feet, downward-dominated force, random moment."""
    pts = draw(convex_feet())
    s = float(np.abs(pts[:, :2]).max())
    cog = np.array(
        [draw(st.floats(-0.3, 0.3)) * s, draw(st.floats(-0.3, 0.3)) * s, draw(st.floats(0.5, 3.0))]
    )
    fz = draw(st.floats(1.0, 1e4))
    f = np.array([draw(st.floats(-0.5, 0.5)) * fz, draw(st.floats(-0.5, 0.5)) * fz, -fz])
    n = np.array([draw(st.floats(-0.3, 0.3)) * fz * s for _ in range(3)])
    return pts, cog, f, n


def rotation_strategy():
    return st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
        lambda q: sum(x * x for x in q) > 0.05
    ).map(lambda q: Rotation.from_quat(q).as_matrix())


def ang_diff(a, b):
    """Signed circular difference in degrees."""
    return (np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0


# ------------------------------------------------------------------------------------------------
# 1. rectangle, gravity only
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("w,L,h", [(1.91, 2.44, 1.75), (0.5, 1.0, 2.0), (2.0, 0.3, 0.1)])
def test_rectangle_gravity_only_centred(w, L, h):
    P = rect(w, L)
    res = fasm(P, [0.0, 0.0, h], GRAV, ZERO)
    em = edge_map(res)
    side = math.degrees(math.atan(w / h))
    end = math.degrees(math.atan(L / h))
    assert em[frozenset((0, 1))] == pytest.approx(side, abs=1e-9)  # left  (y = +w)
    assert em[frozenset((2, 3))] == pytest.approx(side, abs=1e-9)  # right (y = -w)
    assert em[frozenset((1, 2))] == pytest.approx(end, abs=1e-9)  # rear  (x = -L)
    assert em[frozenset((3, 0))] == pytest.approx(end, abs=1e-9)  # front (x = +L)
    assert res.margin_deg == pytest.approx(min(side, end), abs=1e-9)
    assert len(res.edges_deg) == 4


@SETTINGS
@given(
    w=st.floats(0.2, 3.0),
    L=st.floats(0.2, 3.0),
    h=st.floats(0.1, 5.0),
    u=st.floats(-0.95, 0.95),
    v=st.floats(-0.95, 0.95),
    z0=st.floats(-2.0, 2.0),
)
def test_rectangle_gravity_offset_cog(w, L, h, u, v, z0):
    """Each edge: atan(horizontal distance from the CoG's projection to that edge / h)."""
    P = rect(w, L, z0)
    cx, cy = u * L, v * w
    res = fasm(P, [cx, cy, z0 + h], GRAV, ZERO)
    em = edge_map(res)
    deg = lambda d: math.degrees(math.atan(d / h))  # noqa: E731
    assert em[frozenset((0, 1))] == pytest.approx(deg(w - cy), abs=1e-7)
    assert em[frozenset((2, 3))] == pytest.approx(deg(w + cy), abs=1e-7)
    assert em[frozenset((1, 2))] == pytest.approx(deg(L + cx), abs=1e-7)
    assert em[frozenset((3, 0))] == pytest.approx(deg(L - cx), abs=1e-7)


# ------------------------------------------------------------------------------------------------
# 2. CoG above / outside an edge
# ------------------------------------------------------------------------------------------------


def test_cog_above_edge_is_critical_and_outside_is_negative():
    w, L, h = 1.0, 2.0, 1.5
    P = rect(w, L)
    on = edge_map(fasm(P, [0.3, -w, h], GRAV, ZERO))
    assert on[frozenset((2, 3))] == pytest.approx(0.0, abs=1e-9)
    for d in (0.01, 0.2, 1.0):
        res = fasm(P, [0.3, -w - d, h], GRAV, ZERO)
        ang = edge_map(res)[frozenset((2, 3))]
        assert ang == pytest.approx(-math.degrees(math.atan(d / h)), abs=1e-9)
        assert res.margin_deg < 0
        assert set(res.min_edge) == {2, 3}


# ------------------------------------------------------------------------------------------------
# 3. horizontal push
# ------------------------------------------------------------------------------------------------


@SETTINGS
@given(F=st.floats(-3.0, 3.0), h=st.floats(0.3, 3.0), L=st.floats(0.3, 3.0), w=st.floats(0.3, 3.0))
def test_horizontal_push_toward_front_edge(F, h, L, w):
    """f_r = (F mg, 0, -mg): front edge atan(L/h) - atan(F), rear atan(L/h) + atan(F), sides unchanged
    (the edge-parallel component is projected out by eq. 5)."""
    P = rect(w, L)
    res = fasm(P, [0.0, 0.0, h], [F * MG, 0.0, -MG], ZERO)
    em = edge_map(res)
    end = math.atan(L / h)
    assert em[frozenset((3, 0))] == pytest.approx(math.degrees(end - math.atan(F)), abs=1e-7)
    assert em[frozenset((1, 2))] == pytest.approx(math.degrees(end + math.atan(F)), abs=1e-7)
    side = math.degrees(math.atan(w / h))
    assert em[frozenset((0, 1))] == pytest.approx(side, abs=1e-7)
    assert em[frozenset((2, 3))] == pytest.approx(side, abs=1e-7)


def test_push_beyond_tip_point_is_negative():
    L, h = 1.0, 2.0
    F = 1.01 * L / h  # just past atan(L/h)
    res = fasm(rect(1.0, L), [0, 0, h], [F * MG, 0, -MG], ZERO)
    assert res.margin_deg < 0 and set(res.min_edge) == {3, 0}


# ------------------------------------------------------------------------------------------------
# 4. the moment term acts (and has the right sign)
# ------------------------------------------------------------------------------------------------


def test_moment_about_edge_equals_cog_shift_toward_it():
    """n_r = M â (â the CCW edge direction) lowers that edge exactly as moving the CoG M/(mg) toward it.

    Derivation: gravity at G + δ n̂ (n̂ the edge's outward normal), seen from G, is the force -mg ẑ at G
    plus the moment δ n̂ × (-mg ẑ) = δ mg (ẑ × n̂) = δ mg â for a CCW edge (ẑ × n̂_out = â). So a
    positive moment along â is a shift toward that edge. Dropping the moment term would leave the angle
    at atan(d/h)."""
    w, L, h = 1.2, 2.0, 1.5
    P = rect(w, L)
    G = np.array([0.0, 0.0, h])
    res0 = fasm(P, G, GRAV, ZERO)
    for (i, j), d, n_out in [((2, 3), w, (0, -1)), ((3, 0), L, (1, 0)), ((0, 1), w, (0, 1)), ((1, 2), L, (-1, 0))]:
        a_hat = (P[j] - P[i]) / np.linalg.norm(P[j] - P[i])
        assert np.allclose(np.cross(Z, [n_out[0], n_out[1], 0.0]), a_hat)
        for delta in (0.1, 0.5, d + 0.3):
            M = delta * MG
            res = fasm(P, G, GRAV, M * a_hat)
            ang = edge_map(res)[frozenset((i, j))]
            expect = math.degrees(math.atan((d - delta) / h))
            assert ang == pytest.approx(expect, abs=1e-9)
            assert ang < edge_map(res0)[frozenset((i, j))] - 1.0  # fails if the moment is dropped
            shifted = fasm(P, G + delta * np.array([n_out[0], n_out[1], 0.0]), GRAV, ZERO)
            assert edge_map(shifted)[frozenset((i, j))] == pytest.approx(expect, abs=1e-9)


@SETTINGS
@given(
    pts=convex_feet(z_spread=0.0),
    h=st.floats(0.5, 3.0),
    dx=st.floats(-0.4, 0.4),
    dy=st.floats(-0.4, 0.4),
)
def test_moment_from_balanced_contacts_equals_shifted_cog(pts, h, dx, dy):
    """Same contact forces, two reference points: the body whose CoG is at G_A = c + δ (balanced, n_r = 0)
    and the same forces read about c (n_r ≠ 0, from eq. 4). Every edge angle must agree exactly."""
    s = float(np.abs(pts[:, :2]).max())
    c = np.array([0.0, 0.0, h])
    G_A = c + np.array([dx * s, dy * s, 0.0])
    F = balanced_vertical_forces(pts, G_A)
    f_A, n_A = net_wrench_from_contacts(pts, F, G_A)
    f_c, n_c = net_wrench_from_contacts(pts, F, c)
    assert np.allclose(f_A, GRAV) and np.allclose(f_c, GRAV)
    assert np.allclose(n_A, 0.0, atol=1e-6 * MG)
    # eq. 4 sign: n_r about c is gravity's moment at G_A about c, (G_A - c) × (-mg ẑ)
    assert np.allclose(n_c, np.cross(G_A - c, GRAV), atol=1e-6 * MG)
    ref = fasm(pts, G_A, f_A, n_A)
    got = fasm(pts, c, f_c, n_c)
    assert np.array_equal(ref.order, got.order)
    assert np.allclose(got.edges_deg, ref.edges_deg, atol=1e-6)
    dropped = fasm(pts, c, f_c, ZERO)
    if np.hypot(dx, dy) > 0.05:
        assert not np.allclose(dropped.edges_deg, ref.edges_deg, atol=1e-3)


# ------------------------------------------------------------------------------------------------
# 5. ERRATA E1 sign regression
# ------------------------------------------------------------------------------------------------


def test_errata_e1_ccw_centred_stance_is_positive():
    P = rect(1.0, 1.5)
    G = [0.0, 0.0, 1.0]
    order = support_polygon(P)
    V = P[order]
    # the polygon is CCW seen from above: positive signed area
    area2 = np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1])
    assert area2 > 0
    ours = edge_angles(V, G, GRAV, ZERO)
    assert np.all(ours > 0)
    # printed eq. (8) sign rule (read as (l̂ × f*)·â < 0 → +) on the paper's CCW edges: all negative
    printed = reference_edge_angles(V, np.array(G), GRAV, ZERO, printed_rule=True)
    assert np.all(printed < 0)
    assert np.allclose(printed, -ours)
    # and a clockwise polygon flips every sign (the order is part of the definition)
    assert np.allclose(edge_angles(V[::-1], G, GRAV, ZERO), -np.roll(ours[::-1], -1))


@SETTINGS
@given(case=load_case())
def test_vectorised_matches_literal_reference(case):
    """The vectorised atan2 form equals the literal eqs. (5)–(8) with ERRATA E1 (arccos + sign rule)."""
    pts, cog, f, n = case
    res = fasm(pts, cog, f, n)
    ref = reference_edge_angles(pts[res.order], cog, f, n)
    assert np.all(np.abs(ang_diff(res.edges_deg, ref)) < 1e-6)
    assert np.allclose(edge_angles(pts[res.order], cog, f, n), res.edges_deg)
    e = int(np.argmin(res.edges_deg))
    assert res.margin_deg == res.edges_deg[e]
    assert res.min_edge == (int(res.order[e]), int(res.order[(e + 1) % len(res.order)]))


# ------------------------------------------------------------------------------------------------
# 6. hexapod numbers (ERRATA E2)
# ------------------------------------------------------------------------------------------------


def test_hexapod_six_leg_stance_hull():
    res = fasm(HEX, HEX_COG, GRAV, ZERO)
    assert abs(res.margin_deg - 47.5) < 1.0
    assert res.margin_deg == pytest.approx(math.degrees(math.atan(1.91 / 1.75)), abs=1e-9)
    assert sorted(res.order.tolist()) == [0, 2, 3, 5]  # middle feet (16 mm inside) are not vertices
    assert set(res.min_edge) in ({0, 2}, {3, 5})  # a side edge (legs 1-3 or 4-6)
    em = edge_map(res)
    assert em[frozenset((0, 3))] == pytest.approx(math.degrees(math.atan((2.44 - 0.05) / 1.75)), abs=1e-9)
    assert em[frozenset((2, 5))] == pytest.approx(math.degrees(math.atan((2.44 + 0.05) / 1.75)), abs=1e-9)


def test_hexapod_literal_polygon_has_reflex_edges():
    hull = fasm(HEX, HEX_COG, GRAV, ZERO)
    lit = fasm(HEX, HEX_COG, GRAV, ZERO, hull=False)
    assert sorted(lit.order.tolist()) == list(range(6))
    assert len(lit.edges_deg) == 6
    # CCW: 6 (right rear) → 5 (right middle) → 4 (right front) → 1 → 2 → 3
    assert np.array_equal(np.roll(lit.order, -int(np.argmax(lit.order == 5))), [5, 4, 3, 0, 1, 2])
    # the middle feet are reflex vertices: cross of consecutive edges < 0 there
    V = HEX[lit.order][:, :2]
    e = np.roll(V, -1, axis=0) - V
    turn = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    reflex = {int(lit.order[(i + 1) % 6]) for i in np.flatnonzero(turn < 0)}
    assert reflex == {1, 4}
    # hand value for the edge 6 → 5: distance from (0.05, 0) to the line (-2.44,-1.91)-(0,-1.894)
    p, q, g = np.array([-2.44, -1.91]), np.array([0.0, -1.894]), np.array([0.05, 0.0])
    d = abs((q - p)[0] * (g - p)[1] - (q - p)[1] * (g - p)[0]) / np.linalg.norm(q - p)
    assert directed_edge_map(lit)[(5, 4)] == pytest.approx(math.degrees(math.atan(d / 1.75)), abs=1e-9)
    assert lit.margin_deg < hull.margin_deg - 0.1  # different and lower
    assert lit.margin_deg == pytest.approx(47.26, abs=0.01)


def test_hexapod_tripod_135():
    tri = HEX[[0, 2, 4]]  # legs 1, 3, 5

    def hand(g):
        """min over the three edges of atan(dist(g, edge line) / 1.75), plain 2-D geometry."""
        out = []
        for a, b in [(0, 1), (1, 2), (2, 0)]:
            p, q = tri[a, :2], tri[b, :2]
            d = abs((q - p)[0] * (g - p)[1] - (q - p)[1] * (g - p)[0]) / np.linalg.norm(q - p)
            out.append(math.degrees(math.atan(d / 1.75)))
        return min(out)

    res = fasm(tri, HEX_COG, GRAV, ZERO)
    # CoG at x = +0.05: the front diagonal (legs 1-5) is 0.98 m away → 29.26°. (With the CoG at the
    # origin both diagonals are 1.023 m away → 30.30°; the paper's 31.41° comes from its gait state.)
    assert res.margin_deg == pytest.approx(hand(HEX_COG[:2]), abs=1e-9)
    assert res.margin_deg == pytest.approx(29.26, abs=0.01)
    assert set(res.min_edge) == {0, 2}  # legs 1 and 5 (a51)
    centred = fasm(tri, ZERO, GRAV, ZERO)
    assert 30.0 <= centred.margin_deg <= 31.0
    assert centred.margin_deg == pytest.approx(hand(np.zeros(2)), abs=1e-9)
    # hull and literal polygon coincide for a triangle
    lit = directed_edge_map(fasm(tri, HEX_COG, GRAV, ZERO, hull=False))
    assert lit.keys() == directed_edge_map(res).keys()
    assert all(lit[k] == pytest.approx(v, abs=1e-12) for k, v in directed_edge_map(res).items())


# ------------------------------------------------------------------------------------------------
# 7. invariances
# ------------------------------------------------------------------------------------------------


@SETTINGS
@given(case=load_case(), R=rotation_strategy(), t=st.lists(st.floats(-10, 10), min_size=3, max_size=3))
def test_rigid_motion_invariance(case, R, t):
    pts, cog, f, n = case
    t = np.array(t)
    base = fasm(pts, cog, f, n)
    moved = fasm(pts @ R.T + t, R @ cog + t, R @ f, R @ n, up=R @ Z)
    a, b = directed_edge_map(base), directed_edge_map(moved)
    assert a.keys() == b.keys()
    assert all(abs(ang_diff(a[k], b[k])) < 1e-6 for k in a)
    assert abs(ang_diff(base.margin_deg, moved.margin_deg)) < 1e-6


@SETTINGS
@given(
    pts=st.lists(
        st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-0.5, 0.5)), min_size=3, max_size=8
    ),
    perm_seed=st.integers(0, 2**32 - 1),
    fz=st.floats(1.0, 1e4),
)
def test_permutation_invariance(pts, perm_seed, fz):
    P = np.array(pts)
    xy = P[:, :2]
    assume(np.ptp(xy, axis=0).max() > 0.1)
    perm = np.random.default_rng(perm_seed).permutation(len(P))
    G = np.array([0.1, -0.2, 1.5])
    f = np.array([0.1 * fz, 0.05 * fz, -fz])
    n = np.array([0.2, -0.1, 0.3]) * fz
    a = fasm(P, G, f, n)
    b = fasm(P[perm], G, f, n)
    assert np.allclose(np.sort(a.edges_deg), np.sort(b.edges_deg), atol=1e-9)
    assert a.margin_deg == pytest.approx(b.margin_deg, abs=1e-9)
    # same polygon vertices (as points) and same tipping axis
    assert sorted(map(tuple, P[a.order])) == sorted(map(tuple, P[perm][b.order]))
    assert {tuple(P[i]) for i in a.min_edge} == {tuple(P[perm][i]) for i in b.min_edge}


@SETTINGS
@given(case=load_case(), s=st.floats(1e-6, 1e6))
def test_positive_scaling_of_loads_invariance(case, s):
    pts, cog, f, n = case
    a = fasm(pts, cog, f, n)
    b = fasm(pts, cog, s * f, s * n)
    assert np.all(np.abs(ang_diff(a.edges_deg, b.edges_deg)) < 1e-7)


# ------------------------------------------------------------------------------------------------
# 8. degenerate supports
# ------------------------------------------------------------------------------------------------


def test_coincident_points_are_one_contact():
    """Feet closer than 1e-9 of the support's extent are merged (lexicographically first kept). The
    falsifying example of test_permutation_invariance: two feet 7e-44 m apart made a zero-length edge
    once G was subtracted, and a NaN margin."""
    P = np.array([(0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-7.275443134302462e-44, 1.0, 0.0)])
    G, f, n = np.array([0.1, -0.2, 1.5]), np.array([0.1, 0.05, -1.0]), np.array([0.2, -0.1, 0.3])
    res, line = fasm(P, G, f, n), fasm(P[[0, 2]], G, f, n)
    assert math.isfinite(res.margin_deg) and res.margin_deg == line.margin_deg
    assert sorted(map(tuple, P[res.order])) == sorted(map(tuple, P[[0, 2]]))
    # a line support runs between its true ends, also when x hardly varies along it
    assert sorted(support_polygon(np.vstack([P, (0.0, 2.0, 0.0)])).tolist()) == [0, 3]
    assert sorted(support_polygon(np.array([(0.0, 0, 0), (1e-12, 1, 0), (0, 2, 0)])).tolist()) == [0, 2]
    # 1e-6 of the extent apart: two real contacts, a short but proper edge
    sq = np.array([(-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 1.0, 0.0), (-1.0, 1.0, 0.0)])
    assert len(support_polygon(np.vstack([sq, sq[2] + (1e-6, -1e-6, 0.0)]))) == 5


def test_two_points_give_two_edges():
    P = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    res = fasm(P, [0.0, 0.0, 1.0], GRAV, ZERO)
    assert len(res.order) == 2 and len(res.edges_deg) == 2
    assert sorted(res.order.tolist()) == [0, 1]
    assert np.allclose(res.edges_deg, 0.0, atol=1e-9)  # gravity through the line: critical
    # CoG 0.3 to the left (+y) of the line, h = 1: the edge with the CoG on its left is +, the other -
    res = fasm(P, [0.0, 0.3, 1.0], GRAV, ZERO)
    dm = directed_edge_map(res)
    expect = math.degrees(math.atan(0.3))
    assert dm[(1, 0)] == pytest.approx(expect, abs=1e-9)  # (-1,0)→(1,0): +y is on its left
    assert dm[(0, 1)] == pytest.approx(-expect, abs=1e-9)
    assert res.margin_deg == pytest.approx(-expect, abs=1e-9)
    assert res.min_edge == (0, 1)


def test_collinear_and_duplicate_points():
    line = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0], [1.0, 0, 0]])
    for hull in (True, False):
        order = support_polygon(line, hull=hull)
        assert sorted(order.tolist()) == [0, 3]
        res = fasm(line, [1.5, 0.0, 1.0], GRAV, ZERO, hull=hull)
        assert len(res.edges_deg) == 2 and np.allclose(res.edges_deg, 0.0, atol=1e-9)
    # a square with a duplicated corner and a point in the middle of an edge
    sq = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [1, 1, 0], [0.5, 0, 0], [0.5, 0.5, 0]])
    order = support_polygon(sq)
    assert len(order) == 4  # one copy of the duplicated corner (2 or 4), no edge midpoint, no centre
    assert {tuple(sq[i]) for i in order} == {tuple(sq[i]) for i in range(4)}
    res = fasm(sq, [0.5, 0.5, 1.0], GRAV, ZERO)
    assert np.allclose(res.edges_deg, math.degrees(math.atan(0.5)))
    lit = support_polygon(sq, hull=False)  # duplicates dropped, everything else kept
    assert len(lit) == 6 and {0, 1, 3, 5, 6} <= set(lit.tolist())
    assert np.all(np.isfinite(fasm(sq, [0.5, 0.4, 1.0], GRAV, ZERO, hull=False).edges_deg))
    # three collinear + one off the line → triangle
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]])
    assert sorted(support_polygon(tri).tolist()) == [0, 2, 3]
    # points stacked along up (same projection): one of them is kept
    stacked = np.array([[0.0, 0, 0], [0.0, 0, 0.5], [1, 0, 0], [0, 1, 0]])
    assert len(support_polygon(stacked)) == 3


def test_too_few_distinct_points_raise():
    with pytest.raises(ValueError):
        support_polygon(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        fasm(np.zeros((1, 3)), ZERO, GRAV, ZERO)
    with pytest.raises(ValueError):
        fasm(np.array([[0, 0, 0], [np.nan, 0, 0]]), ZERO, GRAV, ZERO)


def test_support_polygon_is_ccw_about_up():
    P = rect(1.0, 2.0) + np.array([0, 0, 0.1]) * np.arange(4)[:, None]  # uneven heights
    o = support_polygon(P)
    V = P[o]
    assert np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1]) > 0
    down = support_polygon(P, up=-Z)  # seen from below: the reverse cycle
    assert list(down) in [list(np.roll(o[::-1], s)) for s in range(4)]


# ------------------------------------------------------------------------------------------------
# 9. static tilt
# ------------------------------------------------------------------------------------------------


@SETTINGS
@given(alpha=st.floats(-40.0, 40.0), w=st.floats(0.5, 2.0), L=st.floats(0.5, 3.0), h=st.floats(0.5, 2.0))
def test_static_tilt_about_edge_axis(alpha, w, L, h):
    """Gravity rotated by α about +x (parallel to the side edges) leans toward +y: the left edge's angle
    drops by exactly α, the right edge's rises by α, front/rear are unchanged (projection, eq. 5)."""
    P = rect(w, L)
    g = Rotation.from_rotvec([math.radians(alpha), 0, 0]).apply(GRAV)
    assert g[1] * alpha >= 0  # leans toward +y for α > 0
    em = edge_map(fasm(P, [0, 0, h], g, ZERO))
    side = math.degrees(math.atan(w / h))
    assert em[frozenset((0, 1))] == pytest.approx(side - alpha, abs=1e-7)
    assert em[frozenset((2, 3))] == pytest.approx(side + alpha, abs=1e-7)
    end = math.degrees(math.atan(L / h))
    assert em[frozenset((1, 2))] == pytest.approx(end, abs=1e-7)
    assert em[frozenset((3, 0))] == pytest.approx(end, abs=1e-7)


# ------------------------------------------------------------------------------------------------
# guards, eq. (4) helper, result type
# ------------------------------------------------------------------------------------------------


def test_no_net_force_is_critical():
    res = fasm(rect(1.0, 1.0), [0, 0, 1.0], ZERO, ZERO)
    assert np.array_equal(res.edges_deg, np.zeros(4)) and res.margin_deg == 0.0


def test_cancelled_tipping_force_on_one_edge_is_critical():
    """f ⟂ l̂ in the edge's plane and a moment cancelling it: f* = 0 on that edge → θ = 0."""
    w, L, h = 1.0, 2.0, 1.5
    P = rect(w, L)
    l = np.array([0.0, -w, -h])  # CoG → right edge (â = +x)
    s = 100.0
    f = s * np.array([0.0, h, -w])  # ⟂ l and ⟂ â: f = s|l| b̂
    n = s * (l @ l) * np.array([1.0, 0.0, 0.0])  # |l| f·b̂ = â·n  →  f* = 0
    ang = edge_map(fasm(P, [0, 0, h], f, n))[frozenset((2, 3))]
    assert ang == 0.0
    # rotated and shifted, the cancellation is only up to rounding: still exactly critical (without
    # the guard atan2 of rounding noise gives arbitrary angles, e.g. 70° or 88°)
    for rv in ([0.3, -0.2, 0.5], [1.0, 2.0, 3.0], [-2.0, 0.1, 0.7]):
        R = Rotation.from_rotvec(rv).as_matrix()
        t = np.array([0.7, -0.3, 2.1])
        res = fasm(P @ R.T + t, R @ [0, 0, h] + t, R @ f, R @ n, up=R @ Z)
        em = edge_map(res)
        assert em[frozenset((2, 3))] == 0.0
        assert em[frozenset((0, 1))] != 0.0


def test_net_wrench_from_contacts_sign_eq4():
    P = rect(1.0, 2.0)
    G = np.array([0.2, -0.1, 1.0])
    F = balanced_vertical_forces(P, G)
    f, n = net_wrench_from_contacts(P, F, G)
    assert np.allclose(f, GRAV) and np.allclose(n, 0.0, atol=1e-6)
    F2 = np.array([[1.0, 2.0, 3.0], [0, 0, 0], [0, 0, 0], [0, 0, 0]])
    f2, n2 = net_wrench_from_contacts(P, F2, G)
    assert np.allclose(f2, -F2[0]) and np.allclose(n2, -np.cross(P[0] - G, F2[0]))


def test_result_is_frozen():
    res = fasm(rect(1.0, 1.0), [0, 0, 1.0], GRAV, ZERO)
    with pytest.raises(AttributeError):
        res.margin_deg = 1.0  # type: ignore[misc]
    assert isinstance(res.margin_deg, float)
    assert all(isinstance(i, int) for i in res.min_edge)


def test_edge_angles_zero_length_edge_is_nan():
    V = rect(1.0, 1.0)[[0, 1, 1, 2, 3]]
    out = edge_angles(V, [0, 0, 1.0], GRAV, ZERO)
    assert np.isnan(out[1]) and np.all(np.isfinite(np.delete(out, 1)))
    assert np.allclose(np.delete(out, 1), 45.0)


# ------------------------------------------------------------------------------------------------
# 10. effective support legs (§2.2)
# ------------------------------------------------------------------------------------------------


def test_effective_support_legs():
    F = np.zeros((6, 3))
    F[:, 2] = [100.0, 500.0, 300.0, 450.0, 50.0, 200.0]
    F[:, 0] = [900.0, 0, 0, 0, 0, 0]  # tangential force does not count
    labels = [1, 2, 3, 4, 5, 6]
    assert effective_support_legs(F, Z, labels) == (2, 4)
    # normal along a tilted up direction
    up = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    F2 = np.array([[0, 10, 0], [0, 0, 5], [0, 3, 3], [0, -10, 12]], dtype=float)
    assert effective_support_legs(F2, up, "abcd") == ("a", "c")
    # ties keep input order
    assert effective_support_legs(np.tile([0, 0, 1.0], (3, 1)), Z, ["x", "y", "z"]) == ("x", "y")


# ------------------------------------------------------------------------------------------------
# 11. the scalar fast path equals the previous numpy-vectorised implementation
# ------------------------------------------------------------------------------------------------
# _prev_* is a verbatim copy (trimmed of comments) of hexatip_gym.method.fasm before the plain-Python rewrite.


def _prev_plane_basis(ux, uy, uz):
    nu = math.sqrt(ux * ux + uy * uy + uz * uz)
    if not 0.0 < nu < math.inf:
        raise ValueError("up")
    ux, uy, uz = ux / nu, uy / nu, uz / nu
    if abs(ux) < 0.9:
        e1x, e1y, e1z = 1.0 - ux * ux, -ux * uy, -ux * uz
    else:
        e1x, e1y, e1z = -uy * ux, 1.0 - uy * uy, -uy * uz
    ne = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x, e1y, e1z = e1x / ne, e1y / ne, e1z / ne
    e2x, e2y, e2z = uy * e1z - uz * e1y, uz * e1x - ux * e1z, ux * e1y - uy * e1x
    return np.array([[e1x, e2x, ux], [e1y, e2y, uy], [e1z, e2z, uz]])


def _prev_hull_2d(xy):
    pts = xy.tolist()
    idx = sorted(range(len(pts)), key=pts.__getitem__)
    (x0, y0, _), (x1, y1, _) = pts[idx[0]], pts[idx[-1]]
    scale2 = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not 0.0 < scale2 < math.inf:
        raise ValueError("support polygon")
    eps = 1e-10 * scale2

    def chain(seq):
        out = []
        for i in seq:
            px, py, _ = pts[i]
            while len(out) >= 2:
                ox, oy, _ = pts[out[-2]]
                ax, ay, _ = pts[out[-1]]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > eps:
                    break
                out.pop()
            out.append(i)
        return out

    lower = chain(idx)
    upper = chain(reversed(idx))
    return lower[:-1] + upper[:-1]


def _prev_support_polygon(points, up=Z, hull=True):
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise ValueError("points")
    xyh = p @ _prev_plane_basis(*np.asarray(up, dtype=float).reshape(3).tolist())
    h = _prev_hull_2d(xyh)
    if hull or len(h) < 3:
        return np.array(h, dtype=np.intp)
    xy = xyh[:, :2]
    scale = float(np.ptp(xy, axis=0).max())
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
    dup = np.triu(d2 <= (1e-9 * scale) ** 2, k=1).any(axis=0)
    keep = np.flatnonzero(~dup)
    c = xy[keep].mean(axis=0)
    ang = np.arctan2(xy[keep, 1] - c[1], xy[keep, 0] - c[0])
    return keep[np.argsort(ang, kind="stable")].astype(np.intp)


def _prev_edge_angles_rad(V, G, f, n):
    nxt = np.roll(np.arange(V.shape[0]), -1)
    Q = V - G
    Qn = Q.take(nxt, axis=0)
    A = Qn - Q
    f0, f1, f2 = f.tolist()
    n0, n1, n2 = n.tolist()
    H = np.array([[0.0, f2, -f1, f0, n0], [-f2, 0.0, f0, f1, n1], [f1, -f0, 0.0, f2, n2]])
    B = Q @ H
    Bn = B.take(nxt, axis=0)
    D = Bn - B
    aa = np.vecdot(A, A)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.vecdot(A, Qn) / aa
        x = Bn[:, 3] - D[:, 3] * t
        y = (np.vecdot(Q, Bn[:, :3]) - D[:, 4]) / np.sqrt(aa)
        theta = np.arctan2(y, x)
        q0, q1, q2 = Q[0].tolist()
        R = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        thr = 1e-9 * (math.sqrt(f0 * f0 + f1 * f1 + f2 * f2) * R + math.sqrt(n0 * n0 + n1 * n1 + n2 * n2))
        theta *= np.hypot(x, y) > thr
    return theta


def _prev_edge_angles(vertices, cog, net_force, net_moment):
    V = np.asarray(vertices, dtype=float)
    G, f, n = (np.asarray(v, dtype=float).reshape(3) for v in (cog, net_force, net_moment))
    A = np.roll(V, -1, axis=0) - V
    ok = np.einsum("ij,ij->i", A, A) > 0.0
    if ok.all():
        return np.degrees(_prev_edge_angles_rad(V, G, f, n))
    out = np.full(V.shape[0], np.nan)
    for i in np.flatnonzero(ok):
        out[i] = _prev_edge_angles_rad(V[[i, (i + 1) % V.shape[0]]], G, f, n)[0]
    return np.degrees(out)


def _prev_fasm(points, cog, net_force, net_moment, up=Z, hull=True):
    P = np.asarray(points, dtype=float)
    order = _prev_support_polygon(P, up, hull)
    G, f, n = (np.asarray(v, dtype=float).reshape(3) for v in (cog, net_force, net_moment))
    theta = np.degrees(_prev_edge_angles_rad(P.take(order, axis=0), G, f, n))
    e = int(np.argmin(theta))
    m = order.shape[0]
    return float(theta[e]), theta, order, (int(order[e]), int(order[(e + 1) % m]))


def _prev_net_wrench(points, forces, cog):
    P, F = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
    G = np.asarray(cog, dtype=float).reshape(3)
    return -F.sum(axis=0), -np.cross(P - G, F).sum(axis=0)


def _prev_effective_support_legs(forces, up, labels):
    F = np.asarray(forces, dtype=float)
    labels = list(labels)
    u = np.asarray(up, dtype=float).reshape(3)
    normal = F @ (u / np.sqrt(u @ u))
    top = np.argsort(-normal, kind="stable")[:2]
    return labels[int(top[0])], labels[int(top[1])]


def _random_up(rng, kind):
    if kind == "default":
        return None
    if kind == "z":
        return np.array([0.0, 0.0, 2.5])
    if kind == "-z":
        return -Z
    if kind == "x":  # the |u_x| >= 0.9 branch of the plane basis
        return np.array([1.0, 0.2, -0.1])
    if kind == "list":
        return list(Rotation.from_rotvec(rng.normal(0.0, 0.3, 3)).as_matrix()[:, 2])
    R = Rotation.from_rotvec(rng.normal(0.0, 0.3 if kind == "tilted" else 2.0, 3)).as_matrix()
    return R[:, 2]  # a strided view, as the env passes it


UP_KINDS = ["default", "z", "-z", "x", "list", "tilted", "any"]


def _points_along_up(rng, k, up):
    """k random feet roughly in the plane ⟂ up (so the projected polygon is not degenerate)."""
    u = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float) / np.linalg.norm(up)
    e1 = np.cross(u, [0.3, 0.5, 0.7])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    ab = rng.uniform(-3.0, 3.0, (k, 2))
    if rng.random() < 0.5:  # convex position, as real stances mostly are
        ang = np.sort(rng.uniform(0.0, 2 * np.pi, k))
        ab = 2.5 * np.column_stack([np.cos(ang), np.sin(ang)])
    h = rng.uniform(-0.3, 0.3, k)
    return ab[:, :1] * e1 + ab[:, 1:] * e2 + h[:, None] * u + rng.uniform(-5.0, 5.0, 3), u


def _assert_same_result(res, ref, tol=1e-9):
    margin, edges, order, min_edge = ref
    assert np.array_equal(res.order, order)
    assert res.edges_deg.shape == edges.shape
    assert np.array_equal(np.isnan(res.edges_deg), np.isnan(edges))
    assert np.all(np.abs(ang_diff(res.edges_deg, edges))[~np.isnan(edges)] <= tol)
    if res.min_edge != min_edge:  # a tie (collinear edges of the literal polygon) broken by round-off
        e, m = list(zip(order.tolist(), np.roll(order, -1).tolist())).index(res.min_edge), len(order)
        assert abs(res.edges_deg[e] - margin) <= tol and m == len(res.order)
    assert isinstance(res.margin_deg, float)
    assert abs(ang_diff(res.margin_deg, margin)) <= tol or (math.isnan(margin) and math.isnan(res.margin_deg))


@pytest.mark.parametrize("up_kind", UP_KINDS)
@pytest.mark.parametrize("hull", [True, False])
def test_fast_path_matches_previous_implementation(up_kind, hull):
    rng = np.random.default_rng(UP_KINDS.index(up_kind) + 10 * hull)
    for _ in range(300):
        k = int(rng.integers(2, 9))
        up = _random_up(rng, up_kind)
        P, u = _points_along_up(rng, k, up)
        cog = P.mean(axis=0) + rng.uniform(0.5, 2.5) * u + rng.normal(0.0, 0.3, 3)
        fz = rng.uniform(1.0, 1e5)
        f = -fz * u + rng.normal(0.0, 0.3 * fz, 3)
        n = rng.normal(0.0, 0.5 * fz, 3) if rng.random() < 0.8 else np.zeros(3)
        args = (P, cog, f, n) if up is None else (P, cog, f, n, up)
        ref = _prev_fasm(*args, hull=hull)
        res = fasm(*args, hull=hull)
        _assert_same_result(res, ref)
        assert np.array_equal(support_polygon(*((P,) if up is None else (P, up)), hull=hull), ref[2])
        # list inputs take the slow conversion path: same answer
        lists = (P.tolist(), cog.tolist(), f.tolist(), n.tolist()) + (() if up is None else (up,))
        _assert_same_result(fasm(*lists, hull=hull), ref)


@pytest.mark.parametrize("up", [Z, -Z, np.array([0.0, 3.0, 0.0]), np.array([-1.0, 0.0, 0.0])])
@pytest.mark.parametrize("hull", [True, False])
def test_fast_path_matches_previous_on_degenerate_grids(up, hull):
    """Collinear, duplicated and stacked points on an integer grid (exact projections, so both versions
    must make the same collinearity decisions), up along an axis."""
    rng = np.random.default_rng(7)
    for _ in range(400):
        k = int(rng.integers(2, 9))
        P = rng.integers(-2, 3, (k, 3)).astype(float)
        if rng.random() < 0.5:
            P[:, int(rng.integers(0, 3))] = 0.0  # many collinear / coincident projections
        cog = np.array([0.3, -0.2, 0.1]) + 2.0 * up / np.linalg.norm(up)
        f, n = -100.0 * up + rng.normal(0.0, 10.0, 3), rng.normal(0.0, 50.0, 3)
        try:
            ref = _prev_fasm(P, cog, f, n, up, hull=hull)
        except ValueError:
            with pytest.raises(ValueError):
                fasm(P, cog, f, n, up, hull=hull)
            continue
        _assert_same_result(fasm(P, cog, f, n, up, hull=hull), ref)


def test_edge_angles_matches_previous_implementation():
    rng = np.random.default_rng(3)
    for _ in range(300):
        m = int(rng.integers(2, 8))
        V = rng.normal(0.0, 2.0, (m, 3))
        if rng.random() < 0.3:
            V[int(rng.integers(0, m))] = V[int(rng.integers(0, m))]  # maybe a zero-length edge
        G, f, n = rng.normal(0.0, 1.0, 3), rng.normal(0.0, 100.0, 3), rng.normal(0.0, 100.0, 3)
        ref = _prev_edge_angles(V, G, f, n)
        got = edge_angles(V, G, f, n)
        assert got.flags.writeable
        assert np.array_equal(np.isnan(got), np.isnan(ref))
        assert np.all(np.abs(ang_diff(got, ref))[~np.isnan(ref)] <= 1e-9)


def test_net_wrench_and_effective_legs_match_previous_implementation():
    rng = np.random.default_rng(4)
    for _ in range(300):
        k = int(rng.integers(0, 8))
        P, F, G = rng.normal(0.0, 2.0, (k, 3)), rng.normal(0.0, 1e4, (k, 3)), rng.normal(0.0, 1.0, 3)
        f_ref, n_ref = _prev_net_wrench(P, F, G)
        f, n = net_wrench_from_contacts(P, F, G)
        assert f.shape == n.shape == (3,) and f.dtype == n.dtype == np.float64
        assert np.allclose(f, f_ref, rtol=1e-12, atol=1e-9) and np.allclose(n, n_ref, rtol=1e-12, atol=1e-8)
        f[0] = 1.0  # fresh, writable arrays
        if k >= 2:
            Fi = rng.integers(0, 4, (k, 3)).astype(float)  # integer forces: many exact ties
            labels = list(range(10, 10 + k))
            for up in (Z, np.array([0.0, 0.0, 3.0]), rng.normal(0.0, 1.0, 3)):
                for FF in (F, Fi):
                    got = effective_support_legs(FF, up, labels)
                    assert got == _prev_effective_support_legs(FF, up, labels)
    # NaN normal forces sort last, as np.argsort does
    Fn = np.array([[0, 0, np.nan], [0, 0, 1.0], [0, 0, np.nan], [0, 0, 2.0]])
    assert effective_support_legs(Fn, Z, "abcd") == _prev_effective_support_legs(Fn, Z, "abcd") == ("d", "b")


def test_fasm_rejects_non_finite_points_anywhere():
    """A NaN/inf point that is not a lexicographic extreme used to slip through the sort silently."""
    for bad in (np.nan, np.inf, -np.inf):
        for col in range(3):
            P = np.array([[0.0, 0, 0], [1, 0.5, 0], [2, 0, 0], [1, 1, 0]])
            P[1, col] = bad
            for up in (Z, np.array([0.1, 0.2, 1.0])):
                with pytest.raises(ValueError):
                    fasm(P, [1, 0.3, 1], GRAV, ZERO, up)


def test_result_arrays_are_read_only_for_good():
    a = fasm(rect(1.0, 1.0), [0, 0, 1.0], GRAV, ZERO)
    b = fasm(rect(1.0, 1.0), [0.1, 0, 1.0], GRAV, ZERO)
    for r in (a, b):
        with pytest.raises(ValueError):
            r.order[0] = 1
        with pytest.raises(ValueError):
            r.edges_deg[0] = 1.0
        with pytest.raises(ValueError):
            r.order.flags.writeable = True  # order arrays may be shared between results
    assert r.order.dtype == np.intp
    assert np.array_equal(a.order, b.order)


# --------------------------------------------------------------------------------------------------
# static_margin: eqs. (3)–(9) with f_r = the weight, n_r = 0, at the true CoG (issue #11)
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("half, height", [(1.0, 1.0), (1.9, 1.75), (0.5, 2.0)])
def test_static_margin_square_support_centred_cog(half, height):
    """Square support ±half, CoG at height h over its centre: the weight reaches an edge after tilting
    by atan(half / h) -- every edge alike."""
    sq = np.array([[half, half, 0.0], [-half, half, 0.0], [-half, -half, 0.0], [half, -half, 0.0]])
    res = static_margin(sq, [0.0, 0.0, height], 5000.0)
    expected = math.degrees(math.atan(half / height))
    assert res.margin_deg == pytest.approx(expected, abs=1e-9)
    assert np.allclose(res.edges_deg, expected, atol=1e-9)


def test_static_margin_goes_negative_outside_the_polygon():
    sq = np.array([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0]])
    on_edge = static_margin(sq, [1.0, 0.0, 1.0], 5000.0)
    outside = static_margin(sq, [1.5, 0.0, 1.0], 5000.0)
    assert on_edge.margin_deg == pytest.approx(0.0, abs=1e-9)
    # 0.5 m beyond the edge x = 1 at 1 m height: −atan(0.5)
    assert outside.margin_deg == pytest.approx(-math.degrees(math.atan(0.5)), abs=1e-9)
    assert set(outside.min_edge) == {0, 3}                      # the edge x = +1 (unordered pair, E8)


def test_static_margin_on_a_tilted_plate_is_the_level_margin_minus_the_tilt():
    """A 1-3-5-like rectangle on a plate rolled by α about x, CoG at height h over its centre (plate
    frame): the downhill edge's margin is atan(half_y / h) − α, the uphill one's atan(half_y / h) + α."""
    hx, hy, h, alpha = 2.4, 1.9, 1.75, math.radians(20.0)
    rect = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    rot = Rotation.from_euler("x", alpha).as_matrix()
    res = static_margin(rect @ rot.T, rot @ [0.0, 0.0, h], 5600.0, up=rot[:, 2])
    base = math.atan(hy / h)
    assert res.margin_deg == pytest.approx(math.degrees(base - alpha), abs=1e-9)
    assert max(res.edges_deg) == pytest.approx(math.degrees(max(base + alpha, math.atan(hx / h))), abs=1e-9)
    # past the static limit α > atan(hy / h) ≈ 47.4°: negative
    rot = Rotation.from_euler("x", math.radians(50.0)).as_matrix()
    assert static_margin(rect @ rot.T, rot @ [0.0, 0.0, h], 5600.0, up=rot[:, 2]).margin_deg < 0


def test_static_margin_equals_contact_fasm_at_rest():
    """On level ground at rest the net contact wrench is the weight (eq. 3, no inertia): the contact
    FASM from statically admissible foot forces then equals the static margin, for any support + CoG."""
    rng = np.random.default_rng(11)
    for stance in ([0, 2, 4], [1, 3, 5], list(range(6)), [0, 2, 3, 5]):
        pts = HEX[stance]
        cog = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), 0.0])
        # vertical forces with Σ f = m g and zero moment about the CoG (minimum-norm for k > 3)
        a = np.vstack([np.ones(len(pts)), pts[:, 0] - cog[0], pts[:, 1] - cog[1]])
        fz = np.linalg.pinv(a) @ np.array([MG, 0.0, 0.0])
        assert (fz > 0).all()
        forces = np.zeros((len(pts), 3))
        forces[:, 2] = fz
        fr, nr = net_wrench_from_contacts(pts, forces, cog)
        assert np.allclose(fr, GRAV) and np.allclose(nr, 0.0, atol=1e-6)
        contact = fasm(pts, cog, fr, nr)
        static = static_margin(pts, cog, MG / 9.81)
        assert static.margin_deg == pytest.approx(contact.margin_deg, abs=1e-7)
        assert np.allclose(static.edges_deg, contact.edges_deg, atol=1e-7)
        assert static.min_edge == contact.min_edge


def test_static_margin_ignores_the_size_of_the_weight_and_checks_its_inputs():
    sq = np.array([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0]])
    cog = [0.2, -0.1, 1.3]
    a = static_margin(sq, cog, 5000.0).margin_deg
    assert static_margin(sq, cog, 1.0, g=1.62).margin_deg == pytest.approx(a, abs=1e-12)
    # gravity given as an arbitrary-length direction: only its direction counts
    assert static_margin(sq, cog, 5000.0, down=(0.0, 0.0, -7.0)).margin_deg == pytest.approx(a, abs=1e-12)
    for bad in (dict(total_mass=0.0), dict(total_mass=float("nan")), dict(total_mass=5000.0, g=-9.81),
                dict(total_mass=5000.0, down=(0.0, 0.0, 0.0))):
        with pytest.raises(ValueError):
            static_margin(sq, cog, **bad)
