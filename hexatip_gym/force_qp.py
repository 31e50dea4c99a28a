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

OSQP (default) always has 18 force variables (6 legs × 3); a leg not in the
stance set gets its three force components pinned to 0 by ``l = u = 0`` rows
(its five constraint rows are rewritten to the identity rows ``e_x, e_y, e_z``
and two free rows), so the sparsity pattern is fixed: OSQP is set up once and
each call only does ``update(Px, q, Ax, l, u)`` and a warm-started solve.  A
19th, decoupled "anchor" variable with an always-active bound keeps OSQP's
polishing switched on (see ``_setup_osqp``).

Accuracy.  eq. (17) is ill-conditioned by design: the internal-force
directions (null space of A, dimension 3k − 6) are held only by κW, so
λ_max/λ_min(U) ~ 1e5 and ADMM alone stops far from the optimum (at
eps = 1e-5 errors of tens of % were seen).  The OSQP result is therefore made
exact by an active-set "polish" whose result is CERTIFIED by a KKT check:

1. OSQP's own polish, accepted only if (x, y) passes ``_kkt_ok`` (OSQP can
   accept a wrong active set, osqp/osqp#790);
2. else ``_polish_kkt``: feet at the pyramid apex (f_i = 0, where four facets
   meet and OSQP's polish fails for lack of LICQ) are pinned, the other
   active rows are taken from the ADMM iterate, the equality-constrained QP is
   solved and its multipliers/feasibility checked, with up to 4 rounds of
   primal-dual active-set correction;
3. else (≈0.1 % of hard random problems) an exact dense DAQP solve;
4. else the ADMM iterate.  ``ForceQP.last_polish`` says which step was used.

"daqp" builds the dense problem over the stance feet only and solves it
exactly with the dual active-set method (no set-up state).  It is both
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
N_VAR = 3 * N_LEGS          # always 18 variables (OSQP path)
ROWS_PER_FOOT = 5           # n·f, ±t1·f − c n·f, ±t2·f − c n·f
_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_AR3 = np.arange(3)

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


class _Sol:
    __slots__ = ("x", "y")

    def __init__(self, x, y):
        self.x, self.y = x, y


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
        self._U_base = np.diag(self._2kW18)
        # foot-row bounds in units of m g: fz_min ≤ n·f ≤ fz_max, four pyramid rows ≤ 0
        self._lo_foot = np.array([self.fz_min_frac, -np.inf, -np.inf, -np.inf, -np.inf])
        self._hi_foot = np.array([self.fz_max_frac, 0.0, 0.0, 0.0, 0.0])
        self._lo_tiled = np.tile(self._lo_foot, N_LEGS)
        self._hi_tiled = np.tile(self._hi_foot, N_LEGS)
        self._diag_k = {kk: np.arange(kk) for kk in range(N_LEGS + 1)}
        self._sense = np.zeros(N_LEGS * ROWS_PER_FOOT + self.n_extra_max, dtype=np.intc)
        self._polish_rounds = 4
        self.fast_osqp = True          # call OSQP's compiled object directly (see _solve_osqp)
        self.last_info = None          # OSQP info of the last solve (diagnostics)
        self.last_polish = ""          # "osqp" | "kkt" | "daqp" | "admm": step that produced x
        if solver == "osqp":
            self._setup_osqp()

    # ------------------------------------------------------------------ OSQP set-up
    def _setup_osqp(self) -> None:
        import osqp

        ne = self.n_extra_max
        nv = N_VAR + 1                      # 18 forces + 1 "anchor" variable (index 18)
        self._n_con = N_LEGS * ROWS_PER_FOOT + ne + 1
        # P: dense upper triangle of the 18×18 force block + the anchor's diagonal, CSC order.
        rows, cols = np.triu_indices(N_VAR)
        rows = np.append(rows, N_VAR)
        cols = np.append(cols, N_VAR)
        order = np.lexsort((rows, cols))
        rows, cols = rows[order], cols[order]
        P = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=(nv, nv))
        P.sort_indices()
        assert P.nnz == rows.size
        pc = np.repeat(np.arange(nv), np.diff(P.indptr))
        assert pc[-1] == N_VAR and P.indices[-1] == N_VAR
        self._P_flat = (P.indices[:-1] + N_VAR * pc[:-1]).astype(np.intp)   # into U(18×18).ravel()
        self._Px = np.ones(P.nnz)                                            # last entry: anchor, 1
        # A: source vector = [foot blocks (6,5,3).ravel(), extra block (ne,18).ravel(), 1.0]
        #    A[5 j + a, 3 j + c] <- foot[j, a, c];  A[30 + e, v] <- extra[e, v];  A[-1, 18] <- 1.
        r_list, c_list, s_list = [], [], []
        for j in range(N_LEGS):
            for a in range(ROWS_PER_FOOT):
                for c in range(3):
                    r_list.append(ROWS_PER_FOOT * j + a)
                    c_list.append(3 * j + c)
                    s_list.append((j * ROWS_PER_FOOT + a) * 3 + c)
        n_foot_src = N_LEGS * ROWS_PER_FOOT * 3
        for e in range(ne):
            for v in range(N_VAR):
                r_list.append(N_LEGS * ROWS_PER_FOOT + e)
                c_list.append(v)
                s_list.append(n_foot_src + e * N_VAR + v)
        r_list.append(self._n_con - 1)
        c_list.append(N_VAR)
        s_list.append(n_foot_src + ne * N_VAR)
        r_arr, c_arr, s_arr = map(np.asarray, (r_list, c_list, s_list))
        order = np.lexsort((r_arr, c_arr))
        A = sp.csc_matrix((np.ones(r_arr.size), (r_arr[order], c_arr[order])),
                          shape=(self._n_con, nv))
        A.sort_indices()
        assert A.nnz == r_arr.size
        self._A_src = s_arr[order].astype(np.intp)
        self._src = np.zeros(n_foot_src + ne * N_VAR + 1)
        self._src[-1] = 1.0
        self._foot_vals = self._src[:n_foot_src].reshape(N_LEGS, ROWS_PER_FOOT, 3)   # views
        self._extra_vals = self._src[n_foot_src:-1].reshape(ne, N_VAR)
        # Swing (non-stance) legs: rows e_x, e_y, e_z with l = u = 0 pin the force to 0;
        # the remaining two rows are free (0·x in (−∞, ∞)).
        self._pin_foot = np.zeros((ROWS_PER_FOOT, 3))
        self._pin_foot[0, 0] = self._pin_foot[1, 1] = self._pin_foot[2, 2] = 1.0
        self._pin_l = np.array([0.0, 0.0, 0.0, -np.inf, -np.inf])
        self._pin_u = np.array([0.0, 0.0, 0.0, np.inf, np.inf])
        self._foot_vals[:] = self._pin_foot
        # Anchor: min ½d² + d s.t. d ≥ 0  ->  d = 0 with multiplier −1, i.e. one constraint is
        # ALWAYS active.  Without it OSQP 1.x skips polishing when no foot constraint is active
        # (returning only the ADMM iterate, eps-accurate on this ill-conditioned problem) and
        # prints "Polishing not needed" on every such solve even with verbose=False
        # (osqp/osqp#785).  The anchor is decoupled from the forces, so the optimum is unchanged.
        l0 = np.concatenate([np.tile(self._pin_l, N_LEGS), np.full(ne, -np.inf), [0.0]])
        u0 = np.concatenate([np.tile(self._pin_u, N_LEGS), np.full(ne, np.inf), [np.inf]])
        self._q = np.zeros(nv)
        self._q[N_VAR] = 1.0
        P.data[:] = 0.0
        P.data[-1] = 1.0
        P.data[np.flatnonzero(rows[:-1] == cols[:-1])] = 1.0
        A.data[:] = self._src[self._A_src]
        # Explicit zeros stay in the pattern because we assign .data directly.
        self._osqp = osqp.OSQP()
        self._osqp.setup(P, self._q.copy(), A, l0, u0, **OSQP_SETTINGS)
        inf = float(self._osqp.constant("OSQP_INFTY"))
        clip = lambda v: np.clip(v, -inf, inf)  # noqa: E731
        self._pin_l, self._pin_u = clip(self._pin_l), clip(self._pin_u)
        self._lo_foot_o, self._hi_foot_o = clip(self._lo_foot), clip(self._hi_foot)
        self._inf = inf
        self._l = clip(l0)
        self._u = clip(u0)
        ext = getattr(self._osqp, "_solver", None)
        needed = ("update_data_vec", "update_data_mat", "warm_start", "solve", "info", "solution")
        self._ext = ext if (self.fast_osqp and all(hasattr(ext, a) for a in needed)) else None
        nfr = N_LEGS * ROWS_PER_FOOT
        self._l5 = self._l[:nfr].reshape(N_LEGS, ROWS_PER_FOOT)
        self._u5 = self._u[:nfr].reshape(N_LEGS, ROWS_PER_FOOT)
        self._eu = self._u[nfr:nfr + ne]            # extra rows: l stays −∞, u = h or +∞
        self._x0 = np.zeros(nv)
        self._y0 = np.zeros(self._n_con)
        self._need_cold = True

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
        mg = self.mg
        if tangent is not None and not np.isfinite(tangent).all():
            tangent = None
        L, C, A, S = self._geometry(r, normal, mu, tangent)
        b_s = b / mg                                   # wrench in units of (m g, m g L)
        b_s[3:] /= L
        Gn = hn = None
        if G is not None:
            Gn, hn = self._normalise_rows(G, h, mg)
        if self.solver == "osqp":
            x_s, sstat, iters = self._solve_osqp(feet, C, A, S, b_s, Gn, hn)
        else:
            x_s, sstat, iters = self._solve_daqp(C, A, S, b_s, Gn, hn)
        if x_s is not None:
            viol = self._violation_s(C, x_s.reshape(k, 3), Gn, hn) * mg
            if sstat != "solved" and viol > 1.0:      # "solved inaccurate" is accepted only if feasible to 1 N
                x_s = None
        if x_s is None:
            if self.solver == "osqp":
                self._need_cold = True
            return self._fallback(t0, feet, r, b, normal, mu, G, h, sstat, geom=(L, C, A, S))
        if self.solver == "osqp":
            sstat = f"{sstat} (x from {self.last_polish})"
        return QPResult(x_s.reshape(k, 3) * mg, "solved", time.perf_counter() - t0, viol,
                        self._objective_s(A, S, b_s, x_s), iters, sstat)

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

    def _solve_osqp(self, feet, C, A, S, b_s, Gn, hn):
        H, f, Acon, bl, bu = self._dense(C, A, S, b_s, Gn, hn)
        cols = (3 * feet[:, None] + _AR3).ravel()      # columns of the stance legs in the 18-layout
        U = self._U_base.copy()                        # swing legs: 2κW on the diagonal, q = 0
        U[cols[:, None], cols] = H
        q = self._q
        q[:N_VAR] = 0.0
        q[cols] = f
        # Constraint rows: stance legs get their 5 rows, swing legs the pin rows.
        fv = self._foot_vals
        fv[:] = self._pin_foot
        fv[feet] = C
        l5, u5 = self._l5, self._u5                    # views into self._l, self._u
        l5[:] = self._pin_l
        u5[:] = self._pin_u
        l5[feet] = self._lo_foot_o
        u5[feet] = self._hi_foot_o
        ev = self._extra_vals
        eu = self._eu
        ev[:] = 0.0
        eu[:] = self._inf                              # unused extra rows: −∞ ≤ 0 ≤ +∞ (inactive)
        m = 0
        if Gn is not None:
            m = Gn.shape[0]
            ev[:m, cols] = Gn
            eu[:m] = np.minimum(hn, self._inf)
        Px = self._Px
        Px[:-1] = U.ravel()[self._P_flat]
        Ax = self._src[self._A_src]
        if self._ext is not None:
            # Direct calls into the compiled solver object: the public update()/solve()
            # wrappers cost ~150 µs of Python per call here (derivative caches, info
            # namespace).  Bounds are pre-clipped to ±OSQP_INFTY as update() would do.
            ext = self._ext
            ext.update_data_vec(q=q, l=self._l, u=self._u)
            ext.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
            if self._need_cold:
                ext.warm_start(x=self._x0, y=self._y0)
            ext.solve()
            info = ext.info
            sol = ext.solution
            res = _Sol(sol.x, sol.y)
        else:
            solver = self._osqp
            solver.update(Px=Px, q=q, Ax=Ax, l=self._l, u=self._u)
            if self._need_cold:
                solver.warm_start(x=self._x0, y=self._y0)
            res = solver.solve(raise_error=False)
            info = res.info
        self.last_info = info
        self.last_polish = "osqp"
        x = res.x
        finite = x is not None and bool(np.all(np.isfinite(x)))
        ok = info.status_val in (1, 2) and finite
        self._need_cold = not ok
        st = "solved" if info.status_val == 1 else info.status
        if not ok:
            if finite and info.status_val == 7:
                # Iteration limit: the iterate may still identify the active set; accept it
                # only with a KKT certificate (then it IS the optimum), else fall back.
                cand = self._polish_candidate(feet, res, m, H, f, Acon, bl, bu, C)
                if cand is not None:
                    self.last_polish = "kkt"
                    return cand, "solved", int(info.iter)
            return None, st, int(info.iter)
        xs, y = self._stance_xy(feet, res, m)
        if info.status_polish == 1 and self._kkt_ok(H, f, Acon, bl, bu, xs, y):
            return xs, st, int(info.iter)
        # OSQP's polish fails when a foot sits at the pyramid apex (f_i = 0: four facets
        # through one point, LICQ fails) and can accept a wrong active set (osqp/osqp#790),
        # so its result is KKT-checked; otherwise re-polish with apex feet pinned.
        xp = self._polish_kkt(H, f, Acon, bl, bu, C, xs, y)
        if xp is not None:
            self.last_polish = "kkt"
            return xp, st, int(info.iter)
        # Last resort (rare): an exact dense solve; else keep the (eps-accurate) ADMM iterate.
        xd, _, _ = self._solve_daqp_dense(H, f, Acon, bl, bu)
        if xd is not None:
            self.last_polish = "daqp"
            return xd, st, int(info.iter)
        self.last_polish = "admm"
        return xs, st, int(info.iter)

    @staticmethod
    def _stance_xy(feet, res, m):
        """Stance-feet part of OSQP's primal/dual solution (order of the dense problem)."""
        nfr = N_LEGS * ROWS_PER_FOOT
        xs = res.x[:N_VAR].reshape(N_LEGS, 3)[feet].ravel()
        y = np.concatenate([res.y[:nfr].reshape(N_LEGS, ROWS_PER_FOOT)[feet].ravel(), res.y[nfr:nfr + m]])
        return xs, y

    def _polish_candidate(self, feet, res, m, H, f, Acon, bl, bu, C):
        xs, y = self._stance_xy(feet, res, m)
        return self._polish_kkt(H, f, Acon, bl, bu, C, xs, y)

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

    def _polish_kkt(self, H, f, Acon, bl, bu, C, x, y, tol_p=1e-8, tol_d=1e-7):
        """Exact solve of the QP on the active set guessed from an ADMM iterate (x, y).

        Feet at the pyramid apex (fz_min = 0 and ≥ 3 facets active, or n·f ≈ 0) are pinned
        to f_i = 0; the remaining active rows (OSQP's rule: upper-active if u − z < y,
        lower-active if z − l < −y) become equalities.  The result is accepted only if it is
        primal feasible and the KKT multipliers have the right signs -- for an apex foot its
        reaction ν_i must lie in the polar of the pyramid, ν_i·e_j ≤ 0 for the four edge
        generators e_j = n + c(±t1 ± t2).  Returns x or None.  All in scaled units.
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

    def _solve_daqp_dense(self, H, f, Acon, bl, bu):
        import daqp

        x, _fval, flag, info = daqp.solve(H, f, Acon, bu, bl, self._sense[: bu.size], **DAQP_SETTINGS)
        ok = flag == 1 and bool(np.all(np.isfinite(x)))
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
