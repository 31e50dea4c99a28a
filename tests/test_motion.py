"""Platform motion beyond ramps (hexatip_gym.sim.motion) and the scenario fields that drive it."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from hexatip_gym.scenarios import Scenario, _draw, suite_scenarios
from hexatip_gym.sim.motion import MotionProfile
from hexatip_gym.sim.stewart import PlatformPoseError, StewartGeometry, TiltProfile

RAMP = TiltProfile(azimuth_deg=30.0, rate_deg_s=2.0, peak_deg=-20.0, start_s=1.0, ramp_s=0.5)
ALL = MotionProfile(RAMP, sine=(6.0, 5.0, 120.0, 40.0), jolt=(4.0, 15.0, 0.3, 250.0),
                    random=(2.0, 0.05, 0.4, 7), end_s=12.0)


def _skew_inv(W):
    return np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2


@pytest.mark.parametrize("t", [0.3, 1.2, 2.7, 4.1, 4.25, 6.0, 9.9, 13.0])
def test_omega_matches_finite_differences_and_R_is_a_rotation(t):
    R, w = ALL.pose(t)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
    h = 1e-6
    Rd = (ALL.pose(t + h)[0] - ALL.pose(t - h)[0]) / (2 * h)
    W = Rd @ R.T
    assert np.allclose(W, -W.T, atol=1e-6)                    # Ṙ Rᵀ is skew
    assert np.allclose(_skew_inv(W), w, atol=1e-6)            # ... and equals [ω]×


def test_rotation_is_a_tilt_about_a_horizontal_axis():
    for t in np.linspace(0, 14, 57):
        R, _ = ALL.pose(float(t))
        ang = math.degrees(math.acos(R[2, 2]))
        assert ang == pytest.approx(ALL.angle_deg(float(t)), abs=1e-9)
        assert R[0, 1] == pytest.approx(R[1, 0], abs=1e-12)   # exp of a horizontal rotation vector


def test_ramp_only_motion_equals_the_tilt_profile():
    mp = MotionProfile(RAMP)
    for t in np.linspace(0, 15, 31):
        R1, w1 = RAMP.pose(float(t))
        R2, w2 = mp.pose(float(t))
        assert np.allclose(R1, R2, atol=1e-12) and np.allclose(w1, w2, atol=1e-12)
    assert mp.end_time() == RAMP.end_time()


def test_jolt_offsets_the_angle_by_rate_times_duration():
    level = TiltProfile(azimuth_deg=0.0, rate_deg_s=1.0, peak_deg=0.0)
    mp = MotionProfile(level, jolt=(2.0, 10.0, 0.3, 90.0))
    assert mp.angle_deg(1.9) == 0.0
    assert mp.angle_deg(5.0) == pytest.approx(3.0)
    assert np.allclose(mp.pose(2.1)[1], [0.0, math.radians(10.0), 0.0])
    assert np.allclose(mp.pose(2.5)[1], 0.0)
    assert mp.end_time() == pytest.approx(2.3)


def test_sine_and_random_start_level_and_at_rest():
    R, w = ALL.pose(0.0)
    assert np.allclose(R, np.eye(3)) and np.allclose(w, 0.0)


def test_random_motion_rms_and_seed():
    level = TiltProfile(azimuth_deg=0.0, rate_deg_s=1.0, peak_deg=0.0)
    a = MotionProfile(level, random=(3.0, 0.05, 0.3, 1), fade_s=0.0)
    ang = np.array([a.angle_deg(float(t)) for t in np.arange(0, 400, 0.1)])
    assert math.sqrt(np.mean(ang ** 2)) == pytest.approx(3.0, rel=0.2)
    b = MotionProfile(level, random=(3.0, 0.05, 0.3, 2), fade_s=0.0)
    assert a.angle_deg(10.0) != b.angle_deg(10.0)
    assert a.angle_deg(10.0) == MotionProfile(level, random=(3.0, 0.05, 0.3, 1), fade_s=0.0).angle_deg(10.0)


def test_validate_refuses_an_unreachable_motion():
    geom = StewartGeometry()
    ALL.validate(geom)
    big = MotionProfile(TiltProfile(azimuth_deg=90.0, rate_deg_s=3.0, peak_deg=45.0, start_s=1.0),
                        sine=(10.0, 6.0, 90.0, 0.0), end_s=20.0)
    with pytest.raises(PlatformPoseError, match="MotionProfile at t"):
        big.validate(geom)


def test_default_scenario_profile_is_the_plain_tilt_profile():
    sc = Scenario()
    p = sc.profile()
    assert type(p) is TiltProfile
    assert p == TiltProfile(azimuth_deg=90.0, rate_deg_s=1.5, peak_deg=-30.0, start_s=3.0, ramp_s=0.5)
    assert not any(s.has_extra_motion for s in suite_scenarios("random") + suite_scenarios("paper6"))
    m = Scenario(sine_amplitude_deg=3.0).profile()
    assert isinstance(m, MotionProfile) and m.horizon_s == pytest.approx(m.end_time() + sc.hold_s)


def test_gated_draws():
    rng = np.random.default_rng(0)
    assert _draw("x", {"p": 0.0, "draw": [1.0, 2.0]}, rng) == 0.0
    assert 1.0 <= _draw("x", {"p": 1.0, "draw": [1.0, 2.0]}, rng) <= 2.0
    assert _draw("x", {"p": 0.0, "draw": [1.0, 2.0], "else": 5.0}, rng) == 5.0
    with pytest.raises(ValueError):
        _draw("x", {"q": 1.0}, rng)


def test_unreachable_draws_are_redrawn(tmp_path):
    spec = {"seed": 3, "episodes": 6, "unreachable": "redraw",
            "distribution": {"stance": ["all"], "tilt_peak_deg": [40.0, 48.0], "tilt_azimuth_deg": [0.0, 360.0],
                             "sine_amplitude_deg": [2.0, 9.0], "motion_end_s": 10.0}}
    path = tmp_path / "reach.yaml"
    path.write_text(yaml.safe_dump(spec))
    scs = suite_scenarios(str(path))
    geom = StewartGeometry()
    for sc in scs:
        sc.profile().validate(geom)
    assert scs == suite_scenarios(str(path))                        # deterministic
    spec.pop("unreachable")
    path.write_text(yaml.safe_dump(spec))
    raw = suite_scenarios(str(path))
    bad = 0
    for sc in raw:
        try:
            sc.profile().validate(geom)
        except PlatformPoseError:
            bad += 1
    assert bad > 0                         # without re-drawing some draws are unreachable
    assert [s.seed for s in raw] != [s.seed for s in scs]


def test_every_randomized_suite_redraws_unreachable_platform_poses():
    """A held-out draw (`--seed`) must never hand an episode a pose the Stewart platform cannot reach
    (hard@1-sixleg-007 did: 49.7° at azimuth 195° puts actuator 6 at 14.0004 m > l_max 14 m)."""
    from hexatip_gym.scenarios import available_suites, load_suite_file
    for name in available_suites():
        spec = load_suite_file(name)
        if ("distribution" in spec or "families" in spec) and spec.get("env") != "walk":   # walking: no plate
            assert spec.get("unreachable") == "redraw", name


def test_beyond_friction_draws_are_redrawn(tmp_path):
    """``beyond_friction: redraw``: no draw tilts the plate past atan μ; the others are the same draws."""
    import math

    from hexatip_gym.scenarios import BeyondFrictionError, check_friction_feasible
    dist = {"stance": ["135"], "tilt_peak_deg": [20.0, 45.0], "tilt_azimuth_deg": [0.0, 360.0],
            "friction": [0.5, 1.0]}
    spec = {"seed": 5, "episodes": 30, "distribution": dist}
    path = tmp_path / "fric.yaml"
    path.write_text(yaml.safe_dump(spec))
    raw = suite_scenarios(str(path))
    steep = [s for s in raw if s.tilt_peak_deg > math.degrees(math.atan(s.friction))]
    assert steep                                                    # the plain draw has steep ones
    with pytest.raises(BeyondFrictionError):
        check_friction_feasible(steep[0])
    path.write_text(yaml.safe_dump({**spec, "beyond_friction": "redraw"}))
    kept = suite_scenarios(str(path))
    assert all(s.tilt_peak_deg <= math.degrees(math.atan(s.friction)) for s in kept)
    assert kept == suite_scenarios(str(path))                       # deterministic
    same = [a == b for a, b in zip(raw, kept)]
    assert sum(same) == len(raw) - len(steep)                       # only the steep draws changed


def test_unknown_suite_keys_are_errors(tmp_path):
    good = {"seed": 1, "episodes": 2, "distribution": {"stance": ["135"]}}
    for bad, msg in (({**good, "beyond_fricton": "redraw"}, "unknown suite key"),
                     ({**good, "unreachable": "ignore"}, "must be 'redraw'"),
                     ({"seed": 1, "distribution": {}, "families": [{"name": "a", "episodes": 1, "distribution": {},
                                                                   "weight": 2}]}, "unknown family key")):
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump(bad))
        with pytest.raises(ValueError, match=msg):
            suite_scenarios(str(path))


def test_a_walking_family_in_a_plate_suite(tmp_path):
    """Issue #13: a family of another env (hard's walking ``cliff``) draws from its own distribution and
    defaults; appending it leaves every plate family's draws, names and seeds unchanged."""
    from hexatip_gym.envs.decision_env import standing_only
    from hexatip_gym.scenarios import Scenario, WalkScenario
    plate = {"seed": 3, "beyond_friction": "redraw", "defaults": {"hold_s": 2.0},
             "distribution": {"tilt_start_s": [1.0, 2.0], "friction": [0.7, 1.0]},
             "families": [{"name": "a", "episodes": 3, "distribution": {"tilt_peak_deg": [20.0, 30.0]}}]}
    walk = {"name": "w", "episodes": 2, "env": "walk", "defaults": {"terrain": "cliff", "walk_cycles": 4},
            "distribution": {"cliff_x": [3.0, 6.0], "cliff_side": ["left", "right"]}}
    path = tmp_path / "mixed.yaml"
    path.write_text(yaml.safe_dump(plate))
    before = suite_scenarios(str(path))
    path.write_text(yaml.safe_dump({**plate, "families": plate["families"] + [walk]}))
    after = suite_scenarios(str(path))
    assert after[:3] == before and all(isinstance(s, Scenario) for s in before)
    assert [type(s) for s in after[3:]] == [WalkScenario, WalkScenario]
    assert [s.name for s in after[3:]] == ["mixed-w-000", "mixed-w-001"]
    assert all(3.0 <= s.cliff_x <= 6.0 and s.walk_cycles == 4 and s.terrain == "cliff" for s in after[3:])
    assert standing_only(after) == before                            # the standing envs' fixed lists and pools
    with pytest.raises(ValueError, match="walking families must come after"):
        standing_only(after[3:] + after[:3])
    for fam, msg in ((dict(walk, env="swim"), "suite kind"), (dict(walk, env="tilt"), "own defaults only")):
        path.write_text(yaml.safe_dump({**plate, "families": plate["families"] + [fam]}))
        with pytest.raises(ValueError, match=msg):
            suite_scenarios(str(path))


def test_a_suite_file_is_read_again_when_it_changes_and_callers_get_their_own_copy(tmp_path):
    """load_suite_file parses a file once per content: an edit (even of the same size) is seen at once,
    and changing a returned spec changes nothing for the next caller."""
    from hexatip_gym.scenarios import load_suite_file
    path = tmp_path / "edit.yaml"
    spec = {"seed": 1, "episodes": 3, "distribution": {"stance": ["135"], "tilt_peak_deg": [20.0, 30.0]}}
    path.write_text(yaml.safe_dump(spec))
    first = load_suite_file(str(path))
    first["distribution"]["tilt_peak_deg"][0] = 99.0                 # a caller changes its copy
    assert load_suite_file(str(path))["distribution"]["tilt_peak_deg"] == [20.0, 30.0]
    path.write_text(yaml.safe_dump({**spec, "seed": 2}))              # same size, at once
    assert load_suite_file(str(path))["seed"] == 2
    assert [s.seed for s in suite_scenarios(str(path))] != [s.seed for s in _fresh(spec, tmp_path)]


def _fresh(spec, tmp_path):
    path = tmp_path / "fresh.yaml"
    path.write_text(yaml.safe_dump(spec))
    return suite_scenarios(str(path))
