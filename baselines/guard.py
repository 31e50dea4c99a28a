"""``paper-guard``: ``paper-posture`` plus a per-tick *missed-touchdown* rule for walking (a rule of this
benchmark, not the paper's; docs/hard/guard/README.md).

**What it reads** (the robot's own knowledge only):

* its **gait schedule** — the :class:`~hexatip_gym.control.gait.TripodGait` the robot itself walks, a pure
  function of time (which legs it planned in stance now, and since when). It is read-only from the
  unwrapped env's ``driver.gait`` (the robot's own plan, set at reset); nothing else of the driver, the
  terrain or the simulator is read;
* its **clock**, counted in control ticks from the reset observation (which comes after the
  ``settle_s`` standing phase, ``round(settle_s / dt)`` ticks; checked against the env's time in
  tests/test_guard.py);
* its **contact estimate** from the observation: ``stance{n}``, which the walking gait sets when the
  leg's foot force sensor exceeds ``contact_threshold`` (200 N) during its touchdown search; and its
  encoder foot positions (``ObsView.feet_body``) for the posture direction.

**When it fires**: at the first tick where some leg, planned in stance since its latest planned
touchdown ``td`` (``gait.last_touchdown_s``), still carries no load (not in the stance set) at
``t − td ≥ GRACE_S`` — a missed touchdown: the foot went through the planned ground height and
kept searching downwards. Only while the policy has sent no command yet (a command freezes the gait,
after which planned stance legs legitimately hang), and once per episode.

**What it commands**: the missed leg itself — the only leg off the ground in the six-leg window,
so the only one a leg command may name — re-placed at foothold ``FOOTHOLD`` of its reachable region on
the fitted ground, swing ``SWING_S``, with the posture shifted away from the missing foot (towards the
centroid of the loaded feet, ``SHIFT_MAX``) and lowered ``LOWER_MAX`` (ramp ``POSTURE_S``). An accepted
leg command freezes the time-driven gait (HexapodWalk-v0), so the other tripod never lifts at the end of
the six-leg window and the robot keeps five (or, if the re-placed foot finds ground, six) loaded feet
instead of the two that §4.1–4.2 cannot handle. Constants: chosen on the ``cliff`` and ``cliff-paper``
suites (design), see the README.

On the standing env (HexapodTip-v0: no gait) the rule is disabled and :meth:`act` returns exactly what
``paper-posture`` returns (the same calls in the same order; the guard adds no state the base reads).
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.commands import LOWER_MAX, NOOP
from hexatip_gym.control.gait import MISSED_TOUCHDOWN_GRACE_S, missed_touchdown, reset_observation_time
from hexatip_gym.envs.multi_decision import GUARD_SWING_S, away_from_foot, posture_keys

from hexatip_gym.observation import ObservationReader

from .paper import PaperPosturePolicy

GRACE_S = MISSED_TOUCHDOWN_GRACE_S   # 0.13 s after the planned touchdown (design: ordinary touchdowns load by ≤ 0.10 s)
FOOTHOLD = (0.0, 0.0)     # (u, v) of the missed leg's reachable region
SWING_S = GUARD_SWING_S   # 0.8 s, the re-placing swing
POSTURE_S = 1.0           # s, the posture ramp (the paper-posture rule's)


class MissedTouchdownRule:
    """The guard itself, for any base policy: fed every tick with the base's command and the robot's view,
    it returns the command to send (the base's, or its own on a missed touchdown)."""

    def __init__(self, gait_of=None, t0: float = 0.0, dt: float = 0.02, grace_s: float = GRACE_S,
                 foothold=FOOTHOLD, swing_s: float = SWING_S, posture: bool = True):
        self._gait_of = gait_of          # () -> the robot's own TripodGait, or None (standing env)
        self._t0, self._dt = float(t0), float(dt)
        self.grace_s, self.foothold, self.swing_s, self.posture = float(grace_s), tuple(foothold), float(swing_s), posture
        self.log: list[dict] = []
        self.reset()

    def reset(self) -> None:
        self._k = 0
        self._commanded = False
        self.log = []

    def step(self, cmd: dict, view) -> dict:
        gait = self._gait_of() if self._gait_of is not None else None
        t = self._t0 + self._k * self._dt
        self._k += 1
        if gait is None:
            return cmd
        if cmd is not NOOP:
            self._commanded = True
            return cmd
        if self._commanded:
            return NOOP
        leg = missed_touchdown(gait, t, view.stance, self.grace_s)
        if leg is None:
            return NOOP
        self._commanded = True
        out = {"recover": 1, "leg": leg - 1, "foothold": np.array(self.foothold, np.float32),
               "swing_time": np.array([self.swing_s], np.float32)}
        if self.posture:
            out.update(posture_keys(away_from_foot(view.feet_body, view.stance, leg), LOWER_MAX, POSTURE_S))
        self.log.append({"t": round(t, 4), "rule": "missed_touchdown", "leg": leg})
        return out


def rule_for(env, **kw) -> MissedTouchdownRule:
    """The rule on ``env``: the robot's own gait schedule (``driver.gait``, read-only; None on the standing
    env) and its clock counted from the reset observation (after ``settle_s``)."""
    u = env.unwrapped
    t0 = reset_observation_time(u.control.settle_s, u.dt)
    return MissedTouchdownRule(gait_of=lambda: getattr(u.driver, "gait", None), t0=t0, dt=u.dt, **kw)


class PaperGuardPolicy(PaperPosturePolicy):
    name = "paper-guard"

    def __init__(self, obs_names, robot, env_rho: float, dt: float = 0.02, nearest: bool = False,
                 rule: MissedTouchdownRule | None = None, **method_kw):
        super().__init__(obs_names, robot, env_rho, dt, nearest=nearest, **method_kw)
        self.rule = rule if rule is not None else MissedTouchdownRule(dt=dt)

    @property
    def log(self) -> list[dict]:
        return self.rule.log

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.rule.reset()

    def _act_view(self, view) -> dict:
        return self.rule.step(super()._act_view(view), view)   # the base policy runs every tick, unchanged


class GuardedPolicy:
    """``guard:BASE``: any policy (``ppo:PATH``, ``paper``, …) with the missed-touchdown rule: the base
    runs every tick, unchanged; the rule acts only on a tick where the base sends nothing, before the
    base's first command (then the base goes on deciding; the env's ``max_recoveries`` counts both)."""

    def __init__(self, base, rule: MissedTouchdownRule, obs_names, robot):
        self.base, self.rule = base, rule
        self.reader = ObservationReader(obs_names, robot)
        self.name = f"guard:{getattr(base, 'name', type(base).__name__)}"

    @property
    def log(self) -> list[dict]:
        return list(getattr(self.base, "log", None) or []) + self.rule.log

    def reset(self, seed: int | None = None) -> None:
        self.base.reset(seed)
        self.rule.reset()

    def act(self, obs) -> dict:
        return self.rule.step(self.base.act(obs), self.reader.read(obs))
