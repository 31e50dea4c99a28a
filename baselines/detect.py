"""``detect:NAME+paper``: any detector triggers the paper's recovery (§4) — detection and recovery end to end.

Every tick the detector (:mod:`hexatip_gym.detectors`, fed only the observation) scores the observation
and the paper's method keeps its eq. (15) margin history; on the first tick the score reaches the
detector's threshold, the paper's §4 decision (Table II leg, reachable foothold, eq. 15 time) is
commanded.  ``detect:fasm+paper`` is the paper's own trigger and so ``paper`` itself.
"""
from __future__ import annotations

from hexatip_gym.commands import NOOP
from hexatip_gym.detectors import make_detector
from hexatip_gym.method.paper_method import PaperMethod
from hexatip_gym.observation import ObservationReader

from .paper import decision_command

RECOVERIES = ("paper",)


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
        det, _ = parse(name)
        u = env.unwrapped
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

    def act(self, obs) -> dict:
        view = self.reader.read(obs)
        self.method.judgment.update(view.margin_deg)       # the eq. (15) history, whatever fires
        fired = self.detector.update(obs) >= self.detector.threshold
        if self.done or not fired or not view.swing_legs:
            return NOOP
        self.done = True
        self.decision = self.method.decide(view)
        return NOOP if self.decision is None else decision_command(self.decision)
