"""Tests for hexatip_gym.method.stability_cone — the stability-cone rows of Zhang et al. 2024 §4.3, eqs. (19)–(24),
with ERRATA E5 (the l̂× of the equivalent couple, z_G for x_G, T_j = skew(P_j − P_G)).

The references here are independent of the module: f*_i straight from eqs. (5)–(7) on the wrench of
fasm.net_wrench_from_contacts, a literal 3×3k V_i built from skew matrices, the cone's centroid from the
shoelace formula in in-plane coordinates, and "inside the circular cone" as "the ray hits the base disk".
Hand-derived numbers: a level square of feet (±1, ±1, −1) with the CoG at the origin.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hexatip_gym.method.fasm import fasm, net_wrench_from_contacts
from hexatip_gym.method.force_qp import ForceQP
from hexatip_gym.method.stability_cone import (
    CONE_STATUSES,
    DegenerateConeError,
    cone_geometry,
    cone_rows,
    fasm_net_force_matrix,
    implied_margin_deg,
    solve_with_cone,
)
from hexatip_gym.params import G as GRAVITY

M = 5000.0
MG = M * GRAVITY  # ForceQP's force unit
Z = np.array([0.0, 0.0, 1.0])
SQ = np.array([[1.0, 1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, -1.0], [1.0, -1.0, -1.0]])
O = np.zeros(3)
# Hexapod level stance (body frame, m), legs 1-3 left (front, middle, rear), 4-6 right (as test_fasm.py)
HEX = np.array([[2.44, 1.91, -1.75], [0.0, 1.894, -1.75], [-2.44, 1.91, -1.75],
                [2.44, -1.91, -1.75], [0.0, -1.894, -1.75], [-2.44, -1.91, -1.75]])
HEX_COG = np.array([0.05, 0.0, 0.0])
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)


# ------------------------------------------------------------------------------------------------
# independent references
# ------------------------------------------------------------------------------------------------


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def hull_ccw(P):
    """CCW convex hull of the xy projection (Andrew's monotone chain, collinear points dropped), input
    indices, starting at the lexicographically smallest (x, y) vertex."""
    idx = sorted(range(len(P)), key=lambda i: (P[i, 0], P[i, 1]))

    def turn(o, a, b):
        return (P[a, 0] - P[o, 0]) * (P[b, 1] - P[o, 1]) - (P[a, 1] - P[o, 1]) * (P[b, 0] - P[o, 0])

    chains = []
    for seq in (idx, idx[::-1]):
        ch = []
        for i in seq:
            while len(ch) >= 2 and turn(ch[-2], ch[-1], i) <= 1e-12:
                ch.pop()
            ch.append(i)
        chains.append(ch[:-1])
    return chains[0] + chains[1]


def fstar_ref(P, cog, forces, order):
    """f*_i of eqs. (5)–(7) for every edge of the polygon ``order``, from fasm's own eq. (4) wrench."""
    fr, nr = net_wrench_from_contacts(P, forces, cog)
    out = []
    m = len(order)
    for e in range(m):
        Vi, Vj = P[order[e]], P[order[(e + 1) % m]]
        a = (Vj - Vi) / np.linalg.norm(Vj - Vi)
        Pa = np.outer(a, a)
        l = (np.eye(3) - Pa) @ (Vj - cog)
        lh = l / np.linalg.norm(l)
        out.append((np.eye(3) - Pa) @ fr + np.cross(lh, Pa @ nr) / np.linalg.norm(l))  # eqs. 5–7
    return np.array(out)


def V_literal(P, cog, order, printed=False):
    """ERRATA E5: V_i = (E − ââᵀ)[E … E] + (1/‖l‖)[l̂]×(ââᵀ)[T_1 … T_k], T_j = skew(P_j − P_G).
    printed=True: the paper's eq. (20) as printed (no [l̂]×)."""
    k = len(P)
    Es = np.hstack([np.eye(3)] * k)
    Ts = np.hstack([skew(p - cog) for p in P])
    out = []
    for e in range(len(order)):
        Vi, Vj = P[order[e]], P[order[(e + 1) % len(order)]]
        a = (Vj - Vi) / np.linalg.norm(Vj - Vi)
        Pa = np.outer(a, a)
        l = (np.eye(3) - Pa) @ (Vj - cog)
        L = np.eye(3) if printed else skew(l / np.linalg.norm(l))
        out.append((np.eye(3) - Pa) @ Es + L @ Pa @ Ts / np.linalg.norm(l))
    return np.array(out)


def edge_angle(w, P, cog, i, j):
    """FASM angle (rad) of a vector w about the edge P_i → P_j: atan2(w·b̂, w·l̂) (eq. 8, ERRATA E1)."""
    a = (P[j] - P[i]) / np.linalg.norm(P[j] - P[i])
    l = (np.eye(3) - np.outer(a, a)) @ (P[j] - cog)
    lh = l / np.linalg.norm(l)
    return math.atan2(w @ np.cross(a, lh), w @ lh)


def ref_cone(P, cog, lam, n):
    """G_s, ρ of eqs. (21)–(22) on the plane with normal n through the feet's mean: shoelace centroid in
    in-plane coordinates of the hull projected along z, distances to the edge lines."""
    n = n / np.linalg.norm(n)
    o = P.mean(axis=0)
    order = hull_ccw(P)
    Q = np.array([p - ((p - o) @ n / n[2]) * Z for p in P[order]])
    u = np.array([1.0, 0.0, 0.0]) - n[0] * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    xy = np.c_[(Q - o) @ u, (Q - o) @ v]
    x, y = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y1 - x1 * y
    A = cr.sum() / 2
    c2 = np.array([((x + x1) * cr).sum(), ((y + y1) * cr).sum()]) / (6 * A)
    Gs = o + c2[0] * u + c2[1] * v
    d = []
    for i in range(len(xy)):
        e, w = xy[(i + 1) % len(xy)] - xy[i], c2 - xy[i]
        d.append(abs(e[0] * w[1] - e[1] * w[0]) / np.linalg.norm(e))
    return Gs, lam * min(d), order


def in_disk_ratio(w, cog, Gs, n, rho):
    """|X − G_s|/ρ for the point X where the ray cog + s w (s > 0) meets the plane; inf if it does not."""
    wn = w @ n
    if wn >= 0:
        return math.inf
    s = ((Gs - cog) @ n) / wn
    return float(np.linalg.norm(cog + s * w - Gs) / rho)


def random_stance(rng, k, tilt=0.0, offset=0.3):
    """k feet on a rough ellipse ~1.8 m below the CoG, optional tilted ground, CoG offset."""
    if k > 3:
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
    else:
        ang = np.array([0.3, 2.4, 4.3]) + rng.uniform(-0.3, 0.3, 3)
    rad = rng.uniform(1.6, 2.6)
    P = np.c_[rad * 1.2 * np.cos(ang), rad * np.sin(ang), np.full(k, -1.8)]
    P[:, :2] += rng.normal(scale=0.15, size=(k, 2))
    gx, gy = rng.uniform(-tilt, tilt, 2)
    P[:, 2] += gx * P[:, 0] + gy * P[:, 1] + rng.normal(scale=0.02, size=k)
    cog = np.r_[rng.uniform(-offset, offset, 2), 0.0]
    return P, cog


def static_forces(P, cog):
    """Vertical foot forces carrying m g with zero moment (least norm), for 'standing still'."""
    k = len(P)
    A = np.vstack([np.ones(k), P[:, 0] - cog[0], P[:, 1] - cog[1]])
    fz = np.linalg.lstsq(A, [MG, 0.0, 0.0], rcond=None)[0]
    return np.c_[np.zeros((k, 2)), fz]


points_st = st.integers(3, 6).flatmap(
    lambda k: st.tuples(
        st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-2.2, -1.2)), min_size=k,
                 max_size=k),
        st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3)),
        st.lists(st.tuples(st.floats(-3e4, 3e4), st.floats(-3e4, 3e4), st.floats(-1e3, 6e4)), min_size=k,
                 max_size=k),
    )
)


# ------------------------------------------------------------------------------------------------
# 1. f*_i = −V_i x (eqs. 19–20, ERRATA E5)
# ------------------------------------------------------------------------------------------------


def _near_collinear(P2: np.ndarray, rtol: float = 1e-6) -> bool:
    """Some three of the points are collinear to within rtol: which of them is a hull vertex is then
    decided by round-off (hull_ccw and fasm may legitimately keep different ones)."""
    k = len(P2)
    for i in range(k):
        for j in range(i + 1, k):
            for m in range(j + 1, k):
                a, b = P2[j] - P2[i], P2[m] - P2[i]
                if abs(a[0] * b[1] - a[1] * b[0]) <= rtol * max(np.dot(a, a), np.dot(b, b), 1e-300):
                    return True
    return False


@SETTINGS
@given(points_st)
def test_V_reproduces_fasm_net_force(data):
    P, cog, F = (np.array(d, dtype=float) for d in data)
    try:
        g = cone_geometry(P, cog, 0.5)
    except DegenerateConeError:
        assume(False)
    assume(g.l_norm.min() > 1e-3)
    order = list(g.order)
    ref_order = hull_ccw(P)
    if len(ref_order) == len(order) and not _near_collinear(P[:, :2]):  # else either vertex set is right
        key = lambda idx: sorted(map(tuple, np.round(P[idx, :2], 9)))  # duplicates: either copy
        assert key(order) == key(ref_order)
    x = F.ravel()
    V = fasm_net_force_matrix(g)
    ref = fstar_ref(P, cog, F, order)
    scale = np.abs(F).sum() * (1 + np.abs(P - cog).max() / g.l_norm.min())
    assert np.abs(-V @ x - ref).max() <= 1e-9 * scale
    # the literal ERRATA-E5 matrix is the same matrix
    assert np.abs(V - V_literal(P, cog, order)).max() <= 1e-9 * (1 + np.abs(P - cog).max() / g.l_norm.min())
    # and fasm's own edge angles are the angles of −V_i x
    res = fasm(P, cog, *net_wrench_from_contacts(P, F, cog))
    assert list(res.order) == order
    ang = [math.degrees(edge_angle(-V[e] @ x, P, cog, order[e], order[(e + 1) % len(order)]))
           for e in range(len(order))]
    nz = np.linalg.norm(ref, axis=1) > 1e-6 * scale  # fasm calls |f*| ≈ 0 critical (0°)
    diff = (np.array(ang) - res.edges_deg + 180.0) % 360.0 - 180.0  # ±180° are the same direction
    assert np.abs(diff[nz]).max(initial=0.0) <= 1e-7


def test_printed_V_lacks_the_couple_cross_product():
    """ERRATA E5: without [l̂]× the moment part is along the edge and f* is wrong (a moment about an edge
    must tilt f* like moving the CoG, ERRATA 'other facts')."""
    P, cog = SQ, O
    F = static_forces(P, cog)
    F[:, 2] += np.array([1.0, -1.0, -1.0, 1.0]) * 0.05 * MG  # a moment about the body y axis
    g = cone_geometry(P, cog, 0.5)
    ref = fstar_ref(P, cog, F, list(g.order))
    x = F.ravel()
    assert np.allclose(-fasm_net_force_matrix(g) @ x, ref, atol=1e-6)
    bad = -V_literal(P, cog, list(g.order), printed=True) @ x
    assert np.abs(bad - ref).max() > 0.01 * MG


def test_interior_feet_contribute_and_columns_follow_input_order():
    P = np.vstack([SQ, [0.2, 0.1, -1.0]])  # the 5th foot is inside the polygon
    g = cone_geometry(P, O, 0.5)
    assert 4 not in g.order
    G, h = cone_rows(P, O, 0.5)
    assert G.shape == (16, 15) and np.abs(G[:, 12:]).max() > 0.1
    perm = np.array([2, 4, 0, 3, 1])
    G2, _ = cone_rows(P[perm], O, 0.5)
    cols = np.concatenate([np.arange(3 * j, 3 * j + 3) for j in perm])
    # the same rows up to their order (the polygon order is re-derived from the permuted input)
    A = np.round(G[:, cols], 9)
    B = np.round(G2, 9)
    assert sorted(map(tuple, A)) == sorted(map(tuple, B))


# ------------------------------------------------------------------------------------------------
# 2. geometry: hand-derived square, references, validation
# ------------------------------------------------------------------------------------------------


def test_hand_square_geometry():
    lam = 0.5
    g = cone_geometry(SQ, O, lam)
    assert np.allclose(g.centroid, [0, 0, -1]) and math.isclose(g.d_min, 1.0)
    assert math.isclose(g.radius, 0.5) and np.allclose(g.normal, Z) and np.allclose(g.axis, -Z)
    # labelling: T1 front (+x), T2 left (+y), T3 rear, T4 right
    assert np.allclose(g.T, [[0.5, 0, -1], [0, 0.5, -1], [-0.5, 0, -1], [0, -0.5, -1]])
    assert np.allclose(g.alpha, math.atan(lam))
    # facet form: |w_x| + |w_y| ≤ tan α (−w_z), i.e. N ∝ (±1, ±1, 0.5)
    want = sorted((sx * 2, sy * 2, 1) for sx in (1, -1) for sy in (1, -1))
    assert np.allclose(sorted(map(tuple, g.facets * 3)), want)


@pytest.mark.parametrize("seed", range(12))
def test_geometry_matches_independent_reference(seed):
    rng = np.random.default_rng(seed)
    P, cog = random_stance(rng, int(rng.integers(3, 7)), tilt=0.15)
    n = np.array([*rng.uniform(-0.2, 0.2, 2), 1.0])
    lam = rng.uniform(0.2, 1.2)
    g = cone_geometry(P, cog, lam, plane_normal=n)
    Gs, rho, order = ref_cone(P, cog, lam, n)
    assert list(g.order) == order
    assert np.allclose(g.centroid, Gs, atol=1e-12) and math.isclose(g.radius, rho, rel_tol=1e-12)
    for T, a in zip(g.T, g.alpha):  # T_j on the base circle, α_j the angle at the CoG (eq. 22)
        assert math.isclose(np.linalg.norm(T - Gs), rho, rel_tol=1e-12) and abs((T - Gs) @ n) < 1e-12
        c, t = Gs - cog, T - cog
        assert math.isclose(a, math.atan2(np.linalg.norm(np.cross(c, t)), c @ t), rel_tol=1e-12)
    # default plane: least-squares fit z = a x + b y + c (exact for three feet)
    g3 = cone_geometry(P[:3], cog, lam)
    nn = np.cross(P[1] - P[0], P[2] - P[0])
    assert np.allclose(g3.normal, nn / np.linalg.norm(nn) * np.sign(nn[2]))


@pytest.mark.parametrize("lam", [0.0, -0.5, math.nan, math.inf, "a", None, True])
def test_lambda_is_validated(lam):
    qp = ForceQP(M)
    with pytest.raises(ValueError):
        cone_rows(SQ, O, lam)
    with pytest.raises(ValueError):
        implied_margin_deg(SQ, O, lam)
    with pytest.raises(ValueError):
        solve_with_cone(qp, np.arange(4), SQ - O, np.r_[0, 0, MG, 0, 0, 0], Z, SQ, O, lam)


def test_degenerate_stances_raise_degenerate_error():
    for P, cog in [(SQ[:2], O), (np.array([[1, 0, -1], [0, 0, -1], [-1, 0, -1.0]]), O),  # line
                   (SQ, np.array([0, 0, -2.0])),  # CoG below the ground
                   (SQ, np.array([1.0, 0.0, -1.0]))]:  # CoG on an edge line
        with pytest.raises(DegenerateConeError):
            cone_rows(P, cog, 0.5)
    with pytest.raises(ValueError):
        cone_rows(SQ[:, :2], O, 0.5)  # misuse, not degeneracy
    with pytest.raises(ValueError):
        cone_rows(SQ, O, 0.5, form="round")


# ------------------------------------------------------------------------------------------------
# 3. the pyramid: inscribed, the paper's S_M and its printed sign
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(20))
def test_facet_pyramid_is_inscribed_in_the_circular_cone(seed):
    rng = np.random.default_rng(100 + seed)
    P, cog = random_stance(rng, int(rng.integers(3, 7)), tilt=0.2, offset=1.0)
    n = np.array([*rng.uniform(-0.3, 0.3, 2), 1.0])
    n /= np.linalg.norm(n)
    lam = rng.uniform(0.05, 1.5)
    g = cone_geometry(P, cog, lam, plane_normal=n)
    Gs, rho, _ = ref_cone(P, cog, lam, n)
    G, h = cone_rows(P, cog, lam, per_edge=False, plane_normal=n)
    for t in g.generators:  # the corners are on the cone
        assert math.isclose(in_disk_ratio(t, cog, Gs, n, rho), 1.0, rel_tol=1e-9)
    # every w that satisfies the rows (tested on random vectors and random positive combinations of the
    # generators) is inside the circular cone
    spread = 1.5 * math.tan(g.alpha.max())  # vectors around the axis, inside and outside the pyramid
    W = np.vstack([g.axis + spread * rng.normal(size=(4000, 3)), rng.normal(size=(1000, 3)),
                   rng.dirichlet(np.ones(4), 2000) @ g.generators])
    ok = (W @ g.facets.T <= 1e-12 * np.linalg.norm(W, axis=1)[:, None]).all(axis=1)
    assert ok[5000:].all() and 200 < ok[:4000].sum() < 3800
    assert max(in_disk_ratio(w, cog, Gs, n, rho) for w in W[ok]) <= 1.0 + 1e-9
    # the rows on x are the facets applied to f_r = −Σ f_j
    x = rng.normal(size=3 * len(P))
    assert np.allclose(G @ x, g.facets @ (-x.reshape(-1, 3).sum(axis=0))) and not h.any()
    # a larger λ gives a larger pyramid (feasibility is monotone in λ)
    g2 = cone_geometry(P, cog, lam * 1.5, plane_normal=n)
    assert (g.generators @ g2.facets.T <= 1e-9 * np.abs(g.generators).max()).all()


def test_square_form_is_the_papers_S_M_with_the_sign_corrected():
    lam = 0.5
    g = cone_geometry(SQ, O, lam, form="square")
    ta = math.tan(math.atan(lam))
    # S_M columns (eq. 24) in the cone frame x' = x, y' = ±y, z' = −ĉ = +z: s = (±1, 0, tan α/√2), ...
    S = np.array([[1, 0, ta / math.sqrt(2)], [0, 1, ta / math.sqrt(2)], [-1, 0, ta / math.sqrt(2)],
                  [0, -1, ta / math.sqrt(2)]])
    S_unit = S / np.linalg.norm(S, axis=1)[:, None]
    # corrected: S_Mᵀ f*' ≤ 0, i.e. the rows on w are the unit S_M columns; the module's facets agree
    assert sorted(map(tuple, np.round(S_unit, 12))) == sorted(map(tuple, np.round(g.facets, 12)))
    # the square is inscribed for this right circular cone: its corners lie on the cone
    for t in g.generators:
        assert math.isclose(in_disk_ratio(t, O, g.centroid, Z, g.radius), 1.0, rel_tol=1e-12)


def test_square_form_labelling_with_unequal_alphas():
    """CoG 0.5 m to the left (+y): α2 (T2, left, right below the CoG) = atan 0.5, α4 = 45° − atan 0.5,
    α1 = α3. The S_M square's half-width toward +y (T2's side) is tan α2/√2, toward −y tan α4/√2."""
    cog = np.array([0.0, 0.5, 0.0])
    g = cone_geometry(SQ, cog, 0.5, form="square")
    assert g.alpha[1] == pytest.approx(math.atan(0.5))
    assert g.alpha[3] == pytest.approx(math.pi / 4 - math.atan(0.5))
    assert g.alpha[0] == pytest.approx(g.alpha[2])
    c = g.axis
    ex = np.array([1.0, 0, 0]) - c[0] * c
    ex /= np.linalg.norm(ex)
    ey = np.array([0, 1.0, 0]) - c[1] * c - (ex @ [0, 1.0, 0]) * ex
    ey /= np.linalg.norm(ey)
    assert ey[1] > 0.8
    for gq in g.generators / (g.generators @ c)[:, None]:
        u, v = gq @ ex, gq @ ey
        assert abs(u) == pytest.approx(math.tan(g.alpha[0 if u > 0 else 2]) / math.sqrt(2))
        assert abs(v) == pytest.approx(math.tan(g.alpha[1 if v > 0 else 3]) / math.sqrt(2))


def test_printed_eq24_sign_rejects_the_axis():
    """Eq. (24) as printed, S_Mᵀ V_i x ≤ 0, with f*_i = −V_i x (eq. 20): standing still over the centroid
    (f* exactly along the cone axis) violates every row; the sign-corrected rows hold with margin."""
    lam = 0.5
    F = static_forces(SQ, O)
    x = F.ravel()
    g = cone_geometry(SQ, O, lam)
    V = fasm_net_force_matrix(g)
    t = math.tan(math.atan(lam)) / math.sqrt(2)
    SMt = np.array([[1, 0, t], [0, 1, t], [-1, 0, t], [0, -1, t]])  # S_Mᵀ (4 × 3), body frame = cone frame
    printed = np.concatenate([SMt @ V[i] @ x for i in range(4)])
    assert (printed > 0.1 * MG).all()
    # the corrected form S_Mᵀ f*' ≤ 0 with f*' in the cone frame (z' = −ĉ = +z here) holds
    assert (np.concatenate([SMt @ (-V[i] @ x) for i in range(4)]) < -0.1 * MG).all()
    G, h = cone_rows(SQ, O, lam)
    assert (G @ x < -0.1 * MG).all()


def test_square_form_is_not_inscribed_for_an_oblique_cone():
    """CoG at (0.5, 0.5) over the level square: the α_j differ and a corner of the S_M square lies outside
    the base circle (by > 20 %); the facet form's corners stay on it."""
    cog = np.array([0.5, 0.5, 0.0])
    gs = cone_geometry(SQ, cog, 0.5, form="square")
    ratios = [in_disk_ratio(t, cog, gs.centroid, Z, gs.radius) for t in gs.generators]
    assert max(ratios) > 1.2
    gf = cone_geometry(SQ, cog, 0.5)
    assert np.allclose([in_disk_ratio(t, cog, gf.centroid, Z, gf.radius) for t in gf.generators], 1.0)


# ------------------------------------------------------------------------------------------------
# 4. rows in the QP, the hand-derived square
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("per_edge", [True, False])
def test_square_vertical_wrench_constraint_inactive(per_edge):
    qp = ForceQP(M, mu=0.8, solver="daqp")
    b = np.r_[0, 0, MG, 0, 0, 0]
    feet = np.arange(4)
    free = qp.solve(feet, SQ, b, Z)
    G, h = cone_rows(SQ, O, 0.5, per_edge=per_edge)
    res = qp.solve(feet, SQ, b, Z, G=G, h=h)
    assert res.status == "solved" and np.allclose(res.forces, free.forces, atol=1e-6 * MG)
    assert (G @ res.forces.ravel() <= 1e-6 * MG).all()
    assert (G @ res.forces.ravel() < -0.1 * MG).all()  # strictly inside: inactive


@pytest.mark.parametrize("push", [(0.8, 0.0), (0.0, -0.8), (0.6, 0.6)])
def test_square_horizontal_push_is_pulled_back_into_the_cone(push):
    lam = 0.5
    qp = ForceQP(M, mu=1.5, solver="daqp")
    b = np.r_[push[0] * MG, push[1] * MG, MG, 0, 0, 0]
    feet = np.arange(4)
    free = qp.solve(feet, SQ, b, Z)
    tilt = lambda F: math.atan2(np.linalg.norm(F.sum(0)[:2]), F.sum(0)[2])  # angle of f_r from −z
    assert tilt(free.forces) > math.atan(lam) + 0.05
    G, h = cone_rows(SQ, O, lam, per_edge=False)
    res = qp.solve(feet, SQ, b, Z, G=G, h=h)
    assert res.status == "solved"
    assert (G @ res.forces.ravel() <= 1e-6 * MG).all()
    assert tilt(res.forces) <= math.atan(lam) + 1e-6
    # the diamond: |w_x| + |w_y| ≤ tan α |w_z|, active at the solution
    fr = -res.forces.sum(0)
    assert abs(fr[0]) + abs(fr[1]) == pytest.approx(lam * -fr[2], rel=1e-6)


def test_implied_margin_hand_square():
    """Level square, CoG 1 m above the centre: the nearest generator to edge x = 1 is T1 = (λ, 0, −1), at
    45° − atan λ from l̂ = (1, 0, −1)/√2; the same for every edge, in both forms of the rows. The
    circular cone's own bound is the same (T_j are its edge-nearest generators)."""
    for lam in (0.2, 0.5, 0.9):
        want = 45.0 - math.degrees(math.atan(lam))
        assert implied_margin_deg(SQ, O, lam) == pytest.approx(want, abs=1e-10)
        assert implied_margin_deg(SQ, O, lam, per_edge=False) == pytest.approx(want, abs=1e-10)
        assert implied_margin_deg(SQ, O, lam, shape="cone") == pytest.approx(want, abs=1e-10)
        # standing still gives 45° (≥ the bound)
        F = static_forces(SQ, O)
        assert fasm(SQ, O, *net_wrench_from_contacts(SQ, F, O)).margin_deg == pytest.approx(45.0)


@pytest.mark.parametrize("seed", range(16))
def test_pyramid_bound_is_at_least_the_cone_bound(seed):
    rng = np.random.default_rng(200 + seed)
    P, cog = random_stance(rng, int(rng.integers(3, 7)), tilt=0.1, offset=0.5)
    lam = rng.uniform(0.2, 0.95)
    pyr = implied_margin_deg(P, cog, lam, per_edge=False, per_edge_bounds=True)
    sec = implied_margin_deg(P, cog, lam, per_edge=True, per_edge_bounds=True)
    cone = implied_margin_deg(P, cog, lam, shape="cone", per_edge_bounds=True)
    assert (pyr >= cone - 1e-8).all()
    ok = sec > -180.0
    assert (sec[ok] >= pyr[ok] - 1e-9).all()  # the section lies inside the pyramid
    # brute force: the cone bound is the min over the circle's generators
    g = cone_geometry(P, cog, lam)
    phi = np.linspace(0, 2 * np.pi, 20001)
    u, v = g.gx, np.cross(g.normal, g.gx)
    for e in range(len(g.order)):
        i, j = g.order[e], g.order[(e + 1) % len(g.order)]
        w = g.centroid - cog + g.radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        a = (P[j] - P[i]) / np.linalg.norm(P[j] - P[i])
        l = (np.eye(3) - np.outer(a, a)) @ (P[j] - cog)
        lh = l / np.linalg.norm(l)
        th = np.arctan2(w @ np.cross(a, lh), w @ lh)
        assert math.degrees(th.min()) >= cone[e] - 1e-9
        assert math.degrees(th.min()) <= cone[e] + 1e-5


# ------------------------------------------------------------------------------------------------
# 5. what the constraint buys: the QP solution on random feasible cases
# ------------------------------------------------------------------------------------------------


def _random_case(rng):
    k = int(rng.integers(3, 7))
    P, cog = random_stance(rng, k, tilt=0.1, offset=0.4)
    b = np.r_[rng.normal(scale=0.25 * MG, size=2), MG * rng.uniform(0.8, 1.3),
              rng.normal(scale=0.2 * MG, size=3)]
    n = np.array([0.0, 0.0, 1.0])
    return P, cog, b, n, rng.uniform(0.3, 0.95)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_qp_solution_satisfies_rows_and_the_implied_margin(solver):
    rng = np.random.default_rng(7 if solver == "daqp" else 8)
    qp = ForceQP(M, mu=0.9, fz_min_frac=0.02, solver=solver)
    n_solved = n_active = n_raised = 0
    n_edge_solved = n_edge_active = n_edge_positive = 0
    n_cases = 120 if solver == "daqp" else 40
    for _ in range(n_cases):
        P, cog, b, n, lam = _random_case(rng)
        feet = np.arange(len(P))
        g = cone_geometry(P, cog, lam)
        for per_edge in (True, False):
            if per_edge and g.degenerate_edges.size:
                continue  # see test_degenerate_section_pins_fstar
            G, h = cone_rows(P, cog, lam, per_edge=per_edge)
            res = qp.solve(feet, P - cog, b, n, G=G, h=h)
            if res.status != "solved":
                continue
            n_solved += 1
            x = res.forces.ravel()
            rn = np.linalg.norm(G, axis=1)
            tol = 1e-6 * MG if solver == "daqp" else 1e-5 * MG  # OSQP: violation_N < 0.01 N documented
            assert ((G @ x - h) <= tol * np.maximum(rn, 1.0)).all()  # (a) the rows hold
            free = qp.solve(feet, P - cog, b, n)
            Gfree = G @ free.forces.ravel()
            n_active += bool((Gfree > 1e-3 * MG).any())
            bound = implied_margin_deg(P, cog, lam, per_edge=per_edge, per_edge_bounds=True)
            if per_edge:  # (b) the FASM of the QP forces, edge by edge ≥ the implied bound
                n_edge_solved += 1
                n_edge_active += bool((Gfree > 1e-3 * MG).any())
                n_edge_positive += bound.min() > 5.0
                res_f = fasm(P, cog, *net_wrench_from_contacts(P, res.forces, cog))
                assert list(res_f.order) == list(g.order)
                atol = 1e-6 if solver == "daqp" else 2e-3
                assert (res_f.edges_deg >= bound - atol).all()
                assert res_f.margin_deg >= bound.min() - atol
                n_raised += res_f.margin_deg > fasm(P, cog, *net_wrench_from_contacts(
                    P, free.forces, cog)).margin_deg + 1e-3
            else:  # force-only margin (n_r = 0): the rows constrain f_r only
                fr = -res.forces.sum(0)
                res_f = fasm(P, cog, fr, np.zeros(3))
                atol = 1e-6 if solver == "daqp" else 2e-3
                assert (res_f.edges_deg >= bound - atol).all()
    assert n_solved >= (100 if solver == "daqp" else 30)
    assert n_edge_solved >= (40 if solver == "daqp" else 12)  # the per-edge branch is not vacuous
    assert n_edge_positive >= n_edge_solved // 2  # ... and its bounds say something
    assert n_active >= 20 and n_edge_active >= 5  # the cone changed the solution in many cases
    if solver == "daqp":
        assert n_raised >= 3  # ... and then raised the FASM margin


def test_degenerate_section_pins_fstar():
    """Hexapod tripod (legs 1, 3, 5): the CoG is 0.63 m off the triangle's centroid, so for small λ the plane
    w·â_i = 0 misses the cone for two edges and the per-edge rows force f*_i = 0 — with fz_min = 0 the QP
    then 'solves' by unloading every foot (the reason for solve_with_cone's load check)."""
    tri = [0, 2, 4]
    P = HEX[tri]
    g = cone_geometry(P, HEX_COG, 0.3)
    assert list(g.degenerate_edges) == [0, 1]
    assert (implied_margin_deg(P, HEX_COG, 0.3, per_edge_bounds=True)[[0, 1]] == -180.0).all()
    assert cone_geometry(P, HEX_COG, 0.7).degenerate_edges.size == 0
    qp = ForceQP(M, mu=0.8, solver="daqp")
    b = np.r_[0, 0, MG, 0, 0, 0]
    G, h = cone_rows(P, HEX_COG, 0.3)
    res = qp.solve(np.array(tri), P - HEX_COG, b, Z, G=G, h=h)
    assert res.status == "solved"
    V = fasm_net_force_matrix(g)
    assert max(np.linalg.norm(V[i] @ res.forces.ravel()) for i in (0, 1)) < 1e-6 * MG
    assert res.forces.sum(0)[2] < 1e-3 * MG  # unloaded
    out, status = solve_with_cone(qp, np.array(tri), P - HEX_COG, b, Z, P, HEX_COG, 0.3)
    assert status == "collapsed-dropped" and out.forces.sum(0)[2] == pytest.approx(MG, rel=1e-3)
    out, status = solve_with_cone(qp, np.array(tri), P - HEX_COG, b, Z, P, HEX_COG, 0.3, min_load_frac=0.0)
    assert status == "active" and out.forces.sum(0)[2] < 1e-3 * MG  # the literal rule accepts it


# ------------------------------------------------------------------------------------------------
# 6. infeasible cone → fallback, solve_with_cone
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
@pytest.mark.parametrize("per_edge", [True, False])
def test_infeasible_cone_falls_back_and_solve_with_cone_drops_it(solver, per_edge):
    """A narrow cone (λ = 0.1) around an axis tilted 39° (CoG 0.8 m off the centroid) needs f_r tilted far
    beyond the friction pyramid (μ/√2 = 0.35) while every foot carries ≥ 5 % m g: infeasible. (The cone
    only widens with λ, so a LARGE λ never makes the QP infeasible; the wrench demand b is soft.)"""
    cog = np.array([0.8, 0.0, 0.0])
    qp = ForceQP(M, mu=0.5, fz_min_frac=0.05, solver=solver)
    feet = np.arange(4)
    b = np.r_[0.3 * MG, 0, MG, 0, 0.2 * MG, 0]
    G, h = cone_rows(SQ, cog, 0.1, per_edge=per_edge)
    res = qp.solve(feet, SQ - cog, b, Z, G=G, h=h)  # no exception
    assert res.status == "fallback"
    out, status = solve_with_cone(qp, feet, SQ - cog, b, Z, SQ, cog, 0.1, per_edge=per_edge)
    assert status == "infeasible-dropped" and status in CONE_STATUSES
    plain = qp.solve(feet, SQ - cog, b, Z)
    assert out.status == "solved" and np.allclose(out.forces, plain.forces, atol=1e-3 * MG)
    # the same stance with a wide cone is feasible and the rows are kept
    out, status = solve_with_cone(qp, feet, SQ - cog, b, Z, SQ, cog, 1.5, per_edge=per_edge)
    assert status == "active" and out.status == "solved"
    G, h = cone_rows(SQ, cog, 1.5, per_edge=per_edge)
    assert (G @ out.forces.ravel() <= 1e-5 * MG * np.maximum(np.linalg.norm(G, axis=1), 1)).all()


def test_solve_with_cone_degenerate_and_tangent():
    qp = ForceQP(M, mu=0.8)
    b = np.r_[0.1 * MG, 0, MG, 0, 0, 0]
    two = SQ[[0, 2]]
    out, status = solve_with_cone(qp, np.array([0, 2]), two, b, Z, two, O, 0.5)
    assert status == "degenerate-dropped" and out.status in ("solved", "fallback")
    out, status = solve_with_cone(qp, np.arange(4), SQ, b, Z, SQ, O, 0.5, tangent=np.array([1.0, 0, 0]))
    assert status == "active" and out.status == "solved"
    with pytest.raises(ValueError):
        solve_with_cone(qp, np.arange(4), SQ, b, Z, SQ, O, 0.5, min_load_frac=2.0)


def test_per_edge_rows_fit_forceqp_capacity_for_six_feet():
    # the hexapod's middle feet lie inside the hull (ERRATA E2): 4 edges, 16 rows
    assert cone_rows(HEX, HEX_COG, 0.5)[0].shape == (16, 18)
    hexagon = HEX.copy()
    hexagon[[1, 4], 1] *= 1.15  # middle feet pushed out: 6 edges, 24 rows = ForceQP's default capacity
    G, h = cone_rows(hexagon, HEX_COG, 0.5)
    assert G.shape == (24, 18) and h.shape == (24,)
    qp = ForceQP(M, mu=0.8)
    for P in (HEX, hexagon):
        res, status = solve_with_cone(qp, np.arange(6), P - HEX_COG, np.r_[0, 0, MG, 0, 0, 0], Z, P,
                                      HEX_COG, 0.5)
        assert status == "active" and res.status == "solved"
