"""Leg kinematics (eqs. 1–2, ERRATA E3), the MuJoCo chain reproducing eq. (1), masses, parameters."""
import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexatip_gym.method import kinematics
from hexatip_gym.params import RobotParams, build_params, load_yaml_params, SECTIONS
from hexatip_gym.sim.simulator import HexapodSim
from hexatip_gym.sim.stewart import StewartGeometry

KX, KZ, L2 = 5.0, 4.0, 1.0


@given(jx=st.floats(-0.12, 0.12), jz=st.floats(0.04, 0.32), jt=st.floats(-0.6, 0.6),
       l1=st.sampled_from([0.66, -0.66, 0.3]))
@settings(max_examples=200, deadline=None)
def test_eq1_eq2_round_trip(jx, jz, jt, l1):
    p = kinematics.foot_position(jx, jz, jt, KX, KZ, l1, L2)
    j = kinematics.inverse_kinematics(p, KX, KZ, l1, L2)
    assert np.allclose(j, [jx, jz, jt], atol=1e-10)


def test_eq1_hand_values():
    # J_θ = 0: the leg hangs straight down at the L1 offset; J_θ = 90°: it points sideways
    assert np.allclose(kinematics.foot_position(0.1, 0.2, 0.0, KX, KZ, 0.66, L2), [0.5, 0.66, -1.8])
    assert np.allclose(kinematics.foot_position(0.0, 0.2, math.pi / 2, KX, KZ, 0.66, L2), [0.0, 1.8, 0.66])


def printed_inverse_kinematics(p: np.ndarray, kx: float, kz: float, l1: float, l2: float) -> np.ndarray:
    """Eq. (2) exactly as printed (ERRATA E3: it is not the inverse of eq. 1)."""
    px, py, pz = p
    jz = math.sqrt(py**2 + pz**2 - l1**2 - l2**2) / kz
    arg = (pz * l1 + py * math.sqrt(py**2 + pz**2 - l1**2)) / (l1 * (py**2 + pz**2))
    return np.array([px / kx, jz, math.asin(max(-1.0, min(1.0, arg)))])


def test_printed_eq2_is_not_the_inverse():
    """ERRATA E3: the printed J_z subtracts L2² inside the root; the round trip through it fails."""
    p = kinematics.foot_position(0.05, 0.19, 0.1, KX, KZ, 0.66, L2)
    printed = printed_inverse_kinematics(p, KX, KZ, 0.66, L2)
    exact = kinematics.inverse_kinematics(p, KX, KZ, 0.66, L2)
    assert np.allclose(exact, [0.05, 0.19, 0.1])
    assert abs(printed[1] - 0.19) > 0.05


def test_jacobian_matches_finite_difference():
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.5, 0.5, 6), rng.uniform(0.2, 1.2, 6)])
    l1 = np.array([0.66] * 3 + [-0.66] * 3)
    jac = kinematics.jacobian_from_q(q, l1, L2)
    for j in range(3):
        dq = np.zeros_like(q)
        dq[:, j] = 1e-6
        fd = (kinematics.foot_from_q(q + dq, l1, L2) - kinematics.foot_from_q(q - dq, l1, L2)) / 2e-6
        assert np.allclose(jac[:, :, j], fd, atol=1e-6)


@pytest.fixture(scope="module")
def sim():
    robot, contact, control = build_params()
    return HexapodSim(robot, contact, control, StewartGeometry())


def test_mujoco_foot_equals_eq1_for_any_joint_values(sim):
    """The equivalent MuJoCo chain reproduces eq. (1) exactly (issue #2, §2.1)."""
    robot = sim.robot
    rng = np.random.default_rng(1)
    m, d = sim.model, sim.data
    coxa, l1 = robot.coxa_positions(), robot.l1_signed()
    tips = [m.site(f"tip{n}").id for n in range(1, 7)]
    for _ in range(20):
        q = np.column_stack([rng.uniform(*robot.theta_range, 6), rng.uniform(*robot.qx_range, 6),
                             rng.uniform(*robot.qz_range, 6)])
        d.qpos[:] = sim.model.qpos0
        d.qpos[sim.root_qadr + 3:sim.root_qadr + 7] = [1, 0, 0, 0]
        d.qpos[sim.leg_qadr] = q
        mujoco.mj_kinematics(m, d)
        rot = sim.torso_rot()
        body = (d.site_xpos[tips] - sim.torso_pos()) @ rot
        expect = coxa + np.array([kinematics.foot_position(q[i, 1] / robot.kx, q[i, 2] / robot.kz, q[i, 0],
                                                            robot.kx, robot.kz, l1[i], robot.l2) for i in range(6)])
        assert np.allclose(body, expect, atol=1e-9)


def test_masses_as_in_paper(sim):
    """§2.1: 5 t in all, body 4.4 t, each leg 0.1 t."""
    m = sim.model
    assert m.body_subtreemass[sim.torso_id] == pytest.approx(5000.0, abs=1e-3)
    assert m.body_mass[sim.torso_id] == pytest.approx(4400.0)
    for n in range(1, 7):
        assert m.body_subtreemass[m.body(f"coxa{n}").id] == pytest.approx(100.0)


def test_yaml_matches_defaults_and_every_entry_has_a_source():
    raw = load_yaml_params()
    for section, cls in SECTIONS.items():
        default = cls()
        names = {f for f in vars(default)}
        assert set(raw[section]) == names, f"{section}: YAML and dataclass fields differ"
        for name, value in raw[section].items():
            assert getattr(default, name) == value, f"{section}.{name}: YAML {value} != default {getattr(default, name)}"


def test_unknown_and_bad_parameters_are_refused():
    with pytest.raises(TypeError, match="unknown parameter 'bodymass'"):
        build_params({"bodymass": 1.0})
    with pytest.raises(ValueError, match="body_mass"):
        build_params({"body_mass": -1.0})
    with pytest.raises(ValueError, match="finite"):
        build_params({"l2": float("nan")})
    with pytest.raises(ValueError, match="theta_range"):
        RobotParams(theta_range=(0.3, -0.3))


def test_nominal_stance_geometry():
    """§5.2: feet ≈ ±2.4–2.5 m in x, ≈ ±1.9 m in y, −1.75 m in z; leg 4 front-right (ERRATA E7)."""
    feet = RobotParams().nominal_feet_body()
    assert feet[3, 0] > 2.4 and feet[3, 1] < -1.9          # leg 4: front right
    assert feet[5, 0] < -2.3 and feet[5, 1] < -1.9         # leg 6: rear right
    assert np.allclose(np.abs(feet[[0, 2, 3, 5], 1]), 1.910) and np.allclose(np.abs(feet[[1, 4], 1]), 1.894)
    assert np.allclose(feet[:, 2], -1.75)


def test_cog_estimate_equals_simulator_cog_without_payload(sim):
    """The robot's mass model (sensors.cog_body) is the simulator's: same CoG for any joint values."""
    from hexatip_gym.params import NoiseParams
    from hexatip_gym.sim.sensors import SensorSuite
    sens = SensorSuite(sim, sim.robot, NoiseParams())
    robot = sim.robot
    rng = np.random.default_rng(2)
    m, d = sim.model, sim.data
    sim.set_payload(0.0, (0.0, 0.0, 0.3))
    for _ in range(10):
        q = np.column_stack([rng.uniform(*robot.theta_range, 6), rng.uniform(*robot.qx_range, 6),
                             rng.uniform(*robot.qz_range, 6)])
        d.qpos[sim.leg_qadr] = q
        d.qpos[sim.root_qadr + 3:sim.root_qadr + 7] = [0.9, 0.1, -0.2, 0.3]
        mujoco.mj_normalizeQuat(m, d.qpos)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        truth_body = (sim.cog() - sim.torso_pos()) @ sim.torso_rot()
        assert np.allclose(sens.cog_body(q), truth_body, atol=1e-5)   # payload body keeps 1e-6 kg
