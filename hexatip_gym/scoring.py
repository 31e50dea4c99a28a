"""Episode scores: detection latency and lead time, false alarms, recovery and post-recovery margin.

Definitions (times in seconds of simulated time, margins in degrees, ground truth):

* ``t_onset``: first tick at which the true FASM falls below ξ_f *in the no-intervention timeline*
  (before a trigger this is the episode itself; after it, the counterfactual rollout).
* ``t_detect``: the tick the policy commanded recovery; ``detect_latency = t_detect − t_onset``
  (negative = the policy acted before the true margin crossed ξ_f).
* ``t_fall``: when the robot tips over without intervention: for a triggered episode an exact
  counterfactual rollout from the simulator state saved at the trigger, otherwise the episode itself;
  ``lead_time = t_fall − t_detect``.
* ``false_alarm``: a recovery was commanded and the no-intervention rollout does not fall.
* ``fallen``: body tilted by more than ``fall_tilt_deg`` relative to the plate, or torso–plate contact.
* ``recovered``: the commanded leg touched down, the robot was standing at the end of the episode (as ``success``)
  and the true margin stayed positive over the post-recovery window.
* ``post_recovery_margin_mean/min``: the true margin over ``window_s`` after touchdown.
* ``success``: the robot is **standing where it stood** at the end of the episode: not fallen, not
  ``slid`` (no contact point drifted more than ``SLIDE_M`` on the ground), and statically stable on its
  last tick (``final_static_margin`` > 0: the weight at the true CoG falls inside the true support, so it
  would stay up if the platform stopped).  A robot sliding down the plate, or still rotating about an
  edge when the scenario's time runs out, has not been saved.
* Issue #13 (only with ``extended``: ``max_recoveries > 1`` or the posture action): ``n_commands``,
  ``commands`` (time, leg, target, swing time, applied posture offset of each accepted command),
  ``final_margin`` (the true margin on the last tick) and ``min_margin_after_trigger``.  With a
  posture-only first command ``t_touchdown`` is the end of its posture ramp (the window starts there).
* ``qp_failures``: ticks whose QP fell back to least squares; ``cone_drops``: ticks whose stability-cone
  QP (§4.3) was infeasible or degenerate and was re-solved without the cone.
* ``fall_cause`` (fallen episodes; None otherwise), from ground truth, whichever came first before the
  fall: ``slide`` — a contact point drifted more than ``SLIDE_M`` on the ground; ``tip`` — the static
  margin (the weight at the true CoG over the true support, :func:`hexatip_gym.method.fasm.static_margin`)
  reached 0, i.e. the robot rotated about a support edge past its static limit; if neither:
  ``torso_contact`` (the torso hit the ground while statically stable) or ``collapse`` (the body tilted
  past ``fall_tilt_deg`` while statically stable and not sliding — the legs gave way); ``sim_error``.
* ``static_margin_min``: the smallest static margin of the episode; ``final_static_margin``: the
  static margin on the last tick; ``slid``: some contact point drifted more than ``SLIDE_M``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np


SLIDE_M = 0.10          # assumed: a foot that drifted 10 cm on the ground has slid (not crept)
FALL_CAUSES = ("tip", "slide", "collapse", "torso_contact", "sim_error")


def _nan_if_none(x):
    return float("nan") if x is None else float(x)


@dataclass
class EpisodeScorer:
    xi_f_deg: float
    window_s: float = 2.0
    t_onset: float | None = None
    t_detect: float | None = None
    t_touchdown: float | None = None
    t_fall: float | None = None
    t_fall_actual: float | None = None
    cf_falls: bool | None = None
    chosen_leg: int | None = None
    adjust_time: float | None = None
    target_foothold_body: tuple | None = None
    peak_foot_force: float = 0.0
    qp_failures: int = 0
    cone_drops: int = 0
    qp_time_total: float = 0.0
    ticks: int = 0
    max_slip: float = 0.0
    sim_error: str | None = None
    static_min: float = float("inf")
    t_static_negative: float | None = None
    t_slide: float | None = None
    static_last: float | None = None
    torso_hit_at_fall: bool = False
    extended: bool = False
    final_margin: float | None = None
    min_after_trigger: float | None = None
    commands: list = field(default_factory=list)
    _post: list = field(default_factory=list)

    def record(self, t: float, margin_true: float, peak_force: float, qp_failed: bool, qp_time: float,
               fallen: bool, slip: float) -> None:
        self.ticks += 1
        if self.t_onset is None and self.t_detect is None and margin_true < self.xi_f_deg:
            self.t_onset = t
        self.peak_foot_force = max(self.peak_foot_force, peak_force)
        self.qp_failures += int(qp_failed)
        self.qp_time_total += qp_time
        self.max_slip = max(self.max_slip, slip)
        if fallen and self.t_fall_actual is None:
            self.t_fall_actual = t
        if self.t_touchdown is not None and t - self.t_touchdown <= self.window_s + 1e-9:
            self._post.append(margin_true)
        self.final_margin = margin_true
        if self.t_detect is not None:
            self.min_after_trigger = margin_true if self.min_after_trigger is None else min(self.min_after_trigger, margin_true)

    def reads_margin(self, t: float) -> bool:
        """Whether :meth:`record` at ``t`` (after this tick's touchdown, if any) puts the true margin into a
        score: before the first command (``t_onset``), over the post-touchdown window
        (``post_recovery_margin_*``, ``recovered``), and every tick when ``extended`` (``final_margin``,
        ``min_margin_after_trigger``).  On the other ticks :meth:`record` may get NaN."""
        if self.extended or (self.t_onset is None and self.t_detect is None):
            return True
        return self.t_touchdown is not None and t - self.t_touchdown <= self.window_s + 1e-9

    @property
    def post_margins(self) -> list[float]:
        """True margins recorded over the post-touchdown window so far."""
        return list(self._post)

    def record_ground(self, t: float, static_margin: float, slip: float, torso_hit: bool, fallen: bool) -> None:
        """Ground truth for the fall cause: the static margin, the foot slip, the torso contact."""
        self.static_min = min(self.static_min, static_margin)
        self.static_last = static_margin
        if self.t_static_negative is None and static_margin <= 0.0:
            self.t_static_negative = t
        if self.t_slide is None and slip > SLIDE_M:
            self.t_slide = t
        if fallen and self.t_fall_actual == t:
            self.torso_hit_at_fall = torso_hit

    def fall_cause(self, fallen: bool) -> str | None:
        """Why the episode fell, from ground truth (see FALL_CAUSES)."""
        if not fallen:
            return None
        if self.sim_error is not None:
            return "sim_error"
        t_fall = self.t_fall_actual if self.t_fall_actual is not None else math.inf
        firsts = [(t, c) for t, c in ((self.t_slide, "slide"), (self.t_static_negative, "tip"))
                  if t is not None and t <= t_fall + 1e-9]
        if firsts:
            return min(firsts)[1]
        return "torso_contact" if self.torso_hit_at_fall else "collapse"

    def post_window_done(self, t: float) -> bool:
        """The post-touchdown window (the one ``post_recovery_margin_*`` use) is complete at ``t``."""
        return self.t_touchdown is not None and t - self.t_touchdown >= self.window_s - 1e-9

    def on_trigger(self, t: float, leg: int, target_body, adjust_time: float) -> None:
        self.t_detect = t
        self.chosen_leg = leg
        self.target_foothold_body = None if target_body is None else tuple(float(v) for v in target_body)
        self.adjust_time = adjust_time

    def on_command(self, entry: dict) -> None:
        """An accepted command (issue #13's record of every command)."""
        self.commands.append(entry)

    def on_counterfactual(self, t_onset_cf: float | None, t_fall_cf: float | None) -> None:
        if self.t_onset is None:
            self.t_onset = t_onset_cf
        self.t_fall = t_fall_cf
        self.cf_falls = t_fall_cf is not None

    def on_touchdown(self, t: float) -> None:
        """The commanded leg landed: the post-recovery window starts."""
        self.t_touchdown = t

    def on_sim_error(self, message: str) -> None:
        self.sim_error = message

    def on_cone_drops(self, n: int) -> None:
        """The stance controller's count of ticks whose stability-cone QP was dropped (§4.3)."""
        self.cone_drops = n

    def snapshot(self) -> EpisodeScorer:
        """An independent copy of every score so far (for :meth:`restore`)."""
        return dataclasses.replace(self, _post=list(self._post), commands=list(self.commands))

    def restore(self, snap: EpisodeScorer) -> None:
        for f in dataclasses.fields(self):
            setattr(self, f.name, getattr(snap, f.name))
        self._post = list(snap._post)
        self.commands = list(snap.commands)

    def summary(self, fallen_at_end: bool) -> dict:
        triggered = self.t_detect is not None
        t_fall = self.t_fall if triggered else self.t_fall_actual
        post = np.array(self._post) if self._post else None
        # standing where it stood: not fallen, not slid, statically stable on the last tick (the env records
        # the ground truth every tick; a scorer fed no ground truth is judged on the fall alone)
        standing = bool(not fallen_at_end and self.sim_error is None and self.t_slide is None
                        and (self.static_last is None or self.static_last > 0.0))
        recovered = bool(triggered and self.t_touchdown is not None and standing
                         and post is not None and post.min() > 0)
        out = {
            "t_onset": _nan_if_none(self.t_onset),
            "t_detect": _nan_if_none(self.t_detect),
            "detect_latency": _nan_if_none(self.t_detect - self.t_onset) if triggered and self.t_onset is not None else float("nan"),
            "t_fall": _nan_if_none(t_fall),
            "lead_time": _nan_if_none(t_fall - self.t_detect) if triggered and t_fall is not None else float("nan"),
            "would_fall": bool(t_fall is not None),
            "false_alarm": bool(triggered and not self.cf_falls),
            "triggered": triggered,
            "fallen": bool(fallen_at_end),
            "success": standing,
            "recovered": recovered,
            "chosen_leg": self.chosen_leg,
            "target_foothold_body": list(self.target_foothold_body) if self.target_foothold_body else None,
            "t_touchdown": _nan_if_none(self.t_touchdown),
            "adjust_time": _nan_if_none(self.adjust_time),
            "post_recovery_margin_mean": float(post.mean()) if post is not None else float("nan"),
            "post_recovery_margin_min": float(post.min()) if post is not None else float("nan"),
            "peak_foot_force": float(self.peak_foot_force),
            "qp_failures": int(self.qp_failures),
            "cone_drops": int(self.cone_drops),
            "qp_time_mean_us": 1e6 * self.qp_time_total / max(self.ticks, 1),
            "max_foot_slip": float(self.max_slip),
            "sim_error": self.sim_error,
            "fall_cause": self.fall_cause(fallen_at_end),
            "static_margin_min": float(self.static_min) if math.isfinite(self.static_min) else float("nan"),
            "final_static_margin": _nan_if_none(self.static_last),
            "slid": bool(self.t_slide is not None),
        }
        if self.extended:
            out.update(n_commands=len(self.commands), commands=[dict(c) for c in self.commands],
                       final_margin=_nan_if_none(self.final_margin),
                       min_margin_after_trigger=_nan_if_none(self.min_after_trigger))
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}


def job_score(job_progress: float, success: bool) -> float:
    """Issue #22's per-episode score in [0, 1]: the fraction of the robot's job done (steps completed of
    those scheduled, or the course walked), counted only when the robot ends standing where it stood
    (``success``: not fallen, not slid, no simulation error, statically stable on the last tick) — 0
    after a fall or a slide, whatever was done before it."""
    return float(job_progress) if success else 0.0


def with_job(scores: dict, job: dict, n_commands: int) -> dict:
    """An episode's scores with its job's (issue #22): ``job``, ``job_progress`` and the ground's own
    (steps or course), ``n_commands``, ``t_first_command`` and the ``score`` (:func:`job_score`)."""
    scores.update(job)
    scores["n_commands"] = n_commands
    scores["t_first_command"] = scores["t_detect"]
    scores["score"] = job_score(scores["job_progress"], scores["success"])
    return scores
