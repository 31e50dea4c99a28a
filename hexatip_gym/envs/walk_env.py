"""``hexatip_gym/HexapodWalk-v0``: the 5 t hexapod walking with the §5.1 tripod gait on fixed ground.

:class:`~hexatip_gym.envs.base.HexapodEnv` on the :class:`~hexatip_gym.envs.gait_driver.GaitDriver`:
the same action (the recovery command), observation layout (``obs_names``), info keys, reward terms and
episode scores as :class:`~hexatip_gym.envs.tip_env.HexapodTipEnv`, so that every ``baselines`` policy
runs on it unchanged.  What differs:

* **Ground**: fixed boxes instead of the Stewart plate (:mod:`hexatip_gym.sim.terrain`): flat, or the
  unilateral cliff of §5.1 (the ground of one side ends at ``cliff_x`` and continues ``cliff_depth``
  lower).  ``info["platform_tilt_deg"]`` is then the ground tilt, 0; "fallen" is the body tilted past
  ``fall_tilt_deg`` from vertical, or torso–ground contact.
* **Gait** (:class:`~hexatip_gym.control.gait.TripodGait`, the paper's β = 14/24, 500 mm, T = 6 s, 3 s standing):
  every control tick the planned stance legs are force-controlled through the same
  :class:`~hexatip_gym.control.stance.StanceController` as standing (posture PD → eq. 16 wrench → QP →
  −Jᵀf), with moving foot references: each stance foot's reference moves backwards at the walking
  speed (velocity feed-forward), so the posture PD carries the body forward.  Swing legs are
  position-servoed along the gait's swing trajectory (inverse kinematics, eq. 1).
* **Touchdown**: at its planned touchdown a leg joins the stance set once its foot force exceeds
  ``contact_threshold``; until then it keeps lowering at ``press_speed`` for at most ``press_depth``
  (the tip env's touchdown search), then holds — a foot over the void never becomes a stance leg
  (``info["gait_events"]``: ``void_step`` when the search starts with the foot tip over the void,
  ``edge_caught`` when such a foot still lands seated on the edge (tip within ``edge_seat_tol`` of the
  top level) — the void step is then withdrawn; a foot that only grazes the edge corner further down
  joins the stance set on that contact but keeps its void step —,
  ``touchdown_failed``).
  The schedule is time-driven: the other tripod lifts off at its planned time whether or not the
  landing legs found ground (the robot has no terrain perception, like the paper's).
* **Recovery command**: accepted as in the tip env (a leg that is not in stance, foothold (u, v) on its
  reachable region of the fitted ground, quintic swing, touchdown search, stability cone); it *freezes*
  the gait: stance feet stop moving (the body stops), the other swing legs hold where they are.  The
  counterfactual no-intervention rollout (scores' ``t_fall``, lead time, false alarm) keeps walking.

Scenarios (:mod:`hexatip_gym.scenarios`): a :class:`WalkScenario`, a dict of its fields, a named
one (``walk-straight``, ``walk-diagonal``, ``walk-payload``, ``cliff-paper``) or the randomized suite
``"cliff"`` (drawn per reset from the env's generator, like ``"random"`` in the tip env).

Extra info keys: ``body_pos`` (torso origin, world), ``heading_deg`` (body yaw), ``gait_modes``
(per leg: stance / swing / search / hold / recovery), ``gait_frozen``; extra scores:
``t_void_step`` / ``void_leg`` (first planned touchdown over the void) and ``distance_m``.
"""
from __future__ import annotations

from typing import Any

from hexatip_gym.envs.base import HexapodEnv
from hexatip_gym.envs.gait_driver import GaitDriver
from hexatip_gym.scenarios import WalkScenario


class HexapodWalkEnv(HexapodEnv):
    def __init__(self, scenario: WalkScenario | dict | str | None = "walk-straight", **kwargs: Any):
        super().__init__(GaitDriver, scenario, **kwargs)
