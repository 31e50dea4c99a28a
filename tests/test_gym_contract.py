"""Gymnasium's generic env tests (its tests/envs: env checker, determinism, pickle, render modes, reset
options and info, reward = sum of the reward_* terms, out-of-bound Box actions) adapted to our three ids,
plus the end-of-episode contract (step after the end, step limits, scores on every truncation)."""
from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP

QUICK = {"stance": "135", "tilt_azimuth_deg": 90.0, "tilt_peak_deg": -35.0, "tilt_rate_deg_s": 6.0,
         "tilt_start_s": 0.5, "tilt_ramp_s": 0.3, "hold_s": 0.5}
WALK = {"terrain": "flat", "walk_cycles": 0.2, "stand_s": 0.5}
DECISION = {"scenarios": [QUICK], "cache": True}
IDS = {"hexatip_gym/HexapodTip-v0": {"scenario": QUICK}, "hexatip_gym/HexapodWalk-v0": {"scenario": WALK},
       "hexatip_gym/HexapodTipDecision-v0": DECISION,
       "hexatip_gym/HexapodTipMultiDecision-v0": {"scenarios": "hard-small"}}


def make(env_id, **kw):
    return gym.make(env_id, **{**IDS[env_id], **kw})


@pytest.mark.parametrize("env_id", IDS)
def test_registered_with_a_step_limit(env_id):
    assert gym.spec(env_id).max_episode_steps is not None


@pytest.mark.parametrize("env_id", IDS)
def test_env_checker(env_id):
    env = make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_env_checker_with_the_registered_defaults(env_id):
    """gym.make(id) with no kwargs, as a newcomer makes it (the decision envs then draw their pools; the
    default HexapodTipDecision-v0 takes ~1 min here: every seeded reset builds a new pool)."""
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_sampled_actions_are_valid_actions(env_id):
    """action_space.sample() never raises: a masked decision choice falls back and is flagged."""
    env = make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    flagged = 0
    for _ in range(12 if env_id.endswith("Decision-v0") else 40):
        *_, term, trunc, info = env.step(env.action_space.sample())
        flagged += "action_masked" in info
        if term or trunc:
            env.reset()
    if env_id.endswith("MultiDecision-v0"):
        assert flagged                                # hard-small's decisions mask the paper move or legs


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("options", [{"scenario": "no-such-scenario"}, {"no_such_option": 1}, "index"])
def test_unknown_reset_options_raise(env_id, options):
    env = make(env_id)
    if env_id.endswith("Decision-v0") or options != {"scenario": "no-such-scenario"}:
        with pytest.raises(ValueError, match="unknown reset option|must be a dict"):
            env.reset(seed=0, options=options)
    else:                                             # the tick envs know the option: the name is refused
        with pytest.raises(ValueError, match="no-such-scenario"):
            env.reset(seed=0, options=options)


@pytest.mark.parametrize("env_id", IDS)
def test_determinism_rollout(env_id):
    a, b = make(env_id), make(env_id)
    oa, ia = a.reset(seed=3)
    ob, ib = b.reset(seed=3)
    assert data_equivalence(oa, ob)
    a.action_space.seed(5)
    b.action_space.seed(5)
    for _ in range(30):
        act = a.action_space.sample()
        assert data_equivalence(act, b.action_space.sample())
        ra, rb = a.step(act), b.step(act)
        assert data_equivalence(ra[0], rb[0]) and ra[1] == rb[1] and ra[2:4] == rb[2:4]
        if ra[2] or ra[3]:
            break


@pytest.mark.parametrize("env_id", IDS)
def test_pickle_and_deepcopy_continue_identically(env_id):
    env = make(env_id)
    env.reset(seed=1)
    for twin in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        act = env.action_space.sample() if env_id.endswith("Decision-v0") else NOOP
        a, b = copy.deepcopy(env).step(act), twin.step(act)
        assert data_equivalence(a[0], b[0]) and a[1] == b[1]


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = make(env_id, render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    env.close()


@pytest.mark.parametrize("env_id", ["hexatip_gym/HexapodTip-v0", "hexatip_gym/HexapodWalk-v0"])
def test_reward_is_the_sum_of_its_terms_and_reset_info(env_id):
    env = make(env_id)
    _, info = env.reset(seed=0)
    assert isinstance(info["scenario"], dict) and info["scenario"]["name"] == info["scenario_name"]
    total = 0.0
    for t in range(60):
        act = NOOP if t != 5 else {**NOOP, "recover": 1, "leg": 1}
        _, r, term, trunc, info = env.step(act)
        terms = sum(v for k, v in info.items() if k.startswith("reward_"))
        assert r == pytest.approx(terms, abs=1e-12)
        total += r
        if term or trunc:
            break
    assert np.isfinite(total)


def test_out_of_bound_box_actions_act_as_clipped():
    """Gymnasium's test_box_actions_out_of_bound, on the Box parts of the command."""
    a, b = make("hexatip_gym/HexapodTip-v0"), make("hexatip_gym/HexapodTip-v0")
    a.reset(seed=0)
    b.reset(seed=0)
    cmd = {"recover": 1, "leg": 1, "foothold": np.array([0.4, -0.2], np.float32), "swing_time": np.array([1.0], np.float32)}
    far = {**cmd, "foothold": np.array([3.0, -5.0], np.float32), "swing_time": np.array([10.0], np.float32)}
    clipped = {**cmd, "foothold": np.array([1.0, -1.0], np.float32), "swing_time": np.array([4.0], np.float32)}
    ra, rb = a.step(far), b.step(clipped)
    assert data_equivalence(ra[0], rb[0])
    assert ra[4]["action_clipped"] == ["foothold", "swing_time"] and "action_clipped" not in rb[4]


def test_box_action_wrapper_out_of_bounds():
    from hexatip_gym.wrappers import BoxAction
    a, b = BoxAction(make("hexatip_gym/HexapodTip-v0")), BoxAction(make("hexatip_gym/HexapodTip-v0"))
    a.reset(seed=0)
    b.reset(seed=0)
    act = np.array([1.0, -0.4, 0.3, 0.2, 0.0], np.float32)
    ra, rb = a.step(act * 3.0), b.step(np.clip(act * 3.0, -1, 1))
    assert data_equivalence(ra[0], rb[0])


@pytest.mark.parametrize("options, match", [
    ("scenario", "must be a dict"), ({"scenario": None}, "None"), ({"scenaro": "climb-135"}, "unknown reset option"),
])
def test_bad_reset_options(options, match):
    env = make("hexatip_gym/HexapodTip-v0")
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_step_after_the_end_raises_until_reset():
    env = make("hexatip_gym/HexapodTip-v0", scenario=dict(QUICK, tilt_peak_deg=-5.0))
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(NOOP)
        if term or trunc:
            break
    assert "scores" in info
    with pytest.raises(RuntimeError, match="reset"):
        env.step(NOOP)
    env.reset(seed=0)
    env.step(NOOP)


def test_the_registered_step_limit_gives_scores():
    """The env truncates itself at the registered limit, with its scores; gym.make's TimeLimit (the same
    limit) then never cuts an episode short.  A shorter outer limit (max_episode_steps=N) cannot be
    seen from inside the env: its scores are env.unwrapped.episode_scores()."""
    gym.register(id="hexatip_gym/ShortTip-v0", entry_point="hexatip_gym.envs:HexapodTipEnv", max_episode_steps=7)
    env = gym.make("hexatip_gym/ShortTip-v0", scenario=QUICK)
    env.reset(seed=0)
    for _ in range(7):
        _, _, term, trunc, info = env.step(NOOP)
    assert trunc and "scores" in info
    env = make("hexatip_gym/HexapodTip-v0", max_episode_steps=5)
    env.reset(seed=0)
    for _ in range(5):
        *_, trunc, info = env.step(NOOP)
    assert trunc and "scores" not in info
    assert env.unwrapped.episode_scores()["fallen"] is False


@pytest.mark.parametrize("kw, match", [
    ({"w_margin": float("nan")}, "w_margin"), ({"w_fall": float("inf")}, "w_fall"), ({"post_window_s": -1.0}, "post_window_s"),
    ({"max_duration_s": 0.0}, "max_duration_s"), ({"reset_noise_scale": float("nan")}, "reset_noise_scale"),
    ({"rho": "0.9"}, "rho"), ({"privileged": 1}, "privileged"), ({"width": 0}, "width"),
])
def test_bad_env_kwargs(kw, match):
    with pytest.raises(ValueError, match=match):
        make("hexatip_gym/HexapodTip-v0", **kw)


def test_scenario_kwargs_apply_to_every_randomized_draw():
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="random-small", friction=0.55, stance="all")
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert info["scenario"]["friction"] == 0.55 and info["scenario"]["stance"] == "all"


def test_a_divergence_in_reset_is_a_flagged_truncated_episode():
    """An impossible configuration (stance height beyond the legs) must not crash reset(), which
    would take a whole vector of envs down: reset flags it and the first step truncates."""
    env = make("hexatip_gym/HexapodTip-v0", stance_height=5.0)
    obs, info = env.reset(seed=0)
    if "sim_error" not in info:
        pytest.skip("this configuration did not diverge during settling on this build")
    assert np.isfinite(obs).all()
    _, _, term, trunc, info = env.step(NOOP)
    assert trunc and not term and info["sim_error"] and "scores" in info


def test_nan_in_the_state_truncates_with_sim_error():
    env = make("hexatip_gym/HexapodTip-v0")
    env.reset(seed=0)
    import mujoco
    m = env.unwrapped.sim.model
    root = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")]
    env.unwrapped.sim.data.qvel[root + 2] = np.nan        # the torso's vertical velocity
    _, r, term, trunc, info = env.step(NOOP)
    assert trunc and "sim_error" in info and info["scores"]["sim_error"]
    assert r == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))


def test_a_randomized_suite_with_families_draws_them_in_the_env():
    """``gym.make(id, scenario="hard")``: each reset draws one of the suite's plate families (∝ its size)
    with the suite's defaults and redraw rules, as evaluate.py's draws are made; it drew the shared
    distribution alone before (no family, no defaults: hold_s 5 instead of hard's 3)."""
    from hexatip_gym.scenarios import check_friction_feasible, load_suite_file, make_scenario
    spec = load_suite_file("hard")
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="hard")
    names = set()
    for seed in range(6):
        _, info = env.reset(seed=seed)
        sc = info["scenario"]
        family = sc["name"].split("-", 1)[1]
        assert family in {f["name"] for f in spec["families"] if f.get("env", "tilt") == "tilt"}
        assert sc["hold_s"] == spec["defaults"]["hold_s"] and sc["tilt_ramp_s"] == spec["defaults"]["tilt_ramp_s"]
        check_friction_feasible(make_scenario(sc))         # beyond_friction: redraw (raises otherwise)
        names.add(family)
    assert len(names) >= 3
    assert env.reset(seed=4)[1]["scenario"] == env.reset(seed=4)[1]["scenario"]      # deterministic
