"""Tripod gait (§5.1) and terrain: schedule, six-leg windows, swing boundary conditions, stride — by hand."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexatip_gym.control.gait import TripodGait, _blend
from hexatip_gym.params import RobotParams
from hexatip_gym.sim.terrain import Terrain

NOM = RobotParams().nominal_feet_body()
A, B = [0, 2, 4], [1, 3, 5]          # indices of legs 1-3-5 and 2-4-6


def test_paper_defaults_and_derived_speeds():
    g = TripodGait()
    assert g.duty_factor == pytest.approx(14 / 24) and g.step_length == 0.5 and g.cycle_s == 6.0 and g.stand_s == 3.0
    assert g.speed == pytest.approx(0.5 / 6)                 # stride: body advance per cycle / T
    assert g.stroke == pytest.approx(14 / 24 * 0.5)          # R = β S
    assert g.swing_s == pytest.approx(2.5) and g.six_leg_s == pytest.approx(0.5)
    s = TripodGait(step_length_means="stroke")
    assert s.speed == pytest.approx(0.5 / (14 / 24 * 6)) and s.stroke == pytest.approx(0.5)


@pytest.mark.parametrize("t, stance", [
    (0.0, "111111"), (3.0, "111111"), (3.49, "111111"),      # standing, then the opening six-leg window
    (3.5, "010101"), (5.99, "010101"),                        # A (1-3-5) swings 3.5–6
    (6.0, "111111"), (6.49, "111111"),                        # six-leg window 6–6.5
    (6.5, "101010"), (8.99, "101010"),                        # B (2-4-6) swings 6.5–9
    (9.0, "111111"), (9.4, "111111"),                         # paper: six legs at 9.4 s
    (9.5, "010101"), (11.91, "010101"),                       # paper: 11.91 s, just before A lands
    (21.0, "111111"), (21.49, "111111"), (21.5, "010101"),    # B (with leg 4) lands at 21 s (paper: 21.06 s)
])
def test_phase_timing_by_hand(t, stance):
    g = TripodGait()
    assert "".join(str(int(x)) for x in g.in_stance(t)) == stance


@settings(max_examples=25, deadline=None)
@given(beta=st.floats(0.5, 0.95), T=st.floats(1.0, 10.0), stand=st.floats(0.0, 3.0))
def test_tripods_move_together_and_six_leg_windows_iff_beta_above_half(beta, T, stand):
    g = TripodGait(duty_factor=beta, cycle_s=T, stand_s=stand)
    ts = stand + np.linspace(0.0, 3 * T, 1201)
    six = 0
    for t in ts:
        s = g.in_stance(t)
        assert s[A].all() or not s[A].any()            # a tripod is all in or all out
        assert s[B].all() or not s[B].any()
        assert s.sum() >= 3                           # never fewer than three feet
        six += int(s.all())
    frac = six / len(ts)
    assert frac == pytest.approx(2 * (beta - 0.5), abs=0.012)   # two windows of (β − ½) T per cycle
    assert (len(g.six_leg_windows(stand + 3 * T)) > 0) == (g.six_leg_s > 0)


def test_beta_half_has_no_six_leg_window():
    g = TripodGait(duty_factor=0.5)
    assert g.six_leg_windows(60.0) == []
    assert not any(g.in_stance(t).all() for t in np.linspace(3.0 + 1e-6, 30.0, 5001))


@settings(max_examples=20, deadline=None)
@given(beta=st.floats(0.5, 0.9), S=st.floats(0.1, 0.8), T=st.floats(2.0, 10.0), psi=st.floats(-40.0, 40.0),
       meaning=st.sampled_from(["stride", "stroke"]))
def test_swing_boundaries_continuous_with_zero_ground_velocity(beta, S, T, psi, meaning):
    """At lift-off and touchdown the swing foot joins the stance foot: same position, same body-frame
    velocity (−v e, i.e. zero velocity over the ground), zero lift; the lift peaks at mid-swing."""
    g = TripodGait(duty_factor=beta, step_length=S, cycle_s=T, direction_deg=psi, step_length_means=meaning)
    e = g.direction
    for leg in (1, 4):                                  # one leg of each tripod
        for k in (0, 1, 2):
            lo = g.first_liftoff_s(leg) + k * T
            td = lo + g.swing_s
            eps = 1e-7
            for t_edge, t_body in ((lo, lo - eps), (td, td + eps)):   # the body speed while the foot is down
                p0, v0 = g.foot_reference(t_edge - eps, NOM)
                p1, v1 = g.foot_reference(t_edge + eps, NOM)
                i = leg - 1
                assert np.allclose(p0[i], p1[i], atol=1e-5)
                assert np.allclose(v0[i], v1[i], atol=1e-4)
                assert np.allclose(v1[i], -g.body_speed_at(t_body) * e, atol=1e-4)   # ground velocity 0
                assert p1[i, 2] == pytest.approx(NOM[i, 2], abs=1e-6)
            pm, _ = g.foot_reference(lo + 0.5 * g.swing_s, NOM)
            assert pm[leg - 1, 2] == pytest.approx(NOM[leg - 1, 2] + g.lift_height, abs=1e-9)


@pytest.mark.parametrize("meaning", ["stride", "stroke"])
@pytest.mark.parametrize("psi", [0.0, 25.0])
def test_stride_equals_step_length(meaning, psi):
    """Each foot moves over the ground by the body's advance per cycle between two touchdowns; with
    "stride" that is the step length, with "stroke" the stance travel relative to the body is."""
    g = TripodGait(step_length_means=meaning, direction_deg=psi)
    for leg in range(1, 7):
        td1 = g.first_liftoff_s(leg) + g.swing_s + g.cycle_s     # a steady-state touchdown
        td2 = td1 + g.cycle_s
        world = [g.body_displacement(t) + g.foot_reference(t + 1e-9, NOM)[0][leg - 1] for t in (td1, td2)]
        stride = np.linalg.norm(world[1] - world[0])
        assert stride == pytest.approx(g.speed * g.cycle_s, rel=1e-6)
        travel = (g.foot_reference(td1 + 1e-9, NOM)[0][leg - 1] - g.foot_reference(td1 + g.duty_factor * g.cycle_s - 1e-9, NOM)[0][leg - 1])
        assert np.linalg.norm(travel) == pytest.approx(g.stroke, rel=1e-5)
        assert np.allclose(travel / np.linalg.norm(travel), g.direction, atol=1e-6)   # backwards = along +e
    target = g.step_length
    assert (g.speed * g.cycle_s if meaning == "stride" else g.stroke) == pytest.approx(target)


def test_stance_feet_move_back_and_body_starts_at_first_touchdown():
    g = TripodGait()
    assert g.move_start_s == pytest.approx(6.0)
    assert np.allclose(g.body_displacement(5.9), 0.0)
    assert g.body_displacement(12.0)[0] == pytest.approx(6.0 / 12)
    p, v = g.foot_reference(6.3, NOM)          # B still on its first stance, A landed at +R/2 at 6 s
    assert p[1, 0] - NOM[1, 0] == pytest.approx(-g.speed * 0.3)
    assert p[0, 0] - NOM[0, 0] == pytest.approx(g.stroke / 2 - g.speed * 0.3)
    assert np.allclose(v[:, 0], -g.speed)


def test_swing_from_an_actual_liftoff_point_ends_on_plan():
    g = TripodGait()
    lo = NOM.copy()
    lo[3] += np.array([-0.05, 0.04, -0.3])                 # e.g. a leg left hanging over a void
    t_lo, t_td = 18.5, 21.0
    p0, _ = g.foot_reference(t_lo + 1e-9, NOM, lo)
    p1, _ = g.foot_reference(t_td - 1e-9, NOM, lo)
    plan, _ = g.foot_reference(t_td + 1e-9, NOM)
    assert np.allclose(p0[3], lo[3], atol=1e-5) and np.allclose(p1[3], plan[3], atol=1e-5)


@pytest.mark.parametrize("kw, match", [
    (dict(duty_factor=0.4), "duty_factor"), (dict(duty_factor=1.0), "duty_factor"),
    (dict(step_length=-0.1), "step_length"), (dict(cycle_s=0.0), "cycle_s"),
    (dict(step_length_means="stroll"), "step_length_means"), (dict(direction_deg=float("nan")), "finite"),
    (dict(groups=((1, 2, 3), (3, 4, 5))), "groups"), (dict(lift_height=-1.0), "lift_height"),
])
def test_bad_gait_kwargs(kw, match):
    with pytest.raises(ValueError, match=match):
        TripodGait(**kw)


def test_cliff_terrain_geometry():
    t = Terrain(kind="cliff", cliff_x=4.0, cliff_side="right", cliff_depth=1.5)
    assert t.height_at(3.9, -1.9) == 0.0 and t.height_at(4.1, -1.9) == -1.5     # right side ends at x = 4
    assert t.height_at(10.0, 1.9) == 0.0                                        # left side does not
    assert t.in_void(4.1, -0.1) and not t.in_void(4.1, 0.1)
    left = Terrain(kind="cliff", cliff_x=4.0, cliff_side="left", cliff_depth=1.5)
    assert left.in_void(4.1, 1.0) and not left.in_void(4.1, -1.0)
    assert not Terrain().in_void(30.0, -5.0)
    assert math.isinf(Terrain().height_at(1e3, 0.0))


@pytest.mark.parametrize("kw, match", [
    (dict(kind="stairs"), "kind"), (dict(kind="cliff", cliff_depth=0.0), "cliff_depth"),
    (dict(kind="cliff", cliff_side="up"), "cliff_side"), (dict(kind="cliff", cliff_x=1e3), "cliff_x"),
])
def test_bad_terrain_kwargs(kw, match):
    with pytest.raises(ValueError, match=match):
        Terrain(**kw)


@settings(max_examples=25, deadline=None)
@given(beta=st.floats(0.5, 0.9), S=st.floats(0.0, 0.8), T=st.floats(1.0, 10.0), psi=st.floats(-60.0, 60.0),
       meaning=st.sampled_from(["stride", "stroke"]), t=st.floats(0.0, 40.0), seed=st.integers(0, 1000))
def test_vectorised_reference_equals_the_leg_by_leg_one(beta, S, T, psi, meaning, t, seed):
    g = TripodGait(duty_factor=beta, step_length=S, cycle_s=T, direction_deg=psi, step_length_means=meaning)
    lo = NOM + np.random.default_rng(seed).uniform(-0.1, 0.1, NOM.shape)
    for lo_feet in (None, lo):
        p1, v1 = g.foot_reference(t, NOM, lo_feet)
        p2, v2 = foot_reference_loop(g, t, NOM, lo_feet)
        assert np.allclose(p1, p2, atol=1e-9) and np.allclose(v1, v2, atol=1e-9)


def foot_reference_loop(self: TripodGait, t: float, nominal: np.ndarray, lo_feet: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Leg-by-leg reference implementation of TripodGait.foot_reference from its scalar schedule methods.

    ``nominal``: (6,3) nominal stance feet; ``lo_feet``: (6,3) actual feet at their latest lift-off
    (optional: swings then start from there and blend their height to the nominal one).
    """
    e = self.direction
    pos = np.array(nominal, dtype=float, copy=True)
    vel = np.zeros((6, 3))
    for i in range(6):
        leg = i + 1
        iv = self.swing_interval(leg, t)
        if iv is None:
            pos[i] += self.stance_offset(leg, t) * e
            vel[i] = -self.body_speed_at(t) * e
            continue
        p_lo = None if lo_feet is None else lo_feet[i]
        s_lo = None if p_lo is None else float((p_lo - nominal[i]) @ e)
        s, ds, h, dh = self.swing_offset(leg, t, s_lo)
        sig = (t - iv[0]) / self.swing_s
        z0 = nominal[i, 2] if p_lo is None else p_lo[2]
        bl, dbl = _blend(sig)
        base = nominal[i] if p_lo is None else p_lo - ((p_lo - nominal[i]) @ e) * e
        pos[i] = base + s * e
        pos[i, 2] = z0 + (nominal[i, 2] - z0) * bl + h
        vel[i] = ds * e
        vel[i, 2] = (nominal[i, 2] - z0) * dbl / self.swing_s + dh
        if p_lo is not None:     # the across-e error of the lift-off point closes with the same blend
            lat = base - nominal[i]
            lat[2] = 0.0
            pos[i] -= lat * bl
            vel[i] -= lat * dbl / self.swing_s
    return pos, vel
