"""The stance legs' gravity compensation (kernel/gravity.py) against known answers: MuJoCo's own
generalized gravity of the leg joints at rest (the true model, here equal to the robot's nominal one),
a hand-derived upright case, and the clip."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP
from hexatip_gym.kernel.gravity import add_stance_gravity, link_model
from hexatip_gym.params import G, RobotParams

TILTED = dict(name="tilted", stance="135", tilt_azimuth_deg=30.0, tilt_peak_deg=8.0, tilt_rate_deg_s=4.0,
              tilt_start_s=0.0, hold_s=3.0)


def test_matches_mujoco_generalized_gravity_at_rest_on_a_tilted_plate():
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=TILTED, counterfactual=False)
    env.reset(seed=0)
    for _ in range(150):                  # tilt to 8° and settle (3 s)
        env.step(NOOP)
    u = env.unwrapped
    sim, rd = u.sim, u.reading
    assert np.abs(sim.data.qvel).max() < 0.05           # at rest: qfrc_bias is gravity alone
    motor = np.zeros((6, 3))
    all_legs = np.ones(6, dtype=bool)
    big = np.full(3, 1e12)
    add_stance_gravity(motor, all_legs, rd.q, rd.quat, link_model(u.robot), big)
    bias = sim.data.qfrc_bias[sim.leg_vadr]
    scale = np.abs(bias).max(axis=0)                    # per joint kind: N·m, N, N
    assert scale.min() > 10.0                           # every joint kind carries some of the weight
    np.testing.assert_allclose(motor / scale, bias / scale, atol=2e-3)
    env.close()


def test_upright_hand_derived():
    """Upright body, θ = 0: g_b = (0, 0, −G); Q_θ = −G Σ m y, Q_x = 0, Q_z = m_sh G (the shank slides
    along −z, gravity pulls it that way); the motors supply −Q."""
    robot = RobotParams()
    links = link_model(robot)
    q = np.zeros((6, 3))
    q[:, 2] = 0.3
    motor = np.zeros((6, 3))
    add_stance_gravity(motor, np.ones(6, dtype=bool), q, np.array([1.0, 0, 0, 0]), links, np.full(3, 1e12))
    m_th, m_ca, m_sh = (robot.leg_mass * f for f in robot.leg_mass_split)
    sum_my = (0.5 * m_th + m_ca + m_sh) * robot.l1_signed()
    np.testing.assert_allclose(motor[:, 0], G * sum_my, rtol=1e-12)
    np.testing.assert_allclose(motor[:, 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(motor[:, 2], -m_sh * G, rtol=1e-12)


def test_swing_legs_untouched_and_stance_clipped():
    robot = RobotParams()
    motor = np.full((6, 3), 5.0)
    stance = np.array([True, False, True, False, True, False])
    lim = np.array([1.0, 2.0, 3.0])
    add_stance_gravity(motor, stance, np.zeros((6, 3)), np.array([1.0, 0, 0, 0]), link_model(robot), lim)
    assert (motor[~stance] == 5.0).all()
    assert (np.abs(motor[stance]) <= lim).all()
    # upright, θ = 0: 5 + G Σ m y (± thousands, by the leg's side) → ±1; 5 + 0 → 2; 5 − m_sh G → −3
    np.testing.assert_array_equal(motor[stance, 0], np.sign(robot.l1_signed()[stance]))
    np.testing.assert_array_equal(motor[stance, 1:], [[2.0, -3.0]] * 3)
