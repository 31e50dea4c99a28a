"""HexapodTip-v0: Gymnasium contract, level-ground margins, tipping physics, determinism, bad input."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hexatip_gym  # noqa: F401
from hexatip_gym.sim.stewart import PlatformPoseError
from hexatip_gym.commands import NOOP

FAST_CLIMB = dict(name="fast-climb", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-40.0,
                  tilt_rate_deg_s=4.0, tilt_start_s=1.0, hold_s=2.0)
SAFE = dict(name="safe", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-8.0,
            tilt_rate_deg_s=4.0, tilt_start_s=1.0, hold_s=4.0)


def make(scenario=FAST_CLIMB, **kw):
    return gym.make("hexatip_gym/HexapodTip-v0", scenario=scenario, **kw)


def run(env, seed=0, policy=None, max_steps=10_000):
    obs, info = env.reset(seed=seed)
    infos = [info]
    for _ in range(max_steps):
        obs, r, term, trunc, info = env.step(policy(obs, info) if policy else NOOP)
        infos.append(info)
        if term or trunc:
            return infos, term, trunc
    raise AssertionError("episode did not end")


def test_check_env_passes():
    env = make(SAFE)
    check_env(env.unwrapped, skip_render_check=True)


def test_level_ground_margins_and_estimate():
    """§5.1: ≈ 48° on six legs (hull, ERRATA E2), ≈ 30–31° on a tripod; estimate within 1° (no noise)."""
    # six legs: 48.97° under numerics 1, 49.11° under 2 (the gravity-compensated stance legs stand 7 mm lower)
    for stance, lo, hi in (("all", 46.5, 49.5), ("135", 29.5, 31.5), ("246", 29.5, 31.5)):
        env = make(dict(name="level", stance=stance, tilt_peak_deg=0.0, tilt_start_s=0.0, hold_s=1.0))
        obs, info = env.reset(seed=0)
        for _ in range(25):
            obs, _, term, trunc, info = env.step(NOOP)
        assert lo < info["fasm_true_deg"] < hi, (stance, info["fasm_true_deg"])
        assert abs(info["fasm_est_deg"] - info["fasm_true_deg"]) < 1.0
        assert info["platform_tilt_deg"] == pytest.approx(0.0, abs=1e-9)
        k = len(info["support_points"])
        # six legs: the middle feet lie inside the hull of the corner feet (|y| 1.894 < 1.910, ERRATA E2)
        assert k == (4 if stance == "all" else 3) and len(info["fasm_true_edges_deg"]) == k
        # counterclockwise seen from above
        p = np.asarray(info["support_points"])[:, :2]
        area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        assert area > 0
        f = np.asarray(info["foot_forces"])
        assert f[:, 2].sum() == pytest.approx(5000 * 9.81, rel=0.01)


def test_climbing_without_intervention_tips_over():
    env = make()
    infos, term, trunc = run(env)
    margins = np.array([i["fasm_true_deg"] for i in infos])
    assert term and not trunc and infos[-1]["fallen"]
    assert margins.max() > 25 and (margins < 20).any() and margins[-1] < 10
    # the estimate tracks the truth until the fall
    est = np.array([i["fasm_est_deg"] for i in infos[:-20]])
    assert np.abs(est - margins[:-20]).max() < 1.0
    s = infos[-1]["scores"]
    assert s["would_fall"] and s["fallen"] and not s["success"]
    assert s["t_onset"] < s["t_fall"]
    assert infos[-1]["tipping_axis"] in ((3, 5), (5, 3))   # tips backwards over the rear diagonal a35


def test_safe_tilt_never_falls():
    env = make(SAFE)
    infos, term, trunc = run(env)
    assert trunc and not term
    s = infos[-1]["scores"]
    assert not s["fallen"] and s["success"] and not s["would_fall"]
    assert min(i["fasm_true_deg"] for i in infos) > 20


def test_same_seed_same_episode_bit_for_bit():
    noisy = dict(FAST_CLIMB, noise_attitude_deg=0.2, noise_force_frac=0.02, noise_joint=1e-3, payload_mass=300.0)
    outs = []
    for _ in range(2):
        env = make(noisy)
        obs, _ = env.reset(seed=123)
        traj = [obs]
        for _ in range(60):
            obs, *_ = env.step(NOOP)
            traj.append(obs)
        outs.append(np.array(traj))
    assert np.array_equal(outs[0], outs[1])
    env = make(noisy)
    obs, _ = env.reset(seed=124)
    assert not np.array_equal(obs, outs[0][0])          # noise differs with the seed


def test_random_scenarios_are_seeded():
    env = make("random-small")
    _, i1 = env.reset(seed=5)
    a = env.unwrapped.active
    _, i2 = env.reset(seed=5)
    assert env.unwrapped.active == a
    env.reset(seed=6)
    assert env.unwrapped.active != a


def test_bad_actions_raise_clear_errors():
    env = make(SAFE)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step({**NOOP, "foothold": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="out of range"):
        env.step({**NOOP, "leg": 7})
    with pytest.raises(ValueError, match="keys"):
        env.step({"recover": 1})
    # a stance leg is rejected without effect, and flagged
    _, _, _, _, info = env.step({**NOOP, "recover": 1, "leg": 0})
    assert "stance leg" in info["action_rejected"]
    assert info["stance_legs"] == [1, 3, 5]


def test_unknown_kwarg_and_unreachable_platform_pose():
    with pytest.raises(TypeError, match="unknown kwarg"):
        make(SAFE, bodymass=1.0)
    with pytest.raises(PlatformPoseError, match="actuator"):
        make(dict(SAFE, tilt_peak_deg=70.0))
    with pytest.raises(ValueError, match="stance"):
        make(dict(SAFE, stance="12"))


def test_diverging_simulation_is_flagged_and_truncated():
    env = make(SAFE)
    env.reset(seed=0)
    env.unwrapped.sim.data.qvel[:] = 1e9            # blow up the physics
    obs, r, term, trunc, info = env.step(NOOP)
    assert trunc and not term and "diverged" in info["sim_error"]
    assert np.isfinite(obs).all() and info["scores"]["sim_error"]
    assert r == sum(v for k, v in info.items() if k.startswith("reward_"))


def test_vector_env_survives_a_diverging_member():
    envs = gym.vector.SyncVectorEnv([lambda: make(SAFE) for _ in range(2)])
    envs.reset(seed=0)
    envs.envs[0].unwrapped.sim.data.qvel[:] = 1e9
    act = {k: np.stack([v, v]) for k, v in NOOP.items()}
    _, _, term, trunc, _ = envs.step(act)
    assert trunc[0] and not trunc[1]


def test_recovery_command_lands_and_counterfactual_is_exact():
    """Commanding a leg swings it down; t_fall of the counterfactual equals the no-intervention run."""
    env = make()
    infos_none, _, _ = run(env, seed=3)
    t_fall_none = infos_none[-1]["scores"]["t_fall"]

    def policy(obs, info):
        if info["fasm_est_deg"] < 20 and not env.unwrapped.commanded:
            return {"recover": 1, "leg": 5, "foothold": np.array([0.0, -1.0], np.float32),
                    "swing_time": np.array([0.6], np.float32)}
        return NOOP
    infos, term, trunc = run(env, seed=3, policy=policy)
    s = infos[-1]["scores"]
    assert s["triggered"] and s["chosen_leg"] == 6
    assert s["t_fall"] == pytest.approx(t_fall_none, abs=1e-9)
    assert s["lead_time"] == pytest.approx(s["t_fall"] - s["t_detect"])
    assert s["t_touchdown"] is not None and 6 in infos[-1]["stance_legs"]
    assert not s["false_alarm"]


def test_reward_terms_sum_to_reward():
    env = make(SAFE)
    env.reset(seed=0)
    for _ in range(5):
        _, r, _, _, info = env.step(NOOP)
        assert r == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))


def test_render_rgb_array_headless():
    env = make(SAFE, render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    try:
        frame = env.render()
    except RuntimeError as e:                  # no OpenGL on this machine: the error must say so
        assert "OpenGL" in str(e)
        pytest.skip(str(e))
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0


@pytest.mark.parametrize("mu, slides", [(0.4, True), (0.9, False)])
def test_sliding_is_real_physics(mu, slides):
    """Six legs on a 30° plate: tan 30° = 0.58, so the robot slides when μ < 0.58 and holds when μ > 0.58."""
    env = make(dict(name="slide", stance="all", tilt_azimuth_deg=0.0, tilt_peak_deg=30.0, tilt_rate_deg_s=10.0,
                    tilt_start_s=0.6, hold_s=1.5, friction=mu))
    infos, term, trunc = run(env)
    slip = infos[-1]["scores"]["max_foot_slip"]
    if slides:
        assert slip > 0.1
    else:
        assert slip < 0.02 and not term


def test_no_foot_chatter_while_standing():
    """Light feet under a 4.4 t body: the contact model keeps the standing foot forces steady."""
    env = make(dict(name="stand", stance="135", tilt_peak_deg=0.0, hold_s=2.0))
    env.reset(seed=0)
    fz = []
    for _ in range(50):
        _, _, _, _, info = env.step(NOOP)
        fz.append(np.asarray(info["foot_forces"])[[0, 2, 4], 2])
    fz = np.array(fz)
    assert (fz.std(axis=0) < 0.01 * fz.mean(axis=0)).all()
    assert np.abs(np.diff(fz, axis=0)).max() < 0.01 * fz.mean()


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_save_and_load_state_replays_bit_for_bit(solver):
    env = make(dict(FAST_CLIMB, noise_force_frac=0.01), qp_solver=solver).unwrapped
    env.reset(seed=1)
    for _ in range(60):
        env.step(NOOP)
    st = env.save_state()
    rng_state = env.np_random.bit_generator.state
    a = [env.step(NOOP)[0] for _ in range(40)]
    env.load_state(st)
    env.np_random.bit_generator.state = rng_state
    b = [env.step(NOOP)[0] for _ in range(40)]
    if solver == "daqp":       # stateless exact active-set solver: the replay is bit for bit
        assert np.array_equal(np.array(a), np.array(b))
    else:                      # OSQP's warm start / adaptive ρ differ after a restore: round-off only
        assert np.allclose(np.array(a), np.array(b), rtol=1e-4, atol=1e-4)


def test_observation_layout_matches_its_names():
    env = make(SAFE, privileged=True).unwrapped
    obs, info = env.reset(seed=0)
    obs, *_, info = env.step(NOOP)
    n = env.obs_names
    rd = env.reading
    assert obs[n.index("q_z3")] == np.float32(rd.q[2, 2]) and obs[n.index("qd_x6")] == np.float32(rd.qd[5, 1])
    assert obs[n.index("force_z5")] == pytest.approx(rd.force[4, 2] / (5000 * 9.81), rel=1e-6)
    assert obs[n.index("stance2")] == 0.0 and obs[n.index("stance1")] == 1.0
    assert obs[n.index("fasm_est_deg")] == pytest.approx(info["fasm_est_deg"], abs=1e-4)
    assert obs[n.index("fasm_true_deg")] == pytest.approx(info["fasm_true_deg"], abs=1e-4)
    a, b = info["tipping_axis_est"]
    assert obs[n.index(f"tip_axis{a}")] == 1.0 and obs[n.index(f"tip_axis{b}")] == 1.0
    assert obs[[n.index(f"tip_axis{i}") for i in range(1, 7)]].sum() == 2.0


def test_observation_blocks_follow_the_names():
    env = make(SAFE, privileged=True).unwrapped
    layout, names = env.layout, env.obs_names
    assert [n for b in layout.blocks for n in names[layout[b]]] == names
    assert names[layout["force"]] == [f"force_{a}{n}" for n in range(1, 7) for a in "xyz"]
    assert names[layout["fasm_est"]] == ["fasm_est_deg"] and names[layout["true_contact"]][-1] == "true_contact6"
    assert "fasm_true" not in make(SAFE).unwrapped.layout
