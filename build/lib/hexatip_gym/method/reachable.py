"""Approximate reachable space of a swing leg on the fitted ground, paper §4.2, eqs. (10)–(13), Fig. 3.

All quantities are in the BODY frame {C} (x forward, y left, z up), like the paper's §4.2.

Reading of the paper's construction (and where this module departs from it, with the reason)
-----------------------------------------------------------------------------------------------
* **H** — the coxa origin B_i projected onto the fitted plane *along body z* (not along the normal).
* **L_max** — "the maximum length of the leg in the y_C z_C plane".  By eq. (1),
  ``P_y² + P_z² = L1² + R²`` with ``R = q_z + L2``, so ``L_max = √(L1² + R_max²)``.  If
  ``‖B_i H‖ > L_max`` the paper finds no viable ground: :class:`NoReachableGround` is raised.  (This
  test also guarantees that eq. (10) has real roots on both sides of H.)
* **The line through H.**  ``r_HR ⊥ x_C`` and ``r_HR ⊥ n_s``, and x_C is the normal of the plane
  B_i H R, so R and L lie on the intersection of the ground with the leg's y–z plane
  (``x = B_ix``), direction ``ŷ = n × x_C / ‖n × x_C‖`` (``y_dir``).  "The projection of y_C onto the
  ground is opposite to r_HR": we use it for the *sign* only, ``r̂_HR = −ŷ`` (``ŷ·y_C = n_z > 0``).
  The projection of y_C is exactly antiparallel to r̂_HR only when ``n_x n_y = 0``; in general it is
  not perpendicular to x_C, which the first statement requires, so the first statement wins.
  Hence **R is on the −y side of H and L on the +y side** (right/left in the body's own sense).
  Eq. (12) writes ``L = H − ϱ‖r_HL‖ r̂_HL`` with the same minus sign, i.e. r̂_HL is taken parallel to
  r̂_HR: both readings put L at ``H + ϱ‖r_HL‖ ŷ``.
* **Eq. (10)**, law of cosines in the triangle B_i H R with ``‖B_i R‖ = L_max``:
  ``‖r_HR‖ = ‖B_iH‖ cos β + √(L_max² − ‖B_iH‖² sin² β)``, β = ∠(r_HR, r_HB_i); for L, β_L = π − β_R.
* **Joint-limit clip** — the paper's law-of-sines test "∠H B_i R ≤ θ_max" treats the swing angle as
  the angle at B_i measured from the body's −z axis.  By eq. (1) it is not: the foot is offset by L1
  from the swing axis, ``p_yz = Rot(J_θ)·(L1, −R)``, so J_θ = (angle of p from −z) − atan(L1/R) (left
  legs).  E.g. H itself (straight below B_2, 1.75 m) needs J_θ = −atan(0.66/1.6208) = −0.3867 rad,
  outside ±0.35.  The exact version used here: the interval of the line that the leg reaches is
  found by computing the actual (J_θ, q_x, q_z) of candidate points with
  :func:`hexatip_gym.method.kinematics.q_from_foot` and bisecting along the line to the boundary where
  ``J_θ ∈ theta_range`` and ``R ∈ [R_min, R_max]`` stop holding (R ≤ R_max is the same as
  ``‖B_i p‖ ≤ L_max``, i.e. the eq. (10) endpoints).
* **Eqs. (11)–(12), safety factor ϱ** — distances are scaled by ϱ *from H*:
  ``R = H + ϱ‖r_HR‖ r̂_HR``.  When H itself is not reachable (the L1 offset above: it happens for
  every leg of the default robot on level ground), scaling toward H would move R or L *out of* the
  workspace, so the centre of the scaling is the reachable point of the line nearest to H (= H
  whenever H is reachable, which reproduces eqs. (11)–(12) exactly).  The side of H that lies beyond
  the joint limit then collapses onto that nearest reachable point (zero extent, no ϱ margin there).
* **Eq. (13)** — ``r_LA = ϱ(1 − n nᵀ)(P_x,max, 0, 0)ᵀ``, ``r_LB = ϱ(1 − n nᵀ)(P_x,min, 0, 0)ᵀ``:
  the along-x extent is the plane projection of the x stroke.  The points are **A = L + r_LA
  (front, L side), B = L + r_LB (rear, L side), C = R + r_LB (rear, R side), D = R + r_LA (front, R
  side)**.  The text fixes A and B (eq. 13; Fig. 3's caption: A_f front, B_b rear).  For C and D it
  says "if H lies on the tipping axis, the distances from B and D, A and C, L and R to the tipping
  axis are equal": for any line through H that holds for points symmetric about H, and with this
  labelling A↔C, B↔D, L↔R are exactly the pairs symmetric about H (when the region is centred on
  H), and A-B-C-D is the boundary in cyclic order ("segments AB, BC, CD and DA").  The region is a
  parallelogram.  The shifts need ``P_x,min ≤ 0 ≤ P_x,max`` (they start from L and R, at P_x = 0).
* **Reachability of the whole region** — on ground pitched about y (``n_x ≠ 0``) the x shift of
  eq. (13) also moves the foot in the leg's y–z plane (by ``−ϱ P_x n_x (n_y, n_z)``), which the
  paper ignores and which can leave A–D outside the joint ranges.  Here the lateral interval is
  searched with the whole x-extent of the region at once (each lateral position is accepted only if
  its full front-to-rear cross-section is reachable), and the final parallelogram is checked exactly
  (corners in range, and its y–z image clear of the ``R < R_min`` disk; the J_θ limits are straight
  rays in the y–z plane, so corners suffice for them) — shrunk toward the centre if needed.  Every
  point of the region is then reachable.  On level or purely rolled ground nothing changes.

``ReachableRegion.map(u, v)`` maps ``[−1, 1]²`` bilinearly onto A-B-C-D: u along body x
(−1 rear edge B–C, +1 front edge A–D), v across (−1 the R side C–D, +1 the L side A–B).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexatip_gym.method.ground import Z_AXIS, project_to_plane

__all__ = ["NoReachableGround", "ReachableRegion", "reachable_region", "reachable_region_for_leg"]

_EX = np.array([1.0, 0.0, 0.0])
_GRID = 17           # coarse scan of the eq. (10) chord before bisection (the feasible set is an interval
                     # for every case tested; the scan only has to land inside it)
_BISECT_ITERS = 32   # ≈ 1e-9 of the chord; the returned side is always the reachable one


class NoReachableGround(Exception):
    """No point of the fitted ground is reachable by the leg.

    Raised when ``‖B_i H‖ > L_max`` (the paper's test, §4.2) or when no point of the line through H
    satisfies the joint ranges (the exact joint-limit check).
    """


@dataclass(frozen=True, eq=False)
class ReachableRegion:
    """Approximate reachable ground region of one leg (body frame); see the module docstring.

    ``H, L, R, A, B, C, D`` are points (3,); ``normal`` the plane's unit normal (normal·z > 0);
    ``x_dir`` the unit plane projection of body x (direction of r_LA), ``y_dir`` the unit in-plane
    direction perpendicular to body x toward +y (so ``r̂_HR = −y_dir``).
    """

    H: np.ndarray
    L: np.ndarray
    R: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    normal: np.ndarray
    x_dir: np.ndarray
    y_dir: np.ndarray

    def __post_init__(self) -> None:
        for name in ("H", "L", "R", "A", "B", "C", "D", "normal", "x_dir", "y_dir"):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != (3,):
                raise ValueError(f"ReachableRegion.{name} must have shape (3,), got {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def corners(self) -> np.ndarray:
        """(4, 3) corners in cyclic order A, B, C, D (front-L, rear-L, rear-R, front-R)."""
        return np.stack([self.A, self.B, self.C, self.D])

    def map(self, u, v) -> np.ndarray:
        """Bilinear map of (u, v) ∈ [−1, 1]² onto A-B-C-D: (+1,+1)→A, (−1,+1)→B, (−1,−1)→C, (+1,−1)→D.

        u: −1 rear edge (P_x,min), +1 front edge (P_x,max); v: −1 the R side (−y), +1 the L side (+y).
        Accepts scalars or broadcastable arrays; returns (..., 3).
        """
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        if np.any(np.abs(u) > 1.0 + 1e-12) or np.any(np.abs(v) > 1.0 + 1e-12):
            raise ValueError("ReachableRegion.map expects u, v in [-1, 1]")
        fu = ((np.clip(u, -1.0, 1.0) + 1.0) / 2.0)[..., None]   # 0 rear → 1 front
        fv = ((np.clip(v, -1.0, 1.0) + 1.0) / 2.0)[..., None]   # 0 R side → 1 L side
        l_edge = (1.0 - fu) * self.B + fu * self.A
        r_edge = (1.0 - fu) * self.C + fu * self.D
        return (1.0 - fv) * r_edge + fv * l_edge

    def uv(self, p) -> tuple[float, float, float]:
        """Inverse of :meth:`map` for the parallelogram: ``(u, v, residual)`` (residual = distance
        from p to the affine span of the region, so 0 for points of the plane)."""
        p = np.asarray(p, dtype=float)
        centre = self.corners().mean(axis=0)
        eu = (self.A - self.B + self.D - self.C) / 4.0
        ev = (self.A + self.B - self.C - self.D) / 4.0
        m = np.stack([eu, ev], axis=1)
        sol, *_ = np.linalg.lstsq(m, p - centre, rcond=None)
        resid = float(np.linalg.norm(m @ sol + centre - p))
        return float(sol[0]), float(sol[1]), resid

    def contains(self, p, tol: float = 1e-9) -> bool:
        """True when p lies on the region (within ``tol`` metres of the plane and of the quadrilateral)."""
        p = np.asarray(p, dtype=float)
        if abs(float(self.normal @ (p - self.H))) > tol:
            return False
        u, v, resid = self.uv(p)
        if resid > tol:
            return False
        q = self.map(np.clip(u, -1.0, 1.0), np.clip(v, -1.0, 1.0))
        return bool(np.linalg.norm(q - p) <= tol)


# --------------------------------------------------------------------------------------------------
def _check_range(name: str, r) -> tuple[float, float]:
    lo, hi = float(r[0]), float(r[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{name} must be finite (lo, hi) with lo < hi, got {r}")
    return lo, hi


def _eq10_reach(h_to_b: np.ndarray, direction: np.ndarray, l_max: float) -> float:
    """Eq. (10): distance from H along ``direction`` (unit, in the leg's y–z plane) to the point at
    ``l_max`` from B_i — law of cosines in triangle B_i H R, β = ∠(r_HR, r_HB_i)."""
    d = float(np.linalg.norm(h_to_b))
    if d < 1e-15:
        return l_max
    cos_b = float(direction @ h_to_b) / d
    sin2_b = max(0.0, 1.0 - cos_b * cos_b)
    return d * cos_b + math.sqrt(max(0.0, l_max * l_max - d * d * sin2_b))


class _LegCheck:
    """Exact reachability of the region's pieces for one leg (coxa-frame coordinates)."""

    def __init__(self, h, ydir, xdir, t_lo, t_hi, l1, l2, th, qx, qz):
        self.h, self.ydir, self.xdir = h, ydir, xdir
        self.t = (t_lo, t_hi)
        self.l1, self.l2 = l1, l2
        self.th, self.qx, self.qz = th, qx, qz
        # R ≥ R_min ⇔ ‖p_yz‖ ≥ √(L1² + R_min²): a disk the region's y–z image must stay out of.
        self.rho_in = math.hypot(l1, l2 + qz[0])
        # Orthonormal frame of the leg's y–z plane: e1 along the ground line, e2 across it (the
        # eq. (13) shift is along e2 because x_dir ⊥ y_dir and y_dir has no x component).
        e1 = ydir[1:]
        self.e1 = e1 / np.linalg.norm(e1)
        self.e2 = np.array([-self.e1[1], self.e1[0]])
        self._h, self._yd, self._xd = (tuple(float(v) for v in a) for a in (h, ydir, xdir))
        self._e1, self._e2 = tuple(float(v) for v in self.e1), tuple(float(v) for v in self.e2)

    def point(self, s: float, t: float) -> np.ndarray:
        return self.h + s * self.ydir + t * self.xdir

    def _yz_ok(self, s: float, t: float):
        """Joint ranges at point (s, t) with scalar maths (this runs ~100× per region); returns the
        point's y–z coordinates in the (e1, e2) frame, or None when out of range."""
        h, yd, xd = self._h, self._yd, self._xd
        px = h[0] + s * yd[0] + t * xd[0]
        py = h[1] + s * yd[1] + t * xd[1]
        pz = h[2] + s * yd[2] + t * xd[2]
        l1 = self.l1
        rho2 = py * py + pz * pz - l1 * l1
        if not rho2 >= 0.0:
            return None                       # closer than |L1| to the swing axis
        r = math.sqrt(rho2)
        th = math.atan2(pz * l1 + py * r, py * l1 - pz * r)      # exact inverse of eq. (1), ERRATA E3
        qz = r - self.l2
        if not (self.th[0] <= th <= self.th[1] and self.qx[0] <= px <= self.qx[1]
                and self.qz[0] <= qz <= self.qz[1]):
            return None
        e1, e2 = self._e1, self._e2
        return py * e1[0] + pz * e1[1], py * e2[0] + pz * e2[1]

    def box_ok(self, s0: float, s1: float) -> bool:
        """Is the parallelogram {s ∈ [s0, s1], t ∈ [t_lo, t_hi]} entirely reachable?

        Exact: its y–z image is a rectangle; J_θ limits are straight rays and R ≤ R_max a disk, so
        the corners decide them; R ≥ R_min needs the whole rectangle outside the inner disk.
        """
        ss = (s0,) if s0 == s1 else (s0, s1)
        ts = (self.t[0],) if self.t[0] == self.t[1] else self.t
        c1, c2 = [], []
        for s_ in ss:
            for t_ in ts:
                c = self._yz_ok(s_, t_)
                if c is None:
                    return False
                c1.append(c[0])
                c2.append(c[1])
        lo1, hi1, lo2, hi2 = min(c1), max(c1), min(c2), max(c2)
        g1 = max(lo1, 0.0, -hi1)               # origin (swing axis) to the box, per axis
        g2 = max(lo2, 0.0, -hi2)
        return math.hypot(g1, g2) >= self.rho_in

    def section_ok(self, s: float) -> bool:
        return self.box_ok(s, s)


def _bisect(pred, good: float, bad: float) -> float:
    """Boundary of ``pred`` between a good and a bad abscissa; returns a good one."""
    for _ in range(_BISECT_ITERS):
        mid = 0.5 * (good + bad)
        if mid == good or mid == bad:
            break
        if pred(mid):
            good = mid
        else:
            bad = mid
    return good


def reachable_region(coxa, l1: float, l2: float, theta_range, qx_range, qz_range,
                     normal, point, rho: float) -> ReachableRegion:
    """Reachable region of one leg on the plane (normal, point), eqs. (10)–(13).

    ``coxa``: B_i in the body frame; ``l1``: signed L1 (left +, right −); ``l2``: L2;
    ``theta_range``: (J_θ,min, J_θ,max) rad; ``qx_range``: (P_x,min, P_x,max); ``qz_range``:
    (q_z,min, q_z,max) so that R ∈ [L2 + q_z,min, L2 + q_z,max]; ``rho``: safety factor ϱ ∈ (0, 1).

    Raises ``ValueError`` for invalid arguments and :class:`NoReachableGround` when nothing is
    reachable.
    """
    rho = float(rho)
    if not 0.0 < rho < 1.0:
        raise ValueError(f"safety factor rho must lie in (0, 1) (paper: 1 > ϱ > 0), got {rho}")
    th = _check_range("theta_range", theta_range)
    if not (-math.pi < th[0] and th[1] < math.pi):
        raise ValueError(f"theta_range must lie within (-pi, pi), got {theta_range}")
    qx = _check_range("qx_range", qx_range)
    if not qx[0] <= 0.0 <= qx[1]:
        raise ValueError(f"qx_range must contain 0 (eq. 13 shifts L and R, at P_x = 0), got {qx_range}")
    qz = _check_range("qz_range", qz_range)
    l1, l2 = float(l1), float(l2)
    r_min, r_max = l2 + qz[0], l2 + qz[1]
    if r_min <= 0.0:
        raise ValueError(f"L2 + qz_range[0] must be > 0, got {r_min}")
    b = np.asarray(coxa, dtype=float).reshape(3)
    n = np.asarray(normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    if n[2] < 0.0:
        n = -n
    if n[2] < 1e-9:
        raise ValueError("the ground normal must not be horizontal (H is found along body z)")

    # H: B_i projected onto the ground along body z (§4.2).
    H = project_to_plane(b, n, np.asarray(point, dtype=float), along=Z_AXIS)
    h_to_b = b - H
    # L_max: longest leg in the y–z plane, from eq. (1): √(L1² + R_max²).
    l_max = math.hypot(l1, r_max)
    if np.linalg.norm(h_to_b) > l_max:
        raise NoReachableGround(f"‖B_i H‖ = {np.linalg.norm(h_to_b):.4f} > L_max = {l_max:.4f} (§4.2)")

    y_dir = np.cross(n, _EX)
    y_dir /= np.linalg.norm(y_dir)            # ⊥ x_C and ⊥ n, y_dir·y_C = n_z > 0; r̂_HR = −y_dir
    x_dir = _EX - n[0] * n
    x_scale = float(np.linalg.norm(x_dir))    # √(1 − n_x²)
    x_dir /= x_scale
    # Eq. (13): r_LA = ϱ (1 − n nᵀ)(P_x,max, 0, 0) = ϱ P_x,max √(1 − n_x²) x_dir (same for P_x,min).
    t_lo, t_hi = rho * qx[0] * x_scale, rho * qx[1] * x_scale

    chk = _LegCheck(H - b, y_dir, x_dir, t_lo, t_hi, l1, l2, th, qx, qz)

    # Eq. (10): the L_max chord of the line, R side (−y_dir) and L side (+y_dir).
    s_lo = -_eq10_reach(h_to_b, -y_dir, l_max)
    s_hi = _eq10_reach(h_to_b, y_dir, l_max)

    # Exact joint-limit clip (replaces the law-of-sines test): scan the chord, then bisect.
    grid = np.unique(np.concatenate([np.linspace(s_lo, s_hi, _GRID), [0.0]]))
    ok = np.array([chk.section_ok(float(s)) for s in grid])
    if not ok.any():
        raise NoReachableGround("no point of the ground line through H is within the joint ranges")
    i_h = int(np.searchsorted(grid, 0.0))
    if ok[i_h]:
        i0 = i_h
    else:
        feas = np.flatnonzero(ok)
        i0 = int(feas[np.argmin(np.abs(grid[feas]))])
    lo_i, hi_i = i0, i0
    while lo_i > 0 and ok[lo_i - 1]:
        lo_i -= 1
    while hi_i < grid.size - 1 and ok[hi_i + 1]:
        hi_i += 1
    s_r0 = float(grid[lo_i]) if lo_i == 0 else _bisect(chk.section_ok, float(grid[lo_i]), float(grid[lo_i - 1]))
    s_l0 = float(grid[hi_i]) if hi_i == grid.size - 1 else _bisect(chk.section_ok, float(grid[hi_i]),
                                                                    float(grid[hi_i + 1]))
    # Centre of the ϱ scaling: H when reachable (eqs. 11–12 verbatim), else the nearest reachable point.
    c = min(max(0.0, s_r0), s_l0)

    # Eqs. (11)–(12): ‖r_HR‖_new = ϱ‖r_HR‖ (measured from the centre c).
    s_r = c + rho * (s_r0 - c)
    s_l = c + rho * (s_l0 - c)
    if not chk.box_ok(s_r, s_l):
        # Only if the cross-section-feasible set is not an interval: shrink toward c (box(c, c) is ok).
        k = _bisect(lambda kk: chk.box_ok(c + kk * (s_r - c), c + kk * (s_l - c)), 0.0, 1.0)
        s_r, s_l = c + k * (s_r - c), c + k * (s_l - c)

    R = H + s_r * y_dir
    L = H + s_l * y_dir
    r_la, r_lb = t_hi * x_dir, t_lo * x_dir   # eq. (13)
    return ReachableRegion(H=H, L=L, R=R, A=L + r_la, B=L + r_lb, C=R + r_lb, D=R + r_la,
                           normal=n, x_dir=x_dir, y_dir=y_dir)


def reachable_region_for_leg(robot, leg: int, normal, point, rho: float) -> ReachableRegion:
    """:func:`reachable_region` for leg ``leg`` (1..6) of a :class:`~hexatip_gym.params.RobotParams`."""
    if not (isinstance(leg, (int, np.integer)) and 1 <= int(leg) <= 6):
        raise ValueError(f"leg must be an integer in 1..6, got {leg!r}")
    i = int(leg) - 1
    return reachable_region(robot.coxa_positions()[i], float(robot.l1_signed()[i]), robot.l2,
                            robot.theta_range, robot.qx_range, robot.qz_range, normal, point, rho)
