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
