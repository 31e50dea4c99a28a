"""HexapodWalk-v0: Gymnasium contract, flat tripod walking, the §5.1 cliff, the recovery command, bad input."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import evaluate
import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.params import build_params
from hexatip_gym.sim.simulator import HexapodSim
from hexatip_gym.sim.terrain import Terrain
from hexatip_gym.commands import NOOP

FLAT2 = dict(name="flat-2", walk_cycles=2.0)            # 3 s standing + 2 cycles = 15 s


def make(scenario=FLAT2, **kw):
    return gym.make("hexatip_gym/HexapodWalk-v0", scenario=scenario, counterfactual=False, **kw)


def run(env, seed=0, policy=None, until=None):
    obs, info = env.reset(seed=seed)
    infos = [info]
    while True:
        obs, r, term, trunc, info = env.step(policy(obs, info) if policy else NOOP)
        infos.append(info)
        if term or trunc or (until is not None and info["time"] >= until):
            return infos, term, trunc


def test_check_env_passes():
    env = make(dict(FLAT2, walk_cycles=0.2))
    check_env(env.unwrapped, skip_render_check=True)


@pytest.fixture(scope="module")
def flat_walk():
    env = make()
    infos, term, trunc = run(env)
    return env.unwrapped, infos, term, trunc


def test_flat_walking_two_cycles(flat_walk):
    """Two gait cycles: no fall, advance ≈ v (t − 6 s) with v = 0.5 m / 6 s, straight, ≈ level margins."""
    env, infos, term, trunc = flat_walk
    assert trunc and not term and not infos[-1]["fallen"]
    g = env.driver.gait
    t = infos[-1]["time"]
    planned = g.speed * (t - g.move_start_s)
    pos = infos[-1]["body_pos"]
    assert pos[0] == pytest.approx(planned, rel=0.05)
    assert abs(pos[1]) < 0.03
    assert max(abs(i["heading_deg"]) for i in infos) < 0.5
    assert abs(pos[2] - infos[0]["body_pos"][2]) < 0.02
    s = infos[-1]["scores"]
    assert s["success"] and not s["would_fall"] and not s["triggered"] and s["t_void_step"] is None
    assert s["distance_m"] == pytest.approx(np.linalg.norm(pos[:2]))


def test_flat_walking_margin_follows_the_support_phases(flat_walk):
    """§5.1: ≈ 48° in six-leg support, ≈ 30–31° on a tripod; the stance set follows the gait."""
    env, infos, _, _ = flat_walk
    by_t = {round(i["time"], 2): i for i in infos}
    for t, legs, lo, hi in ((6.3, [1, 2, 3, 4, 5, 6], 45, 51), (9.3, [1, 2, 3, 4, 5, 6], 45, 51),
                            (7.0, [1, 3, 5], 26, 34), (10.0, [2, 4, 6], 26, 34), (12.3, [1, 2, 3, 4, 5, 6], 45, 51)):
        i = by_t[t]
        assert i["stance_legs"] == legs, t
        assert lo < i["fasm_true_deg"] < hi, (t, i["fasm_true_deg"])
        assert abs(i["fasm_est_deg"] - i["fasm_true_deg"]) < 1.0
    walking = np.array([i["fasm_true_deg"] for i in infos if i["time"] > 6.0])
    assert walking.min() > 25 and walking.max() < 52
    swinging = [i for i in infos if 4.0 < i["time"] < 5.5]
    assert all(i["gait_modes"][0] == "swing" and i["gait_modes"][1] == "stance" for i in swinging)


def test_cliff_without_intervention_tips_after_a_leg_steps_into_the_void():
    env = make("cliff-paper")
    infos, term, trunc = run(env)
    assert term and infos[-1]["fallen"]
    s = infos[-1]["scores"]
    assert s["void_leg"] == 4 and s["t_void_step"] == pytest.approx(21.0, abs=0.05)   # paper: leg 4, 21.06 s
    assert s["would_fall"] and not s["success"]
    assert s["t_void_step"] < s["t_onset"] < s["t_fall"] < s["t_void_step"] + 2.0
    five = [i for i in infos if s["t_void_step"] + 0.1 < i["time"] < s["t_void_step"] + 0.45]
    assert five and all(i["stance_legs"] == [1, 2, 3, 5, 6] and i["fasm_true_deg"] > 20 for i in five)


def test_a_loaded_swing_leg_holds_instead_of_sinking():
    """Issue #11 item 2. On cliff-paper, 1-3-5 lift off on schedule at 21.5 s while leg 4 hangs over the
    void: stance {2, 6} is a line 1.2 m behind the CoG, so the robot rolls onto the just-lifted legs 1 and 5
    (their feet are ≈ 2 cm up).  A bare PD swing servo (4e4 N/m in z, ``swing_loaded_gain=1``) lets them
    sink ≈ 0.3 m and the body drop ≈ 0.19 m while the static margin over the touching feet stays ≈ +20°
    (a ``collapse``); the loaded-servo model holds them, so the body drops about half as far and the
    fall is a ``tip`` (the static margin over stance {2, 6} went below 0 first)."""
    out = {}
    for gain in (1.0, None):
        env = make("cliff-paper", **({} if gain is None else {"swing_loaded_gain": gain}))
        infos, term, _ = run(env)
        z0 = next(i["body_pos"][2] for i in infos if i["time"] >= 21.5)
        out[gain] = (z0 - min(i["body_pos"][2] for i in infos if i["time"] >= 21.5), infos[-1]["scores"])
        assert term and infos[-1]["scores"]["void_leg"] == 4
    (soft, s_soft), (stiff, s_stiff) = out[1.0], out[None]
    assert soft > 0.15 and stiff < 0.6 * soft
    assert s_soft["fall_cause"] == "collapse" and s_stiff["fall_cause"] == "tip"


def test_recovery_command_freezes_the_gait_and_lands_the_leg():
    env = make(dict(FLAT2, walk_cycles=1.5))
    u = env.unwrapped
    state = {}

    def policy(obs, info):
        if info["time"] >= 7.5 and "t" not in state:
            state["t"] = info["time"]
            return {"recover": 1, "leg": 1, "foothold": np.zeros(2, np.float32), "swing_time": np.array([0.8], np.float32)}
        return NOOP
    infos, term, trunc = run(env, policy=policy, until=10.5)
    i_cmd = next(k for k, i in enumerate(infos) if i.get("command"))
    assert infos[i_cmd]["command"] == "accepted" and infos[i_cmd]["gait_frozen"]
    after = infos[i_cmd + 10:]
    x = np.array([i["body_pos"][0] for i in after])
    assert np.ptp(x) < 0.01                                  # the body stops
    assert any(i.get("touchdown") == 2 for i in infos) and 2 in infos[-1]["stance_legs"]
    assert infos[-1]["gait_modes"][1] == "recovery" and not u.fallen
    assert infos[-1]["stance_legs"] == [1, 2, 3, 5]          # legs 4 and 6 hold in the air


def test_baseline_policies_run_unchanged():
    env = make(dict(FLAT2, walk_cycles=0.5))
    for name in ("none", "paper", "threshold"):
        obs, info = env.reset(seed=1)
        pol = make_policy(name, env)
        pol.reset(1)
        for _ in range(60):
            obs, _, term, trunc, info = env.step(pol.act(obs))
        assert not term and not info.get("command")           # standing/walking on flat ground: no alarm


def test_save_and_load_state_replays_walking_bit_for_bit():
    env = make(dict(FLAT2, stand_s=0.6, noise_force_frac=0.01)).unwrapped
    env.reset(seed=2)
    for _ in range(140):          # into the first swing
        env.step(NOOP)
    st = env.save_state()
    rng = env.np_random.bit_generator.state
    a = [env.step(NOOP)[0] for _ in range(60)]
    env.load_state(st)
    env.np_random.bit_generator.state = rng
    b = [env.step(NOOP)[0] for _ in range(60)]
    assert np.array_equal(np.array(a), np.array(b))


def test_random_cliff_suite_is_seeded():
    env = make("cliff")
    env.reset(seed=5)
    a = env.unwrapped.active
    env.reset(seed=5)
    assert env.unwrapped.active == a
    env.reset(seed=6)
    assert env.unwrapped.active != a and env.unwrapped.active.terrain == "cliff"


def test_bad_kwargs_raise_clear_errors():
    with pytest.raises(TypeError, match="HexapodWalk-v0 got unknown kwarg"):
        make(FLAT2, tilt_peak_deg=10.0)          # a tilting-scenario field is not a walking one
    with pytest.raises(ValueError, match="duty_factor"):
        make(dict(FLAT2, duty_factor=0.3))
    with pytest.raises(ValueError, match="cliff_side"):
        make(dict(FLAT2, terrain="cliff", cliff_side="north"))
    with pytest.raises(ValueError, match="unknown WalkScenario"):
        make("climb-135")
    with pytest.raises(ValueError, match="walk_cycles"):
        make(dict(FLAT2, walk_cycles=0.0))


def test_fixed_terrain_sim_has_no_platform():
    robot, contact, control = build_params()
    sim = HexapodSim(robot, contact, control, None, terrain=Terrain())
    sim.reset(np.zeros((6, 3)) + [0.0, 0.0, 0.5], np.array([0.0, 0.0, 2.0]), np.array([1.0, 0, 0, 0]), np.ones(6, bool))
    assert np.allclose(sim.platform_rot(), np.eye(3))
    with pytest.raises(RuntimeError, match="no platform"):
        sim.set_platform(np.eye(3), np.zeros(3))


def test_evaluate_runs_a_walking_suite(tmp_path):
    p = tmp_path / "walkq.yaml"
    p.write_text("env: walk\nscenarios:\n  - {name: quick-walk, walk_cycles: 0.6}\n")
    assert evaluate.main(["--policy", "none", "--suite", str(p), "--workers", "1", "--out", str(tmp_path / "o"),
                          "--plots", str(tmp_path / "pl")]) == 0
    import json
    rec = json.loads((tmp_path / "o" / "episodes.jsonl").read_text().splitlines()[0])
    assert rec["scenario"] == "quick-walk" and rec["success"] and "t_void_step" in rec
    assert rec["stance_legs"] == [1, 2, 3, 4, 5, 6] and len(list((tmp_path / "pl").glob("*.png"))) == 1


def test_a_cliff_episodes_scores_are_plain_python_values():
    """The records are JSON (hexatip-evaluate writes each episode's scores): no numpy scalar may reach
    them, e.g. the leg that stepped into the void (the gait kernel's flags are numpy arrays)."""
    import json

    from hexatip_gym.scenarios import suite_scenarios
    sc = suite_scenarios("cliff-paper")[0]
    env = gym.make(sc.env_id, scenario=sc, counterfactual=False)
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(NOOP)
        if term or trunc:
            break
    scores = info["scores"]
    assert isinstance(scores["void_leg"], int) and 1 <= scores["void_leg"] <= 6
    json.dumps(scores)                    # raises on a numpy scalar
    env.close()
