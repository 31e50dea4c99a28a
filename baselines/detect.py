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

from hexatip_gym.detectors import make_detector

from .paper import PaperPolicy, PaperPosturePolicy

RECOVERIES = {"paper": PaperPolicy, "paper-posture": PaperPosturePolicy}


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
    """RECOVERY's policy (baselines/paper.py) with DETECTOR's fire as its trigger: the detector scores
    every observation (its state advances every tick, whatever the policy does with the fire)."""

    def __init__(self, env, name: str):
        det, self.recovery = parse(name)
        u = env.unwrapped
        if self.recovery == "paper-posture" and not getattr(u, "posture_action", False):
            raise ValueError(f"{name}: the posture needs an env made with posture_action=True (as hard.yaml)")
        self.name = name
        self.detector = make_detector(det, u.obs_names, u.robot, u.dt)
        self.policy = RECOVERIES[self.recovery](u.obs_names, u.robot, env_rho=u.rho, dt=u.dt, trigger=self._fires)

    def _fires(self, obs) -> bool:
        return self.detector.update(obs) >= self.detector.threshold

    @property
    def decision(self):
        return self.policy.decision

    def reset(self, seed: int | None = None) -> None:
        self.detector.reset()
        self.policy.reset(seed)

    def act(self, obs) -> dict:
        return self.policy.act(obs)
