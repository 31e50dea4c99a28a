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
an orthonormal tangent basis, :func:`tangent_basis`):

* unilateral / load limits: ``fz_min ≤ n_i·f_i ≤ fz_max`` with
  ``fz_min = fz_min_frac·m·g`` and ``fz_max = fz_max_frac·m·g`` (N, per foot);
* friction: the INSCRIBED pyramid of the Coulomb cone ``‖f_t‖ ≤ μ n·f``:
  ``|t1·f| ≤ (μ/√2) n·f`` and ``|t2·f| ≤ (μ/√2) n·f``.  The inscribed
  pyramid is conservative: every force it admits is inside the true cone
  (the pyramid's corners touch the cone), so the solution never slips, at the
  price of giving up up to 1 − 1/√2 ≈ 29 % of the friction along the
  diagonals;
* friction used where the demand needs it (issue #11): ``μ`` is the DESIGN
  coefficient (the controller passes ``qp_mu_scale`` × the plate's μ).  The
  demanded net force has its own ratio ``ρ = |F_t| / F_n`` (about the mean
  ground normal), and no distribution of it can keep every foot below ρ
  (``Σ|f_t,i| ≥ |F_t|`` while ``Σ f_n,i = F_n``).  When ``ρ (1 + RELAX_MARGIN)``
  exceeds μ the pyramid widens to ``c = min(ρ (1 + RELAX_MARGIN), μ / friction_safety)``
  (turned so the demand lies on an edge): every foot then stays within 2 % of the
  least possible largest ratio, up to the true μ, instead of the demand being
  cut at μ while the least-loaded feet sit on the pyramid (the robot then
  slid at ≈ 35° on a μ = 0.8 plate, atan 0.8 = 38.7°).  c is continuous in ρ
  and equals μ below the threshold, so the default path is the exact eq. (18)
  problem; ``friction_safety=None`` keeps the strict pyramid at μ always;
* optional extra rows ``G x ≤ h`` (dense, at most ``n_extra_max`` rows;
  intended for the stability-cone constraint eq. (24), built by
  :func:`hexatip_gym.method.stability_cone.cone_rows`).

Numerics
--------
Forces are solved in units of the robot weight ``m g`` (``x/(m g)``, wrench
``(F, T)/(m g)``, lever arms in metres), so the data are O(1) and the scaled
objective is exactly ``(eq. 17)/(m g)²``: the minimiser is unchanged.  The
dense problem over the stance feet is built by compiled kernels
(hexatip_gym.kernel.stance: ``qp_build``, ``put_rows``, ``qp_post``) in one
preallocated workspace per k (``_KData``); stance sets are validated once and
cached by ``tuple(feet)``.  The stance controller builds and solves on the same
workspace without this class's Python layer (control/stance.py), with the same
kernels, so both give the same bits.  eq. (17) is ill-conditioned by design: the internal-force
directions (null space of A, dimension 3k − 6) are held only by κW, so
λ_max/λ_min(U) ~ 1e5.

Backends (:class:`QPBackend`, ``solve(H, f, A, l, u)`` on the dense scaled data):

* ``"daqp"`` (default): DAQP's dual active-set method -- exact on this
  problem, stateless, and the faster one (benchmarks/bench_qp.py);
* ``"osqp"``: OSQP's ADMM, a thin adapter (a fresh workspace per call, warm
  started from the previous solution).  ADMM converges slowly on this
  conditioning: at eps = 1e-9 the solved problems match the exact optimum to
  < 2e-4 relative (violation < 0.01 N), but about 1 in 1 000 hard random
  problems reaches the iteration limit and comes back as the flagged fallback
  (tests/test_force_qp.py); it is also 10–20× slower than DAQP.

Copies: ``copy.deepcopy`` and pickle of a :class:`ForceQP` rebuild the buffers
(they hold numpy views, which a copy would turn into stale arrays) and keep the
backend state (OSQP: the warm-start iterate), so a copy's next solves are
bit-identical to the original's.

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
from typing import Protocol

import daqp
import numpy as np

from hexatip_gym._np import ALL, EINSUM, MIN
from hexatip_gym.kernel import stance as _kernel
from hexatip_gym.params import G as _GRAVITY
from hexatip_gym.params import ControlParams as _ControlParams

_SAFETY = float(_ControlParams.qp_mu_scale)     # the shipped YAML's control.qp_mu_scale

__all__ = ["QPWeights", "QPResult", "ForceQP", "QPBackend", "DaqpBackend", "OsqpBackend",
           "OSQP_SETTINGS", "DAQP_SETTINGS", "RELAX_MARGIN", "tangent_basis"]

N_LEGS = 6
ROWS_PER_FOOT = 5           # n·f, ±t1·f − c n·f, ±t2·f − c n·f
_INV_SQRT2 = 1.0 / math.sqrt(2.0)

#: Slack of the widened pyramid over the demand's own friction ratio (assumed: room for the body
#: moment, which the parallel-force distribution at exactly ρ cannot always carry).
RELAX_MARGIN = 0.02

#: DAQP settings (exact dense active-set; tolerances in scaled units).
DAQP_SETTINGS = dict(primal_tol=1e-9, iter_limit=1000)

#: OSQP settings for the scaled (O(1)) problem.  The ADMM iterate itself is the answer (no
#: polishing: OSQP's polish needs LICQ, which fails when a foot sits at the pyramid apex, and it
#: prints "Polishing not needed" on problems without active rows even with verbose=False,
#: osqp/osqp#785), so eps must be tight: 1e-9 (in units of m g, 5e-5 N for 5 t) gives < 2e-4
#: relative error against the exact solve, 1e-8 gave up to 1e-3.  sigma = 1e-4 (default 1e-6)
#: halves the problems that stall at max_iter.
OSQP_SETTINGS = dict(eps_abs=1e-9, eps_rel=1e-9, sigma=1e-4, polishing=False, max_iter=10000,
                     verbose=False)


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
    solver_status: solver status string (diagnostics; for the fallback the reason).
    mu_used:      friction coefficient of the pyramid this solve used (μ, or widened; module doc).
    """

    forces: np.ndarray
    status: str
    solve_time_s: float
    violation_N: float
    objective: float = float("nan")
    iterations: int = 0
    solver_status: str = ""
    mu_used: float = float("nan")


# ---------------------------------------------------------------------------------------- geometry
def _frames(ns, d):
    """(k, 6) array of (t1, t2) per unit normal in ``ns`` (float triples); see tangent_basis. The
    arithmetic is the kernel's (hexatip_gym.kernel.stance.frames), which also builds the QP's rows."""
    a = np.array(ns, dtype=float).reshape(-1, 3)
    out = np.empty((a.shape[0], 6))
    dx, dy, dz = (0.0, 0.0, 0.0) if d is None else d
    _kernel.frames(a, float(dx), float(dy), float(dz), d is not None, out)
    return out


def tangent_basis(n: np.ndarray, direction: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent basis (t1, t2), each (k, 3), for unit normals ``n`` (k, 3) -- the basis of
    the friction-pyramid rows.

    Default: t1 is body x projected on the ground plane (body y if |n_x| > 0.9).  With ``direction``
    (3,), the basis is turned so that the projected direction lies on the bisector of t1 and t2 —
    i.e. along an *edge* of the inscribed pyramid, where the pyramid touches the true cone — so a
    tangential force in that direction may use the full μ instead of μ/√2 (the pyramid stays inside
    the cone everywhere); if it is (nearly) normal to some foot's ground, the default is used.
    t2 = n × t1, so (t1, t2, n) is right-handed.
    """
    ns = np.asarray(n, dtype=float).reshape(-1, 3).tolist()
    d = None if direction is None else np.asarray(direction, dtype=float).reshape(3).tolist()
    t = _frames(ns, d)
    return t[:, :3], t[:, 3:]


def _unit(nx, ny, nz):
    """Normalised (nx, ny, nz), or None if it is not a usable normal (zero, NaN or inf)."""
    nn = nx * nx + ny * ny + nz * nz
    if not nn > 1e-18:                                  # also NaN
        return None
    if nn != 1.0:                                       # (already unit: nothing to do)
        s = math.sqrt(nn) if nn < math.inf else math.hypot(nx, ny, nz)
        if not s < math.inf:
            return None
        return nx / s, ny / s, nz / s
    return nx, ny, nz


def _row_norms(G):
    """Row norms of G, 1 for (near-)zero rows (left unscaled): rows G/‖g‖ have residuals in N."""
    nrm = np.sqrt(EINSUM("ij,ij->i", G, G))
    if not MIN(nrm) > 1e-12:
        nrm = np.where(nrm > 1e-12, nrm, 1.0)
    return nrm


# ---------------------------------------------------------------------------------------- backends
class QPBackend(Protocol):
    """A dense QP solver: ``min ½xᵀHx + fᵀx  s.t.  l ≤ A x ≤ u`` (l may hold −inf).

    ``solve`` returns (x, status, iterations): x is None unless the solver reports an optimum
    ("solved") or an inaccurate one (any other status string; ForceQP accepts it only if it is
    feasible to 1 N).  A backend must survive ``copy.deepcopy`` and pickle with its state intact.
    """

    name: str

    def solve(self, H: np.ndarray, f: np.ndarray, A: np.ndarray, l: np.ndarray,
              u: np.ndarray) -> tuple[np.ndarray | None, str, int]: ...


class DaqpBackend:
    """Exact dense dual active-set solve (DAQP); stateless, so copies are trivially exact."""

    name = "daqp"

    def __init__(self, settings: dict = DAQP_SETTINGS):
        self.settings = dict(settings)
        self._sense = np.zeros(0, dtype=np.intc)        # constraint types: all 0 (two-sided bounds)

    def solve(self, H, f, A, l, u):
        sense = self._sense
        if sense.size < u.size:
            sense = self._sense = np.zeros(u.size, dtype=np.intc)
        x, _fval, flag, info = daqp.solve(H, f, A, u, l, sense[:u.size], **self.settings)
        if flag == 1 and bool(ALL(np.isfinite(x))):
            return x, "solved", int(info["iterations"])
        return None, f"daqp exitflag {flag}", int(info["iterations"])


class OsqpBackend:
    """Thin OSQP adapter: a fresh workspace per call, warm-started from the last solution.

    The only state is that (x, y) pair (plain arrays), so a deep copy or pickle continues exactly
    as the original would; OSQP's own workspace (a native handle, with its adapted ρ and the
    scaling of the data it was set up with) is never kept between calls.  scipy.sparse and osqp
    are imported here, on first use, not with the package (≈ 0.1 s of import time).
    """

    name = "osqp"

    def __init__(self, settings: dict = OSQP_SETTINGS):
        self.settings = dict(settings)
        self._warm = None                               # (x, y) of the last solved problem

    def solve(self, H, f, A, l, u):
        import osqp
        import scipy.sparse as sp

        solver = osqp.OSQP()
        solver.setup(sp.csc_matrix(np.triu(H)), f, sp.csc_matrix(A), l, u, **self.settings)
        warm = self._warm
        if warm is not None and warm[0].size == f.size and warm[1].size == u.size:
            solver.warm_start(x=warm[0], y=warm[1])
        res = solver.solve(raise_error=False)
        info = res.info
        x = res.x
        ok = info.status_val in (1, 2) and x is not None and bool(np.isfinite(x).all())
        self._warm = (x.copy(), res.y.copy()) if ok else None
        status = "solved" if info.status_val == 1 else info.status
        return (x if ok else None), status, int(info.iter)


_BACKENDS = {"daqp": DaqpBackend, "osqp": OsqpBackend}


# ---------------------------------------------------------------------------------------- buffers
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
    """Preallocated buffers of the dense scaled problem with k stance feet, views of one flat
    workspace ``ws`` (the layout of hexatip_gym.kernel.stance.layout, which the kernels fill).

    ``A`` is eq. (17)'s A with the weights folded in, stacked on the regulariser::

        A″ = [√(2S) ∘ A ; √(2κW)]   (6 + 3k rows),   so   H = A″ᵀA″ = 2AᵀSA + 2κW   (eq. 18)

    and, with ``nsb = −√(2S) ∘ b/(m g)`` padded with zeros, ``f = A″ᵀ nsb = −2AᵀSb/(m g)`` and the
    scaled objective is ``½‖A″x + nsb‖²``.  Only A″'s lever-arm entries (rows 3..5) change per problem.

    ``B = [−n_1 … −n_k rows; Acon]`` with ``Acon`` the foot rows (block diagonal, 5 per foot) and
    up to ``n_extra_max`` extra rows, ``bb = [−fz_min …; bu]``: every row of ``B x − bb`` is a
    constraint in "≤ 0" form (the normal rows are the only ones with a finite lower bound), so one
    product gives the violation.  ``bl``/``bu`` are the bounds of ``Acon`` (foot part constant).
    These are views of ``ws``, so a copy of a ``_KData`` is not one: ForceQP rebuilds them on copy.
    """

    __slots__ = ("k", "n", "nf", "ne", "ws", "A", "H", "f", "nsb", "B", "bb", "Acon", "bl", "bu", "z3k",
                 "views", "owner")

    def __init__(self, qp: "ForceQP", k: int):
        n, nf, ne = 3 * k, ROWS_PER_FOOT * k, qp.n_extra_max
        self.k, self.n, self.nf, self.ne = k, n, nf, ne
        o_h, o_f, o_nsb, o_b, o_bb, o_bl, size = _kernel.layout.py_func(k, ne)
        ws = self.ws = np.zeros(size)
        A = self.A = ws[:o_h].reshape(6 + n, n)
        s2 = np.sqrt(2.0 * qp._S)
        for j in range(n):
            A[j % 3, j] = s2[j % 3]                              # [E E … E], weighted
        A[6:, :] = np.diag(np.sqrt(2.0 * qp._kappa * qp._W18[:n]))
        self.H = ws[o_h:o_f].reshape(n, n)
        self.f = ws[o_f:o_nsb]
        self.nsb = ws[o_nsb:o_b]
        self.B = ws[o_b:o_bb].reshape(k + nf + ne, n)
        self.Acon = self.B[k:]                    # view: contiguous rows
        self.bb = ws[o_bb:o_bl]
        self.bb[:] = np.inf
        self.bb[:k] = -qp.fz_min_frac
        self.bu = self.bb[k:]
        self.bu[:nf] = np.tile(qp._hi_foot, k)
        self.bl = ws[o_bl:size]
        self.bl[:] = -np.inf
        self.bl[:nf] = np.tile(qp._lo_foot, k)
        self.z3k = np.zeros(n)
        self.views = {}                           # m -> views of the problem with m extra rows
        self.owner = None                         # ForceQP._memo of the problem built here, if any

    def view(self, m: int) -> tuple:
        """(Acon, bl, bu, B, bb) restricted to the foot rows and m extra rows."""
        v = self.views.get(m)
        if v is None:
            nc = self.nf + m
            v = self.views[m] = (self.Acon[:nc], self.bl[:nc], self.bu[:nc],
                                 self.B[:self.k + nc], self.bb[:self.k + nc])
        return v


# ---------------------------------------------------------------------------------------- the QP
class ForceQP:
    """Foot-force distribution QP (eqs. 17-18) for up to 6 stance feet.

    Parameters
    ----------
    total_mass:   robot mass m, kg (sets the force unit m g of the scaled problem).
    mu:           design friction coefficient μ of the pyramid (the inscribed pyramid uses μ/√2).
    friction_safety: μ / (the true friction coefficient), e.g. the controller's ``qp_mu_scale``
                  (default: the shipped YAML's, 0.8): the pyramid may widen up to μ / friction_safety
                  when the demand needs it (module doc); None = strict pyramid at μ.
    fz_min_frac:  lower bound on each stance foot's normal force, fraction of m g (≥ 0).
    fz_max_frac:  upper bound on each stance foot's normal force, fraction of m g.
    weights:      :class:`QPWeights` of eq. (17) (SI units).
    solver:       "daqp" (default, exact) or "osqp" (ADMM, see the module docstring).
    n_extra_max:  capacity of the optional ``G x ≤ h`` block (rows).
    g:            gravity, m/s².
    """

    def __init__(self, total_mass: float, mu: float = 0.8, fz_min_frac: float = 0.0,
                 fz_max_frac: float = 1.0, weights: QPWeights = QPWeights(),
                 solver: str = "daqp", n_extra_max: int = 24, g: float = _GRAVITY,
                 friction_safety: float | None = _SAFETY):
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
        if solver not in _BACKENDS:
            raise ValueError(f"solver must be 'osqp' or 'daqp', got {solver!r}")
        if isinstance(n_extra_max, bool) or not isinstance(n_extra_max, (int, np.integer)) or n_extra_max < 0:
            raise ValueError(f"n_extra_max must be a non-negative int, got {n_extra_max!r}")
        if friction_safety is not None:
            friction_safety = _finite_positive("friction_safety", friction_safety)
            if friction_safety > 1.0:
                raise ValueError(f"friction_safety must be in (0, 1], got {friction_safety}")
        self.friction_safety = friction_safety
        self.weights = weights
        self.solver = solver
        self.backend: QPBackend = _BACKENDS[solver]()
        self.n_extra_max = int(n_extra_max)
        self.mg = self.total_mass * self.g
        self._S = S
        self._kappa = float(weights.kappa)
        self._W18 = np.tile(W, N_LEGS)
        # the kernel's constants of A″ and nsb (_KData): √(2 S_T) with the signs of [r]× for the six
        # lever-arm entries of rows 3..5 ([[0, −r_z, r_y], [r_z, 0, −r_x], [−r_y, r_x, 0]]), −√(2S)/(m g)
        s2 = np.sqrt(2.0 * S)
        self._qc = np.concatenate([[-s2[3], s2[3], s2[4], -s2[4], -s2[5], s2[5]], -s2 / self.mg])
        # foot-row bounds in units of m g: fz_min ≤ n·f ≤ fz_max, four pyramid rows ≤ 0
        self._lo_foot = np.array([self.fz_min_frac, -np.inf, -np.inf, -np.inf, -np.inf])
        self._hi_foot = np.array([self.fz_max_frac, 0.0, 0.0, 0.0, 0.0])
        self._feet_cache: dict = {}    # validated stance sets: tuple(feet) -> (k, feet, _KData)
        self._kdata: dict = {}         # k -> _KData (buffers and index patterns)
        # the last problem solved WITH extra rows: (stance, input bytes, normals, μ, orientation); a
        # following solve of the same inputs without rows (the stability cone dropped, §4.3) reuses its
        # build (the rows of the feet, H and f are those of the same inputs): see solve()
        self._memo: tuple | None = None

    # The buffers hold numpy views of each other, which copy/pickle would turn into independent
    # (stale) arrays; they carry no state between calls, so a copy starts with none and rebuilds.
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_feet_cache"] = {}
        state["_kdata"] = {}
        state["_memo"] = None
        return state

    def _stance(self, feet) -> tuple:
        """(k, feet, _KData) of a stance set, validated once and cached by ``tuple(feet)``."""
        fa = feet if type(feet) is np.ndarray else np.asarray(feet)
        if fa.ndim == 1 and fa.dtype.kind in "iu":
            fe = self._feet_cache.get(tuple(fa.tolist()))
            if fe is not None:
                return fe
        if fa.ndim != 1 or (fa.size and not np.issubdtype(fa.dtype, np.integer)):
            raise ValueError(f"feet must be a 1-D integer array of leg indices 0..5, got {feet!r}")
        key = tuple(fa.astype(np.intp).tolist())
        k = len(key)
        if k > N_LEGS:
            raise ValueError(f"at most {N_LEGS} stance feet, got {k}")
        if k and (min(key) < 0 or max(key) >= N_LEGS):
            raise ValueError(f"leg indices must be in 0..5, got {fa}")
        if len(set(key)) != k:
            raise ValueError(f"duplicate leg indices in feet {fa}")
        kd = self._kdata.get(k)
        if kd is None:
            kd = self._kdata[k] = _KData(self, k)
        fe = self._feet_cache[key] = (k, np.array(key, dtype=np.intp), kd)
        return fe

    def _extra_rows(self, k, G, h):
        """Validated (G, h) as float arrays, or (None, None) without rows."""
        if G is None and h is None:
            return None, None
        if G is None or h is None:
            raise ValueError("G and h must be given together")
        G = np.asarray(G, dtype=float)
        h = np.asarray(h, dtype=float)
        if G.ndim != 2 or G.shape[1] != 3 * k or h.shape != (G.shape[0],):
            raise ValueError(f"G must be (m, {3 * k}) and h (m,), got {G.shape}, {h.shape}")
        if G.shape[0] > self.n_extra_max:
            raise ValueError(f"{G.shape[0]} extra rows exceed n_extra_max={self.n_extra_max}")
        return (None, None) if G.shape[0] == 0 else (np.ascontiguousarray(G), np.ascontiguousarray(h))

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
        fe = self._stance(feet)
        k, kd = fe[0], fe[2]
        r = np.ascontiguousarray(r, dtype=float)       # (the kernels take contiguous float64)
        b = np.ascontiguousarray(b, dtype=float)
        normal = np.asarray(normal, dtype=float)
        if r.shape != (k, 3):
            raise ValueError(f"r must have shape ({k}, 3), got {r.shape}")
        if b.shape != (6,):
            raise ValueError(f"b must have shape (6,), got {b.shape}")
        if normal.shape != (3,) and normal.shape != (k, 3):
            raise ValueError(f"normal must have shape (3,) or ({k}, 3), got {normal.shape}")
        G, h = self._extra_rows(k, G, h)
        d = None
        if tangent is not None:
            tangent = np.asarray(tangent, dtype=float)
            if tangent.shape != (3,):
                raise ValueError(f"tangent must have shape (3,), got {tangent.shape}")
            d = tangent.tolist()
            if not (math.isfinite(d[0]) and math.isfinite(d[1]) and math.isfinite(d[2])):
                d = None                               # documented: ignored, default orientation
        mu = self.mu if mu is None else float(mu)
        key = None
        memo = self._memo
        if G is not None or (memo is not None and memo[0] is fe):
            # the inputs exactly (bytes: -0.0 is not 0.0); every step below is a function of them
            key = (r.tobytes(), b.tobytes(), normal.tobytes(), None if tangent is None else tangent.tobytes(), mu)
            if G is None:
                if key == memo[1] and kd.owner is memo:
                    # the same problem as the last one with rows, without them: what the steps below
                    # would compute (the same normals, μ, orientation and kd build, the rows left out)
                    return self._core(t0, fe, r, b, memo[2], memo[3], memo[4], None, None, built=True)
                self._memo = None
        if k == 0:
            bb = np.where(np.isfinite(b), b, 0.0)
            return QPResult(np.zeros((0, 3)), "fallback", time.perf_counter() - t0, 0.0,
                            float(bb @ (self._S * bb)), 0, "no stance feet")
        ns = [_unit(*v) for v in normal.reshape(-1, 3).tolist()]
        bx = b.tolist()
        # 0·v sums to 0 iff every entry of v is finite (inf·0 = NaN), without overflow
        finite = (r.reshape(-1) @ kd.z3k == 0.0 and None not in ns and 0.0 < mu < math.inf
                  and (math.isfinite(bx[0] + bx[1] + bx[2] + bx[3] + bx[4] + bx[5])
                       or all(map(math.isfinite, bx)))
                  and (G is None or bool(ALL(np.isfinite(G), None) and ALL(np.isfinite(h)))))
        if not finite:
            return self._fallback(t0, fe, r, b, ns, mu, d, G, h, "non-finite input", built=False)
        if self.friction_safety is not None:
            mu, d = self._widened(b, ns, mu, d)
        res = self._core(t0, fe, r, b, ns, mu, d, G, h)
        if G is not None:                              # kd now holds this problem's build (rows included)
            self._memo = kd.owner = (fe, key, ns, mu, d)
        return res

    def _widened(self, b, ns, mu, d):
        """(pyramid μ, orientation) for the demanded force b[:3]: μ, or widened toward the true μ
        when the demand's own friction ratio needs it (module doc; the kernel's arithmetic)."""
        dx, dy, dz = (0.0, 0.0, 0.0) if d is None else d
        mu, has_d, dx, dy, dz = _kernel.widened(np.array(ns), b, mu, self.friction_safety, dx, dy, dz,
                                                d is not None)
        return mu, ([dx, dy, dz] if has_d else None)

    def _build(self, kd: _KData, r, b, ns, mu, d, G, h) -> int:
        """Fill kd with the scaled problem (eq. 18, rows of the feet and m extra rows; the kernel
        hexatip_gym.kernel.stance.qp_build); returns m."""
        kd.owner = None
        dx, dy, dz = (0.0, 0.0, 0.0) if d is None else d
        _kernel.qp_build(kd.ws, kd.k, kd.ne, r, b, np.array(ns), mu, dx, dy, dz, d is not None, self._qc)
        if G is None:
            return 0
        _kernel.put_rows(kd.ws, kd.k, kd.ne, G, h, G.shape[0], self.mg)
        return G.shape[0]

    def _core(self, t0, fe, r, b, ns, mu, d, G, h, built: bool = False) -> QPResult:
        """Build the dense scaled problem in the buffers of k, solve, check feasibility.
        ``built``: kd already holds the problem (without extra rows: G is None)."""
        k, _, kd = fe
        m = 0 if built else self._build(kd, r, b, ns, mu, d, G, h)
        Acon, bl, bu, B, bb = kd.view(m)
        x_s, sstat, iters = self.backend.solve(kd.H, kd.f, Acon, bl, bu)
        return self._result(t0, fe, r, b, ns, mu, d, G, h, m, x_s, sstat, iters)

    def _result(self, t0, fe, r, b, ns, mu, d, G, h, m, x_s, sstat, iters) -> QPResult:
        """The QPResult of the solver's answer x_s on kd's problem with m extra rows (or the flagged
        fallback): forces, violation and objective from the kernel (qp_post)."""
        k, _, kd = fe
        if x_s is not None:
            forces = np.empty((k, 3))
            ok, viol, obj = _kernel.qp_post(kd.ws, k, kd.ne, m, x_s, self.mg, forces)
            # "solved inaccurate" is accepted only if feasible to 1 N
            if ok and (sstat == "solved" or viol <= 1.0):
                return QPResult(forces, "solved", time.perf_counter() - t0, viol, obj, iters, sstat, mu)
        return self._fallback(t0, fe, r, b, ns, mu, d, G, h, sstat, built=True)

    def _fallback(self, t0, fe, r, b, ns, mu, d, G, h, why, built) -> QPResult:
        """Regularised LS of eq. (17) without constraints, then per-foot clipping (see module doc).

        ``built``: kd already holds this problem (the solver failed on it); else the inputs may be
        non-finite and are cleaned first.
        """
        k, _, kd = fe
        mg = self.mg
        bb = np.where(np.isfinite(b), b, 0.0)          # non-finite wrench entries -> 0
        if G is not None and not (np.isfinite(G).all() and np.isfinite(h).all()):
            G = h = None                                # unusable extra rows: not measured
        geometry = built or (None not in ns and bool(np.isfinite(r).all()))
        if geometry:
            if not 0.0 < mu < math.inf:
                mu = self.mu
            m = self._build(kd, r, bb, ns, mu, d, G, h) if not built else (0 if G is None else G.shape[0])
            x = np.linalg.solve(kd.H, -kd.f).reshape(k, 3)   # H x = −f: min of eq. (17), no constraints
            # per foot: normal component into [0, fz_max], tangential into the pyramid (_frames basis)
            n = np.broadcast_to(np.array(ns), (k, 3))
            t = np.broadcast_to(np.array(_frames(ns, d)), (k, 6))
            t1, t2 = t[:, :3], t[:, 3:]
            fn = np.clip(np.sum(x * n, axis=1), 0.0, self.fz_max_frac)
            lim = mu * _INV_SQRT2 * fn
            a1 = np.clip(np.sum(x * t1, axis=1), -lim, lim)
            a2 = np.clip(np.sum(x * t2, axis=1), -lim, lim)
            x = fn[:, None] * n + a1[:, None] * t1 + a2[:, None] * t2
            _, _, _, B, bbs = kd.view(m)
            viol = max(0.0, float((B @ x.ravel() - bbs).max())) * mg
            forces = x * mg
        else:
            # unusable geometry: zero forces; their violation is fz_min (and −h of the extra rows)
            forces = np.zeros((k, 3))
            viol = self.fz_min_frac * mg
            if G is not None:
                viol = max(viol, float(np.max(-h / _row_norms(G))))
        obj = self.objective17(np.nan_to_num(r), bb, forces)
        return QPResult(forces, "fallback", time.perf_counter() - t0, viol, obj, 0, str(why), mu)
