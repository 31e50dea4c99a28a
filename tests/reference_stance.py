"""The numpy / plain-Python code the stance kernels replaced (numerics version 1, main 5fa2b6a), kept
as the reference of tests/test_kernel_stance.py — not shipped.

``ForceQP`` here is numerics 1's class (its buffers, index patterns and BLAS products), with the
package's unchanged pieces (QPResult, the backends, validation helpers) imported; ``fit_plane``,
``cone_rows`` / ``solve_with_cone`` and ``compute`` (StanceController.compute as a function of a
controller) are numerics 1's code, verbatim up to names.
"""
from __future__ import annotations

import math
import time

import numpy as np

from hexatip_gym._np import ALL, EINSUM, MIN
from hexatip_gym.method.force_qp import (_BACKENDS, _SAFETY, N_LEGS, RELAX_MARGIN, ROWS_PER_FOOT, QPBackend,
                                         QPResult, QPWeights, _finite_positive)
from hexatip_gym.method.ground import _COLLINEAR_RTOL
from hexatip_gym.method.stability_cone import DegenerateConeError, _core as _cone_core, _wrench_matrix
from hexatip_gym.params import G
from hexatip_gym.params import G as _GRAVITY

_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_Z_UP = np.array([0.0, 0.0, 1.0])


# ---------------------------------------------------------------------------------------- force_qp
def _frames(ns, d):
    """(t1x, t1y, t1z, t2x, t2y, t2z) per unit normal in ``ns`` (float triples); see tangent_basis.

    Plain float arithmetic: at k ≤ 6 feet one numpy call costs more than the arithmetic.
    """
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
            # t1 = (ê − n × ê)/√2: ê on the bisector of t1 and t2 = n × t1, i.e. on a pyramid edge
            ax = (ex - (ny * ez - nz * ey)) * _INV_SQRT2
            ay = (ey - (nz * ex - nx * ez)) * _INV_SQRT2
            az = (ez - (nx * ey - ny * ex)) * _INV_SQRT2
            out.append((ax, ay, az, ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax))
        else:
            return out
    out = []
    for nx, ny, nz in ns:
        if abs(nx) > 0.9:                              # body y projected on the ground plane
            ax, ay, az = -(ny * nx), 1.0 - ny * ny, -(ny * nz)
        else:                                          # body x projected on the ground plane
            ax, ay, az = 1.0 - nx * nx, -(nx * ny), -(nx * nz)
        t = math.sqrt(ax * ax + ay * ay + az * az)
        if t == 0.0:
            t = math.nan
        ax, ay, az = ax / t, ay / t, az / t
        out.append((ax, ay, az, ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax))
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
    t = np.array(_frames(ns, d)).reshape(-1, 6)
    return t[:, :3], t[:, 3:]


def _pyramid_rows(ns, d, c):
    """Foot rows [n, t1 − c n, −t1 − c n, t2 − c n, −t2 − c n] and −n per foot, flat (18 per foot)."""
    vals = []
    for (nx, ny, nz), (ax, ay, az, bx, by, bz) in zip(ns, _frames(ns, d)):
        cx, cy, cz = c * nx, c * ny, c * nz
        vals += (nx, ny, nz, ax - cx, ay - cy, az - cz, -ax - cx, -ay - cy, -az - cz,
                 bx - cx, by - cy, bz - cz, -bx - cx, -by - cy, -bz - cz, -nx, -ny, -nz)
    return vals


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


class _KData:
    """Preallocated buffers and index patterns of the dense scaled problem with k stance feet.

    ``A`` is eq. (17)'s A with the weights folded in, stacked on the regulariser::

        A″ = [√(2S) ∘ A ; √(2κW)]   (6 + 3k rows),   so   H = A″ᵀA″ = 2AᵀSA + 2κW   (eq. 18)

    and, with ``nsb = −√(2S) ∘ b/(m g)`` padded with zeros, ``f = A″ᵀ nsb = −2AᵀSb/(m g)`` and the
    scaled objective is ``½‖A″x + nsb‖²``.

    ``B = [−n_1 … −n_k rows; Acon]`` with ``Acon`` the foot rows (block diagonal, 5 per foot) and
    up to ``n_extra_max`` extra rows, ``bb = [−fz_min …; bu]``: every row of ``B x − bb`` is a
    constraint in "≤ 0" form (the normal rows are the only ones with a finite lower bound), so one
    product gives the violation.  ``bl``/``bu`` are the bounds of ``Acon`` (foot part constant).
    Many of these are views of each other, so a copy of a ``_KData`` is not one: ForceQP rebuilds
    them on copy instead.
    """

    __slots__ = ("k", "n", "nf", "A", "AT", "r_src", "r_dst", "r_coef", "H", "f", "nsb", "nsb6",
                 "c6", "B", "bb", "Acon", "foot_dst", "bl", "bu", "z3k", "views", "owner")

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
        self.f = np.zeros(n)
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
        self.bu[:nf] = np.tile(qp._hi_foot, k)
        self.bl = np.full(nf + ne, -np.inf)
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
        return (None, None) if G.shape[0] == 0 else (G, h)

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
        r = np.asarray(r, dtype=float)
        b = np.asarray(b, dtype=float)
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
            mu, d = self._widened(bx, ns, mu, d)
        res = self._core(t0, fe, r, b, ns, mu, d, G, h)
        if G is not None:                              # kd now holds this problem's build (rows included)
            self._memo = kd.owner = (fe, key, ns, mu, d)
        return res

    def _widened(self, bx, ns, mu, d):
        """(pyramid μ, orientation) for the demanded force bx[:3]: μ, or widened toward the true μ
        when the demand's own friction ratio needs it (module doc)."""
        nx = ny = nz = 0.0
        for a, b_, c in ns:
            nx, ny, nz = nx + a, ny + b_, nz + c
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        fx, fy, fz = bx[0], bx[1], bx[2]
        fn = (fx * nx + fy * ny + fz * nz) / nn if nn > 0.0 else 0.0
        if not fn > 0.0:
            return mu, d                               # the ground is not pressed: nothing to widen
        s = fn / nn
        tx, ty, tz = fx - s * nx, fy - s * ny, fz - s * nz
        want = math.sqrt(tx * tx + ty * ty + tz * tz) / fn * (1.0 + RELAX_MARGIN)
        if not want > mu:
            return mu, d
        return min(want, mu / self.friction_safety), (d if d is not None else [fx, fy, fz])

    def _build(self, kd: _KData, r, b, ns, mu, d, G, h) -> int:
        """Fill kd with the scaled problem (eq. 18, rows of the feet and m extra rows); returns m."""
        kd.owner = None
        # constraint rows of the feet (shared normal: 18 values, repeated by put)
        kd.B.put(kd.foot_dst, _pyramid_rows(ns, d, mu * _INV_SQRT2))
        # eq. (18): H = A″ᵀA″, f = A″ᵀ nsb (see _KData)
        A = kd.A
        rt = r.take(kd.r_src)
        rt *= kd.r_coef
        A.put(kd.r_dst, rt)
        np.matmul(kd.AT, A, out=kd.H)
        np.multiply(b, kd.c6, out=kd.nsb6)
        np.matmul(kd.AT, kd.nsb, out=kd.f)
        if G is None:
            return 0
        # rows of G scaled to unit norm, h to units of m g (so row residuals are forces)
        m, nf = G.shape[0], kd.nf
        nrm = _row_norms(G)
        np.divide(G, nrm[:, None], out=kd.Acon[nf:nf + m])
        np.divide(h, nrm * self.mg, out=kd.bu[nf:nf + m])
        return m

    def _core(self, t0, fe, r, b, ns, mu, d, G, h, built: bool = False) -> QPResult:
        """Build the dense scaled problem in the buffers of k, solve, check feasibility.
        ``built``: kd already holds the problem (without extra rows: G is None)."""
        k, _, kd = fe
        mg = self.mg
        m = 0 if built else self._build(kd, r, b, ns, mu, d, G, h)
        Acon, bl, bu, B, bb = kd.view(m)
        x_s, sstat, iters = self.backend.solve(kd.H, kd.f, Acon, bl, bu)
        if x_s is not None:
            w = B @ x_s
            w -= bb
            viol = max(0.0, max(w.tolist())) * mg
            if sstat != "solved" and viol > 1.0:      # "solved inaccurate" is accepted only if feasible to 1 N
                x_s = None
        if x_s is None:
            return self._fallback(t0, fe, r, b, ns, mu, d, G, h, sstat, built=True)
        e = kd.A @ x_s
        e += kd.nsb                                     # √(2S)∘(A x − b_s) and √(2κW)∘x
        return QPResult(x_s.reshape(k, 3) * mg, "solved", time.perf_counter() - t0, viol,
                        0.5 * float(e @ e) * mg * mg, iters, sstat, mu)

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



# ---------------------------------------------------------------------------------------- ground
def _normal_from_gradient(a: float, b: float) -> np.ndarray:
    n = np.array([-a, -b, 1.0])
    return n / math.sqrt(n.dot(n))      # = np.linalg.norm(n) (its own formula), without its wrapper


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane ``z = a x + b y + c`` through ``points`` (k, 3), k ≥ 2.

    Returns ``(normal, point_on_plane)``: ``normal`` is unit with ``normal·z > 0``; the point is the
    centroid's (x, y) lifted onto the plane (for a least-squares fit with intercept the centroid lies
    on the plane, so this is the centroid itself up to rounding).  See the module docstring for the
    two-point / collinear fallback.
    """
    p = points if type(points) is np.ndarray and points.dtype == np.float64 else np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (k, 3), got shape {p.shape}")
    k = p.shape[0]
    if k < 2:
        raise ValueError("fit_plane needs at least 2 points")
    if not ALL(np.isfinite(p), None):
        raise ValueError("points must be finite")
    # p.mean(axis=0) without its Python wrapper (every control tick): numpy's mean is this sum / k
    centroid = np.add.reduce(p, axis=0)
    centroid /= k
    d = p - centroid
    if p.shape[0] >= 3:
        # Fast path (every control tick): the centred 2×2 normal equations in closed form, when the
        # (x, y) cloud is clearly not collinear — the same least-squares solution as the general path.
        sxx, syy, sxy = float(d[:, 0] @ d[:, 0]), float(d[:, 1] @ d[:, 1]), float(d[:, 0] @ d[:, 1])
        det = sxx * syy - sxy * sxy
        if det > 1e-6 * max(sxx * syy, 1e-300):
            sxz, syz = float(d[:, 0] @ d[:, 2]), float(d[:, 1] @ d[:, 2])
            a = (sxz * syy - syz * sxy) / det
            b = (syz * sxx - sxz * sxy) / det
            return _normal_from_gradient(a, b), centroid
    dxy = d[:, :2]
    # Singular values of the centred (x, y) cloud decide whether [x y 1] has full column rank.
    _, sv, vt = np.linalg.svd(dxy, full_matrices=False)
    scale = max(sv[0], 1e-300)
    if sv[0] <= 1e-12 * max(1.0, float(np.abs(p[:, :2]).max())):
        raise ValueError("all points share one (x, y) location: no plane with normal·z > 0 fits them")
    if p.shape[0] >= 3 and sv.shape[0] >= 2 and sv[1] > _COLLINEAR_RTOL * scale:
        # Regular case: centred normal equations of z = a x + b y + c (the intercept is eliminated
        # by centring, which also makes the result independent of the order of the points).
        grad, *_ = np.linalg.lstsq(dxy, d[:, 2], rcond=None)
        a, b = float(grad[0]), float(grad[1])
    else:
        # Degenerate: (x, y) collinear along the unit direction e.  Fit z = m t + c along the line
        # (least squares in the vertical plane holding the points) and take the plane through that
        # line that is level across it: gradient m e, i.e. normal closest to +z.
        e = vt[0]
        t = dxy @ e
        m = float(t @ d[:, 2] / (t @ t))
        a, b = m * float(e[0]), m * float(e[1])
    z0 = centroid[2]  # = a x̄ + b ȳ + c for the centred fit
    return _normal_from_gradient(a, b), np.array([centroid[0], centroid[1], z0])



# ---------------------------------------------------------------------------------------- cone
def cone_rows(points_body, cog, lam, per_edge: bool = True, plane_normal=None,
              form: str = "facet") -> tuple[np.ndarray, np.ndarray]:
    """Rows ``G x ≤ h`` for :meth:`ForceQP.solve` (x = [f_1; …; f_k], ground-on-foot forces, N).

    per_edge=True: 4 rows per support-polygon edge i, N_q·f*_i ≤ 0 with f*_i = −V_i x (eq. 24,
    sign-corrected; rows edge-major in polygon order, facets q = 0..3 within an edge).
    per_edge=False: 4 rows N_q·f_r ≤ 0 on the total resultant f_r = −Σ f_j.
    h = 0; N_q are unit facet normals, so a row's value is the force (N) by which w lies outside
    facet q. Columns follow the order of ``points_body`` (= ForceQP's feet). See the module docstring
    for the conventions and the timing.

    Per edge the row is a row on the contact wrench (F, M) = A x of eq. (17):
    N_q·f*_i = −N_q·(E − ââᵀ)F + (N_q·b̂/‖l‖)(â·M), so G = W A with W (4m, 6) — one matmul, no loop
    over the 3k columns.
    """
    (order, n, Q, Gs, d_min, rho, ch, ugx, ugy, T, alpha, gens, N, A, L, LN, B, pts, g,
     form) = _cone_core(points_body, cog, lam, plane_normal, form, need_alpha=False)
    k = len(pts)
    if not per_edge:
        rows = [[-c for c in nq] * k for nq in N]
        return np.array(rows), np.zeros(4)
    W = []
    for (ax, ay, az), (bx, by, bz), ln in zip(A, B, LN):
        for nx_, ny_, nz_ in N:
            s = nx_ * ax + ny_ * ay + nz_ * az
            c = (nx_ * bx + ny_ * by + nz_ * bz) / ln
            W.append((s * ax - nx_, s * ay - ny_, s * az - nz_, c * ax, c * ay, c * az))
    return np.array(W) @ _wrench_matrix(pts, g), np.zeros(4 * len(A))


def solve_with_cone(qp, feet, r, b, normal, points, cog, lam, tangent=None, per_edge: bool = True,
                    plane_normal=None, form: str = "facet", mu=None, min_load_frac: float = 0.5):
    """ForceQP with the stability-cone rows; if that is not "solved", re-solve WITHOUT them.

    ``points`` (k, 3) are the feet in the same order as ``feet``/``r`` (r = points − cog; not checked).
    Returns (QPResult, cone_status):

    * "active"             — solved with the cone rows (they hold at the solution);
    * "infeasible-dropped" — the QP with the rows did not solve (ForceQP status "fallback": infeasible,
      iteration limit, ...); the result is the QP without them;
    * "collapsed-dropped"  — solved with the rows, but by unloading the feet: the rows are homogeneous
      (h = 0), so x = 0 always satisfies them, and with ``fz_min_frac = 0`` an unsatisfiable cone gives
      a "solved" x ≈ 0 instead of an infeasibility. If the normal load carried, Σ f_j·n̄ (n̄ the mean
      ground normal), is below ``min_load_frac`` × the demanded b_F·n̄ (> 0), the result is the QP
      without the rows. ``min_load_frac = 0`` switches this check off (the literal rule above);
    * "degenerate-dropped" — the cone is undefined for this stance (:class:`DegenerateConeError`: fewer
      than 3 feet, no polygon area, CoG not above the support plane, ...); solved without rows.

    Misuse raises ValueError before anything is solved: λ ≤ 0 / non-finite, a bad ``form``, ``points``
    not (k, 3); so do ForceQP's own checks (e.g. more rows than its ``n_extra_max``: per_edge=True needs
    4 × polygon edges, ≤ 24 for k ≤ 6).
    """
    mlf = float(min_load_frac)
    if not 0.0 <= mlf <= 1.0:
        raise ValueError(f"min_load_frac must be in [0, 1], got {min_load_frac!r}")
    try:
        G, h = cone_rows(points, cog, lam, per_edge=per_edge, plane_normal=plane_normal, form=form)
    except DegenerateConeError:
        return qp.solve(feet, r, b, normal, mu=mu, tangent=tangent), "degenerate-dropped"
    res = qp.solve(feet, r, b, normal, mu=mu, G=G, h=h, tangent=tangent)
    if res.status != "solved":
        return qp.solve(feet, r, b, normal, mu=mu, tangent=tangent), "infeasible-dropped"
    if mlf > 0.0:
        nb = np.asarray(normal, dtype=float)
        if nb.ndim != 1 or not nb.flags.c_contiguous:   # per-foot normals: their mean (a shared one is its own mean)
            nb = nb.reshape(-1, 3)
            # .mean(axis=0) and .sum(axis=0) are add.reduce (÷ count): called directly, without their wrappers
            nb = np.add.reduce(nb, axis=0) / nb.shape[0]
        nn = math.sqrt(float(nb @ nb))
        if nn > 0.0:
            nb = nb / nn
            demand = float(np.asarray(b, dtype=float)[:3] @ nb)
            if demand > 0.0 and float(np.add.reduce(res.forces, axis=0) @ nb) < mlf * demand:
                return qp.solve(feet, r, b, normal, mu=mu, tangent=tangent), "collapsed-dropped"
    return res, "active"



# ---------------------------------------------------------------------------------------- stance



class StanceReference:
    """numerics 1's StanceController.compute on the constants of a (new) StanceController ``ctrl``,
    with its own state (references, cone counters) and numerics 1's ForceQP."""

    def __init__(self, ctrl):
        for name in ("robot", "control", "m", "kp", "kd", "inertia_diag", "_inertia", "force_limit",
                     "cone_active", "cone_lambda", "cone_per_edge", "cone_status", "cone_drops", "qp_failures"):
            setattr(self, name, getattr(ctrl, name))
        self.p_ref = ctrl.p_ref.copy()
        self.p_ref_vel = None if ctrl.p_ref_vel is None else ctrl.p_ref_vel.copy()
        self.qp = ForceQP(**ctrl._qp_args)
        self._pinv_key = None
        self.last_qp = None

    def _posture_pinv(self, idx: np.ndarray) -> np.ndarray:
        key = tuple(idx)
        if key != self._pinv_key:
            a = np.zeros((3 * len(idx), 6))
            for r, i in enumerate(idx):
                a[3 * r:3 * r + 3, :3] = -np.eye(3)
                a[3 * r:3 * r + 3, 3:] = skew(self.p_ref[i])
            self._pinv = np.linalg.pinv(a)
            self._pinv_key = key
        return self._pinv

    def compute(self, rd: Reading, stance: np.ndarray) -> tuple[np.ndarray, dict]:
        """Joint forces (6,3) for the stance legs (zeros for swing legs) and diagnostics."""
        idx = stance.nonzero()[0]
        motor = np.zeros((6, 3))
        if len(idx) < 2:
            return motor, {"qp_status": "no-stance"}
        feet = rd.feet[idx]
        pinv = self._posture_pinv(idx)
        disp = pinv @ (feet - self.p_ref[idx]).ravel()
        jac = rd.jac[idx]
        fvel = EINSUM("nij,nj->ni", jac, rd.qd[idx])
        if self.p_ref_vel is not None:
            fvel -= self.p_ref_vel[idx]
        rate = pinv @ fvel.ravel()
        acc = -self.kp * disp - self.kd * rate           # desired (linear, angular) body acceleration
        # the 3-vector algebra on Python floats (numpy scalars cost ~5× more per operation; same IEEE ops)
        qw, qx, qy, qz = rd.quat.tolist()
        # third row of R (world←body) = body-frame components of world z; g_b = −g · that row
        g_body = np.array([-G * (2 * (qx * qz - qy * qw)), -G * (2 * (qy * qz + qx * qw)),
                           -G * (1 - 2 * (qx * qx + qy * qy))])
        w0, w1, w2 = rd.gyro.tolist()
        i0, i1, i2 = self._inertia
        iw0, iw1, iw2 = i0 * w0, i1 * w1, i2 * w2
        wrench = np.empty(6)
        wrench[:3] = self.m * (acc[:3] - g_body)
        # eq. (16) with ERRATA E6: T = I ω̇ + ω × I ω
        wrench[3:] = self.inertia_diag * acc[3:] + (w1 * iw2 - w2 * iw1, w2 * iw0 - w0 * iw2, w0 * iw1 - w1 * iw0)
        normal = fit_plane(feet)[0] if len(idx) >= 3 else _Z_UP   # §4.2 least-squares ground
        if self.cone_active and len(idx) >= 3:
            res, self.cone_status = solve_with_cone(self.qp, idx, feet - rd.cog, wrench, normal, feet, rd.cog,
                                                    self.cone_lambda, tangent=wrench[:3],
                                                    per_edge=self.cone_per_edge, plane_normal=normal)
            if self.cone_status == "active":
                # the cone only redistributes forces; if it keeps the QP from balancing the body (e.g. a
                # steep plate tilts gravity out of the cone) it would topple the robot: drop it this tick
                err = np.add.reduce(res.forces, axis=0) - wrench[:3]     # (= forces.sum(axis=0) − F)
                ftrack = math.sqrt(err.dot(err)) / self.qp.mg            # (= np.linalg.norm, its own formula)
                if ftrack > self.control.cone_max_force_error:
                    res = self.qp.solve(idx, feet - rd.cog, wrench, normal, tangent=wrench[:3])
                    self.cone_status = "untrackable-dropped"
            if self.cone_status != "active":
                self.cone_drops += 1         # infeasible/degenerate/untrackable: solved without the cone
        else:
            res = self.qp.solve(idx, feet - rd.cog, wrench, normal, tangent=wrench[:3])
        self.last_qp = res
        self.qp_time = res.solve_time_s
        if res.status != "solved":
            self.qp_failures += 1
        motor[idx] = -EINSUM("nji,nj->ni", jac, res.forces)   # τ = −Jᵀ f
        np.minimum(motor, self.force_limit, out=motor)
        np.maximum(motor, -self.force_limit, out=motor)
        return motor, {"qp_status": res.status, "qp_forces": res.forces, "wrench_des": wrench, "posture_disp": disp}


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
