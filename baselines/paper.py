"""The paper's tipping judgment and recovery (Zhang et al. 2024, §3–§4) as a scripted policy.

It sees only the observation (the robot's own sensors, :mod:`baselines.observation`) and acts through
HexapodTip-v0's recovery command:

1. Judgment (§3): the estimated FASM margin falls below ξ_f.
2. Adjustment leg (§4.1): the tipping axis is the edge of the two effective support legs (largest z
   forces, §2.2); Table II gives the leg (``leg_rule="table"``), or the general geometric rule
   (``"geometric"``: the swing leg whose reachable ground lies farthest beyond the axis).
3. Ground fitting (§4.2): least-squares plane through the stance feet.
4. Reachable space (eqs. 10–13) with the safety factor ϱ and the optimal foothold (angle-threshold rule,
   side test eq. 14) — :mod:`hexatip_gym.method.foothold`.
5. Adjustment time (eq. 15 with ERRATA E4) from the margin's rate and acceleration, times ϰ; the env
   swings the leg along a quintic.
6. Force distribution with the stability cone (§4.3) runs in the env's stance controller after touchdown.

The chosen foothold is passed as (u, v) of the env's own reachable region (ϱ_env ≥ ϱ, so the paper's
point is always inside it).
"""
from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import yaml

from hexatip_gym.params import CONFIG_DIR
from hexatip_gym.method import (NoReachableGround, adjustment_time, choose_leg, fit_plane, optimal_foothold,
                                  reachable_region_for_leg, tipping_axis_from_support)

from .observation import ObservationReader
from .policies import NOOP


def load_method_config(path: Path | str | None = None) -> dict:
    raw = yaml.safe_load(Path(path or CONFIG_DIR / "method" / "paper.yaml").read_text())
    return {k: v["value"] for k, v in raw.items()}


class PaperPolicy:
    name = "paper"

    def __init__(self, obs_names, robot, env_rho: float, dt: float = 0.02, xi_f_deg: float = 20.0,
                 rho: float = 0.46, varkappa: float = 0.1, t_min_s: float = 0.5, t_max_s: float = 2.5,
                 angle_threshold_deg: float = 45.0, leg_rule: str = "table", rate_window_s: float = 0.4,
                 cone_lambda: float | None = None, nearest: bool = False):
        if not xi_f_deg >= 0:
            raise ValueError(f"xi_f_deg must be >= 0, got {xi_f_deg}")
        if not 0 < rho < 1:
            raise ValueError(f"rho (ϱ, §4.2) must lie in (0, 1), got {rho}")
        if rho > env_rho:
            raise ValueError(f"rho {rho} must not exceed the env's reachable-region factor {env_rho}")
        if not 0 < varkappa < 1:
            raise ValueError(f"varkappa (ϰ, eq. 15) must lie in (0, 1), got {varkappa}")
        if not 0 < t_min_s <= t_max_s:
            raise ValueError("need 0 < t_min_s <= t_max_s")
        if not 0 <= angle_threshold_deg <= 90:
            raise ValueError("angle_threshold_deg must lie in [0, 90]")
        if leg_rule not in ("table", "geometric"):
            raise ValueError(f"leg_rule must be 'table' or 'geometric', got {leg_rule!r}")
        if rate_window_s < 3 * dt:
            raise ValueError("rate_window_s must cover at least 3 control ticks")
        self.reader = ObservationReader(obs_names, robot)
        self.robot, self.env_rho, self.dt = robot, env_rho, dt
        self.xi_f, self.rho, self.varkappa = xi_f_deg, rho, varkappa
        self.t_min, self.t_max = t_min_s, t_max_s
        self.angle_threshold, self.leg_rule, self.nearest = angle_threshold_deg, leg_rule, nearest
        self.history: deque = deque(maxlen=int(round(rate_window_s / dt)) + 1)
        self.done = False
        self.decision: dict = {}

    def reset(self, seed: int | None = None) -> None:
        self.history.clear()
        self.done = False
        self.decision = {}

    def margin_rate(self) -> tuple[float, float]:
        """(Ṡ, S̈) at the latest tick from a least-squares quadratic over the window (deg/s, deg/s²)."""
        h = np.asarray(self.history)
        if len(h) < 3:
            return 0.0, 0.0
        t = (np.arange(len(h)) - (len(h) - 1)) * self.dt
        c2, c1, _ = np.polyfit(t, h, 2)
        return float(c1), float(2 * c2)

    def decide(self, view) -> dict | None:
        """Leg, foothold and adjustment time for the current observation (None: nothing reachable)."""
        stance = view.stance_legs
        if len(stance) < 3:
            # §4.1–4.2 need a support polygon: with two stance legs (e.g. a walking tripod that lost a
            # leg over a cliff) the tipping axis is the stance line itself and "beyond the axis" and
            # the interior point are undefined — the method gives no decision
            return None
        feet = {leg: view.feet_body[leg - 1] for leg in stance}
        pts = np.array([feet[leg] for leg in stance])
        normal, point = fit_plane(pts)                                        # §4.2 ground fitting
        axis = tipping_axis_from_support(view.effective_support_legs(), stance)  # §2.2
        try:
            choice = choose_leg(self.leg_rule, feet, axis, self.robot, normal, point, self.rho,
                                swing_candidates=view.swing_legs)
        except (NoReachableGround, ValueError):
            return None
        leg = choice.leg
        region = reachable_region_for_leg(self.robot, leg, normal, point, self.rho)
        current = view.feet_body[leg - 1]
        if self.nearest:       # table-nearest baseline: the reachable point nearest the foot
            u, v, _ = region.uv(current)
            target = region.map(float(np.clip(u, -1, 1)), float(np.clip(v, -1, 1)))
            label = "nearest"
        else:
            fh = optimal_foothold(region, feet[axis[0]], feet[axis[1]], pts.mean(axis=0), current,
                                  self.angle_threshold)
            target, label = fh.point, fh.label
        rate, acc = self.margin_rate()
        t_adj = adjustment_time(view.margin_deg, rate, acc, self.varkappa, self.t_min, self.t_max)  # eq. 15
        env_region = reachable_region_for_leg(self.robot, leg, normal, point, self.env_rho)
        u, v, resid = env_region.uv(target)
        return {"leg": leg, "axis": axis, "target_body": np.asarray(target), "label": label, "uv": (u, v),
                "rate": rate, "acc": acc, "adjust_time": t_adj, "rule": choice.rule, "resid": resid}

    def act(self, obs) -> dict:
        view = self.reader.read(obs)
        self.history.append(view.margin_deg)
        if self.done or view.margin_deg >= self.xi_f or not view.swing_legs:
            return NOOP
        self.done = True
        d = self.decide(view)
        if d is None:
            return NOOP
        self.decision = d
        u, v = (float(np.clip(x, -1.0, 1.0)) for x in d["uv"])
        return {"recover": 1, "leg": d["leg"] - 1, "foothold": np.array([u, v], np.float32),
                "swing_time": np.array([d["adjust_time"]], np.float32)}
