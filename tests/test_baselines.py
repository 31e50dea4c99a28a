"""Scripted baselines end to end on fast versions of the §5.2 cases, and their config validation."""
import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy

PAPER_TARGET = {6: (-2.390, -1.908, -1.741), 2: (0.0, 1.894, -1.783)}
FAST = dict(tilt_rate_deg_s=4.0, tilt_ramp_s=0.3, tilt_start_s=1.0, hold_s=2.5)
# past the 1-3-5 tripod's static tipping limit on a climb (36.8° with the stance legs' gravity
# compensation, numerics v2: benchmarks/check_physics.py --roll) and short of sliding (atan 0.8 = 38.7°)
CLIMB_PEAK = -38.0


def episode(policy_name, scenario, **kw):
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=scenario)
    obs, _ = env.reset(seed=0)
    pol = make_policy(policy_name, env, **kw)
    pol.reset(0)
    while True:
        obs, _, term, trunc, info = env.step(pol.act(obs))
        if term or trunc:
            return info["scores"], pol


def test_paper_policy_climbing_picks_leg_6_near_the_papers_foothold_and_recovers():
    s, pol = episode("paper", dict(FAST, name="climb", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=CLIMB_PEAK))
    assert s["chosen_leg"] == 6 and pol.decision.rule == "table"
    assert np.linalg.norm(np.array(s["target_foothold_body"]) - PAPER_TARGET[6]) < 0.15
    assert s["would_fall"] and s["success"] and s["recovered"] and not s["false_alarm"]
    assert s["post_recovery_margin_min"] > 30.0                 # paper: ≈ 40° after leg 6 lands
    assert s["lead_time"] > s["adjust_time"] > 0


def test_geometric_rule_and_table_nearest_pick_the_same_leg():
    sc = dict(FAST, name="climb", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=CLIMB_PEAK)
    s_geo, pol = episode("paper", sc, leg_rule="geometric")
    assert s_geo["chosen_leg"] == 6 and pol.decision.rule == "geometric"
    s_near, _ = episode("table-nearest", sc)
    assert s_near["chosen_leg"] == 6


def test_oracle_tries_every_candidate_and_recovers():
    sc = dict(FAST, name="climb", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=CLIMB_PEAK)
    s, pol = episode("oracle", sc, grid=(-1.0, 1.0), swing_times=(0.6,))
    assert pol.rollouts == 3 * 2 * 2 * 1
    assert s["success"] and s["chosen_leg"] == 6
    best = max(pol.last_scores, key=pol.last_scores.get)      # (leg, u, v, swing time) → min margin
    assert best[0] == s["chosen_leg"] and np.isfinite(pol.last_scores[best])
    assert s["post_recovery_margin_min"] == pytest.approx(pol.last_scores[best], abs=1e-9)  # exact replay


@pytest.mark.parametrize("kw, match", [({"rho": 1.0}, "rho"), ({"xi_f_deg": -1.0}, "xi_f"),
                                       ({"varkappa": 1.5}, "varkappa"), ({"leg_rule": "nope"}, "leg_rule")])
def test_bad_method_constants_are_refused(kw, match):
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=dict(FAST, name="x", tilt_peak_deg=5.0))
    with pytest.raises(ValueError, match=match):
        make_policy("paper", env, **kw)


def test_untrackable_stability_cone_is_dropped_counted_and_harmless():
    """λ → 0 shrinks the §4.3 cone to its axis: the QP cannot balance the body inside it, so each such
    tick is re-solved without the cone and counted; the recovery itself is unaffected."""
    sc = dict(FAST, name="climb", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=CLIMB_PEAK)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, cone_lambda=1e-3)
    obs, _ = env.reset(seed=0)
    pol = make_policy("paper", env)
    statuses = set()
    while True:
        obs, _, term, trunc, info = env.step(pol.act(obs))
        statuses.add(info["cone_status"])
        if term or trunc:
            break
    s = info["scores"]
    assert s["cone_drops"] > 0 and statuses & {"untrackable-dropped", "collapsed-dropped", "infeasible-dropped"}
    assert s["success"] and s["qp_failures"] == 0
