"""``hexatip_gym/HexapodTip-v0``: the 5 t hexapod on the tilting Stewart platform (§5.2).

:class:`~hexatip_gym.envs.base.HexapodEnv` on the :class:`~hexatip_gym.envs.platform.PlatformDriver`.

One ``step`` is one control tick (0.02 s, §5.1).  The robot holds its stance set while the plate tilts
per the scenario.  The action is a *recovery command* so that a policy can both judge and recover:

``Dict(recover=Discrete(2), leg=Discrete(6), foothold=Box(-1, 1, (2,)), swing_time=Box(0.2, 4.0, (1,)))``

* ``recover = 0``: do nothing (the other fields are ignored);
* ``recover = 1``: swing leg ``leg + 1`` (1..6) to the foothold ``(u, v)`` of its reachable region on
  the fitted ground (§4.2, eqs. 10–13: u along body x, −1 rear … +1 front; v across, −1 the −y side …
  +1 the +y side) along a quintic in ``swing_time`` seconds, then lower it until contact; it then
  joins the stance set.  One recovery per episode; later commands are ignored (``info["command"]``).
  Choosing a stance leg is rejected without effect and flagged in ``info["action_rejected"]``.
  A malformed action (wrong keys, NaN, out of the space) raises ``ValueError``.
* Issue #13 (kwargs ``max_recoveries=1``, ``posture_action=False``): up to ``max_recoveries`` commands
  per episode, each accepted once the previous leg has touched down (or its search failed) and a
  posture ramp has ended; optional keys ``posture``/``shift``/``lower``/``posture_time``
  (:mod:`hexatip_gym.commands`) move the stance controller's posture reference (eq. 16) — the body
  shifted over the feet and lowered, scaled to what the stance legs reach — alone or with a leg
  move.  Each command's effect is in ``info`` (``command``, ``commands_left``, ``posture_applied``,
  ``posture_scale``, ``posture_done``, ``touchdown``); the scores then add ``n_commands``, ``commands``,
  ``final_margin``, ``min_margin_after_trigger``.

Observation: a flat float32 vector whose layout is ``env.unwrapped.obs_names`` (its named blocks:
``env.unwrapped.layout``) — the robot's own sensors (IMU quaternion, gyro, accelerometer; 18 joint
positions and velocities; 6 foot forces in the body frame in units of the nominal weight m·g),
estimated contact flags, stance and swing flags, the estimated FASM margin (deg) and the estimated
tipping axis as a 6-vector of leg indicators.  With
``privileged=True`` the true margin, CoG (world), platform tilt (deg) and per-leg true contact flags
are appended.  Ground truth is always in ``info`` (world frame, SI, degrees).

Loose cargo (issue #13, ``Scenario.cargo_*``; only when ``cargo_mass > 0``): a crate sliding on the deck
(Coulomb friction ``cargo_friction``, stopped by the deck's rim, lashed until ``cargo_release_s``).  The
true CoG (``info["cog"]``, the true FASM, the static margin, the privileged ``cog``) includes it;
``info["cargo_offset_m"]`` is its CoM in the torso frame and ``info["cargo_lashed"]`` whether the lashing
still holds, and the scores add ``cargo_shift_m`` (how far it slid).  The robot's own estimate is not told
the crate or where it is (the mass it weighs while settling includes it).

Reward (Gymnasium MuJoCo convention: the terms are ``info["reward_<name>"]`` and sum to the reward):
``margin = w_margin · clip(S_true/45°, −1, 1)`` every tick, ``fall = −w_fall`` on the tick the robot
falls, ``command = −w_command`` on the tick a recovery is commanded.

``terminated`` when the robot has fallen (body tilted past ``fall_tilt_deg`` relative to the plate, or
torso–plate contact); ``truncated`` at the scenario's end or on a simulation failure
(``info["sim_error"]``).  Episode scores (see :mod:`hexatip_gym.scoring`) are in ``info["scores"]`` on
the last step.
"""
from __future__ import annotations

from typing import Any

from hexatip_gym.envs.base import HexapodEnv
from hexatip_gym.envs.platform import PlatformDriver
from hexatip_gym.scenarios import Scenario


class HexapodTipEnv(HexapodEnv):
    def __init__(self, scenario: Scenario | dict | str | None = "climb-135", **kwargs: Any):
        super().__init__(PlatformDriver, scenario, **kwargs)
