"""6-UPS Stewart platform used to tip the hexapod (paper §5.2).

The paper (Zhang et al. 2024, §5.2) puts the heavy-duty hexapod on the moving
platform of a 6-UPS Stewart mechanism and tilts it to provoke sideline tipping.
From the paper we take only:

* moving-platform radius 3.5 m, fixed-base radius 5.5 m;
* actuator length limits [9, 14] m;
* frames: the moving frame {A_s} has z normal to the platform, the inertial
  frame {B_s} has z vertically up; actuator i joins the hinges a_si (platform)
  and b_si (base), numbered i = 1..6.

Everything else is an ASSUMPTION of this module (ERRATA.md, last bullet: "the
Stewart platform's hinge layout and home height are not in the paper"):

Frames
    The world frame {B_s} has z up.  Its origin is placed at the moving
    platform's centre A_s *at the home pose* (A_s lies on the platform's top
    surface, which is the surface the robot stands on, and is the centre of
    rotation for every tilt).  The base hinge plane is therefore at
    ``z = -home_height``.  (The paper puts B_s at the base centre; we shift it
    up by ``home_height`` so that a pure tilt is a pure rotation about the
    world origin.  Nothing depends on where the base's own slab is.)

    Platform hinges a_si are given in {A_s} on the platform's underside at
    ``z = -platform_hinge_depth`` (0.2 m: brackets under a deck).

Hinge layout (the classic "three pairs" 6-6 layout)
    Base hinges at azimuths ``120°·k ± β_b/2`` (radius 5.5 m), platform hinges
    at ``120°·k + 60° ± β_p/2`` (radius 3.5 m), k = 0, 1, 2.  Numbering, by
    azimuth (with β_b = β_p = β):

    ====  ==================  =====================
     i     b_si azimuth        a_si azimuth
    ====  ==================  =====================
     1     -β/2                -60° + β/2
     2     +β/2                +60° - β/2
     3     120° - β/2           60° + β/2
     4     120° + β/2          180° - β/2
     5     240° - β/2          180° + β/2
     6     240° + β/2          300° - β/2
    ====  ==================  =====================

    i.e. each base hinge is joined to the nearer platform hinge of the
    *neighbouring* platform pair, so the actuators alternate in lean.

Chosen values and how they were found
    ``β_b = β_p = 16°``, ``platform_hinge_depth = 0.2 m``,
    ``home_height = 10.825 m``.  A grid search (scratch script, not shipped)
    maximised the *minimum over azimuth* of :func:`max_tilt_deg` (both tilt
    senses, bisection well below 0.01°), in stages: β_b, β_p over 4°..116°
    in 4° steps with home length 11..12 m; β_b, β_p over 10°..60° in 5°
    steps x home height in 5 cm steps; β_b = β_p over 6°..30° x hinge depth
    {0, 0.1, 0.2, 0.3} m x home height in 2.5 cm steps; finally home height in
    5 mm steps for β in {12, 15, 16, 18, 20}° (0.5° azimuth grid).
    The optimum is a ridge: the min reach depends mostly on the angular gap
    ``60° − (β_b+β_p)/2`` between joined hinges and on home height, and
    saturates at ≈ 49.5°–50° (the best cells, 50.0°, need hinge pairs only 6°–
    10° apart, i.e. nearly the 3-3 layout with coincident hinges, which is
    impractical for real joints).  β = 16° keeps hinges
    ≈ 1.0 m (platform) / 1.5 m (base) apart at a min reach only 0.3° below that
    ceiling.  Home height is set where the directions limited by l_min (e.g.
    azimuth 23.5°, 30°: reach 49.76°, 50.41°) and those limited by l_max
    (e.g. 75.9°, 90°: 49.67°, 51.62°) balance; that puts the actuators at
    **11.300 m** at home, 0.2 m below mid-stroke (11.5 m).

    Resulting reach (tilt about any horizontal axis through A_s, either
    sense; 0.1° azimuth grid): **min 49.67°** (azimuths 75.9° and 104.1°,
    +120°·k), **max 54.44°** (azimuths 5.8° and 54.2°, +120°·k).  The paper's
    scenarios: about +y 51.62° (positive) / 50.41° (negative); about +x
    52.13° either way.  A 45° tilt is reachable in every direction, 50° not
    everywhere, 60° nowhere.  Reach has the layout's symmetry:
    reach(az) = reach(az + 120°) = reach(180° − az).

Not modelled: hinge cone-angle limits, actuator/platform collisions, and
actuator dynamics (the platform is position controlled, as in the paper).

Performance: ``TiltProfile.pose(t)`` is closed-form scalar ``math`` (Rodrigues
for a horizontal axis) plus two small ``np.array`` constructions; measured
with ``timeit`` (best of 5 x 200 000 calls, CPython, numpy, dev container CPU)
at 2.6-3.3 µs per call (``angle_deg`` alone 0.3 µs), within the 10 µs budget
for a 2 ms physics substep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "PlatformPoseError",
    "StewartGeometry",
    "actuator_lengths",
    "check_pose",
    "tilt_rotation",
    "max_tilt_deg",
    "tilt_reach_over_azimuth",
    "TiltProfile",
]


class PlatformPoseError(ValueError):
    """A pose puts one or more actuators outside ``[l_min, l_max]``.

    Attributes
    ----------
    actuator : int
        1-based index (a_si b_si numbering) of the worst violating actuator.
    length : float
        Its length (m).
    l_min, l_max : float
        The limits (m).
    violations : list[tuple[int, float]]
        Every violating (actuator, length) pair of the reported pose.
    """

    def __init__(self, actuator: int, length: float, l_min: float, l_max: float,
                 violations=None, context: str = ""):
        self.actuator = int(actuator)
        self.length = float(length)
        self.l_min = float(l_min)
        self.l_max = float(l_max)
        self.violations = list(violations) if violations else [(self.actuator, self.length)]
        side = "below l_min" if self.length < self.l_min else "above l_max"
        msg = (f"actuator {self.actuator} (a_s{self.actuator} b_s{self.actuator}) "
               f"length {self.length:.4f} m is {side}: limits "
               f"[{self.l_min:g}, {self.l_max:g}] m")
        others = [f"{i} ({L:.4f} m)" for i, L in self.violations if i != self.actuator]
        if others:
            msg += "; also out of range: actuator " + ", ".join(others)
        if context:
            msg = f"{context}: {msg}"
        self.context = context
        super().__init__(msg)

    def __reduce__(self):
        # pickle by the constructor's arguments, so the error crosses process boundaries (worker pools,
        # AsyncVectorEnv, SubprocVecEnv) as itself instead of failing to unpickle there
        return (type(self), (self.actuator, self.length, self.l_min, self.l_max, self.violations, self.context))


def _finite(name: str, value) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class StewartGeometry:
    """Geometry of the 6-UPS platform.  See the module docstring for frames,
    hinge numbering and how the assumed defaults were chosen.

    Parameters
    ----------
    base_radius, platform_radius : float
        Hinge circle radii (m), paper §5.2.
    l_min, l_max : float
        Actuator length limits (m), paper §5.2.
    base_pair_angle_deg : float
        ASSUMED β_b: angular separation of the two base hinges in a pair.
    platform_pair_angle_deg : float
        ASSUMED β_p: angular separation of the two platform hinges in a pair.
    home_height : float
        ASSUMED: height of the platform top surface (A_s, world origin) above
        the base hinge plane at home, i.e. base hinges are at z = -home_height.
    platform_hinge_depth : float
        ASSUMED: depth of the platform hinges below the top surface, in {A_s}.
    """

    base_radius: float = 5.5               # paper §5.2
    platform_radius: float = 3.5           # paper §5.2
    l_min: float = 9.0                     # paper §5.2
    l_max: float = 14.0                    # paper §5.2
    base_pair_angle_deg: float = 16.0      # assumed (grid search, module doc)
    platform_pair_angle_deg: float = 16.0  # assumed (grid search, module doc)
    home_height: float = 10.825            # assumed (grid search, module doc)
    platform_hinge_depth: float = 0.2      # assumed

    _b: np.ndarray = field(init=False, repr=False, compare=False)
    _a: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("base_radius", "platform_radius", "l_min", "l_max",
                     "base_pair_angle_deg", "platform_pair_angle_deg",
                     "home_height", "platform_hinge_depth"):
            _finite(name, getattr(self, name))
        if self.base_radius <= 0 or self.platform_radius <= 0:
            raise ValueError("base_radius and platform_radius must be > 0")
        if not 0 < self.l_min < self.l_max:
            raise ValueError(f"need 0 < l_min < l_max, got [{self.l_min}, {self.l_max}]")
        for name in ("base_pair_angle_deg", "platform_pair_angle_deg"):
            if not 0 < getattr(self, name) < 120:
                raise ValueError(f"{name} must be in (0, 120) degrees")
        if self.platform_hinge_depth < 0:
            raise ValueError("platform_hinge_depth must be >= 0")
        if self.home_height <= self.platform_hinge_depth:
            raise ValueError("home_height must exceed platform_hinge_depth "
                             "(platform hinges above the base hinges)")

        hb = 0.5 * self.base_pair_angle_deg
        hp = 0.5 * self.platform_pair_angle_deg
        az_b, az_a = [], []
        for k in range(3):
            c = 120.0 * k
            az_b += [c - hb, c + hb]
            az_a += [c - 60.0 + hp, c + 60.0 - hp]
        az_b = np.radians(az_b)
        az_a = np.radians(az_a)
        b = np.stack([self.base_radius * np.cos(az_b), self.base_radius * np.sin(az_b),
                      np.full(6, -float(self.home_height))], axis=1)
        a = np.stack([self.platform_radius * np.cos(az_a), self.platform_radius * np.sin(az_a),
                      np.full(6, -float(self.platform_hinge_depth))], axis=1)
        b.setflags(write=False)
        a.setflags(write=False)
        object.__setattr__(self, "_b", b)
        object.__setattr__(self, "_a", a)

        L = self.home_lengths()
        bad = (L < self.l_min) | (L > self.l_max)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError("home pose outside actuator limits: " + str(
                PlatformPoseError(i + 1, L[i], self.l_min, self.l_max)))

    def base_points(self) -> np.ndarray:
        """Base hinges b_s1..b_s6 in the world frame, shape (6, 3) (a copy)."""
        return self._b.copy()

    def platform_points(self) -> np.ndarray:
        """Platform hinges a_s1..a_s6 in the platform frame {A_s}, shape (6, 3) (a copy)."""
        return self._a.copy()

    def home_lengths(self) -> np.ndarray:
        """Actuator lengths at home (R = I, p = 0); all equal by symmetry."""
        return np.linalg.norm(self._a - self._b, axis=1)


def actuator_lengths(geom: StewartGeometry, R, p=None) -> np.ndarray:
    """Inverse kinematics: ``l_i = |p + R a_i − b_i|`` (m).

    ``R`` (3, 3) or a batch (..., 3, 3) maps {A_s} to world; ``p`` is the
    world position of A_s (default 0, the home position), shape (3,) or
    broadcastable (..., 3).  Returns shape (6,) or (..., 6).
    """
    R = np.asarray(R, dtype=float)
    pts = np.einsum("...ij,kj->...ki", R, geom._a)  # (..., 6, 3)
    if p is not None:
        pts = pts + np.asarray(p, dtype=float)[..., None, :]
    return np.linalg.norm(pts - geom._b, axis=-1)


def _raise_for(geom: StewartGeometry, L: np.ndarray, tol: float, context: str = ""):
    """Raise PlatformPoseError for the first pose in batch ``L`` (..., 6) that violates."""
    L2 = L.reshape(-1, 6)
    over = np.maximum(geom.l_min - tol - L2, L2 - geom.l_max - tol)
    bad = over > 0
    rows = np.flatnonzero(bad.any(axis=1))
    if rows.size == 0:
        return rows
    r = rows[0]
    i = int(np.argmax(over[r]))
    viol = [(j + 1, float(L2[r, j])) for j in np.flatnonzero(bad[r])]
    raise PlatformPoseError(i + 1, L2[r, i], geom.l_min, geom.l_max, viol, context)


def check_pose(geom: StewartGeometry, R, p=None, tol: float = 1e-9) -> np.ndarray:
    """Actuator lengths of a pose; raise :class:`PlatformPoseError` if any is
    outside ``[l_min − tol, l_max + tol]``.  The error names the worst actuator
    (1-based), its length and the limits.  Batches are accepted (the first
    violating pose is reported)."""
    L = actuator_lengths(geom, R, p)
    _raise_for(geom, L, tol)
    return L


def tilt_rotation(azimuth_rad: float, angle_rad: float) -> np.ndarray:
    """Rotation by ``angle_rad`` about the horizontal unit axis
    ``u = (cos az, sin az, 0)`` (right-hand rule), via Rodrigues:
    ``R = I + sin θ [u]x + (1 − cos θ) (u uᵀ − I)``.

    E.g. azimuth 90° (axis +y) with a positive angle lowers the +x edge.
    Note ``tilt_rotation(az + π, θ) == tilt_rotation(az, −θ)``.
    """
    c = math.cos(azimuth_rad)
    s = math.sin(azimuth_rad)
    C = math.cos(angle_rad)
    S = math.sin(angle_rad)
    V = 1.0 - C
    return np.array(((C + V * c * c, V * c * s, S * s),
                     (V * c * s, C + V * s * s, -S * c),
                     (-S * s, S * c, C)))


def _tilt_rotation_batch(az, ang) -> np.ndarray:
    """Vectorised :func:`tilt_rotation` (broadcast az, ang) -> (..., 3, 3)."""
    az, ang = np.broadcast_arrays(np.asarray(az, float), np.asarray(ang, float))
    c, s, C, S = np.cos(az), np.sin(az), np.cos(ang), np.sin(ang)
    V = 1.0 - C
    R = np.empty(az.shape + (3, 3))
    R[..., 0, 0] = C + V * c * c
    R[..., 0, 1] = V * c * s
    R[..., 0, 2] = S * s
    R[..., 1, 0] = V * c * s
    R[..., 1, 1] = C + V * s * s
    R[..., 1, 2] = -S * c
    R[..., 2, 0] = -S * s
    R[..., 2, 1] = S * c
    R[..., 2, 2] = C
    return R


_SCAN_STEP_DEG = 0.25
_SCAN_MAX_DEG = 180.0


def _feasible(geom, az, ang_rad):
    L = actuator_lengths(geom, _tilt_rotation_batch(az, ang_rad))
    return np.all((L >= geom.l_min) & (L <= geom.l_max), axis=-1)


def _max_tilt_batch(geom: StewartGeometry, az_rad: np.ndarray, tol_deg: float) -> np.ndarray:
    az = np.atleast_1d(np.asarray(az_rad, dtype=float))
    grid = np.radians(np.arange(0.0, _SCAN_MAX_DEG + 0.5 * _SCAN_STEP_DEG, _SCAN_STEP_DEG))
    ok = _feasible(geom, az[:, None], grid[None, :])         # (n_az, n_grid)
    bad = ~ok
    any_bad = bad.any(axis=1)
    first = np.where(any_bad, bad.argmax(axis=1), len(grid) - 1)
    if np.any(first == 0):
        raise ValueError("home pose infeasible")  # cannot happen for a valid geometry
    lo = grid[first - 1]
    hi = grid[first]
    lo = np.where(any_bad, lo, grid[-1])
    hi = np.where(any_bad, hi, grid[-1])
    tol = math.radians(tol_deg)
    while np.any(hi - lo > tol):
        mid = 0.5 * (lo + hi)
        f = _feasible(geom, az, mid)
        lo = np.where(f, mid, lo)
        hi = np.where(f, hi, mid)
    return np.degrees(lo)


def max_tilt_deg(geom: StewartGeometry, azimuth_rad: float, tol: float = 1e-3) -> float:
    """Largest angle (deg, >= 0) such that every tilt in ``[0, angle]`` about
    the axis ``(cos az, sin az, 0)`` through A_s (positive, right-hand sense)
    keeps all actuators within limits.

    The negative sense about the same axis is ``max_tilt_deg(geom, az + π)``.
    Method: scan in 0.25° steps from 0 to 180°, then bisect the first
    infeasible step to ``tol`` degrees; the returned value is feasible.
    (An infeasible window narrower than 0.25° could be missed; lengths vary
    by < 2 cm per 0.25° here so this does not happen for sane geometry.)
    """
    return float(_max_tilt_batch(geom, azimuth_rad, tol)[0])


def tilt_reach_over_azimuth(geom: StewartGeometry, n: int = 360, tol: float = 1e-3):
    """``(azimuth_deg, max_tilt_deg)`` arrays on an ``n``-point azimuth grid over
    [0°, 360°) (covering both tilt senses)."""
    az_deg = np.arange(n) * (360.0 / n)
    return az_deg, _max_tilt_batch(geom, np.radians(az_deg), tol)


_DEG = math.pi / 180.0


@dataclass(frozen=True)
class TiltProfile:
    """A tilt of the platform about a fixed horizontal axis through A_s.

    ``angle(t)`` (deg) is 0 until ``start_s``, then the angular rate rises
    with a raised-cosine ramp ``w (1 − cos(π τ/T))/2`` over ``T = ramp_s``,
    cruises at ``w``, falls with the mirrored ramp and the angle holds at
    ``peak_deg`` from ``end_time()`` on.  The rate is C¹ (zero slope at every
    junction), hence the angle is C².  Each ramp covers ``w T / 2``.

    Normally ``w = rate_deg_s``; if ``|peak| < rate_deg_s · T`` the two ramps
    would overlap, so the cruise rate is lowered to ``w = |peak| / T`` with no
    cruise (a single smooth bell lasting ``2T``): still monotone, still reaches
    the peak exactly, and acceleration stays at or below the nominal.
    ``ramp_s = 0`` gives a trapezoid-free step in rate (angle only C⁰ in rate).

    Parameters
    ----------
    azimuth_deg : tilt axis direction in the world horizontal plane
        (0 = +x, 90 = +y).
    rate_deg_s : cruise angular rate, > 0.
    peak_deg : signed final angle; sign = sense about the axis (right-hand).
    start_s : delay before motion (>= 0).
    ramp_s : acceleration / deceleration time (>= 0).

    ``rate_deg_s_at`` returns the *signed* rate ``d angle/dt``.
    ``pose(t)`` is the hot-loop call: ≈ 3 µs (see module docstring).
    """

    azimuth_deg: float
    rate_deg_s: float
    peak_deg: float
    start_s: float = 0.0
    ramp_s: float = 0.5

    _ux: float = field(init=False, repr=False, compare=False)
    _uy: float = field(init=False, repr=False, compare=False)
    _sgn: float = field(init=False, repr=False, compare=False)
    _P: float = field(init=False, repr=False, compare=False)     # |peak| deg
    _w: float = field(init=False, repr=False, compare=False)     # cruise rate used, deg/s
    _T: float = field(init=False, repr=False, compare=False)     # ramp time used
    _t1: float = field(init=False, repr=False, compare=False)    # end of accel
    _t2: float = field(init=False, repr=False, compare=False)    # end of cruise
    _t3: float = field(init=False, repr=False, compare=False)    # end of motion

    def __post_init__(self):
        self._check_scalars()
        P = abs(float(self.peak_deg))
        T = float(self.ramp_s)
        rate = float(self.rate_deg_s)
        if P == 0.0:
            w, T, tc = 0.0, 0.0, 0.0
        elif P < rate * T:            # ramps would overlap: lower the cruise rate
            w, tc = P / T, 0.0
        else:
            w, tc = rate, P / rate - T
        az = math.radians(self.azimuth_deg)
        t0 = float(self.start_s)
        sets = dict(_ux=math.cos(az), _uy=math.sin(az),
                    _sgn=-1.0 if self.peak_deg < 0 else 1.0, _P=P, _w=w, _T=T,
                    _t1=t0 + T, _t2=t0 + T + tc, _t3=t0 + 2 * T + tc)
        for k, v in sets.items():
            object.__setattr__(self, k, v)

    def _check_scalars(self):
        for name in ("azimuth_deg", "rate_deg_s", "peak_deg", "start_s", "ramp_s"):
            _finite(name, getattr(self, name))
        if self.rate_deg_s <= 0:
            raise ValueError(f"rate_deg_s must be > 0, got {self.rate_deg_s}")
        if self.ramp_s < 0:
            raise ValueError(f"ramp_s must be >= 0, got {self.ramp_s}")
        if self.start_s < 0:
            raise ValueError(f"start_s must be >= 0, got {self.start_s}")

    # -- scalar profile (hot path: pure math) ------------------------------
    def _mag(self, t: float) -> float:
        if t != t:
            raise ValueError("t is NaN")
        if t <= self.start_s:
            return 0.0
        if t >= self._t3:
            return self._P
        T, w = self._T, self._w
        if t < self._t1:
            tau = t - self.start_s
            return w * (0.5 * tau - T / (2 * math.pi) * math.sin(math.pi * tau / T))
        if t <= self._t2:
            return w * (0.5 * T + (t - self._t1))
        sig = self._t3 - t
        return self._P - w * (0.5 * sig - T / (2 * math.pi) * math.sin(math.pi * sig / T))

    def _rate_mag(self, t: float) -> float:
        if t != t:
            raise ValueError("t is NaN")
        if t <= self.start_s or t >= self._t3:
            return 0.0
        if t < self._t1:
            return 0.5 * self._w * (1.0 - math.cos(math.pi * (t - self.start_s) / self._T))
        if t <= self._t2:
            return self._w
        return 0.5 * self._w * (1.0 - math.cos(math.pi * (self._t3 - t) / self._T))

    def angle_deg(self, t: float) -> float:
        """Signed tilt angle (deg) at time ``t`` (s)."""
        return self._sgn * self._mag(t)

    def rate_deg_s_at(self, t: float) -> float:
        """Signed angular rate d(angle)/dt (deg/s) at time ``t``."""
        return self._sgn * self._rate_mag(t)

    def pose(self, t: float):
        """``(R, omega)``: platform rotation (3, 3) {A_s}->world and its angular
        velocity in the world frame (rad/s, shape (3,)); ``Ṙ Rᵀ = [omega]x``.
        Position of A_s stays at the origin."""
        th = self._sgn * self._mag(t) * _DEG
        wd = self._sgn * self._rate_mag(t) * _DEG
        c, s = self._ux, self._uy
        C = math.cos(th)
        S = math.sin(th)
        V = 1.0 - C
        R = np.array(((C + V * c * c, V * c * s, S * s),
                      (V * c * s, C + V * s * s, -S * c),
                      (-S * s, S * c, C)))
        return R, np.array((wd * c, wd * s, 0.0))

    def end_time(self) -> float:
        """Time (s) at which the peak is reached (``start_s`` if peak is 0)."""
        return self._t3

    def peak_tilt_deg(self, duration_s: float | None = None, dt: float = 0.02) -> float:
        """The largest tilt of the path (degrees): the ramp rises monotonically to ``|peak_deg|`` (the
        arguments, as :meth:`MotionProfile.peak_tilt_deg`'s, change nothing here)."""
        return abs(float(self.peak_deg))

    def validate(self, geom: StewartGeometry) -> None:
        """Raise ValueError for bad scalars, and :class:`PlatformPoseError` if
        any pose on the path 0 -> peak is outside the actuator limits.

        The peak pose is checked exactly, and the path (a monotone rotation
        about a fixed axis) is sampled every ≤ 0.25° as well, because the
        peak being feasible does not by itself imply the whole path is.
        """
        self._check_scalars()
        n = max(2, int(math.ceil(self._P / 0.25)) + 1)
        ang = np.linspace(0.0, self.peak_deg, n)[::-1]   # peak first
        L = actuator_lengths(geom, _tilt_rotation_batch(math.radians(self.azimuth_deg),
                                                        np.radians(ang)))
        over = np.maximum(geom.l_min - 1e-9 - L, L - geom.l_max - 1e-9) > 0
        if over.any():
            rows = np.flatnonzero(over.any(axis=1))
            r = rows[0] if over[0].any() else rows[-1]   # peak, else first bad along path
            _raise_for(geom, L[r], 1e-9,
                       context=(f"TiltProfile azimuth {self.azimuth_deg:g} deg, "
                                f"angle {ang[r]:.3f} deg (peak {self.peak_deg:g} deg)"))
