"""``paper``: the paper's judgment and recovery (§3–§4) as a scripted policy.

A thin adapter over :class:`hexatip_gym.method.paper_method.PaperMethod`: it reads the robot's own
sensors from the observation (:mod:`hexatip_gym.observation`), runs the method, and turns its decision
into HexapodTip-v0's recovery command (leg, (u, v) of the env's reachable region, eq. 15 swing time).
``nearest=True`` is the ``table-nearest`` baseline (Table II leg, the reachable point nearest the foot).
``trigger``: a callable ``obs -> bool`` that fires the method in place of the FASM's ξ_f (the
``detect:DETECTOR+RECOVERY`` policies, baselines/detect.py); None: the paper's own trigger.

Issue #13 (multi-step recovery, env kwarg ``max_recoveries > 1``):

* ``paper-repeat`` (:class:`PaperRepeatPolicy`): the paper's judgment and method applied again after each
  touchdown of its adjustment leg, while the estimated margin stays below ξ_f (and a swing leg is left).
* ``paper-posture`` (:class:`PaperPosturePolicy`, a rule of this benchmark, not the paper's): each time
  ``paper-repeat`` fires it also commands the posture — the body shifted ``SHIFT_MAX`` away from the
  estimated tipping edge (towards the stance feet's centroid, in the body x–y plane) and lowered by
  ``LOWER_MAX``; with no swing leg left (a six-leg stance) it commands that posture alone, once.
"""
from __future__ import annotations


from hexatip_gym.commands import NOOP
from hexatip_gym.envs.multi_decision import away_from_edge, paper_command, posture_keys  # noqa: F401 (re-exported)
from hexatip_gym.method.paper_method import PaperMethod, RecoveryDecision
from hexatip_gym.observation import ObservationReader


decision_command = paper_command     # HexapodTip-v0's recovery command for a method decision


class PaperPolicy:
    name = "paper"

    def __init__(self, obs_names, robot, env_rho: float, dt: float = 0.02, nearest: bool = False,
                 trigger=None, **method_kw):
        self.reader = ObservationReader(obs_names, robot)
        self.method = PaperMethod(robot, env_rho, dt, nearest=nearest, **method_kw)
        self.trigger = trigger
        self._fired: bool | None = None           # this tick's trigger (None: the FASM's margin < ξ_f)

    @property
    def decision(self) -> RecoveryDecision | None:
        return self.method.decision

    def reset(self, seed: int | None = None) -> None:
        self.method.reset()

    def act(self, obs) -> dict:
        self._fired = None if self.trigger is None else bool(self.trigger(obs))
        return self._act_view(self.reader.read(obs))

    def _below(self, view) -> bool:
        """This tick's trigger: the detector's fire, or the estimated margin below ξ_f."""
        return view.margin_deg < self.method.cfg.xi_f_deg if self._fired is None else self._fired

    def _act_view(self, view) -> dict:
        if not self.method.observe(view, self._fired) or self.method.decision is None:
            return NOOP
        return decision_command(self.method.decision)


class PaperRepeatPolicy(PaperPolicy):
    name = "paper-repeat"

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._fired_with: int | None = None      # stance legs when the method last fired

    def _act_view(self, view) -> dict:
        m = self.method
        if m.done and self._fired_with is not None and len(view.stance_legs) > self._fired_with:
            m.done = False                       # the adjustment leg landed: judge again (history kept)
        fired = m.observe(view, self._fired)
        if fired:
            self._fired_with = len(view.stance_legs) if m.decision is not None else None
        if not fired or m.decision is None:
            return NOOP
        return decision_command(m.decision)


class PaperPosturePolicy(PaperRepeatPolicy):
    name = "paper-posture"

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._posture_only = False

    def _act_view(self, view) -> dict:
        cmd = super()._act_view(view)
        if cmd is not NOOP:
            d = self.method.decision
            return {**cmd, **posture_keys(away_from_edge(view.feet_body, view.stance_legs, d.axis))}
        if not view.swing_legs and not self._posture_only and self._below(view):
            self._posture_only = True            # no leg to move: the posture is all there is
            edge = view.tipping_axis            # the estimated minimum-margin edge
            return {**NOOP, **posture_keys(away_from_edge(view.feet_body, view.stance_legs, edge))}
        return NOOP
