"""Issue #14: the lazy counterfactual, the lean info and the native vector env."""
from __future__ import annotations

import copy
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.commands import NOOP
from hexatip_gym.scenarios import suite_scenarios, suite_seed

DATA = Path(__file__).parent / "data"


def _paper_episode(idx: int, **kw):
    sc, seed = suite_scenarios("paper6")[idx], suite_seed("paper6", idx)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, **kw)
    obs, _ = env.reset(seed=seed)
    pol = make_policy("paper", env)
    pol.reset(seed)
    u = env.unwrapped
    while True:
        a = pol.act(obs)
        obs, _, term, trunc, info = env.step(a)
        if a["recover"] == 1 and info.get("command") == "accepted":
            # lazy: the step that commands the recovery has not run the rollout
            assert u._cf_pending is not None and u.scorer.t_fall is None
        if term or trunc:
            return env, obs, info


@pytest.mark.parametrize("noise", [False, True])
def test_counterfactual_equals_a_real_rerun_without_intervention(noise):
    """The lazy rollout (state and noise stream saved at the trigger) gives the t_fall of the same
    episode rerun with the same seed and no intervention — sensor noise included (#11)."""
    sc = dict(stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-40.0, tilt_rate_deg_s=4.0, tilt_start_s=1.0,
              hold_s=4.0, **({"noise_attitude_deg": 0.2, "noise_force_frac": 0.02, "noise_joint": 1e-3} if noise else {}))
    scores = {}
    for policy in ("paper", "none"):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc)
        obs, _ = env.reset(seed=11)
        pol = make_policy(policy, env)
        pol.reset(11)
        while True:
            obs, _, term, trunc, info = env.step(pol.act(obs))
            if term or trunc:
                break
        scores[policy] = info["scores"]
    assert scores["paper"]["triggered"] and scores["none"]["would_fall"]
    assert scores["paper"]["t_fall"] == scores["none"]["t_fall"]
    assert scores["paper"]["t_onset"] == scores["none"]["t_onset"]


def test_episode_scores_mid_episode_resolve_and_continue_exactly():
    sc, seed = suite_scenarios("paper6")[0], suite_seed("paper6", 0)

    def run(peek: bool):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc)
        obs, _ = env.reset(seed=seed)
        pol = make_policy("paper", env)
        pol.reset(seed)
        obs_log, peeked = [], None
        while True:
            a = pol.act(obs)
            obs, _, term, trunc, info = env.step(a)
            obs_log.append(obs)
            if peek and a["recover"] == 1:
                peeked = env.unwrapped.episode_scores()     # runs the rollout now
                assert env.unwrapped._cf_pending is None
            if term or trunc:
                return np.array(obs_log), info["scores"], peeked

    o1, s1, _ = run(False)
    o2, s2, peeked = run(True)
    assert np.array_equal(o1, o2)
    for k in ("t_fall", "false_alarm", "lead_time", "would_fall", "t_onset"):
        assert s1[k] == s2[k] == peeked[k]


def test_pending_counterfactual_survives_save_load_and_deepcopy():
    sc, seed = suite_scenarios("paper6")[0], suite_seed("paper6", 0)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc)
    obs, _ = env.reset(seed=seed)
    pol = make_policy("paper", env)
    pol.reset(seed)
    while True:
        a = pol.act(obs)
        obs, *_ = env.step(a)
        if a["recover"] == 1:
            break
    u = env.unwrapped
    st = u.save_state()
    twin = copy.deepcopy(u)
    a = u.episode_scores()
    u.load_state(st)
    assert u._cf_pending is not None
    assert u.episode_scores() == a == twin.episode_scores() | {"qp_time_mean_us": a["qp_time_mean_us"]}


def test_lean_info_keeps_the_full_info_values():
    kw = dict(scenario="climb-135", counterfactual=False)
    full = gym.make("hexatip_gym/HexapodTip-v0", **kw)
    lean = gym.make("hexatip_gym/HexapodTip-v0", info_level="lean", **kw)
    o1, _ = full.reset(seed=3)
    o2, i2 = lean.reset(seed=3)
    for _ in range(30):
        o1, r1, t1, u1, i1 = full.step(NOOP)
        o2, r2, t2, u2, i2 = lean.step(NOOP)
        assert np.array_equal(o1, o2) and r1 == r2
        assert set(i2) < set(i1)
        for k, v in i2.items():
            assert np.array_equal(v, i1[k]), k
    with pytest.raises(ValueError, match="info_level"):
        gym.make("hexatip_gym/HexapodTip-v0", info_level="some")


# ============================================================================== cached resets, unobserved steps
NOISY = dict(name="noisy", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-30.0, tilt_rate_deg_s=6.0,
             tilt_start_s=0.2, hold_s=0.6, noise_gyro=0.01, noise_force_frac=0.02, noise_joint=0.001,
             payload_mass=300.0)
CMD = {"recover": 1, "leg": 1, "foothold": np.array([0.2, -0.1], np.float32), "swing_time": np.array([0.6], np.float32)}


def _episode_rest(u, first):
    """The rest of ``u``'s episode: ``first`` then no-ops; every step's outputs (bytes for arrays)."""
    out, a = [], first
    while True:
        o, r, te, tr, info = u.step(a)
        a = NOOP
        out.append((o.tobytes(), r, te, tr, {k: (v.tobytes() if isinstance(v, np.ndarray) else v)
                                             for k, v in info.items() if k != "scores"},
                    {k: v for k, v in info.get("scores", {}).items() if k != "qp_time_mean_us"}))
        if te or tr:
            return out


def test_reset_from_snapshot_is_reset_then_load_state():
    """The decision envs' cached reset skips the reset's settle: the episode that continues is bit for bit
    the one after reset(seed) + load_state (noise stream, weighed payload mass and a recovery included)."""
    from hexatip_gym.envs.tip_env import HexapodTipEnv
    src = HexapodTipEnv(scenario=NOISY, counterfactual=False, info_level="lean")
    src.reset(seed=5)
    for _ in range(12):
        src.step(NOOP)
    st, rng, extra = src.save_state(), src.np_random.bit_generator.state, src.settled_snapshot()
    assert extra["weighed"] and extra["mass_est"] > src.robot.total_mass + 200   # the payload was weighed
    old = HexapodTipEnv(scenario="climb-135", counterfactual=False, info_level="lean")
    old.reset(seed=5, options={"scenario": NOISY})
    old.load_state(st)
    old.np_random.bit_generator.state = rng
    new = HexapodTipEnv(scenario="climb-135", counterfactual=False, info_level="lean")
    new.reset(seed=1)                                    # an unrelated episode before
    new.reset_from_snapshot(st, extra, rng, seed=5, options={"scenario": NOISY})
    assert new.mass_est == old.mass_est and new.controller.m == old.controller.m
    assert new.active == old.active and new.t_end == old.t_end
    assert _episode_rest(new, CMD) == _episode_rest(old, CMD)


def test_step_unobserved_is_the_step_without_its_observation():
    """step_unobserved changes the env exactly as step does (the estimate and observation are only skipped):
    same lean info (less fasm_est_deg), rewards, flags and scores, and a later step() sees the same state."""
    from hexatip_gym.envs.tip_env import HexapodTipEnv
    a, b = (HexapodTipEnv(scenario=NOISY, counterfactual=True, info_level="lean") for _ in range(2))
    a.reset(seed=2)
    b.reset(seed=2)
    for t in range(200):
        act = CMD if t == 10 else NOOP
        _, r, te, tr, ia = a.step(act)
        te2, tr2, ib = b.step_unobserved(None if t != 10 else CMD)
        assert (te, tr) == (te2, tr2) and r == sum(v for k, v in ib.items() if k.startswith("reward_"))
        assert set(ib) == set(ia) - {"fasm_est_deg"}
        for k, v in ib.items():
            assert (v == ia[k]) if k != "foot_forces" else np.array_equal(v, ia[k]), k
        if t == 20:                                   # switch back: the observed steps are the same too
            rest_a, rest_b = _episode_rest(a, NOOP), _episode_rest(b, NOOP)
            assert rest_a == rest_b and "t_fall" in rest_a[-1][-1]
            return
    raise AssertionError("unreachable")


# ============================================================================== the native vector env
from gymnasium.vector import AutoresetMode, VectorEnv  # noqa: E402

SHORT = dict(name="short", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-6.0, tilt_rate_deg_s=6.0,
             tilt_start_s=0.2, hold_s=0.2, noise_gyro=0.01, noise_force_frac=0.01)


def _vec(n, **kw):
    return gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=n, vectorization_mode="vector_entry_point", **kw)


def _batched(actions):
    return {k: np.stack([np.asarray(a[k]) for a in actions]) for k in actions[0]}


def test_vector_env_spaces_and_contract():
    v = _vec(3, scenario=SHORT)
    assert isinstance(v, VectorEnv) and v.num_envs == 3
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    single = gym.make("hexatip_gym/HexapodTip-v0", scenario=SHORT)
    assert v.single_observation_space == single.observation_space
    assert v.single_action_space == single.action_space
    obs, info = v.reset(seed=0)
    assert obs.shape == (3, len(single.unwrapped.obs_names)) and obs.dtype == np.float32
    assert obs in v.observation_space and info["_time"].all()
    v.action_space.seed(0)
    obs, r, term, trunc, info = v.step(v.action_space.sample())
    assert obs in v.observation_space and r.shape == term.shape == trunc.shape == (3,)
    v.close()


def test_vector_env_robot_k_is_the_single_env_seeded_s_plus_k_with_autoreset():
    """N = 3 over a whole episode and into the next (NEXT_STEP autoreset), commands included."""
    n, seed = 3, 7
    v = _vec(n, scenario=SHORT, counterfactual=True)
    singles = [gym.make("hexatip_gym/HexapodTip-v0", scenario=SHORT, info_level="lean") for _ in range(n)]
    obs, _ = v.reset(seed=seed)
    ref = [e.reset(seed=seed + k)[0] for k, e in enumerate(singles)]
    assert np.abs(obs - np.array(ref)).max() <= 1e-9
    rng = np.random.default_rng(0)
    ended = np.zeros(n, dtype=bool)
    reset_seen = np.zeros(n, dtype=bool)
    steps = 0
    while not reset_seen.all():
        acts = [dict(NOOP) for _ in range(n)]
        for k in range(n):
            if steps == 10 + 5 * k:      # one recovery command each, at different ticks
                acts[k] = {"recover": 1, "leg": 1, "foothold": rng.uniform(-1, 1, 2).astype(np.float32),
                           "swing_time": np.array([0.5], np.float32)}
        obs, r, term, trunc, info = v.step(_batched(acts))
        steps += 1
        for k, e in enumerate(singles):
            if ended[k]:                 # the vector reset this robot on this step: the single env does too
                o, i = e.reset()
                assert not (term[k] or trunc[k]) and r[k] == 0.0
                reset_seen[k] = True
                ended[k] = False
            else:
                o, rr, t1, t2, i = e.step(acts[k])
                assert (rr, t1, t2) == (r[k], term[k], trunc[k])
                if t1 or t2:
                    ended[k] = True
                    sc = info["scores"]
                    assert sc["_t_fall"][k]
                    for key, val in i["scores"].items():
                        if key != "qp_time_mean_us":
                            assert sc[key][k] == val, key
            assert np.abs(obs[k] - o).max() <= 1e-9
        assert steps < 2000
    v.close()


def test_vector_env_threads_do_not_change_results():
    kw = dict(scenario=SHORT)
    a, b = _vec(4, num_threads=1, **kw), _vec(4, num_threads=3, **kw)
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    act = _batched([NOOP] * 4)
    for _ in range(40):
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb)


def test_walk_vector_env_matches_single():
    kw = dict(scenario="walk-straight")
    v = gym.make_vec("hexatip_gym/HexapodWalk-v0", num_envs=2, vectorization_mode="vector_entry_point", **kw)
    singles = [gym.make("hexatip_gym/HexapodWalk-v0", info_level="lean", **kw) for _ in range(2)]
    obs, _ = v.reset(seed=4)
    ref = [e.reset(seed=4 + k)[0] for k, e in enumerate(singles)]
    act = _batched([NOOP] * 2)
    for _ in range(60):
        obs, r, *_ = v.step(act)
        ref = [e.step(NOOP)[0] for e in singles]
        assert np.array_equal(obs, np.array(ref))


def test_vector_info_keeps_none_beside_numbers_and_floats_beside_ints():
    """Two robots ending on one step, one with a chosen leg and one without, used to crash the vector env
    (Gymnasium's _add_info makes an int array, then cannot put None in it); a float after an int was
    truncated.  The array becomes an object array of the values as given; the mask says which are set."""
    from hexatip_gym.envs.vector import put_info_value
    a = put_info_value(np.zeros(3, dtype=int), 0, 2)
    a = put_info_value(a, 2, None)
    assert a.dtype == object and list(a) == [2, 0, None]
    b = put_info_value(put_info_value(np.zeros(2, dtype=np.int64), 0, 1), 1, 2.5)
    assert list(b) == [1, 2.5]
    c = put_info_value(np.zeros((2, 3)), 1, None)
    assert c.shape == (2,) and c[1] is None and np.array_equal(c[0], np.zeros(3))
    d = np.zeros(2)
    assert put_info_value(d, 1, 3) is d and d[1] == 3.0          # the common case: in place, same dtype


def test_vector_env_batched_noops_parse_like_single_actions():
    """The vector env finds the batch's no-ops at once (vector.py _noop_mask): a batch with a no-op whose
    leg is out of range, a NaN foothold or a bool recover still raises parse_action's ValueError, and a
    batch of no-ops and commands steps exactly as the same actions given one per robot."""
    from hexatip_gym.commands import noop
    a, b = _vec(3, scenario=SHORT), _vec(3, scenario=SHORT)
    a.reset(seed=4)
    b.reset(seed=4)
    cmd = {"recover": 1, "leg": 1, "foothold": np.array([0.1, 0.0], np.float32),
           "swing_time": np.array([0.5], np.float32)}
    for t in range(6):
        acts = [noop(), cmd if t == 2 else noop(), noop()]
        oa, ra, ta, ua, ia = a.step(_batched(acts))
        ob, rb, tb, ub, ib = b.step(acts)
        assert oa.tobytes() == ob.tobytes() and np.array_equal(ra, rb) and np.array_equal(ta, tb)
        assert (ia.get("command") == ib.get("command")).all() if "command" in ia else "command" not in ib
    for bad in ({"leg": np.array([0, 6, 0])}, {"foothold": np.array([[0, 0], [np.nan, 0], [0, 0]], np.float32)},
                {"recover": np.array([False, False, False])}):
        acts = _batched([noop(), noop(), noop()])
        acts.update(bad)
        with pytest.raises(ValueError):
            a.step(acts)
    a.close()
    b.close()


def test_step_unobserved_failure_reports_the_estimate_of_the_last_reading():
    """A simulation failure right after unobserved ticks: the truncating step's info (made from the last
    good reading, its estimate computed on demand) and scores are those of step()'s."""
    from hexatip_gym.envs.tip_env import HexapodTipEnv
    from hexatip_gym.sim.simulator import SimulationDiverged
    a, b = (HexapodTipEnv(scenario=NOISY, counterfactual=False, info_level="lean") for _ in range(2))
    for e in (a, b):
        e.reset(seed=3)
        for _ in range(15):
            e.step(NOOP)
    for _ in range(5):
        a.step(NOOP)
        b.step_unobserved()

    def boom():
        raise SimulationDiverged("forced in the test")
    a.sim.check = b.sim.check = boom
    oa, ra, ta, ua, ia = a.step(NOOP)
    te, tr, ib = b.step_unobserved()
    assert ua and tr and not (ta or te) and ia["sim_error"] == ib["sim_error"]
    assert ia["fasm_est_deg"] == ib["fasm_est_deg"] and set(ia) == set(ib)
    assert ia["scores"] | {"qp_time_mean_us": 0} == ib["scores"] | {"qp_time_mean_us": 0}


def test_physics_with_sensors_on_the_last_substep_only_is_mj_step():
    """HexapodSim.physics (sensors computed on the tick's last substep only) leaves the full physics state,
    the sensor block, the warnings and the derived fields exactly as ``mj_step(nstep=frame_skip)``, and
    puts the model's disable flags back."""
    import mujoco
    from hexatip_gym.envs.tip_env import HexapodTipEnv
    env = HexapodTipEnv(scenario=NOISY, counterfactual=False)
    env.reset(seed=4)
    for _ in range(12):
        env.step(NOOP)
    sim = env.sim
    m, d = sim.model, sim.data
    ref = mujoco.MjData(m)
    mujoco.mj_copyData(ref, m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    for _ in range(5):
        flags = m.opt.disableflags
        sim.physics()
        assert m.opt.disableflags == flags
        mujoco.mj_step(m, ref, nstep=sim.frame_skip)
        sa, sb = (np.empty(mujoco.mj_stateSize(m, spec)) for _ in range(2))
        mujoco.mj_getState(m, d, sa, spec)
        mujoco.mj_getState(m, ref, sb, spec)
        assert sa.tobytes() == sb.tobytes()
        for f in ("sensordata", "subtree_com", "xmat", "xpos", "qacc_warmstart", "cfrc_ext"):
            assert getattr(d, f).tobytes() == getattr(ref, f).tobytes(), f
        assert np.array_equal(d.warning.number, ref.warning.number)


@pytest.mark.parametrize("command", [True, False])
def test_step_unobserved_scored_gives_the_same_scores(command):
    """step_unobserved(scored=True) skips the true FASM where no score reads it: the same flags, events,
    foot forces, static margin and end-of-episode scores as step_unobserved(); the true margin where it
    is computed is the same; the skipped ticks lie between the command and the touchdown or after the
    post-touchdown window (with a command), or after the onset (without one)."""
    from hexatip_gym.envs.tip_env import HexapodTipEnv
    a, b = (HexapodTipEnv(scenario=NOISY, counterfactual=True, info_level="lean") for _ in range(2))
    a.reset(seed=2)
    b.reset(seed=2)
    skipped, t_cmd = [], None
    for t in range(400):
        act = dict(CMD, leg=5) if (command and t == 10) else None      # leg 6: lands 9 ticks later
        te, tr, ia = a.step_unobserved(act)
        te2, tr2, ib = b.step_unobserved(act, scored=True)
        assert (te, tr) == (te2, tr2) and set(ia) == set(ib)
        for k, v in ia.items():
            if k in ("fasm_true_deg", "reward_margin") and np.isnan(ib[k]):
                skipped.append(ia["time"])
                continue
            assert (v == ib[k]) if k not in ("foot_forces", "scores") else True, k
        assert np.array_equal(ia["foot_forces"], ib["foot_forces"])
        if ia.get("command") == "accepted":
            t_cmd = ia["time"]
        if te or tr:
            sa, sb = (dict(i["scores"], qp_time_mean_us=0) for i in (ia, ib))
            assert sa == sb
            break
    else:
        raise AssertionError("episode did not end")
    if command:
        assert t_cmd is not None and skipped and a.scorer.t_touchdown is not None
        td, w = a.scorer.t_touchdown, a.scorer.window_s
        assert all(t_cmd <= s < td or s > td + w for s in skipped)
        assert any(s < td for s in skipped) and any(s > td + w for s in skipped)
    else:                           # no command: only the onset reads the margin
        assert skipped and a.scorer.t_onset is not None and min(skipped) > a.scorer.t_onset
