"""The recovery swing (§4.2): foothold on the fitted ground, quintic swing, touchdown search."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hexatip_gym.envs.legs import LegGeometry
from hexatip_gym.method import NoReachableGround, Quintic, fit_plane, reachable_region_for_leg
from hexatip_gym.params import ControlParams, RobotParams

# a touchdown search longer than the press itself plus this margin (s) is reported as failed
TOUCHDOWN_GRACE_S = 0.5


@dataclass
class SwingState:
    """One commanded recovery swing; the arrays are never written after planning."""

    leg: int                    # 0..5
    t0: float                   # s, when it was commanded
    T: float                    # s, swing time
    target: np.ndarray          # (3,) foothold, body frame
    normal: np.ndarray          # (3,) fitted ground normal, body frame (the touchdown search direction)
    trajectory: Quintic
    touchdown: bool = False

    def copy(self) -> SwingState:
        return dataclasses.replace(self)

    @property
    def in_air(self) -> bool:
        return not self.touchdown

    def foot_target(self, t: float, control: ControlParams) -> np.ndarray:
        """Foot position at ``t`` (body frame): the quintic, then lowered along the normal until contact."""
        tau = t - self.t0
        p, _, _ = self.trajectory.eval(min(tau, self.T))
        if tau > self.T:
            p = p - self.normal * min(control.press_speed * (tau - self.T), control.press_depth)
        return p

    def joint_target(self, t: float, control: ControlParams, legs: LegGeometry, hold: np.ndarray) -> np.ndarray:
        """Servo target at ``t``; ``hold`` (the current target) where the foot is out of reach."""
        try:
            q = legs.joints_for(self.leg, self.foot_target(t, control))
        except ValueError:
            return hold
        return legs.clip(q)

    def touches(self, force_body: np.ndarray, control: ControlParams) -> bool:
        return bool(force_body @ self.normal > control.contact_threshold)

    def search_failed(self, t: float, control: ControlParams) -> bool:
        return t - self.t0 > self.T + control.press_depth / control.press_speed + TOUCHDOWN_GRACE_S


def plan_foothold(robot: RobotParams, feet: np.ndarray, stance: np.ndarray, leg: int, uv: np.ndarray,
                  rho: float) -> tuple[np.ndarray, np.ndarray] | str:
    """(target, ground normal) for foothold (u, v) of ``leg``'s reachable region on the ground fitted
    through the stance feet (§4.2, eqs. 10–13), or why there is none."""
    normal, point = fit_plane(feet[np.flatnonzero(stance)])
    try:
        region = reachable_region_for_leg(robot, leg + 1, normal, point, rho)
    except (ValueError, NoReachableGround) as e:     # e.g. the ground under a robot over a cliff edge
        return f"leg {leg + 1}: {e}"
    if region is None:
        return f"leg {leg + 1}: no reachable ground"
    return region.map(float(uv[0]), float(uv[1])), normal


def start_swing(leg: int, t: float, swing_time: float, start: np.ndarray, target: np.ndarray,
                normal: np.ndarray) -> SwingState:
    z = np.zeros(3)
    return SwingState(leg=leg, t0=t, T=swing_time, target=target, normal=normal,
                      trajectory=Quintic(start, z, z, target, z, z, swing_time))


def _smooth(s: float) -> float:
    """Quintic smoothstep on [0, 1] (zero velocity and acceleration at both ends)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class PostureState:
    """The stance controller's posture offset (eq. 16's reference, issue #13): the body displaced by
    ``offset`` (body frame, m) over the stance feet, so every stance foot's reference is ``p_nominal −
    offset``; a command ramps it from ``start`` to ``goal`` over ``T`` seconds from ``t0``."""

    offset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    start: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    goal: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    t0: float = 0.0
    T: float = 0.0
    moving: bool = False

    def copy(self) -> PostureState:
        return PostureState(self.offset.copy(), self.start.copy(), self.goal.copy(), self.t0, self.T, self.moving)

    def command(self, goal: np.ndarray, t: float, T: float) -> None:
        self.start, self.goal, self.t0, self.T, self.moving = self.offset.copy(), np.asarray(goal, float).copy(), t, T, True

    def advance(self, t: float) -> tuple[np.ndarray, bool]:
        """The offset's change to time ``t`` (applied to the references by the caller) and whether the
        ramp ended on this call."""
        s = _smooth((t - self.t0) / self.T) if self.T > 0 else 1.0
        new = self.start + s * (self.goal - self.start)
        delta = new - self.offset
        self.offset = new
        done = s >= 1.0
        if done:
            self.moving = False
        return delta, done


@dataclass
class CommandBook:
    """Issue #13's per-episode command bookkeeping: commands accepted so far, the posture, and the
    start of the latest §4.3 cone window (the commands themselves are in the scorer's record)."""

    n_commands: int = 0
    posture: PostureState = dataclasses.field(default_factory=PostureState)
    t_cone: float | None = None

    def copy(self) -> CommandBook:
        return CommandBook(self.n_commands, self.posture.copy(), self.t_cone)


def posture_scale(legs: LegGeometry, feet_ref: np.ndarray, idx: np.ndarray, delta: np.ndarray,
                  iters: int = 12) -> float:
    """Largest s ∈ [0, 1] such that every stance foot ``idx`` at ``feet_ref − s·delta`` (body frame) is
    reachable within the joint limits (a bisection; reachability is taken as monotone along the ray)."""
    def ok(s: float) -> bool:
        for i in idx:
            try:
                q = legs.joints_for(int(i), feet_ref[i] - s * delta)
            except ValueError:
                return False
            if not (np.all(q >= legs.q_lo - 1e-9) and np.all(q <= legs.q_hi + 1e-9)):
                return False
        return True
    if ok(1.0):
        return 1.0
    if not ok(0.0):
        return 0.0
    lo, hi = 0.0, 1.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def command_gate(book: CommandBook, max_recoveries: int, swing: SwingState | None, t: float,
                 control: ControlParams) -> str | None:
    """Why a new command is ignored now (issue #13's rules), or None: every command counts against
    ``max_recoveries``; a new one waits for the previous leg's touchdown (or its failed search) and
    for the end of a posture ramp."""
    if book.n_commands >= max_recoveries:
        if max_recoveries == 1:
            return "ignored: a recovery was already commanded this episode"
        return f"ignored: all {max_recoveries} commands of this episode were used"
    if swing is not None and swing.in_air and not swing.search_failed(t, control):
        return f"ignored: leg {swing.leg + 1} has not touched down yet"
    if book.posture.moving:
        return "ignored: the posture change is still under way"
    return None


def plan_posture(book: CommandBook, legs: LegGeometry, p_ref: np.ndarray, stance: np.ndarray,
                 goal: np.ndarray | None) -> tuple[np.ndarray, dict]:
    """(offset change, info events) for a posture command to the absolute offset ``goal`` (None: none),
    scaled down to what every stance foot reaches (:func:`posture_scale`)."""
    if goal is None:
        return np.zeros(3), {}
    want = goal - book.posture.offset
    scale = posture_scale(legs, p_ref, np.flatnonzero(stance), want)
    delta = scale * want
    return delta, {"posture_requested": goal.tolist(), "posture_scale": scale,
                   "posture_applied": (book.posture.offset + delta).tolist()}


def advance_posture(posture: PostureState, controller, t: float) -> bool:
    """The posture ramp to ``t`` (eq. 16's reference): every foot reference moves by −Δoffset; True on
    the tick the ramp ends (the posture fit is then refreshed for the final references)."""
    delta, done = posture.advance(t)
    controller.set_references(controller.p_ref - delta, controller.p_ref_vel)
    if done:
        controller.set_reference(0, controller.p_ref[0])
    return done
