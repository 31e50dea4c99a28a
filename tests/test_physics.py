"""Physical fidelity (issue #11): the constraint solver converges at the robot's scale, not the plate's.

The robot's free joint must satisfy Newton–Euler for the whole robot on every tick,
``M q̈ + c − τ_passive − τ_actuator − τ_applied − Jᵀf = 0`` on the 6 root dofs, i.e. the net contact force
is m (a − g).  With the 1e7 kg prescribed-motion plate in tr(M) MuJoCo's default tolerance let this miss by
up to 1.7 % of the weight (benchmarks/check_physics.py); the bound here is 0.2 %.
"""
from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP
from hexatip_gym.params import G
from hexatip_gym.sim.model import free_joint_residual, solver_tolerance_without_plate

# a fast climb on the 1-3-5 tripod: it crosses the static tipping limit (≈ 26–31°) and the feet
# slide while the robot goes over -- the ticks where the loose tolerance left residuals of 0.28 % m g
FAST_CLIMB = dict(name="fast-climb", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-35.0,
                  tilt_rate_deg_s=4.0, tilt_start_s=0.5, hold_s=1.0, friction=0.8)
BOUND = 0.002
# the controller is told the true mass here (not weighed while settling): the trajectory on which the
# loose tolerance's residuals were measured, so the negative control below stays that same episode
EXACT_MASS = dict(counterfactual=False, known_payload=True)


def _residuals(env, steps=None):
    env.reset(seed=0)
    sim = env.unwrapped.sim
    mg = sim.total_mass() * G
    out = []
    n = 0
    while steps is None or n < steps:
        _, _, term, trunc, _ = env.step(NOOP)
        r = free_joint_residual(sim.model, sim.data, sim.root_vadr)
        out.append((np.linalg.norm(r[:3]) / mg, np.linalg.norm(r[3:]) / mg))
        n += 1
        if term or trunc:
            break
    return np.array(out)


# numerics 1's physics settings (no stance gravity compensation, bare-PD swing servo): the episode on which
# the loose tolerance's residuals were measured (with numerics 2's defaults that episode's loose-tolerance
# residual is 0.06 % of m g, under the bound, so it cannot serve as the negative control)
NUMERICS1 = {"stance_gravity_comp": False, "swing_loaded_gain": 1.0}


@pytest.mark.parametrize("physics", [{}, NUMERICS1], ids=["defaults", "numerics1"])
def test_free_joint_residual_bound(physics):
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=FAST_CLIMB, **EXACT_MASS, **physics)
    res = _residuals(env)
    assert len(res) > 400
    assert res[:, 0].max() < BOUND, f"free-joint force residual {100 * res[:, 0].max():.3f} % of m g"
    assert res[:, 1].max() < BOUND            # moment residual / (m g): centre-of-pressure error < 2 mm


def test_residual_is_the_solver_gradient():
    """The measured residual is what the solver leaves: with the plate-scaled (default) tolerance it is
    large on the same episode, so the test above tells the two apart."""
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=FAST_CLIMB, **EXACT_MASS, **NUMERICS1)
    sim = env.unwrapped.sim
    sim.model.opt.tolerance = mujoco.MjModel.from_xml_string(sim.xml).opt.tolerance   # before issue #11
    assert _residuals(env)[:, 0].max() > BOUND


def test_tolerance_scaled_by_robot_share_of_inertia():
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135", counterfactual=False)
    sim = env.unwrapped.sim
    fresh = mujoco.MjModel.from_xml_string(sim.xml)
    m0 = fresh.dof_M0
    plate = fresh.dof_bodyid == sim.platform_id
    assert plate.sum() == 3
    expected = fresh.opt.tolerance * m0[~plate].sum() / m0.sum()
    assert sim.model.opt.tolerance == pytest.approx(expected, rel=1e-12)
    assert sim.model.opt.tolerance < 1e-3 * fresh.opt.tolerance     # the plate dominates tr(M)
    # idempotent per fresh model, and a model without the plate is left alone
    ground = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/><geom size="1"/></body>'
                                            '</worldbody></mujoco>')
    tol = ground.opt.tolerance
    assert solver_tolerance_without_plate(ground) == tol and ground.opt.tolerance == tol


def test_plate_still_follows_its_prescribed_motion():
    """Tighter convergence changes no physics of the plate: between ticks it keeps the set rate."""
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=FAST_CLIMB, counterfactual=False)
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(150):
        env.step(NOOP)
    sim = u.sim
    qv = sim.data.qvel[sim.pl_vadr:sim.pl_vadr + 3]
    assert np.linalg.norm(qv) == pytest.approx(np.deg2rad(FAST_CLIMB["tilt_rate_deg_s"]), rel=1e-3)


@pytest.mark.parametrize("payload", [0.0, 450.0])
def test_the_robot_weighs_its_payload_with_its_foot_sensors(payload):
    """Issue #11: the controller is not told the payload; it uses |Σ measured foot forces| / g after
    settling, which is the true mass at rest on any tilt (here a 12° plate, sensor noise on)."""
    sc = dict(name="weigh", stance="all", tilt_azimuth_deg=30.0, tilt_peak_deg=0.0, tilt_rate_deg_s=1.0,
              tilt_start_s=0.1, hold_s=0.5, friction=0.8, payload_mass=payload, payload_offset=(0.3, 0.0, 0.3),
              noise_force_frac=0.01)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, counterfactual=False)
    _, info = env.reset(seed=3)
    true_mass = env.unwrapped.sim.total_mass()
    assert info["mass_est_kg"] == pytest.approx(true_mass, rel=0.01)
    told = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, counterfactual=False, known_payload=True)
    _, info = told.reset(seed=3)
    assert info["mass_est_kg"] == pytest.approx(true_mass, rel=1e-9)   # the privileged option: told exactly


def test_stance_gravity_comp_spreads_friction_evenly():
    """Issue #11 (opt-in, off by default): with the stance legs' own weight in the joint forces the feet
    carry the QP's forces, so on a 36° lateral plate (tan 36° = 0.727) the lightly loaded uphill foot is no
    longer pushed toward the cone (measured 0.741 vs 0.770 at μ 0.8; the other feet 0.72)."""
    import gymnasium as gym

    from hexatip_gym.commands import NOOP
    sc = dict(stance="135", tilt_azimuth_deg=0.0, tilt_peak_deg=-36.0, tilt_rate_deg_s=4.0, tilt_start_s=0.5,
              hold_s=1.0, friction=0.8, name="lateral-36")
    worst = {}
    for comp in (False, True):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, counterfactual=False, stance_gravity_comp=comp)
        env.reset(seed=0)
        while True:
            _, _, term, trunc, info = env.step(NOOP)
            if term or trunc:
                break
        assert not info["fallen"]
        n = env.unwrapped.sim.platform_rot()[:, 2]
        f = info["foot_forces"][[0, 2, 4]]
        fn = f @ n
        worst[comp] = float((np.linalg.norm(f - np.outer(fn, n), axis=1) / fn).max())
    assert worst[True] < 0.75 < worst[False] - 0.01
