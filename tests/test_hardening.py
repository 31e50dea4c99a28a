"""Bad input gets a clear error, never a silent wrong number; errors cross process boundaries intact."""
from __future__ import annotations

import pickle

import pytest

from hexatip_gym.method.reachable import NoReachableGround
from hexatip_gym.method.stability_cone import DegenerateConeError
from hexatip_gym.sim.simulator import SimulationDiverged
from hexatip_gym.sim.stewart import PlatformPoseError, StewartGeometry, TiltProfile


@pytest.mark.parametrize("exc", [
    PlatformPoseError(3, 2.41, 1.8, 2.4, violations=[(3, 2.41), (5, 2.45)], context="TiltProfile azimuth 90"),
    SimulationDiverged("qvel is not finite"), NoReachableGround("leg 4: no ground"), DegenerateConeError("flat"),
])
def test_every_custom_exception_pickles(exc):
    """Worker pools, AsyncVectorEnv and SubprocVecEnv pickle a worker's exception: it must come back as itself."""
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and str(back) == str(exc)
    if isinstance(exc, PlatformPoseError):
        assert (back.actuator, back.length, back.violations) == (exc.actuator, exc.length, exc.violations)


def test_an_unreachable_tilt_raises_a_picklable_pose_error():
    with pytest.raises(PlatformPoseError) as e:
        TiltProfile(azimuth_deg=90.0, rate_deg_s=2.0, peak_deg=-85.0).validate(StewartGeometry())
    back = pickle.loads(pickle.dumps(e.value))
    assert str(back) == str(e.value) and "actuator" in str(back)


# ------------------------------------------------------------------------------------------- actions
import numpy as np  # noqa: E402

from hexatip_gym.commands import NOOP, parse_action  # noqa: E402

CMD = {"recover": 1, "leg": 3, "foothold": np.array([0.2, -0.4], np.float32), "swing_time": np.array([1.0], np.float32)}


@pytest.mark.parametrize("field, value", [
    ("recover", 0.9), ("recover", 1.7), ("recover", "1"), ("recover", True), ("recover", 2), ("recover", None),
    ("leg", 2.9), ("leg", "3"), ("leg", 6), ("leg", -1), ("leg", np.array([1, 2])),
    ("foothold", np.array([0.1 + 0.5j, 0.0])), ("foothold", np.array([True, False])), ("foothold", [[0.1, 0.2]]),
    ("foothold", np.zeros((2, 1))), ("foothold", [0.1]), ("foothold", [np.nan, 0.0]), ("foothold", "ab"),
    ("swing_time", [np.inf]), ("swing_time", np.array([[1.0]])), ("swing_time", [1.0, 2.0]),
])
def test_malformed_actions_raise_value_error(field, value):
    with pytest.raises(ValueError, match=field):
        parse_action({**CMD, field: value})


def test_wrong_keys_and_types_raise():
    for bad in ({"recover": 1}, [1, 2, 3, 4], None, {**CMD, "extra": 0}):
        with pytest.raises(ValueError, match="keys"):
            parse_action(bad)


def test_out_of_range_box_values_are_clipped_and_flagged():
    """Gymnasium's Box convention: a finite out-of-range value acts as the clipped action."""
    c = parse_action({**CMD, "foothold": np.array([2.0, -0.4]), "swing_time": np.array([9.0])})
    assert c.foothold.tolist() == [1.0, -0.4] and c.swing_time == 4.0
    assert c.clipped == ("foothold", "swing_time")
    c = parse_action(CMD)
    assert c.clipped == () and c.leg == 3
    assert parse_action(NOOP) is None
    assert parse_action({**NOOP, "recover": np.int64(0), "leg": np.array(5)}) is None


# ------------------------------------------------------------------------------------------- parameters
import gymnasium as gym  # noqa: E402

import hexatip_gym  # noqa: E402,F401


@pytest.mark.parametrize("kw, match", [
    ({"impratio": -1.0}, "impratio"), ({"solref": (0.0, 0.0)}, "solref"), ({"force_limit": (-1.0, 1.0, 1.0)}, "force_limit"),
    ({"xi_f_deg": -50.0}, "xi_f_deg"), ({"qz_range": (-5.0, 5.0)}, "qz_range"), ({"coxa_x": (2.49, 0.0)}, "coxa_x"),
    ({"body_mass": True}, "body_mass"), ({"body_mass": "4400"}, "body_mass"), ({"timestep": np.float32(np.inf)}, "timestep"),
    ({"solimp": (0.95, 1.5, 0.002)}, "solimp"), ({"swing_kp": (1.0, -1.0, 1.0)}, "swing_kp"),
    ({"swing_loaded_gain": 0.5}, "swing_loaded_gain"), ({"swing_loaded_gain": float("nan")}, "swing_loaded_gain"),
    ({"stance_gravity_comp": 1}, "stance_gravity_comp"),
])
def test_bad_physical_constants_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        gym.make("hexatip_gym/HexapodTip-v0", **kw)


@pytest.mark.parametrize("kw, match", [
    ({"hold_s": np.float32(np.inf)}, "hold_s"), ({"tilt_peak_deg": True}, "tilt_peak_deg"),
    ({"friction": float("nan")}, "friction"), ({"payload_offset": (0.1, 0.2)}, "payload_offset"),
    ({"noise_gyro": -0.1}, "noise_gyro"), ({"stance": 135}, "stance"),
])
def test_bad_scenario_fields_are_refused(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        gym.make("hexatip_gym/HexapodTip-v0", scenario=dict({"tilt_peak_deg": -10.0}, **kw))


def test_numpy_scalars_are_accepted_as_numbers():
    env = gym.make("hexatip_gym/HexapodTip-v0", body_mass=np.float32(4400.0), scenario={"hold_s": np.float64(1.0)})
    assert env.unwrapped.robot.body_mass == 4400.0 and type(env.unwrapped.robot.body_mass) is float


# ------------------------------------------------------------------------------------------- decision env
def _decision_env(**kw):
    from hexatip_gym.envs.decision_env import HexapodTipDecisionEnv
    return HexapodTipDecisionEnv(scenarios=[{"stance": "135", "tilt_azimuth_deg": 90.0, "tilt_peak_deg": -35.0,
                                             "tilt_rate_deg_s": 6.0, "tilt_start_s": 0.5, "tilt_ramp_s": 0.3,
                                             "hold_s": 0.5}], cache=True, **kw)


def test_decision_env_before_reset_and_bad_actions():
    env = _decision_env()
    for call in (env.action_masks, env.paper_action):
        with pytest.raises(RuntimeError, match="reset"):
            call()
    env.reset(seed=0)
    for bad in (np.array([0 + 1j, 0, 0]), np.array([True, False, True]), np.zeros((1, 3), int), [0, 0],
                np.array([0.5, 1.0, 1.0]), "012", None):
        with pytest.raises(ValueError, match="3 integers"):
            env.step(bad)
    with pytest.raises(ValueError, match="w_fall"):
        _decision_env(w_fall=float("inf"))


def test_decision_env_renders_the_inner_frame():
    env = _decision_env(render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3)
    env.close()
