"""Episode scores from hand-made timelines (pure Python, no MuJoCo)."""
import math

import pytest

from hexatip_gym.scoring import EpisodeScorer


def feed(sc, margins, dt=0.02, t0=0.0, fallen_at=None):
    for i, m in enumerate(margins):
        t = t0 + (i + 1) * dt
        sc.record(t, m, peak_force=1000.0 + i, qp_failed=(i == 3), qp_time=1e-4, fallen=fallen_at is not None and t >= fallen_at, slip=0.001 * i)


def test_no_intervention_fall():
    sc = EpisodeScorer(xi_f_deg=20.0)
    feed(sc, [30, 25, 21, 19.9, 10, 0, -5], fallen_at=0.14)
    s = sc.summary(fallen_at_end=True)
    assert s["t_onset"] == pytest.approx(0.08)            # first tick below ξ_f
    assert s["t_fall"] == pytest.approx(0.14)             # the episode itself is the no-intervention run
    assert s["would_fall"] and s["fallen"] and not s["success"] and not s["triggered"]
    assert s["detect_latency"] is None and s["lead_time"] is None and not s["false_alarm"]
    assert s["peak_foot_force"] == pytest.approx(1006.0) and s["qp_failures"] == 1
    assert s["max_foot_slip"] == pytest.approx(0.006)


def test_trigger_latency_lead_time_and_post_recovery_window():
    sc = EpisodeScorer(xi_f_deg=20.0, window_s=0.05)
    feed(sc, [30, 25, 19])                                 # onset at 0.06
    sc.on_trigger(0.06, leg=6, target_body=(-2.39, -1.9, -1.74), adjust_time=0.7)
    sc.on_counterfactual(t_onset_cf=0.06, t_fall_cf=0.5)
    feed(sc, [18], t0=0.06)                                # 0.08
    sc.t_touchdown = 0.08
    feed(sc, [35, 40, 41, 42, 43], t0=0.08)                # window 0.08..0.13 → margins 35, 40 (0.10, 0.12)
    s = sc.summary(fallen_at_end=False)
    assert s["detect_latency"] == pytest.approx(0.0) and s["lead_time"] == pytest.approx(0.44)
    assert s["recovered"] and s["success"] and not s["false_alarm"]
    assert s["post_recovery_margin_min"] == pytest.approx(35.0)
    assert s["post_recovery_margin_mean"] == pytest.approx(37.5)
    assert s["chosen_leg"] == 6 and s["target_foothold_body"] == [-2.39, -1.9, -1.74]


def test_early_trigger_counts_onset_from_the_counterfactual_and_false_alarm():
    sc = EpisodeScorer(xi_f_deg=20.0)
    feed(sc, [30, 29])
    sc.on_trigger(0.04, leg=2, target_body=(0, 1.9, -1.75), adjust_time=1.0)
    sc.on_counterfactual(t_onset_cf=0.9, t_fall_cf=None)   # would never have fallen
    s = sc.summary(fallen_at_end=False)
    assert s["t_onset"] == pytest.approx(0.9) and s["detect_latency"] == pytest.approx(0.04 - 0.9)
    assert s["false_alarm"] and not s["would_fall"] and s["lead_time"] is None
    assert not s["recovered"]                              # no touchdown recorded


def test_success_means_standing_where_it_stood():
    """Not fallen is not enough: a slide past SLIDE_M, or ending past the static limit, is no success."""
    from hexatip_gym.scoring import SLIDE_M

    def run(static_last, slip):
        sc = EpisodeScorer(xi_f_deg=20.0)
        feed(sc, [30, 29])
        sc.record_ground(0.02, static_margin=25.0, slip=0.0, torso_hit=False, fallen=False)
        sc.record_ground(0.04, static_margin=static_last, slip=slip, torso_hit=False, fallen=False)
        return sc.summary(fallen_at_end=False)

    ok = run(12.0, 0.5 * SLIDE_M)
    assert ok["success"] and not ok["slid"] and ok["final_static_margin"] == pytest.approx(12.0)
    slid = run(12.0, 1.5 * SLIDE_M)
    assert slid["slid"] and not slid["success"] and not slid["fallen"]
    teeter = run(-7.7, 0.0)                 # balancing on an edge past its static limit when time runs out
    assert not teeter["success"] and not teeter["fallen"] and teeter["static_margin_min"] == pytest.approx(-7.7)
    assert run(0.0, 0.0)["success"] is False                # exactly on the limit is not stable


def test_sim_error_is_not_success():
    sc = EpisodeScorer(xi_f_deg=20.0)
    feed(sc, [30])
    sc.sim_error = "physics diverged"
    s = sc.summary(fallen_at_end=False)
    assert not s["success"] and s["sim_error"] == "physics diverged"
    assert all(not (isinstance(v, float) and math.isnan(v)) for v in s.values())   # JSON-safe: None, not NaN


def test_snapshot_and_restore_are_independent_copies():
    sc = EpisodeScorer(xi_f_deg=20.0, window_s=1.0)
    feed(sc, [30, 25])
    sc.on_touchdown(0.04)
    snap = sc.snapshot()
    feed(sc, [10, 5], t0=0.04)
    after = sc.summary(fallen_at_end=False)
    assert sc.post_margins == [10, 5] and snap.post_margins == []
    sc.restore(snap)
    assert sc.post_margins == [] and sc.ticks == 2
    feed(sc, [10, 5], t0=0.04)
    assert sc.summary(fallen_at_end=False) == after and snap.post_margins == []
