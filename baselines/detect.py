"""``detect:NAME+RECOVERY``: any detector triggers a scripted recovery — detection and recovery end to end.

Every tick the detector (:mod:`hexatip_gym.detectors`, fed only the observation) scores the observation
and the paper's method keeps its eq. (15) margin history.

* ``+paper``: on the first tick the score reaches the detector's threshold, the paper's §4 decision
  (Table II leg, reachable foothold, eq. 15 time) is commanded.  ``detect:fasm+paper`` is the paper's own
  trigger and so ``paper`` itself.
* ``+paper-posture``: the recovery track's best scripted method (:class:`baselines.paper.PaperPosturePolicy`)
  with the detector as its trigger: each time the detector fires (again after the adjustment leg has
  landed) the paper's decision plus the posture shifted away from the tipping edge and lowered; with no
  swing leg left, that posture alone, once.  ``detect:fasm+paper-posture`` is ``paper-posture`` itself.
"""
from __future__ import annotations

from hexatip_gym.commands import NOOP
from hexatip_gym.detectors import make_detector
from hexatip_gym.method.paper_method import PaperMethod
from hexatip_gym.observation import ObservationReader

from .paper import away_from_edge, decision_command, posture_keys

RECOVERIES = ("paper", "paper-posture")


def parse(name: str) -> tuple[str, str]:
    """``detect:learned+paper`` → ("learned", "paper"), ``detect:pkg.mod:make+paper`` → ("pkg.mod:make", "paper");
    ValueError for anything else."""
    body = name[len("detect:"):] if name.startswith("detect:") else ""
    det, _, rec = body.rpartition("+")          # a plug-in path may hold a "+" itself
    from hexatip_gym.detectors import available_detectors, check_detector
    try:
        if rec not in RECOVERIES:
            raise ValueError(f"recovery {rec!r}")
        check_detector(det)                  # a built-in, installed or MODULE:FACTORY detector
    except ValueError as e:
        raise ValueError(f"{name!r}: expected detect:DETECTOR+RECOVERY with DETECTOR in {available_detectors()} "
                         f"or MODULE:FACTORY and RECOVERY in {list(RECOVERIES)} ({e})") from None
    return det, rec


class DetectPolicy:
    def __init__(self, env, name: str):
        det, self.recovery = parse(name)
        u = env.unwrapped
        if self.recovery == "paper-posture" and not getattr(u, "posture_action", False):
            raise ValueError(f"{name}: the posture needs an env made with posture_action=True (as hard.yaml)")
        self.name = name
        self.detector = make_detector(det, u.obs_names, u.robot, u.dt)
        self.reader = ObservationReader(u.obs_names, u.robot)
        self.method = PaperMethod(u.robot, u.rho, u.dt)
        self.done = False
        self.decision = None

    def reset(self, seed: int | None = None) -> None:
        self.detector.reset()
        self.method.reset()
        self.done, self.decision = False, None
        self._fired_with: int | None = None         # stance legs when it last fired (paper-posture re-arms)
        self._posture_only = False

    def act(self, obs) -> dict:
        view = self.reader.read(obs)
        self.method.judgment.update(view.margin_deg)       # the eq. (15) history, whatever fires
        fired = self.detector.update(obs) >= self.detector.threshold
        if self.recovery == "paper-posture":
            return self._posture_act(view, fired)
        if self.done or not fired or not view.swing_legs:
            return NOOP
        self.done = True
        self.decision = self.method.decide(view)
        return NOOP if self.decision is None else decision_command(self.decision)

    def _posture_act(self, view, fired: bool) -> dict:
        """PaperPosturePolicy's rule with this trigger (the same branches in the same order)."""
        if self.done and self._fired_with is not None and len(view.stance_legs) > self._fired_with:
            self.done = False                       # the adjustment leg landed: judge again
        if fired and not self.done and view.swing_legs:
            self.done = True
            self.decision = self.method.decide(view)
            self._fired_with = len(view.stance_legs) if self.decision is not None else None
            if self.decision is not None:
                edge = away_from_edge(view.feet_body, view.stance_legs, self.decision.axis)
                return {**decision_command(self.decision), **posture_keys(edge)}
            return NOOP
        if fired and not view.swing_legs and not self._posture_only:
            self._posture_only = True               # no leg to move: the posture is all there is
            return {**NOOP, **posture_keys(away_from_edge(view.feet_body, view.stance_legs, view.tipping_axis))}
        return NOOP
