"""Foot-force distribution QP of Zhang et al. (2024), §4.3, eqs. (16)-(18).

Given a desired body wrench ``b = (F, T)`` (BODY frame; F in N, T in N·m about
the robot CoG -- eq. (16) with ERRATA E6, ``T_b = -(I ω̇ + ω × I ω)``, is the
caller's business) and ``k`` stance feet at ``r_i = P_i − P_G`` (body frame,
metres, relative to the CoG), find the ground-reaction forces
``x = [f_1; …; f_k]`` (force the ground exerts ON foot i, body frame, N)::

    min  (A x − b)ᵀ S (A x − b) + κ xᵀ W x                              (17)
    A = [[E      E      …  E     ],
         [[r_1]× [r_2]× …  [r_k]×]]        (6×3k, ERRATA E5: skew of P_i − P_G)

i.e. ``A x`` is the net force and the net moment ``Σ r_i × f_i`` about the
CoG.  Standard form (eq. 18): ``½ xᵀ U x + fᵀ x + bᵀ S b`` with
``U = 2AᵀSA + 2κW`` and ``f = −2AᵀSb``.

Constraints (per stance foot, ``n_i`` the unit ground normal, ``t1_i, t2_i``
an orthonormal tangent basis):

* unilateral / load limits: ``fz_min ≤ n_i·f_i ≤ fz_max`` with
  ``fz_min = fz_min_frac·m·g`` and ``fz_max = fz_max_frac·m·g`` (N, per foot);
* friction: the INSCRIBED pyramid of the Coulomb cone ``‖f_t‖ ≤ μ n·f``:
  ``|t1·f| ≤ (μ/√2) n·f`` and ``|t2·f| ≤ (μ/√2) n·f``.  The inscribed
  pyramid is conservative: every force it admits is inside the true cone
  (the pyramid's corners touch the cone), so the solution never slips, at the
  price of giving up up to 1 − 1/√2 ≈ 29 % of the friction along the
  diagonals.  The tangent basis is fixed by projecting body x (or body y when
  the normal is close to x) onto the ground plane;
* optional extra rows ``G x ≤ h`` (dense, at most ``n_extra_max`` rows;
  intended for the stability-cone constraint eq. (24), ``S_Mᵀ V_i x ≤ 0``
  with V_i corrected per ERRATA E5).  Unused rows are inactive
  (``−∞ ≤ 0·x ≤ +∞``).

Numerics
--------
The problem is solved in units of the robot weight ``m g``: forces
``x/(m g)``, wrench ``(F/(m g), T/(m g L))`` with ``L`` a length scale (the
largest foot distance ‖r_i‖ of the call), lever arms ``r/L``.  The torque
weights become ``S_T L²`` so the scaled objective is exactly
``(eq. 17)/(m g)²`` -- the minimiser is unchanged, only the conditioning
improves (all data O(1)).

Both solvers work on the same dense scaled problem over the stance feet only,
built in preallocated per-k buffers with index patterns computed once
(``_KData``; stance sets are validated once and cached by ``tuple(feet)``), so
the common call -- a known stance set, finite data -- costs a few dozen numpy
operations besides the solver (``solve`` -> ``_core``; misuse, first use of a
stance set and non-finite data take ``_solve_general``).  The scaling by ``L``
is exact: ``[r/L]×`` with torque weights ``S_T L²`` is the same matrix as
``[r]×`` with ``S_T``, so H and f are built from ``r`` in metres.

OSQP (default) has one workspace per number of stance feet k (and with/without
the extra block): 3k force variables plus a decoupled "anchor" variable with
an always-active bound that keeps OSQP's polishing switched on (see
``_OsqpSlot``).  The sparsity pattern is fixed, so each call only does
``update(q[, u], Px, Ax)`` and a warm-started solve.

Accuracy.  eq. (17) is ill-conditioned by design: the internal-force
directions (null space of A, dimension 3k − 6) are held only by κW, so
λ_max/λ_min(U) ~ 1e5 and ADMM alone stops far from the optimum (at
eps = 1e-5 errors of tens of % were seen).  The OSQP result is therefore made
exact by an active-set "polish" whose result is CERTIFIED by a KKT check:

1. OSQP's own polish, accepted only if (x, y) passes the KKT certificate
   (``_kkt_viol``, which also yields the violation; OSQP can
   accept a wrong active set, osqp/osqp#790);
2. else ``_polish_kkt``: feet at the pyramid apex (f_i = 0, where four facets
   meet and OSQP's polish fails for lack of LICQ) are pinned, the other
   active rows are taken from the ADMM iterate, the equality-constrained QP is
   solved and its multipliers/feasibility checked, with up to 4 rounds of
   primal-dual active-set correction;
3. else (≈0.1 % of hard random problems) an exact dense DAQP solve;
4. else the ADMM iterate.  ``ForceQP.last_polish`` says which step was used.

"daqp" solves the dense problem exactly with the dual active-set method (no
set-up state, no certificate needed).  It is both
faster and exact here (see benchmarks/bench_qp.py).

Failure handling: if the solver does not report an optimum (infeasible,
iteration limit, non-finite input ...), :meth:`ForceQP.solve` returns a
FLAGGED fallback (``status == "fallback"``), never raises: the regularised
least-squares minimiser of eq. (17) without constraints (normal equations
``(AᵀSA + κW) x = AᵀSb`` over the stance feet), then per foot the normal
component clipped to ``[0, fz_max]`` and the tangential components clipped
into the friction pyramid (so a foot never pulls on the ground; extra rows
and ``fz_min`` are NOT enforced -- see ``violation_N``).  Non-finite entries
of ``b`` are treated as 0 for the fallback; if the geometry itself is
non-finite the fallback forces are zero.  Structural misuse (wrong shapes,
leg index outside 0..5, duplicate legs, too many extra rows) raises
``ValueError``; so do bad constructor parameters.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["QPWeights", "QPResult", "ForceQP", "OSQP_SETTINGS", "DAQP_SETTINGS", "tangent_basis"]

N_LEGS = 6
ROWS_PER_FOOT = 5           # n·f, ±t1·f − c n·f, ±t2·f − c n·f
_INV_SQRT2 = 1.0 / math.sqrt(2.0)

#: OSQP settings for the scaled (O(1)) problem.  eps 1e-6 (in units of m g,
#: ~0.05 N for 5 t) is loose enough for speed and tight enough that the ADMM
#: iterate identifies the active set for the certified polish: on 1 500 hard
#: random problems the DAQP safety net was needed for 0.1-0.2 % of them at
#: 1e-6, 1.3 % at 1e-5 and 4.6 % at 1e-4 (without the certified polish, plain
#: OSQP at 1e-5 was off by up to 45 %).  Adaptive rho is essential: with a fixed
#: rho (0.01..1) half of the problems hit max_iter.  Result: matches an exact
#: dense solve to < 1e-6 relative, violation < 0.01 N
#: (tests/test_force_qp.py, benchmarks/bench_qp.py).
OSQP_SETTINGS = dict(
    eps_abs=1e-6,
    eps_rel=1e-6,
    eps_prim_inf=1e-4,          # OSQP defaults for the infeasibility certificates
    eps_dual_inf=1e-4,
    polishing=True,
    polish_refine_iter=5,
    delta=1e-7,
    adaptive_rho=True,
    max_iter=2000,
    check_termination=10,
    verbose=False,
    warm_starting=True,
)

#: DAQP settings (exact dense active-set; tolerances in scaled units).
DAQP_SETTINGS = dict(primal_tol=1e-9, iter_limit=1000)


@dataclass(frozen=True)
class QPWeights:
    """Weights of eq. (17).  The paper gives no values; these are assumptions."""

    S: tuple[float, ...] = (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)  # wrench tracking (F: 1/N², T: 1/(N·m)²)
    kappa: float = 1e-3                                      # κ, regularisation of ‖x‖_W
    W_diag: tuple[float, float, float] = (1.0, 1.0, 1.0)     # W per foot axis (body x, y, z)


@dataclass
class QPResult:
    """Result of :meth:`ForceQP.solve`.

    forces:       (k, 3) ground-on-foot forces, body frame, N, in the order of ``feet``.
    status:       "solved" | "fallback".
    solve_time_s: wall time of the whole ``solve`` call (data build + solver), s.
    violation_N:  largest constraint violation in N (foot rows; extra rows
                  are measured after normalising each row of G to unit norm).
    objective:    value of eq. (17) at ``forces`` in SI units (N², incl. bᵀSb).
    iterations:   solver iterations (0 for the fallback).
    solver_status: solver status string (diagnostics; for OSQP also which polish step gave x,
                  for the fallback the reason).
    """

    forces: np.ndarray
    status: str
    solve_time_s: float
    violation_N: float
    objective: float = float("nan")
    iterations: int = 0
    solver_status: str = ""


def tangent_basis(n: np.ndarray, direction: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent basis (t1, t2) for unit normals ``n`` (k, 3).

    Default: t1 is body x projected on the ground plane (body y if |n_x| > 0.9).  With ``direction``
    (3,), the basis is turned so that the projected direction lies on the bisector of t1 and t2 —
    i.e. along an *edge* of the inscribed pyramid, where the pyramid touches the true cone — so a
    tangential force in that direction may use the full μ instead of μ/√2 (the pyramid stays inside
    the cone everywhere).  t2 = n × t1, so (t1, t2, n) is right-handed.
    """
    if direction is not None:
        d = direction[None, :] - (n @ direction)[:, None] * n
        nd = np.sqrt(np.sum(d * d, axis=1))
        if bool((nd > 1e-9).all()):
            d = d / nd[:, None]
            nxd = np.cross(n, d)
            t1 = (d - nxd) * _INV_SQRT2
            t2 = np.cross(n, t1)
            return t1, t2
    use_y = np.abs(n[:, 0]) > 0.9
    a = np.zeros_like(n)
    a[:, 0] = ~use_y
    a[:, 1] = use_y
    t1 = a - (a[:, 0] * n[:, 0] + a[:, 1] * n[:, 1])[:, None] * n
    t1 /= np.sqrt(np.sum(t1 * t1, axis=1))[:, None]
    t2 = np.empty_like(n)
    t2[:, 0] = n[:, 1] * t1[:, 2] - n[:, 2] * t1[:, 1]
    t2[:, 1] = n[:, 2] * t1[:, 0] - n[:, 0] * t1[:, 2]
    t2[:, 2] = n[:, 0] * t1[:, 1] - n[:, 1] * t1[:, 0]
    return t1, t2


def _finite_positive(name: str, v: float, allow_zero: bool = False) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {v!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v}")
    return v


class _KData:
    """Preallocated buffers and index patterns of the dense scaled problem with k stance feet.

    ``A`` is eq. (17)'s A with the weights folded in, stacked on the regulariser::

        A″ = [√(2S) ∘ A ; √(2κW)]   (6 + 3k rows),   so   H = A″ᵀA″ = 2AᵀSA + 2κW   (eq. 18)

    and, with ``nsb = −√(2S) ∘ b_s`` padded with zeros, ``f = A″ᵀ nsb = −2AᵀSb_s`` and the
    scaled objective is ``½‖A″x + nsb‖²``.  The lever arms enter in metres: ``[r/L]×`` with the
    torque weights ``S_T L²`` (module doc) is the same matrix, so L drops out.

    ``B = [−n_1 … −n_k rows; Acon]`` with ``Acon`` the foot rows (block diagonal, 5 per foot) and
    up to ``n_extra_max`` extra rows, ``bb = [−fz_min …; bu]``: every row of ``B x − bb`` is a
    constraint in "≤ 0" form (the normal rows are the only ones with a finite lower bound), so one
    product gives the violation.  ``bl``/``bu`` are the bounds of ``Acon`` (foot part constant).
    """

    __slots__ = ("k", "n", "nf", "A", "AT", "r_src", "r_dst", "r_coef", "H", "fq", "f", "nsb", "nsb6",
                 "c6", "B", "bb", "Acon", "foot_dst", "bl", "bu", "m_last", "z3k", "views")

    def __init__(self, qp: "ForceQP", k: int):
        n, nf, ne = 3 * k, ROWS_PER_FOOT * k, qp.n_extra_max
        self.k, self.n, self.nf = k, n, nf
        s2 = np.sqrt(2.0 * qp._S)
        A = np.zeros((6 + n, n))
        for j in range(n):
            A[j % 3, j] = s2[j % 3]                              # [E E … E], weighted
        A[6:, :] = np.diag(np.sqrt(2.0 * qp._kappa * qp._W18[:n]))
        src, dst, coef = [], [], []
        for i in range(k):
            # rows 3..5: √(2 S_T) [r_i]×, [r]× = [[0, −r_z, r_y], [r_z, 0, −r_x], [−r_y, r_x, 0]]
            for row, col, comp, sign in ((3, 1, 2, -1.0), (3, 2, 1, 1.0), (4, 0, 2, 1.0),
                                         (4, 2, 0, -1.0), (5, 0, 1, -1.0), (5, 1, 0, 1.0)):
                src.append(3 * i + comp)
                dst.append(row * n + 3 * i + col)
                coef.append(sign * s2[row])
        self.A, self.AT = A, A.T
        self.r_src = np.array(src, dtype=np.intp)
        self.r_dst = np.array(dst, dtype=np.intp)
        self.r_coef = np.array(coef)
        self.H = np.empty((n, n))
        self.fq = np.zeros(n + 1)                 # [f; 1]: OSQP's q (the anchor's linear term is 1)
        self.fq[n] = 1.0
        self.f = self.fq[:n]
        self.nsb = np.zeros(6 + n)
        self.nsb6 = self.nsb[:6]
        self.c6 = -s2 / qp.mg
        self.B = np.zeros((k + nf + ne, n))
        self.Acon = self.B[k:]                    # view: contiguous rows
        # per foot the 18 values of _pyramid_rows: its 5 rows in Acon, then −n in row i of B
        self.foot_dst = np.array([[(k + ROWS_PER_FOOT * i + a) * n + 3 * i + c
                                   for a in range(ROWS_PER_FOOT) for c in range(3)]
                                  + [i * n + 3 * i + c for c in range(3)] for i in range(k)],
                                 dtype=np.intp).ravel()
        self.bb = np.full(k + nf + ne, np.inf)
        self.bb[:k] = -qp.fz_min_frac
        self.bu = self.bb[k:]
        self.bu[:nf] = qp._hi_tiled[:nf]
        self.bl = np.full(nf + ne, -np.inf)
        self.bl[:nf] = qp._lo_tiled[:nf]
        self.m_last = 0                           # extra rows of Acon that may be non-zero
        self.z3k = np.zeros(n)
        self.views = {}                           # m -> views of the problem with m extra rows

    def view(self, m: int, sense: np.ndarray) -> tuple:
        """(Acon, bl, bu, sense, B, bb) restricted to the foot rows and m extra rows."""
        v = self.views.get(m)
        if v is None:
            nc = self.nf + m
            v = self.views[m] = (self.Acon[:nc], self.bl[:nc], self.bu[:nc], sense[:nc],
                                 self.B[:self.k + nc], self.bb[:self.k + nc])
        return v


class _OsqpSlot:
    """OSQP workspace for k stance feet: 3k forces + 1 "anchor" variable, ``5k + ne + 1`` rows.

    P is the dense upper triangle of H plus the anchor's diagonal; A has the block-diagonal
    foot rows, ``ne`` dense extra rows (unused ones are 0·x ≤ +∞) and the anchor row.  The
    pattern is fixed, so each call is ``update(q[, u], Px, Ax)`` + a warm-started solve.
    Anchor: min ½d² + d s.t. d ≥ 0 -> d = 0 with multiplier −1, i.e. one constraint is ALWAYS
    active.  Without it OSQP 1.x skips polishing when no foot constraint is active (returning
    only the ADMM iterate, eps-accurate on this ill-conditioned problem) and prints "Polishing
    not needed" on every such solve even with verbose=False (osqp/osqp#785).  The anchor is
    decoupled from the forces, so the optimum is unchanged.
    """

    __slots__ = ("solver", "ext", "ne", "P_flat", "Px", "Px_head", "A_flat", "Ax", "Ax_head",
                 "l", "u", "u_extra", "m_last", "x0", "y0")

    def __init__(self, qp: "ForceQP", kd: _KData, ne: int):
        import osqp

        k, n, nf = kd.k, kd.n, kd.nf
        nv, ncon = n + 1, nf + ne + 1
        # P (CSC): column j holds rows 0..j; the anchor column n holds row n.
        p_rows = [i for j in range(n) for i in range(j + 1)]
        p_cols = [j for j in range(n) for i in range(j + 1)]
        self.P_flat = np.array([i * n + j for i, j in zip(p_rows, p_cols)], dtype=np.intp)   # into H
        p_ptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1)), [len(p_rows) + 1]])
        p_data = np.array([1.0 if i == j else 0.0 for i, j in zip(p_rows, p_cols)] + [1.0])
        P = sp.csc_matrix((p_data, np.array(p_rows + [n]), p_ptr), shape=(nv, nv))
        # A (CSC): column j (foot j // 3) holds its 5 foot rows, then the ne extra rows.
        a_rows, a_cols = [], []
        for j in range(n):
            i = j // 3
            a_rows += list(range(ROWS_PER_FOOT * i, ROWS_PER_FOOT * i + ROWS_PER_FOOT)) + list(range(nf, nf + ne))
            a_cols += [j] * (ROWS_PER_FOOT + ne)
        self.A_flat = np.array([i * n + j for i, j in zip(a_rows, a_cols)], dtype=np.intp)  # into kd.Acon
        a_ptr = np.concatenate([np.arange(0, n * (ROWS_PER_FOOT + ne) + 1, ROWS_PER_FOOT + ne),
                                [n * (ROWS_PER_FOOT + ne) + 1]])
        # set-up values: a level pyramid (the data are replaced on every call)
        c = qp.mu * _INV_SQRT2
        foot = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, -c], [-1.0, 0.0, -c], [0.0, 1.0, -c], [0.0, -1.0, -c]])
        dense = np.zeros((nf + ne, n))
        for i in range(k):
            dense[ROWS_PER_FOOT * i:ROWS_PER_FOOT * (i + 1), 3 * i:3 * i + 3] = foot
        a_data = np.append(dense.ravel()[self.A_flat], 1.0)
        A = sp.csc_matrix((a_data, np.array(a_rows + [ncon - 1]), a_ptr), shape=(ncon, nv))
        assert P.nnz == p_data.size and A.nnz == a_data.size      # explicit zeros stay in the pattern
        l0 = np.concatenate([kd.bl[:nf], np.full(ne, -np.inf), [0.0]])
        u0 = np.concatenate([kd.bu[:nf], np.full(ne, np.inf), [np.inf]])
        q0 = np.zeros(nv)
        q0[n] = 1.0
        self.solver = osqp.OSQP()
        self.solver.setup(P, q0, A, l0, u0, **OSQP_SETTINGS)
        inf = float(self.solver.constant("OSQP_INFTY"))
        qp._inf = inf
        self.l = np.clip(l0, -inf, inf)
        self.u = np.clip(u0, -inf, inf)
        self.u_extra = self.u[nf:nf + ne]
        self.m_last = 0
        self.ne = ne
        self.Px = np.ones(P.nnz)                      # last entry: the anchor, 1
        self.Px_head = self.Px[:-1]
        self.Ax = np.ones(A.nnz)
        self.Ax_head = self.Ax[:-1]
        ext = getattr(self.solver, "_solver", None)
        needed = ("update_data_vec", "update_data_mat", "warm_start", "solve", "info", "solution")
        self.ext = ext if (qp.fast_osqp and all(hasattr(ext, a) for a in needed)) else None
        self.x0 = np.zeros(nv)
        self.y0 = np.zeros(ncon)


def _frames(ns, d):
    """(t1, t2) per unit normal in ``ns`` (tuples), the rule of :func:`tangent_basis` in floats."""
    if d is not None:
        dx, dy, dz = d
        out = []
        for nx, ny, nz in ns:
            p = nx * dx + ny * dy + nz * dz
            ex, ey, ez = dx - p * nx, dy - p * ny, dz - p * nz
            nd = math.sqrt(ex * ex + ey * ey + ez * ez)
            if not nd > 1e-9:
                break                                  # one degenerate foot: default basis for all
            ex, ey, ez = ex / nd, ey / nd, ez / nd
            ax = (ex - (ny * ez - nz * ey)) * _INV_SQRT2
            ay = (ey - (nz * ex - nx * ez)) * _INV_SQRT2
            az = (ez - (nx * ey - ny * ex)) * _INV_SQRT2
            out.append((ax, ay, az, ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax))
        else:
            return out
    out = []
    for nx, ny, nz in ns:
        if abs(nx) > 0.9:
            ax, ay, az = -(ny * nx), 1.0 - ny * ny, -(ny * nz)
        else:
            ax, ay, az = 1.0 - nx * nx, -(nx * ny), -(nx * nz)
        t = math.sqrt(ax * ax + ay * ay + az * az)
        if t == 0.0:
            t = math.nan
        ax, ay, az = ax / t, ay / t, az / t
        out.append((ax, ay, az, ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax))
    return out


def _pyramid_rows(ns, d, c):
    """Foot rows [n, t1 − c n, −t1 − c n, t2 − c n, −t2 − c n] (as in ForceQP._geometry) and −n, flat."""
    vals = []
    for (nx, ny, nz), (ax, ay, az, bx, by, bz) in zip(ns, _frames(ns, d)):
        cx, cy, cz = c * nx, c * ny, c * nz
        vals += (nx, ny, nz, ax - cx, ay - cy, az - cz, -ax - cx, -ay - cy, -az - cz,
                 bx - cx, by - cy, bz - cz, -bx - cx, -by - cy, -bz - cz, -nx, -ny, -nz)
    return vals


def _unit(nx, ny, nz):
    """Normalised (nx, ny, nz), or None if it is not a usable normal (see ForceQP.solve)."""
    nn = nx * nx + ny * ny + nz * nz
    if not nn > 1e-18:                                  # also NaN
        return None
    if nn != 1.0:                                       # (already unit: nothing to do)
        s = math.sqrt(nn) if nn < math.inf else math.hypot(nx, ny, nz)
        if not s < math.inf:
            return None
        return nx / s, ny / s, nz / s
    return nx, ny, nz


class ForceQP:
    """Foot-force distribution QP (eqs. 17-18) for up to 6 stance feet.

    Parameters
    ----------
    total_mass:   robot mass m, kg (sets the force unit m g of the scaled problem).
    mu:           friction coefficient μ of the Coulomb cone (the inscribed pyramid uses μ/√2).
    fz_min_frac:  lower bound on each stance foot's normal force, fraction of m g (≥ 0).
    fz_max_frac:  upper bound on each stance foot's normal force, fraction of m g.
    weights:      :class:`QPWeights` of eq. (17) (SI units).
    solver:       "osqp" (default) or "daqp".
    n_extra_max:  capacity of the optional ``G x ≤ h`` block (rows).
    g:            gravity, m/s².
    """

    def __init__(self, total_mass: float, mu: float = 0.8, fz_min_frac: float = 0.0,
                 fz_max_frac: float = 1.0, weights: QPWeights = QPWeights(),
                 solver: str = "osqp", n_extra_max: int = 24, g: float = 9.81):
        self.total_mass = _finite_positive("total_mass", total_mass)
        self.g = _finite_positive("g", g)
        self.mu = _finite_positive("mu", mu)
        self.fz_min_frac = _finite_positive("fz_min_frac", fz_min_frac, allow_zero=True)
        self.fz_max_frac = _finite_positive("fz_max_frac", fz_max_frac)
        if self.fz_min_frac > self.fz_max_frac:
            raise ValueError(f"fz_min_frac ({self.fz_min_frac}) must be <= fz_max_frac ({self.fz_max_frac})")
        if not isinstance(weights, QPWeights):
            raise ValueError(f"weights must be a QPWeights, got {type(weights).__name__}")
        S = np.asarray(weights.S, dtype=float)
        W = np.asarray(weights.W_diag, dtype=float)
        if S.shape != (6,):
            raise ValueError(f"weights.S must have 6 entries, got shape {S.shape}")
        if W.shape != (3,):
            raise ValueError(f"weights.W_diag must have 3 entries, got shape {W.shape}")
        if not (np.all(np.isfinite(S)) and np.all(np.isfinite(W)) and math.isfinite(weights.kappa)):
            raise ValueError("weights must be finite (S, kappa, W_diag)")
        if np.any(S < 0):
            raise ValueError(f"weights.S must be >= 0, got {tuple(S)}")
        if np.any(W <= 0) or weights.kappa <= 0:
            # κW > 0 makes U positive definite, so the minimiser of eq. (17) is unique.
            raise ValueError(f"weights.kappa and weights.W_diag must be > 0 (U = 2AᵀSA + 2κW must be "
                             f"positive definite), got kappa={weights.kappa}, W_diag={tuple(W)}")
        if solver not in ("osqp", "daqp"):
            raise ValueError(f"solver must be 'osqp' or 'daqp', got {solver!r}")
        if isinstance(n_extra_max, bool) or not isinstance(n_extra_max, (int, np.integer)) or n_extra_max < 0:
            raise ValueError(f"n_extra_max must be a non-negative int, got {n_extra_max!r}")
        self.weights = weights
        self.solver = solver
        self.n_extra_max = int(n_extra_max)
        self.mg = self.total_mass * self.g
        self._S = S
        self._kappa = float(weights.kappa)
        self._W18 = np.tile(W, N_LEGS)
        self._2kW18 = 2.0 * self._kappa * self._W18
        # foot-row bounds in units of m g: fz_min ≤ n·f ≤ fz_max, four pyramid rows ≤ 0
        self._lo_foot = np.array([self.fz_min_frac, -np.inf, -np.inf, -np.inf, -np.inf])
        self._hi_foot = np.array([self.fz_max_frac, 0.0, 0.0, 0.0, 0.0])
        self._lo_tiled = np.tile(self._lo_foot, N_LEGS)
        self._hi_tiled = np.tile(self._hi_foot, N_LEGS)
        self._diag_k = {kk: np.arange(kk) for kk in range(N_LEGS + 1)}
        self._sense = np.zeros(N_LEGS * ROWS_PER_FOOT + self.n_extra_max, dtype=np.intc)
        self._polish_rounds = 4
        self.fast_osqp = True          # call OSQP's compiled object directly (see _solve_osqp);
                                       # read when the workspaces are built (_setup_osqp)
        self.last_info = None          # OSQP info of the last solve (diagnostics)
        self.last_polish = ""          # "osqp" | "kkt" | "daqp" | "admm": step that produced x
        self._feet_cache: dict = {}    # validated stance sets: tuple(feet) -> (k, feet, _KData)
        self._kdata: dict = {}         # k -> _KData (buffers and index patterns)
        self._inf = 1e30               # OSQP_INFTY (set from OSQP in _OsqpSlot)
        self._daqp_solve = None        # daqp.solve, imported on first use
        self._zeros = np.zeros(3 * N_LEGS)
        if solver == "osqp":
            self._setup_osqp()

    # ------------------------------------------------------------------ OSQP set-up
    def _setup_osqp(self) -> None:
        """(Re)create the OSQP workspaces.

        One workspace per (number of stance feet k, with/without the extra block), built lazily
        on first use (see :class:`_OsqpSlot`); the all-feet workspace is built here, which also
        tells whether OSQP's compiled object can be called directly (``self._ext``).
        """
        self._slots = {}
        self._ws = None                # (slot, feet key, x, y) of the last successful OSQP solve
        self._ext = self._osqp_slot(N_LEGS, False).ext

    def _osqp_slot(self, k: int, extra: bool) -> "_OsqpSlot":
        slot = self._slots.get((k, extra))
        if slot is None:
            slot = self._slots[(k, extra)] = _OsqpSlot(self, self._kd(k), self.n_extra_max if extra else 0)
        return slot

    def _kd(self, k: int) -> "_KData":
        kd = self._kdata.get(k)
        if kd is None:
            kd = self._kdata[k] = _KData(self, k)
        return kd

    def _feet_entry(self, feet: np.ndarray) -> tuple:
        """Cache entry (k, feet, _KData, key) for a VALIDATED stance set (see _parse)."""
        key = tuple(feet.tolist())
        fe = self._feet_cache.get(key)
        if fe is None:
            fe = self._feet_cache[key] = (len(key), np.array(key, dtype=np.intp), self._kd(len(key)), key)
        return fe

    # ------------------------------------------------------------------ helpers
    def _parse(self, feet, r, b, normal, G, h):
        feet = np.asarray(feet)
        if feet.ndim != 1 or (feet.size and not np.issubdtype(feet.dtype, np.integer)):
            raise ValueError(f"feet must be a 1-D integer array of leg indices 0..5, got {feet!r}")
        feet = feet.astype(np.intp)
        k = feet.size
        if k > N_LEGS:
            raise ValueError(f"at most {N_LEGS} stance feet, got {k}")
        if k and (feet.min() < 0 or feet.max() >= N_LEGS):
            raise ValueError(f"leg indices must be in 0..5, got {feet}")
        if len(set(feet.tolist())) != k:
            raise ValueError(f"duplicate leg indices in feet {feet}")
        r = np.asarray(r, dtype=float)
        if r.shape != (k, 3):
            raise ValueError(f"r must have shape ({k}, 3), got {r.shape}")
        b = np.asarray(b, dtype=float)
        if b.shape != (6,):
            raise ValueError(f"b must have shape (6,), got {b.shape}")
        normal = np.asarray(normal, dtype=float)
        if normal.shape != (3,) and normal.shape != (k, 3):
            raise ValueError(f"normal must have shape (3,) or ({k}, 3), got {normal.shape}")
        if G is not None or h is not None:
            if G is None or h is None:
                raise ValueError("G and h must be given together")
            G = np.asarray(G, dtype=float)
            h = np.asarray(h, dtype=float)
            if G.ndim != 2 or G.shape[1] != 3 * k or h.shape != (G.shape[0],):
                raise ValueError(f"G must be (m, {3 * k}) and h (m,), got {G.shape}, {h.shape}")
            if G.shape[0] > self.n_extra_max:
                raise ValueError(f"{G.shape[0]} extra rows exceed n_extra_max={self.n_extra_max}")
            if G.shape[0] == 0:
                G = h = None
        return feet, r, b, normal, G, h

    def _geometry(self, r, normal, mu, tangent=None):
        """Scaled data shared by both solvers (all O(1)).

        Returns L (length scale, m), C (k,5,3) constraint rows per foot
        [n, t1 − c n, −t1 − c n, t2 − c n, −t2 − c n] with c = μ/√2, A (6,3k)
        of eq. (17) with lever arms r/L, and the scaled weights S_s.
        """
        k = r.shape[0]
        L = max(math.sqrt(float((r * r).sum(axis=1).max())), 1e-3)
        shared = normal.ndim == 1
        n = normal.reshape(-1, 3)
        n = n / np.sqrt((n * n).sum(axis=1))[:, None]
        t1, t2 = tangent_basis(n, tangent)
        cn = (mu * _INV_SQRT2) * n           # inscribed friction pyramid, half-width μ/√2
        C = np.empty((n.shape[0], ROWS_PER_FOOT, 3))
        C[:, 0] = n
        C[:, 1] = t1 - cn
        C[:, 2] = -t1 - cn
        C[:, 3] = t2 - cn
        C[:, 4] = -t2 - cn
        if shared:                            # one normal for all feet: same rows, read-only view
            C = np.broadcast_to(C, (k, ROWS_PER_FOOT, 3))
        rs = r / L
        A = np.zeros((6, k, 3))                                  # eq. (17), column block i = foot i
        A[0, :, 0] = A[1, :, 1] = A[2, :, 2] = 1.0               # [E E … E]
        # [r_i]× with r_i = P_i − P_G (ERRATA E5), so rows 3..5 give Σ r_i × f_i
        A[3, :, 1] = -rs[:, 2]
        A[3, :, 2] = rs[:, 1]
        A[4, :, 0] = rs[:, 2]
        A[4, :, 2] = -rs[:, 0]
        A[5, :, 0] = -rs[:, 1]
        A[5, :, 1] = rs[:, 0]
        S = self._S.copy()
        S[3:] *= L * L                                           # scaled objective = eq.(17)/(m g)²
        return L, C, A.reshape(6, 3 * k), S

    @staticmethod
    def _normalise_rows(G, h, mg):
        """Rows of G scaled to unit norm, h to units of m g (so row residuals are forces)."""
        nrm = np.sqrt(np.sum(G * G, axis=1))
        nrm = np.where(nrm > 1e-12, nrm, 1.0)
        return G / nrm[:, None], h / (nrm * mg)

    def _violation_s(self, C, x_s, Gn, hn):
        """Largest constraint violation in units of m g; x_s (k,3) scaled forces."""
        v = np.einsum("kaj,kj->ka", C, x_s)
        viol = max(0.0, self.fz_min_frac - float(v[:, 0].min()),
                   float(v[:, 0].max()) - self.fz_max_frac, float(v[:, 1:].max()))
        if Gn is not None:
            viol = max(viol, float((Gn @ x_s.ravel() - hn).max()))
        return viol

    def _objective_s(self, A, S, b_s, x_s):
        """Eq. (17) in SI units from the scaled data (= (m g)² × scaled objective)."""
        res = A @ x_s - b_s
        return float(res @ (S * res) + self._kappa * (x_s @ (self._W18[: x_s.size] * x_s))) * self.mg ** 2

    def objective17(self, r: np.ndarray, b: np.ndarray, forces: np.ndarray) -> float:
        """Eq. (17) in SI units, straight from the definition: (Ax − b)ᵀ S (Ax − b) + κ xᵀ W x."""
        r = np.asarray(r, float)
        f = np.asarray(forces, float)
        mom = np.sum(np.stack([r[:, 1] * f[:, 2] - r[:, 2] * f[:, 1],
                               r[:, 2] * f[:, 0] - r[:, 0] * f[:, 2],
                               r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]], axis=1), axis=0)
        res = np.concatenate([f.sum(0), mom]) - np.asarray(b, float)
        x = f.ravel()
        return float(res @ (self._S * res) + self._kappa * (x @ (self._W18[: x.size] * x)))

    # ------------------------------------------------------------------ solve
    def solve(self, feet, r, b, normal, mu: float | None = None,
              G: np.ndarray | None = None, h: np.ndarray | None = None,
              tangent: np.ndarray | None = None) -> QPResult:
        """Distribute the body wrench ``b`` over the stance ``feet`` (see module doc).

        feet:   (k,) distinct leg indices 0..5 (legs 1..6); the order is kept in the result.
        r:      (k, 3) foot positions relative to the CoG, P_i − P_G, body frame, m (ERRATA E5).
        b:      (6,) desired wrench (F [N], T [N·m] about the CoG), body frame, eq. (16).
        normal: (3,) shared or (k, 3) per-foot ground normals, body frame (normalised here).
        mu:     friction coefficient for this call (default: the constructor's).
        G, h:   optional extra rows G x ≤ h, G (m, 3k) acting on x = [f_1; …; f_k] in N.
        tangent: optional (3,) direction of the expected tangential force; the pyramid is turned so
                that this direction lies on a pyramid edge (full μ there, see tangent_basis).
        """
        t0 = time.perf_counter()
        # Fast path: a stance set seen before (validated then) and plain, finite data.  Anything
        # else -- first use of a stance set, misuse, non-finite data -- takes _solve_general,
        # which validates, raises or falls back exactly as documented and then joins _core.
        fe = None
        tf = type(feet)
        if tf is np.ndarray or tf is list or tf is tuple:
            fa = feet if tf is np.ndarray else np.asarray(feet)
            if fa.ndim == 1 and fa.dtype.kind in "iu":
                fe = self._feet_cache.get(tuple(fa.tolist()))
        if fe is not None:
            prep = self._fast_inputs(fe[2], r, b, normal, mu, G, h, tangent)
            if prep is not None:
                return self._core(t0, fe, *prep)
        return self._solve_general(t0, feet, r, b, normal, mu, G, h, tangent)

    def _fast_inputs(self, kd, r, b, normal, mu, G, h, tangent):
        """Cheap checks and conversions for the fast path; None sends the call to _solve_general."""
        k = kd.k
        r = np.asarray(r, dtype=float)
        b = np.asarray(b, dtype=float)
        if r.shape != (k, 3) or b.shape != (6,):
            return None
        # 0·v sums to 0 iff every entry of v is finite (inf·0 = NaN), without overflow
        if r.reshape(-1) @ kd.z3k != 0.0:
            return None
        bx = b.tolist()
        if not math.isfinite(bx[0] + bx[1] + bx[2] + bx[3] + bx[4] + bx[5]) and not all(map(math.isfinite, bx)):
            return None
        normal = np.asarray(normal, dtype=float)
        if normal.shape == (3,):
            u = _unit(*normal.tolist())
            if u is None:
                return None
            ns = (u,)
        elif normal.shape == (k, 3):
            ns = [_unit(*v) for v in normal.tolist()]
            if None in ns:
                return None
        else:
            return None
        if mu is None:
            mu = self.mu
        else:
            mu = float(mu)
            if not 0.0 < mu < math.inf:
                return None
        d = None
        if tangent is not None:
            tangent = np.asarray(tangent, dtype=float)
            if tangent.shape != (3,):
                return None
            d = tangent.tolist()
            if not (math.isfinite(d[0]) and math.isfinite(d[1]) and math.isfinite(d[2])):
                tangent = d = None
        if G is not None or h is not None:
            if G is None or h is None:
                return None
            G = np.asarray(G, dtype=float)
            h = np.asarray(h, dtype=float)
            m = G.shape[0] if G.ndim == 2 else -1
            if m < 0 or m > self.n_extra_max or G.shape[1] != 3 * k or h.shape != (m,):
                return None
            if m == 0:
                G = h = None
            elif not (np.isfinite(G).all() and np.isfinite(h).all()):
                return None
        return r, b, normal, ns, mu, G, h, tangent, d

    def _solve_general(self, t0, feet, r, b, normal, mu, G, h, tangent) -> QPResult:
        """Full validation, non-finite handling (fallback), then the common core."""
        feet, r, b, normal, G, h = self._parse(feet, r, b, normal, G, h)
        k = feet.size
        mu = self.mu if mu is None else float(mu)
        if k == 0:
            bb = np.where(np.isfinite(b), b, 0.0)
            return QPResult(np.zeros((0, 3)), "fallback", time.perf_counter() - t0, 0.0,
                            float(bb @ (self._S * bb)), 0, "no stance feet")
        finite = (np.isfinite(r).all() and np.isfinite(b).all() and np.isfinite(normal).all()
                  and (G is None or (np.isfinite(G).all() and np.isfinite(h).all()))
                  and math.isfinite(mu) and mu > 0
                  and bool(((normal * normal).sum(axis=-1) > 1e-18).all()))
        if not finite:
            return self._fallback(t0, feet, r, b, normal, mu, G, h, "non-finite input")
        d = None
        if tangent is not None:
            tangent = np.asarray(tangent, dtype=float)
            if tangent.shape != (3,):
                raise ValueError(f"tangent must have shape (3,), got {tangent.shape}")
            if np.isfinite(tangent).all():
                d = tangent.tolist()
            else:
                tangent = None
        ns = [_unit(*v) for v in normal.reshape(-1, 3).tolist()]
        if None in ns:      # pragma: no cover - finite, non-zero normals always normalise
            return self._fallback(t0, feet, r, b, normal, mu, G, h, "non-finite input")
        return self._core(t0, self._feet_entry(feet), r, b, normal, ns, mu, G, h, tangent, d)

    def _core(self, t0, fe, r, b, normal, ns, mu, G, h, tangent, d) -> QPResult:
        """Build the dense scaled problem in the preallocated buffers of k, solve, check."""
        k, feet, kd, key = fe
        nf = kd.nf
        mg = self.mg
        # constraint rows of the feet (shared normal: 18 values, repeated by put)
        kd.B.put(kd.foot_dst, _pyramid_rows(ns, d, mu * _INV_SQRT2))
        # eq. (18): H = A″ᵀA″, f = A″ᵀ nsb (see _KData)
        A = kd.A
        rt = r.take(kd.r_src)
        rt *= kd.r_coef
        A.put(kd.r_dst, rt)
        H, f = kd.H, kd.f
        np.matmul(kd.AT, A, out=H)
        np.multiply(b, kd.c6, out=kd.nsb6)
        np.matmul(kd.AT, kd.nsb, out=f)
        m = 0
        if G is not None:
            # rows of G scaled to unit norm, h to units of m g (as _normalise_rows)
            m = G.shape[0]
            nrm = np.sqrt(np.einsum("ij,ij->i", G, G))
            if not nrm.min() > 1e-12:
                nrm = np.where(nrm > 1e-12, nrm, 1.0)
            np.divide(G, nrm[:, None], out=kd.Acon[nf:nf + m])
            np.divide(h, nrm * mg, out=kd.bu[nf:nf + m])
            if m < kd.m_last:
                kd.Acon[nf + m:nf + kd.m_last] = 0.0
            kd.m_last = m
        v = kd.view(m, self._sense)
        osqp = self.solver == "osqp"
        if osqp:
            x_s, sstat, iters, viol = self._solve_osqp(kd, key, m, ns, mu, d)
        else:                                           # exact: no certificate needed
            x_s, sstat, iters = self._solve_daqp_dense(H, f, v[0], v[1], v[2], v[3])
            viol = None
        if x_s is not None:
            if viol is None:
                w = v[4] @ x_s
                w -= v[5]
                viol = max(0.0, max(w.tolist()))
            viol *= mg
            if sstat != "solved" and viol > 1.0:      # "solved inaccurate" is accepted only if feasible to 1 N
                x_s = None
        if x_s is None:
            if osqp:
                self._ws = None                         # the next OSQP solve starts cold
            return self._fallback(t0, feet, r, b, normal, mu, G, h, sstat,
                                  geom=self._geometry(r, normal, mu, tangent))
        if osqp:
            sstat = f"{sstat} (x from {self.last_polish})"
        e = A @ x_s
        e += kd.nsb                                     # √(2S)∘(A x − b_s) and √(2κW)∘x
        return QPResult(x_s.reshape(k, 3) * mg, "solved", time.perf_counter() - t0, viol,
                        0.5 * float(e @ e) * mg * mg, iters, sstat)

    def _dense(self, C, A, S, b_s, Gn, hn):
        """Dense scaled QP over the stance feet: ½xᵀHx + fᵀx, bl ≤ Acon x ≤ bu (eq. 18)."""
        k = C.shape[0]
        SA = S[:, None] * A
        H = 2.0 * (A.T @ SA)                           # eq. (18): U = 2AᵀSA + 2κW
        H.flat[:: 3 * k + 1] += self._2kW18[: 3 * k]
        f = -2.0 * (SA.T @ b_s)                        # eq. (18): f = −2AᵀSb
        nf = ROWS_PER_FOOT * k
        m = 0 if Gn is None else Gn.shape[0]
        Acon = np.zeros((nf + m, 3 * k))
        d = self._diag_k[k]
        Acon[:nf].reshape(k, ROWS_PER_FOOT, k, 3)[d, :, d, :] = C      # block diagonal
        bl = np.empty(nf + m)
        bu = np.empty(nf + m)
        bl[:nf] = self._lo_tiled[:nf]
        bu[:nf] = self._hi_tiled[:nf]
        if m:
            Acon[nf:] = Gn
            bl[nf:] = -np.inf
            bu[nf:] = hn
        return H, f, Acon, bl, bu

    def _solve_osqp(self, kd, key, m, ns, mu, d):
        """OSQP on the stance feet (workspace of k, see _OsqpSlot) + the certified polish chain.

        Returns (x, status, iterations, violation or None) in scaled units.
        """
        slot = self._osqp_slot(kd.k, m > 0)
        nf, n = kd.nf, kd.n
        nc = nf + m
        H, f = kd.H, kd.f
        Acon, bl, bu = kd.view(m, self._sense)[:3]
        H.take(slot.P_flat, out=slot.Px_head)
        kd.Acon.take(slot.A_flat, out=slot.Ax_head)
        u = None
        if slot.ne:                                    # extra rows: l stays −∞, u = h or +∞
            np.minimum(kd.bu[nf:nc], self._inf, out=slot.u_extra[:m])
            if m < slot.m_last:
                slot.u_extra[m:slot.m_last] = self._inf
            slot.m_last = m
            u = slot.u
        # Warm start: the workspace keeps its last iterate; after a failure (or at the start)
        # start cold (zeros); when the previous solve was another workspace or stance set, start
        # from its solution mapped leg by leg (legs new to the stance set start from 0).
        ws = self._ws
        warm = None
        if ws is None:
            warm = slot.x0, slot.y0
        elif ws[0] is not slot or ws[1] != key:
            warm = self._warm_mapped(slot, kd, key, ws)
        ext = slot.ext
        if ext is not None:
            # Direct calls into the compiled solver object: the public update()/solve()
            # wrappers cost ~150 µs of Python per call here (derivative caches, info
            # namespace).  Bounds are pre-clipped to ±OSQP_INFTY as update() would do; the
            # constant ones (l, and u without extra rows) are not sent again.
            ext.update_data_vec(q=kd.fq, l=None, u=u)
            ext.update_data_mat(P_x=slot.Px, P_i=None, A_x=slot.Ax, A_i=None)
            if warm is not None:
                ext.warm_start(x=warm[0], y=warm[1])
            ext.solve()
            info = ext.info
            sol = ext.solution
            x, y = sol.x, sol.y
        else:
            solver = slot.solver
            solver.update(Px=slot.Px, q=kd.fq, Ax=slot.Ax, l=slot.l, u=slot.u)
            if warm is not None:
                solver.warm_start(x=warm[0], y=warm[1])
            res = solver.solve(raise_error=False)
            info = res.info
            x, y = res.x, res.y
        self.last_info = info
        self.last_polish = "osqp"
        finite = x is not None and bool(x @ slot.x0 == 0.0)          # 0·x = 0 iff x finite
        sv = info.status_val
        iters = int(info.iter)
        ok = (sv == 1 or sv == 2) and finite
        self._ws = (slot, key, x, y) if ok else None
        st = "solved" if sv == 1 else info.status
        if not ok:
            if finite and sv == 7:
                # Iteration limit: the iterate may still identify the active set; accept it
                # only with a KKT certificate (then it IS the optimum), else fall back.
                cand = self._polish_kkt(H, f, Acon, bl, bu, self._C_rows(kd, ns, mu, d), x[:n], y[:nc])
                if cand is not None:
                    self.last_polish = "kkt"
                    return cand, "solved", iters, None
            return None, st, iters, None
        xs, ys = x[:n], y[:nc]
        if info.status_polish == 1:
            viol = self._kkt_viol(kd, nc, xs, ys)
            if viol is not None:
                return xs, st, iters, viol
        # OSQP's polish fails when a foot sits at the pyramid apex (f_i = 0: four facets
        # through one point, LICQ fails) and can accept a wrong active set (osqp/osqp#790),
        # so its result is KKT-checked; otherwise re-polish with apex feet pinned.
        xp = self._polish_kkt(H, f, Acon, bl, bu, self._C_rows(kd, ns, mu, d), xs, ys)
        if xp is not None:
            self.last_polish = "kkt"
            return xp, st, iters, None
        # Last resort (rare): an exact dense solve; else keep the (eps-accurate) ADMM iterate.
        xd, _, _ = self._solve_daqp_dense(H, f, Acon, bl, bu)
        if xd is not None:
            self.last_polish = "daqp"
            return xd, st, iters, None
        self.last_polish = "admm"
        return xs, st, iters, None

    @staticmethod
    def _warm_mapped(slot, kd, key, ws):
        """Warm-start (x, y) for ``slot`` / stance set ``key`` from another solve ``ws``, per leg."""
        pslot, pkey, px, py = ws
        x = np.zeros(slot.x0.size)
        y = np.zeros(slot.y0.size)
        pos = {leg: i for i, leg in enumerate(pkey)}
        for j, leg in enumerate(key):
            i = pos.get(leg)
            if i is not None:
                x[3 * j:3 * j + 3] = px[3 * i:3 * i + 3]
                y[ROWS_PER_FOOT * j:ROWS_PER_FOOT * (j + 1)] = py[ROWS_PER_FOOT * i:ROWS_PER_FOOT * (i + 1)]
        if pkey == key and slot.ne and pslot.ne:       # same extra rows (same variables)
            y[kd.nf:kd.nf + slot.ne] = py[kd.nf:kd.nf + pslot.ne]
        x[-1] = px[-1]                                 # the anchor
        y[-1] = py[-1]
        return x, y

    @staticmethod
    def _C_rows(kd, ns, mu, d):
        """(k, 5, 3) foot rows (as _geometry's C) for the polish."""
        C = np.array(_pyramid_rows(ns, d, mu * _INV_SQRT2)).reshape(-1, ROWS_PER_FOOT + 1, 3)
        return np.broadcast_to(C[:, :ROWS_PER_FOOT], (kd.k, ROWS_PER_FOOT, 3))

    @staticmethod
    def _kkt_viol(kd, nc, x, y, tol_p=1e-8, tol_d=1e-9):
        """:meth:`_kkt_ok` on the problem in ``kd`` (nc rows of Acon), using the ≤ 0 form
        ``B x − bb``; returns the largest violation (scaled units) if certified, else None."""
        k = kd.k
        Acon, _, _, _, B, bb = kd.views[nc - kd.nf]
        w = B @ x
        w -= bb
        wl = w.tolist()
        mw = max(wl)
        if mw > tol_p:                                 # primal feasibility
            return None
        f = kd.f
        g = kd.H @ x
        g += f
        g += Acon.T @ y                                # stationarity Hx + f + Aᵀy = 0
        fl = f.tolist()
        scale = max(1.0, max(fl), -min(fl))
        gl = g.tolist()
        tol = tol_d * scale
        if max(gl) > tol or min(gl) < -tol:
            return None
        tol_y = 1e-9 * scale
        nf = kd.nf
        for i, yi in enumerate(y.tolist()):
            if yi > tol_y:                             # y > 0 only on rows at their upper bound
                if wl[k + i] < -tol_p:
                    return None
            elif yi < -tol_y:                          # y < 0 only at a lower bound: normal rows
                if i >= nf or i % ROWS_PER_FOOT or wl[i // ROWS_PER_FOOT] < -tol_p:
                    return None
        return max(0.0, mw)

    @staticmethod
    def _kkt_ok(H, f, Acon, bl, bu, x, y, tol_p=1e-8, tol_d=1e-9):
        """KKT certificate of (x, y) for ½xᵀHx + fᵀx, bl ≤ Acon x ≤ bu (scaled units):
        primal feasibility, stationarity Hx + f + Aᵀy = 0, and y > 0 only on rows at their
        upper bound, y < 0 only at their lower bound (complementarity, dual feasibility)."""
        z = Acon @ x
        su = bu - z
        sl = z - bl
        if su.min() < -tol_p or sl.min() < -tol_p:
            return False
        scale = max(1.0, float(np.abs(f).max()))
        if float(np.abs(H @ x + f + Acon.T @ y).max()) > tol_d * scale:
            return False
        tol_y = 1e-9 * scale
        return not (((y > tol_y) & (su > tol_p)).any() or ((y < -tol_y) & (sl > tol_p)).any())

    def _polish_kkt(self, H, f, Acon, bl, bu, C, x, y, tol_p=1e-8, tol_d=1e-9):
        """Exact solve of the QP on the active set guessed from an ADMM iterate (x, y).

        Feet at the pyramid apex (fz_min = 0 and ≥ 3 facets active, or n·f ≈ 0) are pinned
        to f_i = 0; the remaining active rows (OSQP's rule: upper-active if u − z < y,
        lower-active if z − l < −y) become equalities.  The result is accepted only if it is
        primal feasible and the KKT multipliers have the right signs -- for an apex foot its
        reaction ν_i must lie in the polar of the pyramid, ν_i·e_j ≤ 0 for the four edge
        generators e_j = n + c(±t1 ± t2).  Returns x or None.  All in scaled units.
        The sign tolerance ``tol_d`` is that of the certificate (_kkt_ok): with λ_max/λ_min(H)
        ~ 1e5, accepting wrong-sign multipliers of 1e-7·scale (the earlier value) let through
        active sets whose x was off by up to ~1e-3 relative (≈ 3 in 10⁴ hard random problems).
        """
        k = C.shape[0]
        nf = ROWS_PER_FOOT * k
        z = Acon @ x
        up = (bu - z < y) & np.isfinite(bu)
        lo = (z - bl < -y) & np.isfinite(bl) & ~up
        apex = np.zeros(k, dtype=bool)
        if self.fz_min_frac == 0.0:
            npyr = up[:nf].reshape(k, ROWS_PER_FOOT)[:, 1:].sum(axis=1)
            apex = (npyr >= 3) | (z[:nf].reshape(k, ROWS_PER_FOOT)[:, 0] < tol_p)
            rows_apex = np.repeat(apex, ROWS_PER_FOOT)
            up[:nf] &= ~rows_apex
            lo[:nf] &= ~rows_apex
        eq = bl == bu
        free = ~np.repeat(apex, 3)
        Hff = H[np.ix_(free, free)]
        nF = int(free.sum())
        tol = tol_d * max(1.0, float(np.max(np.abs(f))))
        for _ in range(self._polish_rounds):
            act = up | lo
            Ar = Acon[act]
            br = np.where(up[act], bu[act], bl[act])
            na = Ar.shape[0]
            K = np.zeros((nF + na, nF + na))
            K[:nF, :nF] = Hff
            K[:nF, nF:] = Ar[:, free].T
            K[nF:, :nF] = Ar[:, free]
            try:
                sol = np.linalg.solve(K, np.concatenate([-f[free], br]))
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(sol)):
                return None
            xp = np.zeros(3 * k)
            xp[free] = sol[:nF]
            w = np.zeros(act.size)
            w[act] = sol[nF:]
            zp = Acon @ xp
            over = zp > bu + tol_p
            under = zp < bl - tol_p
            if apex.any():                     # rows of pinned feet are not in play
                rows_apex = np.repeat(apex, ROWS_PER_FOOT)
                over[:nf] &= ~rows_apex
                under[:nf] &= ~rows_apex
            bad_up = up & (w < -tol) & ~eq     # equality rows (bl = bu) take either sign
            bad_lo = lo & (w > tol) & ~eq
            if over.any() or under.any() or bad_up.any() or bad_lo.any():
                # primal-dual active-set correction: add violated rows, drop wrong-sign ones
                up = (up & ~bad_up) | over
                lo = (lo & ~bad_lo) | under
                continue
            if apex.any():
                g = H @ xp + f
                nu = -(g + Acon.T @ w).reshape(k, 3)[apex]      # reaction on the pinned feet
                Ca = C[apex]
                # e_j·ν ≤ 0 for e_j = n + c(s1 t1 + s2 t2); C rows 1..4 are ±t − c n, so
                # t1 = (C1 − C2)/2, t2 = (C3 − C4)/2, c n = −(C1 + C2)/2.
                t1 = 0.5 * (Ca[:, 1] - Ca[:, 2])
                t2 = 0.5 * (Ca[:, 3] - Ca[:, 4])
                cn = -0.5 * (Ca[:, 1] + Ca[:, 2])
                n = Ca[:, 0]
                a = np.sum(nu * n, axis=1)
                c = np.sum(cn * n, axis=1)
                if np.any(a + c * (np.abs(np.sum(nu * t1, axis=1)) + np.abs(np.sum(nu * t2, axis=1))) > tol):
                    return None
            return xp
        return None

    def _solve_daqp(self, C, A, S, b_s, Gn, hn):
        return self._solve_daqp_dense(*self._dense(C, A, S, b_s, Gn, hn))

    def _solve_daqp_dense(self, H, f, Acon, bl, bu, sense=None):
        solve = self._daqp_solve
        if solve is None:
            import daqp

            solve = self._daqp_solve = daqp.solve
        if sense is None:
            sense = self._sense[: bu.size]
        x, _fval, flag, info = solve(H, f, Acon, bu, bl, sense, **DAQP_SETTINGS)
        ok = flag == 1 and bool(x @ self._zeros[: x.size] == 0.0)      # 0·x = 0 iff x finite
        return (x if ok else None), ("solved" if ok else f"daqp exitflag {flag}"), int(info["iterations"])

    # ------------------------------------------------------------------ fallback
    def _fallback(self, t0, feet, r, b, normal, mu, G, h, why, geom=None) -> QPResult:
        """Regularised LS of eq. (17) without constraints, then per-foot clipping (see module doc)."""
        k = feet.size
        mg = self.mg
        Gn = hn = None
        if G is not None and np.isfinite(G).all() and np.isfinite(h).all():
            Gn, hn = self._normalise_rows(G, h, mg)
        bb = np.where(np.isfinite(b), b, 0.0)          # non-finite wrench entries -> 0
        try:
            if geom is None:
                if not (np.isfinite(r).all() and np.isfinite(normal).all()
                        and ((normal * normal).sum(axis=-1) > 1e-18).all()):
                    raise FloatingPointError("non-finite geometry")
                if not (math.isfinite(mu) and mu > 0):
                    mu = self.mu
                geom = self._geometry(r, normal, mu)
            L, C, A, S = geom
            b_s = bb / mg
            b_s[3:] /= L
            SA = S[:, None] * A
            M = A.T @ SA
            M.flat[:: 3 * k + 1] += self._kappa * self._W18[: 3 * k]
            x = np.linalg.solve(M, SA.T @ b_s).reshape(k, 3)     # min of eq. (17), no constraints
            # Per-foot clipping: normal component into [0, fz_max], tangential into the pyramid.
            n = C[:, 0, :]
            t1 = 0.5 * (C[:, 1] - C[:, 2])        # the basis the rows were built with
            t2 = 0.5 * (C[:, 3] - C[:, 4])
            fn = np.clip(np.sum(x * n, axis=1), 0.0, self.fz_max_frac)
            lim = mu * _INV_SQRT2 * fn
            a1 = np.clip(np.sum(x * t1, axis=1), -lim, lim)
            a2 = np.clip(np.sum(x * t2, axis=1), -lim, lim)
            x = fn[:, None] * n + a1[:, None] * t1 + a2[:, None] * t2
            if not np.all(np.isfinite(x)):
                raise FloatingPointError("non-finite fallback")
            viol = self._violation_s(C, x, Gn, hn) * mg
            forces = x * mg
        except (FloatingPointError, np.linalg.LinAlgError, ValueError):
            # Unusable geometry: zero forces; their violation is fz_min (and −h of finite extra rows).
            forces = np.zeros((k, 3))
            viol = self.fz_min_frac * mg
            if Gn is not None:
                viol = max(viol, float(np.max(-hn)) * mg)
        try:
            obj = self.objective17(np.nan_to_num(r), bb, forces)
        except ValueError:  # pragma: no cover - diagnostics only
            obj = float("nan")
        return QPResult(forces, "fallback", time.perf_counter() - t0, viol, obj, 0, str(why))
