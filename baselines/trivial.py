"""Trivial rules (issue #22): the bar every method must clear once the robot has a job.

Each reads only which legs are on the ground (the observation's stance flags) and acts from the first
tick, before any tilt has begun — they never detect anything. On the held-tripod task (``job: hold``)
such rules beat every method, because nothing asked the robot to keep doing anything; with a job
(``job: gait``, a walking course) the time they spend stopped is the job they do not do.

* ``crouch-t0``: lower the body by the posture action's maximum (:data:`LOWER_MAX`) at the first tick.
  A posture change needs the gait stopped (envs/commanding.py), so on a robot with a running gait it is
  refused and the rule is ``none``.
* ``legs-down-t0``: every lifted leg down to the centre of its reachable region (1 s swing), one after
  the other as the env accepts them (a new command waits for the previous leg's touchdown).
* ``crouch-legs-t0``: both: the first leg command carries the crouch.
* ``stop-walking``: the first leg the robot lifts, put down at once (walking: the first gait swing after
  the 3 s stand; on the deck: one of the lifted legs at the first tick) — a leg command stops the gait.
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.commands import LOWER_MAX, NOOP

SWING_S = 1.0          # s, the rules' swing time (the skeptic's rule of issue #22)
POSTURE_S = 1.0        # s, the crouch's ramp


def _leg_down(leg: int, crouch: bool) -> dict:
    a = {"recover": 1, "leg": int(leg), "foothold": np.zeros(2, np.float32),
         "swing_time": np.array([SWING_S], np.float32)}
    if crouch:
        a.update(posture=1, shift=np.zeros(2, np.float32), lower=np.array([LOWER_MAX], np.float32),
                 posture_time=np.array([POSTURE_S], np.float32))
    return a


class TrivialRule:
    """One of the rules above (``mode``): ``crouch``, ``legs``, ``crouch-legs`` or ``stop``."""

    MODES = ("crouch", "legs", "crouch-legs", "stop")

    def __init__(self, obs_names: list[str], mode: str, dt: float = 0.02):
        if mode not in self.MODES:
            raise ValueError(f"mode must be one of {self.MODES}, got {mode!r}")
        self.mode, self.dt = mode, dt          # dt: the control period, the rules' clock
        self.name = {"crouch": "crouch-t0", "legs": "legs-down-t0", "crouch-legs": "crouch-legs-t0",
                     "stop": "stop-walking"}[mode]
        self.i_stance = np.array([obs_names.index(f"stance{n}") for n in range(1, 7)])
        self.i_swinging = np.array([obs_names.index(f"swinging{n}") for n in range(1, 7)])
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.ticks = 0
        self.done: set[int] = set()       # legs commanded and landed (or given up on)
        self.current: int | None = None   # the leg commanded last, until it lands
        self.accepted = False             # seen swinging since it was commanded
        self.since = 0                    # ticks since it was first commanded

    def act(self, obs) -> dict:
        self.ticks += 1
        obs = np.asarray(obs)
        if self.mode == "crouch":
            return {**_leg_down(0, True), "recover": 0} if self.ticks == 1 else NOOP
        lifted = [int(i) for i in np.flatnonzero(obs[self.i_stance] < 0.5)]
        if self.current is not None:
            self.since += 1
            leg = self.current
            if leg in lifted and self.since * self.dt < SWING_S + POSTURE_S + 1.0:
                # re-sent until the env takes it (a new command waits for the previous leg's touchdown and
                # the posture ramp's end; an ignored one is not counted), then left to land
                self.accepted = self.accepted or bool(obs[self.i_swinging[leg]] > 0.5)
                return NOOP if self.accepted else _leg_down(leg, False)
            self.done.add(leg)            # landed, or given up on (its touchdown search failed)
            self.current = None
            if self.mode == "stop":
                return NOOP
        if self.mode == "stop" and self.done:
            return NOOP
        todo = [i for i in lifted if i not in self.done]
        if not todo:
            return NOOP
        self.current, self.since, self.accepted = todo[0], 0, False
        return _leg_down(todo[0], self.mode == "crouch-legs" and not self.done)
