"""Platform motion beyond the slow ramp: sinusoidal roll/pitch, jolts and band-limited random tilt.

Every component is a rotation about a *horizontal* axis through A_s, so the composite is written as a
horizontal rotation vector (ERRATA-free: no yaw, no heave)::

    φ(t) = a_ramp(t) u_ramp + a_sine(t) u_sine + a_jolt(t) u_jolt + (r_x(t), r_y(t), 0)      (rad)

with ``u = (cos az, sin az, 0)`` and ``R(t) = exp([φ(t)]×)`` — a tilt by ``|φ|`` about the horizontal
axis ``φ/|φ|``, which is what the Stewart platform can do about any azimuth.  The world angular velocity
is ``ω = J_l(φ) φ̇`` (left Jacobian of SO(3)), ``J_l = I + (1−cos θ)/θ² [φ]× + (θ−sin θ)/θ³ [φ]×²`` with
``θ = |φ|``; then ``Ṙ Rᵀ = [ω]×`` exactly (tests check it against finite differences of R).

Components (all ASSUMED shapes; the paper only ramps the plate, §5.2):

* ramp: the existing :class:`~hexatip_gym.sim.stewart.TiltProfile` (angle and rate in closed form);
* sine: ``A e(t) sin(2π t/P + φ0)`` about azimuth ``az_s``, sea-state-like periods 4–15 s; the envelope
  ``e`` rises as a raised cosine over ``fade_s`` from t = 0 so the plate starts level and at rest (the
  robot settles on a level plate in reset());
* jolt: a step in tilt rate ``w_j`` for ``D`` seconds from ``t_j`` about azimuth ``az_j`` (the angle
  then stays offset by ``w_j D``): the rate is discontinuous on purpose — a knock on the platform;
* random: each horizontal component a sum of ``n`` sinusoids with frequencies evenly spaced in the
  band [f_lo, f_hi] plus a seeded jitter and seeded random phases, scaled so that the total tilt RMS
  (over both components) is the given RMS; same fade-in envelope.

Heave (vertical translation) is NOT modelled: the plate sits on a prescribed ball joint (rotation only).

Performance: ``pose(t)`` is scalar ``math`` (a few sin/cos per component) plus two small ``np.array``
constructions, a few µs per call (measured in ``docs/detection/README.md``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hexatip_gym.sim.stewart import StewartGeometry, TiltProfile, _raise_for, _tilt_rotation_batch, actuator_lengths

_DEG = math.pi / 180.0
_TWO_PI = 2.0 * math.pi


def _envelope(t: float, fade: float) -> tuple[float, float]:
    """Raised-cosine fade-in (value, derivative): 0 at t ≤ 0, 1 from t ≥ fade."""
    if t <= 0.0:
        return 0.0, 0.0
    if fade <= 0.0 or t >= fade:
        return 1.0, 0.0
    x = math.pi * t / fade
    return 0.5 * (1.0 - math.cos(x)), 0.5 * math.pi / fade * math.sin(x)


@dataclass(frozen=True)
class MotionProfile:
    """Ramp (a :class:`TiltProfile`) plus optional sine, jolt and band-limited random tilt.

    Same interface as :class:`TiltProfile`: ``pose(t) -> (R, ω)``, ``end_time()``, ``validate(geom)``
    and ``angle_deg(t)`` (here the total tilt |φ| in degrees).  Angles in degrees, times in seconds.
    """

    ramp: TiltProfile
    sine: tuple[float, float, float, float] = (0.0, 8.0, 0.0, 0.0)     # amplitude deg, period s, azimuth deg, phase deg
    jolt: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)     # start s, rate deg/s, duration s, azimuth deg
    random: tuple[float, float, float, int] = (0.0, 0.05, 0.3, 0)      # RMS deg, band lo Hz, band hi Hz, seed
    random_components: int = 8
    fade_s: float = 2.0
    end_s: float = 0.0          # the motion's "end" for the episode length (≥ the ramp's end)
    horizon_s: float | None = None   # validate() checks [0, horizon_s] (default end_time() + 5 s)

    _c: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        amp, period, s_az, s_ph = (float(x) for x in self.sine)
        j_t, j_w, j_d, j_az = (float(x) for x in self.jolt)
        rms, lo, hi = (float(x) for x in self.random[:3])
        for v in (amp, period, s_az, s_ph, j_t, j_w, j_d, j_az, rms, lo, hi, self.fade_s, self.end_s):
            if not math.isfinite(v):
                raise ValueError(f"MotionProfile: every parameter must be finite, got {self}")
        if period <= 0 or j_d < 0 or j_t < 0 or self.fade_s < 0:
            raise ValueError("MotionProfile: sine period > 0; jolt start, jolt duration, fade_s >= 0")
        if rms < 0 or not 0 < lo <= hi or self.random_components < 1:
            raise ValueError("MotionProfile: random RMS >= 0, 0 < band lo <= hi, random_components >= 1")
        c = {"sa": amp * _DEG, "sw": _TWO_PI / period, "sp": s_ph * _DEG, "sux": math.cos(s_az * _DEG),
             "suy": math.sin(s_az * _DEG), "jw": j_w * _DEG, "jt0": j_t, "jt1": j_t + j_d,
             "jux": math.cos(j_az * _DEG), "juy": math.sin(j_az * _DEG),
             "rux": self.ramp._ux, "ruy": self.ramp._uy, "rnd": ()}
        if rms > 0:
            n = int(self.random_components)
            rng = np.random.default_rng(int(self.random[3]))
            freqs = np.linspace(lo, hi, n) + rng.uniform(-0.5, 0.5, n) * (hi - lo) / max(n, 1)
            phases = rng.uniform(0.0, _TWO_PI, (2, n))
            a = rms * _DEG / math.sqrt(n)     # each sine has RMS a/√2; 2n of them
            c["rnd"] = tuple((a, _TWO_PI * float(f), float(phases[0, k]), float(phases[1, k]))
                             for k, f in enumerate(np.clip(freqs, 0.2 * lo, None)))
        object.__setattr__(self, "_c", c)

    # ------------------------------------------------------------------ rotation vector and its rate
    def rotvec(self, t: float) -> tuple[float, float, float, float]:
        """(φx, φy, φ̇x, φ̇y) at time ``t`` (rad, rad/s); φ_z = 0 always."""
        c = self._c
        ra = self.ramp.angle_deg(t) * _DEG
        rw = self.ramp.rate_deg_s_at(t) * _DEG
        px, py = ra * c["rux"], ra * c["ruy"]
        vx, vy = rw * c["rux"], rw * c["ruy"]
        e, de = _envelope(t, self.fade_s)
        if c["sa"] != 0.0 and e > 0.0:
            arg = c["sw"] * t + c["sp"]
            s, co = math.sin(arg), math.cos(arg)
            a = c["sa"] * e * s
            da = c["sa"] * (de * s + e * c["sw"] * co)
            px += a * c["sux"]
            py += a * c["suy"]
            vx += da * c["sux"]
            vy += da * c["suy"]
        if c["jw"] != 0.0 and t > c["jt0"]:
            a = c["jw"] * (min(t, c["jt1"]) - c["jt0"])
            da = c["jw"] if t < c["jt1"] else 0.0
            px += a * c["jux"]
            py += a * c["juy"]
            vx += da * c["jux"]
            vy += da * c["juy"]
        if c["rnd"] and e > 0.0:
            sx = sy = dsx = dsy = 0.0
            for amp, w, p1, p2 in c["rnd"]:
                a1, a2 = w * t + p1, w * t + p2
                sx += amp * math.sin(a1)
                sy += amp * math.sin(a2)
                dsx += amp * w * math.cos(a1)
                dsy += amp * w * math.cos(a2)
            px += e * sx
            py += e * sy
            vx += de * sx + e * dsx
            vy += de * sy + e * dsy
        return px, py, vx, vy

    def angle_deg(self, t: float) -> float:
        """Total tilt |φ(t)| (deg)."""
        px, py, _, _ = self.rotvec(t)
        return math.hypot(px, py) / _DEG

    def pose(self, t: float):
        """``(R, ω)``: R = exp([φ]×) ({A_s} → world) and the world angular velocity ω = J_l(φ) φ̇."""
        px, py, vx, vy = self.rotvec(t)
        th2 = px * px + py * py
        if th2 < 1e-16:
            return np.eye(3), np.array((vx, vy, 0.0))
        th = math.sqrt(th2)
        ux, uy = px / th, py / th
        C, S = math.cos(th), math.sin(th)
        V = 1.0 - C
        R = np.array(((C + V * ux * ux, V * ux * uy, S * uy),
                      (V * ux * uy, C + V * uy * uy, -S * ux),
                      (-S * uy, S * ux, C)))
        # ω = J_l φ̇ with φ = (px, py, 0): [φ]× φ̇ = (0, 0, px vy − py vx), [φ]×² φ̇ = φ (φ·φ̇) − θ² φ̇
        b1 = V / th2
        b2 = (th - S) / (th2 * th)
        cz = px * vy - py * vx
        dot = px * vx + py * vy
        wx = vx + b2 * (px * dot - th2 * vx)
        wy = vy + b2 * (py * dot - th2 * vy)
        return R, np.array((wx, wy, b1 * cz))

    def end_time(self) -> float:
        """When the scripted motion is over: the ramp's end, the jolt's end, or ``end_s`` (the latest)."""
        t = max(self.ramp.end_time(), self.end_s)
        if self.jolt[1] != 0.0:
            t = max(t, self.jolt[0] + self.jolt[2])
        return t

    # ------------------------------------------------------------------ reachability
    def _angles(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi = np.array([self.rotvec(float(t))[:2] for t in times])
        return np.arctan2(phi[:, 1], phi[:, 0]), np.hypot(phi[:, 0], phi[:, 1])

    def peak_tilt_deg(self, duration_s: float | None = None, dt: float = 0.02) -> float:
        """The largest plate tilt |φ| (degrees) on a ``dt`` grid over ``[0, duration_s]`` (default as
        :meth:`validate`)."""
        if duration_s is None:
            duration_s = self.end_time() + 5.0 if self.horizon_s is None else self.horizon_s
        times = np.arange(0.0, float(duration_s) + 0.5 * dt, dt)
        return math.degrees(float(self._angles(times)[1].max()))

    def validate(self, geom: StewartGeometry, duration_s: float | None = None, dt: float = 0.02) -> None:
        """Raise :class:`~hexatip_gym.sim.stewart.PlatformPoseError` if any pose on a ``dt`` grid over
        ``[0, duration_s]`` (default ``horizon_s``, else ``end_time() + 5 s``) puts an actuator outside its
        stroke."""
        self.ramp.validate(geom)
        if duration_s is None:
            duration_s = self.end_time() + 5.0 if self.horizon_s is None else self.horizon_s
        T = float(duration_s)
        times = np.arange(0.0, T + 0.5 * dt, dt)
        az, ang = self._angles(times)
        L = actuator_lengths(geom, _tilt_rotation_batch(az, ang))
        bad = np.flatnonzero((np.maximum(geom.l_min - 1e-9 - L, L - geom.l_max - 1e-9) > 0).any(axis=1))
        if bad.size:
            k = int(bad[0])
            _raise_for(geom, L[k], 1e-9, context=(f"MotionProfile at t = {times[k]:.2f} s: tilt "
                                                   f"{math.degrees(ang[k]):.2f} deg about azimuth "
                                                   f"{math.degrees(az[k]):.1f} deg"))
