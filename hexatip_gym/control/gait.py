"""Tripod gait of §5.1: phase schedule, stance-foot references and swing trajectories (the per-tick
foot references are compiled: kernel/sense_gait.py).

Paper §5.1: "stand for 3 s after starting the simulation ... The duty factor is set to β = 14/24, the
step length is 500 mm for all gaits, the gait cycle is set as T = 6 s, and the sample time is 0.02 s."
Legs {1, 3, 5} and {2, 4, 6} alternate; with β > 1/2 every half cycle has a six-leg support window of
(β − ½) T (0.5 s with the paper's values, "there are moments when all six legs are in a stance state").

Definitions (all in the body frame; x forward, y left, z up; the walking direction is the unit vector
``e = (cos ψ, sin ψ, 0)``, ψ = ``direction_deg``):

* **step length** S (``step_length_means="stride"``, default): the distance the body advances per gait
  cycle, which is also how far each foot moves over the ground in one step (the usual "stride length"
  λ of wave-gait theory, Song & Waldron 1989).  Body speed ``v = S / T``, and a stance foot travels the
  *stroke* ``R = β S`` backwards relative to the body.  The paper does not define the term; with
  ``step_length_means="stroke"`` S is the stance-foot travel relative to the body instead
  (``v = S / (β T)``, ``R = S``).  Both are kwargs; the default is an assumption (see docs/walk_notes.md).
* **gait time** τ = t − ``stand_s``.  Group A (``groups[0]``, legs 1-3-5) lifts off at
  ``τ = w + k T`` and group B (legs 2-4-6) at ``τ = w + T/2 + k T`` (k = 0, 1, …), w = (β − ½) T: the
  gait opens with a six-leg window as long as the steady ones.  Each swing lasts ``(1 − β) T``.  With
  the paper's values: A swings 3.5–6, 9.5–12, …; B swings 6.5–9, 12.5–15, 18.5–21 s; six-leg windows
  6–6.5, 9–9.5, … s (the paper: six legs at 3 s and 9.4 s, tripod from 9.7 s, leg 4 lands at 21.06 s).
* **start-up**: the body stays at rest until group A's first touchdown (τ = T/2), so that A's first
  swing is a half step from the nominal stance to the front of the stroke; from then on the body moves
  at ``v`` along e and every stance foot moves backwards at ``v`` relative to the body.  (Not in the
  paper; the steady pattern cannot start from six centred feet without one short step.)
* **stance foot**: after touchdown at the front of the stroke ``+R/2`` it moves back linearly, reaching
  ``−R/2`` at lift-off.  Before its first touchdown a leg's foot starts from the nominal stance (0).
* **swing foot**: horizontally a quintic from the lift-off point to ``+R/2`` whose end velocities equal
  the stance velocity ``−v_body e`` (the foot's *ground* velocity is zero at lift-off and touchdown: no
  scuffing), vertically the lift-off height blended to the touchdown height plus a bump
  ``h · 64 σ³ (1 − σ)³`` (height h at mid-swing, zero velocity and acceleration at both ends).

Everything here is a function of time only (no state), so that snapshots/restores of the env need
nothing from the gait, and the tests can check the schedule by hand.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexatip_gym.kernel import sense_gait as KG

GROUPS = ((1, 3, 5), (2, 4, 6))
_PLAN_LO = np.empty((0, 3))     # foot_reference's kernel: no lift-off feet given (the plan's own)
STEP_MEANINGS = ("stride", "stroke")


def _bump(sig: float) -> tuple[float, float]:
    """(b, db/dσ) of b(σ) = 64 σ³ (1 − σ)³: 0 at both ends with zero slope and curvature, 1 at σ = ½."""
    s1 = 1.0 - sig
    return 64.0 * sig**3 * s1**3, 64.0 * 3.0 * sig**2 * s1**2 * (s1 - sig)


def _blend(sig: float) -> tuple[float, float]:
    """(β, dβ/dσ) of the quintic smoothstep 10σ³ − 15σ⁴ + 6σ⁵ (zero slope and curvature at the ends)."""
    return sig**3 * (10 - 15 * sig + 6 * sig * sig), 30 * sig * sig * (1 - sig) ** 2


def _hermite5(p0: float, v0: float, p1: float, v1: float, T: float, t: float) -> tuple[float, float]:
    """Scalar quintic with p, v given and zero acceleration at both ends: (p(t), v(t)), t in [0, T]."""
    d = p1 - p0
    c3 = (20 * d - (8 * v1 + 12 * v0) * T) / (2 * T**3)
    c4 = (-30 * d + (14 * v1 + 16 * v0) * T) / (2 * T**4)
    c5 = (12 * d - 6 * (v1 + v0) * T) / (2 * T**5)
    p = p0 + t * (v0 + t * t * (c3 + t * (c4 + t * c5)))
    v = v0 + t * t * (3 * c3 + t * (4 * c4 + t * 5 * c5))
    return p, v


@dataclass(frozen=True)
class TripodGait:
    """The §5.1 tripod gait; defaults are the paper's values (lift height assumed)."""

    duty_factor: float = 14.0 / 24.0      # paper §5.1: β = 14/24
    step_length: float = 0.5              # paper §5.1: 500 mm (meaning: see step_length_means)
    cycle_s: float = 6.0                  # paper §5.1: T = 6 s
    stand_s: float = 3.0                  # paper §5.1: stand 3 s before moving
    direction_deg: float = 0.0            # walking direction in the body x–y plane (0 = straight ahead)
    lift_height: float = 0.25             # assumed: swing-foot clearance at mid-swing (m)
    step_length_means: str = "stride"     # assumed: "stride" = body advance per cycle; "stroke" = foot travel in stance
    groups: tuple = GROUPS

    def __post_init__(self) -> None:
        for name in ("duty_factor", "step_length", "cycle_s", "stand_s", "direction_deg", "lift_height"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"TripodGait.{name} must be a finite number, got {v!r}")
        if not 0.5 <= self.duty_factor < 1.0:
            raise ValueError(f"TripodGait.duty_factor β must lie in [0.5, 1) for a tripod (β < 0.5 leaves moments "
                             f"with no foot on the ground), got {self.duty_factor}")
        if self.step_length < 0:
            raise ValueError(f"TripodGait.step_length must be >= 0, got {self.step_length}")
        if self.cycle_s <= 0:
            raise ValueError(f"TripodGait.cycle_s must be > 0, got {self.cycle_s}")
        if self.stand_s < 0 or self.lift_height < 0:
            raise ValueError("TripodGait.stand_s and lift_height must be >= 0")
        if self.step_length_means not in STEP_MEANINGS:
            raise ValueError(f"TripodGait.step_length_means must be one of {STEP_MEANINGS}, got {self.step_length_means!r}")
        legs = sorted(int(x) for g in self.groups for x in g)
        if len(self.groups) != 2 or legs != [1, 2, 3, 4, 5, 6]:
            raise ValueError(f"TripodGait.groups must split legs 1..6 into two groups, got {self.groups!r}")
        object.__setattr__(self, "_first_lo_list", [self.first_liftoff_s(n) for n in range(1, 7)])
        a = math.radians(self.direction_deg)
        object.__setattr__(self, "_e", (math.cos(a), math.sin(a)))
        # the schedule as the gait kernels take it (KG.GP_FIELDS), computed as foot_reference's Python used to
        object.__setattr__(self, "_first_lo", np.array(self._first_lo_list, dtype=np.float64))
        kp = [self.cycle_s, self.swing_s, self.speed, 0.5 * self.stroke, self.move_start_s, self.lift_height, *self._e]
        object.__setattr__(self, "_kparams", np.array(kp, dtype=np.float64))

    # ------------------------------------------------------------------ derived constants
    @property
    def speed(self) -> float:
        """Body speed v (m/s) once walking."""
        if self.step_length_means == "stride":
            return self.step_length / self.cycle_s
        return self.step_length / (self.duty_factor * self.cycle_s)

    @property
    def stroke(self) -> float:
        """R: stance-foot travel relative to the body per stance phase (m)."""
        return self.speed * self.duty_factor * self.cycle_s

    @property
    def swing_s(self) -> float:
        return (1.0 - self.duty_factor) * self.cycle_s

    @property
    def six_leg_s(self) -> float:
        """Length of each six-leg support window, (β − ½) T (0 for β = ½)."""
        return (self.duty_factor - 0.5) * self.cycle_s

    @property
    def move_start_s(self) -> float:
        """Simulation time at which the body starts to move (group A's first touchdown)."""
        return self.stand_s + self.six_leg_s + self.swing_s

    @property
    def direction(self) -> np.ndarray:
        a = math.radians(self.direction_deg)
        return np.array([math.cos(a), math.sin(a), 0.0])

    def group_of(self, leg: int) -> int:
        return 0 if leg in self.groups[0] else 1

    def first_liftoff_s(self, leg: int) -> float:
        return self.stand_s + self.six_leg_s + 0.5 * self.cycle_s * self.group_of(leg)

    # ------------------------------------------------------------------ schedule
    def swing_interval(self, leg: int, t: float) -> tuple[float, float] | None:
        """(t_liftoff, t_touchdown) of the swing of ``leg`` (1..6) that contains time t, else None."""
        t0 = self.first_liftoff_s(leg)
        if t < t0:
            return None
        k = math.floor((t - t0) / self.cycle_s + 1e-12)
        lo = t0 + k * self.cycle_s
        if t < lo + self.swing_s - 1e-12:
            return lo, lo + self.swing_s
        return None

    def last_touchdown_s(self, leg: int, t: float) -> float | None:
        """Time of the latest planned touchdown of ``leg`` at or before t (None before the first)."""
        t0 = self.first_liftoff_s(leg) + self.swing_s
        if t < t0 - 1e-12:
            return None
        k = math.floor((t - t0) / self.cycle_s + 1e-12)
        return t0 + k * self.cycle_s

    def in_stance(self, t: float) -> np.ndarray:
        """(6,) bool: the planned stance set at time t."""
        return np.array([self.swing_interval(n, t) is None for n in range(1, 7)])

    def six_leg_windows(self, t_end: float) -> list[tuple[float, float]]:
        """Six-leg support windows [start, end) after the standing phase, up to t_end."""
        out = []
        if self.six_leg_s <= 0:
            return out
        t = self.stand_s
        while t < t_end:
            out.append((t, min(t + self.six_leg_s, t_end)))
            t += 0.5 * self.cycle_s
        return out

    # ------------------------------------------------------------------ kinematics (offsets along e)
    def body_speed_at(self, t: float) -> float:
        return self.speed if t >= self.move_start_s - 1e-12 else 0.0

    def body_displacement(self, t: float) -> np.ndarray:
        """Planned body displacement (body frame at start = world, no turning) since t = 0."""
        return self.speed * max(0.0, t - self.move_start_s) * self.direction

    def stance_offset(self, leg: int, t: float) -> float:
        """Offset along e of a stance foot from its nominal position (planned; valid in stance)."""
        td = self.last_touchdown_s(leg, t)
        if td is None:
            return -self.speed * max(0.0, t - self.move_start_s)
        return 0.5 * self.stroke - self.speed * (t - td)

    def swing_offset(self, leg: int, t: float, s_lo: float | None = None) -> tuple[float, float, float, float]:
        """During a swing: (offset along e, its rate, lift above the blend line, lift rate).

        ``s_lo``: actual lift-off offset (default: the planned one).
        """
        iv = self.swing_interval(leg, t)
        if iv is None:
            raise ValueError(f"leg {leg} is not swinging at t={t}")
        lo, td = iv
        if s_lo is None:
            s_lo = self.stance_offset(leg, lo - 1e-9)
        T = self.swing_s
        tau = t - lo
        s, ds = _hermite5(s_lo, -self.body_speed_at(lo - 1e-9), 0.5 * self.stroke, -self.body_speed_at(td), T, tau)
        b, db = _bump(tau / T)
        return s, ds, self.lift_height * b, self.lift_height * db / T

    def foot_reference(self, t: float, nominal: np.ndarray, lo_feet: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Planned foot positions and velocities (6,3) in the body frame at time t (hot path).

        ``nominal``: (6,3) nominal stance feet; ``lo_feet``: (6,3) actual feet at their latest lift-off
        (optional: swings then start from there and blend their height and across-e offset to the
        plan).  Per leg: in stance, the offset along e from the latest touchdown (or, before the first,
        from the start of the body's motion); in a swing, the quintic along e from the lift-off offset to
        +R/2, the lift bump and the blend of the lift-off point's height and across-e error to the plan
        (kernel/sense_gait.py; the tests compare it with a leg-by-leg version spelled out from the scalar
        schedule methods)."""
        lo = _PLAN_LO if lo_feet is None else np.ascontiguousarray(lo_feet, dtype=np.float64)
        nom = np.ascontiguousarray(nominal, dtype=np.float64)
        return KG.foot_reference(float(t), self._first_lo, self._kparams, nom, lo)


# ---------------------------------------------------------------------------------------------- missed touchdown
def reset_observation_time(settle_s: float, dt: float) -> float:
    """The time of an env's reset observation: it settles ``round(settle_s / dt)`` control ticks first
    (envs/base.py), so a policy's own tick clock starts there (``missed_touchdown``'s callers)."""
    return round(settle_s / dt) * dt


MISSED_TOUCHDOWN_GRACE_S = 0.13   # s after the planned touchdown (ordinary touchdowns load by <= 0.10 s)


def missed_touchdown(gait: TripodGait, t: float, stance, grace_s: float = MISSED_TOUCHDOWN_GRACE_S) -> int | None:
    """The first leg (1..6) planned in stance at time t for >= ``grace_s`` since its latest planned touchdown
    that carries no load (``stance[leg - 1]`` false: the robot's contact estimate), else None — a *missed
    touchdown*: the foot went through the planned ground height and kept searching downwards (a foot over a
    void).  Pure: the robot's own gait schedule, its clock and its contact estimate only.  Shared by
    ``paper-guard``'s rule (baselines/guard.py) and the decider's guard decisions
    (hexatip_gym/envs/multi_decision.py, ``guard_decisions=True``)."""
    for leg in range(1, 7):
        if stance[leg - 1] or gait.swing_interval(leg, t) is not None:
            continue
        td = gait.last_touchdown_s(leg, t)
        if td is not None and t - td >= grace_s:
            return leg
    return None
