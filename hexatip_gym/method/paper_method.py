"""The paper's tipping judgment and recovery decision (Zhang et al. 2024, §3–§4), pure numpy.

1. Judgment (§3): the estimated FASM margin falls below ξ_f (:class:`Judgment`).  It keeps the margin
   history whose quadratic fit gives eq. (15)'s margin rate v_s and acceleration a_s.
2. Adjustment leg (§4.1): the tipping axis is the edge of the two effective support legs (largest z
   forces, §2.2); Table II gives the leg (``leg_rule="table"``), or the general geometric rule.
3. Ground fitting (§4.2): least-squares plane through the stance feet.
4. Reachable space (eqs. 10–13) with the safety factor ϱ and the optimal foothold (angle-threshold rule,
   side test eq. 14).
5. Adjustment time: eq. (15) with ERRATA E4, times ϰ.

The decision is returned in the body frame and as (u, v) of the env's own reachable region (factor
ϱ_env ≥ ϱ, so the paper's point is always inside it).  Force distribution with the stability cone
(§4.3) is the stance controller's part after touchdown.
"""
from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexatip_gym._yaml import safe_load
from hexatip_gym.method.foothold import optimal_foothold
from hexatip_gym.method.ground import fit_plane
from hexatip_gym.method.leg_choice import choose_leg, tipping_axis_from_support
from hexatip_gym.method.reachable import NoReachableGround, reachable_region_for_leg
from hexatip_gym.method.timing import adjustment_time
from hexatip_gym.params import CONFIG_DIR, RobotParams

METHOD_CONFIG = CONFIG_DIR / "method" / "paper.yaml"


@dataclass(frozen=True)
class MethodConfig:
    """The method's constants; defaults and provenance in ``configs/method/paper.yaml``."""

    xi_f_deg: float
    rho: float
    varkappa: float
    t_min_s: float
    t_max_s: float
    angle_threshold_deg: float
    leg_rule: str
    rate_window_s: float
    cone_lambda: float

    def __post_init__(self) -> None:
        if not self.xi_f_deg >= 0:
            raise ValueError(f"xi_f_deg must be >= 0, got {self.xi_f_deg}")
        if not 0 < self.rho < 1:
            raise ValueError(f"rho (ϱ, §4.2) must lie in (0, 1), got {self.rho}")
        if not 0 < self.varkappa < 1:
            raise ValueError(f"varkappa (ϰ, eq. 15) must lie in (0, 1), got {self.varkappa}")
        if not 0 < self.t_min_s <= self.t_max_s:
            raise ValueError("need 0 < t_min_s <= t_max_s")
        if not 0 <= self.angle_threshold_deg <= 90:
            raise ValueError("angle_threshold_deg must lie in [0, 90]")
        if self.leg_rule not in ("table", "geometric"):
            raise ValueError(f"leg_rule must be 'table' or 'geometric', got {self.leg_rule!r}")
        if not self.rate_window_s > 0:
            raise ValueError(f"rate_window_s must be > 0, got {self.rate_window_s}")
        if not self.cone_lambda > 0:
            raise ValueError(f"cone_lambda (λ, §4.3) must be > 0, got {self.cone_lambda}")

    @classmethod
    def load(cls, path: Path | str | None = None, **overrides) -> MethodConfig:
        """The YAML's values (``{name: {value, source}}``) ← ``overrides``; unknown names raise TypeError."""
        p = Path(path) if path else METHOD_CONFIG
        raw = safe_load(p.read_text())
        names = {f.name for f in dataclasses.fields(cls)}
        vals = {}
        for k, entry in raw.items():
            if k not in names:
                raise TypeError(f"{p}: unknown method constant {k!r}; valid: {sorted(names)}")
            if not isinstance(entry, dict) or "value" not in entry or "source" not in entry:
                raise ValueError(f"{p}: {k} needs 'value' and 'source'")
            vals[k] = entry["value"]
        bad = sorted(set(overrides) - names)
        if bad:
            raise TypeError(f"unknown method constant(s) {bad}; valid: {sorted(names)}")
        return cls(**{**vals, **overrides})


class Judgment:
    """§3: fires once the estimated margin drops below ξ_f; keeps the eq. (15) margin history."""

    def __init__(self, xi_f_deg: float, rate_window_s: float, dt: float):
        if rate_window_s < 3 * dt:
            raise ValueError("rate_window_s must cover at least 3 control ticks")
        self.xi_f, self.dt = xi_f_deg, dt
        self.history: deque = deque(maxlen=int(round(rate_window_s / dt)) + 1)

    def reset(self) -> None:
        self.history.clear()

    def update(self, margin_deg: float) -> bool:
        """Record this tick's estimated margin; True when it lies below ξ_f."""
        self.history.append(margin_deg)
        return margin_deg < self.xi_f

    def margin_rate(self) -> tuple[float, float]:
        """(Ṡ, S̈) at the latest tick from a least-squares quadratic over the window (deg/s, deg/s²)."""
        h = np.asarray(self.history)
        if len(h) < 3:
            return 0.0, 0.0
        t = (np.arange(len(h)) - (len(h) - 1)) * self.dt
        c2, c1, _ = np.polyfit(t, h, 2)
        return float(c1), float(2 * c2)


@dataclass(frozen=True)
class RecoveryDecision:
    leg: int                     # 1..6
    axis: tuple[int, int]        # tipping axis (legs) from the effective support legs, §2.2
    target_body: np.ndarray      # foothold, body frame (m)
    label: str                   # which §4.2 rule picked it (A, B, ..., "nearest")
    uv: tuple[float, float]      # the target in the env's reachable-region coordinates
    rate: float                  # eq. (15) v_s (deg/s)
    acc: float                   # eq. (15) a_s (deg/s²)
    adjust_time: float           # eq. (15) (s)
    rule: str                    # leg rule used ("table" / "geometric")
    resid: float                 # distance of the target from the env region's plane (m)
    helps: bool = True           # False: no swing leg reaches beyond the tipping edge (the move cannot widen it)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def decide(cfg: MethodConfig, robot: RobotParams, *, stance_legs: list[int], swing_legs: list[int],
           feet_body: np.ndarray, effective_support_legs: tuple[int, int], margin_deg: float,
           rate: float, acc: float, env_rho: float, nearest: bool = False) -> RecoveryDecision | None:
    """§4: leg, foothold and adjustment time from the robot's own estimate (None: no decision)."""
    if len(stance_legs) < 3:
        # §4.1–4.2 need a support polygon: with two stance legs (e.g. a walking tripod that lost a leg
        # over a cliff) the tipping axis is the stance line itself and "beyond the axis" and the
        # interior point are undefined — the method gives no decision
        return None
    feet = {leg: feet_body[leg - 1] for leg in stance_legs}
    pts = np.array([feet[leg] for leg in stance_legs])
    normal, point = fit_plane(pts)                                            # §4.2 ground fitting
    axis = tipping_axis_from_support(effective_support_legs, stance_legs)    # §2.2
    try:
        choice = choose_leg(cfg.leg_rule, feet, axis, robot, normal, point, cfg.rho,
                            swing_candidates=swing_legs)
    except (NoReachableGround, ValueError):
        return None
    leg = choice.leg
    region = reachable_region_for_leg(robot, leg, normal, point, cfg.rho)
    current = feet_body[leg - 1]
    if nearest:       # the table-nearest baseline: the reachable point nearest the foot
        u, v, _ = region.uv(current)
        target = region.map(float(np.clip(u, -1, 1)), float(np.clip(v, -1, 1)))
        label = "nearest"
    else:
        fh = optimal_foothold(region, feet[axis[0]], feet[axis[1]], pts.mean(axis=0), current,
                              cfg.angle_threshold_deg)
        target, label = fh.point, fh.label
    t_adj = adjustment_time(margin_deg, rate, acc, cfg.varkappa, cfg.t_min_s, cfg.t_max_s)   # eq. (15)
    env_region = reachable_region_for_leg(robot, leg, normal, point, env_rho)
    u, v, resid = env_region.uv(target)
    return RecoveryDecision(leg, axis, np.asarray(target), label, (u, v), rate, acc, t_adj, choice.rule, resid,
                            choice.helps)


class PaperMethod:
    """The method as it runs on the robot: the judgment every tick, one decision when it fires.

    ``observe(view)`` takes the robot's own estimate (an :class:`~hexatip_gym.observation.ObsView`-like
    object: ``margin_deg``, ``stance_legs``, ``swing_legs``, ``feet_body``, ``effective_support_legs()``)
    and returns True on the one tick the judgment fires (margin < ξ_f with a swing leg available);
    :attr:`decision` then holds the §4 decision, or None when the method finds none.
    """

    def __init__(self, robot: RobotParams, env_rho: float, dt: float, config: MethodConfig | None = None,
                 nearest: bool = False, **overrides):
        self.cfg = config if config is not None else MethodConfig.load(**overrides)
        if self.cfg.rho > env_rho:
            raise ValueError(f"rho {self.cfg.rho} must not exceed the env's reachable-region factor {env_rho}")
        self.robot, self.env_rho, self.dt, self.nearest = robot, env_rho, dt, nearest
        self.judgment = Judgment(self.cfg.xi_f_deg, self.cfg.rate_window_s, dt)
        self.done = False
        self.decision: RecoveryDecision | None = None

    def reset(self) -> None:
        self.judgment.reset()
        self.done = False
        self.decision = None

    def margin_rate(self) -> tuple[float, float]:
        return self.judgment.margin_rate()

    def observe(self, view, trigger: bool | None = None) -> bool:
        """Judge this tick: True when it fires and decides (``self.decision``; None: no feasible move).
        It fires once (until ``done`` is cleared) on the first tick with a swing leg left on which the
        trigger holds: eq. (15)'s margin below ξ_f, or ``trigger`` when given (another detector's fire).
        The margin history (eq. 15's rates) is kept either way."""
        below = self.judgment.update(view.margin_deg)
        if trigger is not None:
            below = trigger
        if self.done or not below or not view.swing_legs:
            return False
        self.done = True
        self.decision = self.decide(view)
        return True

    def decide(self, view) -> RecoveryDecision | None:
        rate, acc = self.judgment.margin_rate()
        return decide(self.cfg, self.robot, stance_legs=view.stance_legs, swing_legs=view.swing_legs,
                      feet_body=view.feet_body, effective_support_legs=view.effective_support_legs(),
                      margin_deg=view.margin_deg, rate=rate, acc=acc, env_rho=self.env_rho, nearest=self.nearest)

    def snapshot(self) -> tuple:
        return (self.done, self.decision, tuple(self.judgment.history))

    def restore(self, snap: tuple) -> None:
        self.done, self.decision = snap[0], snap[1]
        self.judgment.history.clear()
        self.judgment.history.extend(snap[2])
