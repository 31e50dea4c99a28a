"""Issue #22: the robot has a job — stepping in place on the deck (job: gait) or walking a course — and
the per-episode score is the fraction of it done, counted only standing where it stood."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.commands import GAIT_RESUME, GAIT_STOP, noop
from hexatip_gym.scoring import job_score
from hexatip_gym import stats

LEVEL = {"stance": "135", "job": "gait", "tilt_peak_deg": 5.0, "tilt_azimuth_deg": 0.0, "tilt_rate_deg_s": 2.0,
         "tilt_start_s": 1.0, "hold_s": 4.0}          # a gentle tilt: stepping in place is safe throughout


def _env(scenario=LEVEL, env_id="hexatip_gym/HexapodTip-v0", **kw):
    return gym.make(env_id, scenario=scenario, max_recoveries=3, posture_action=True, gait_action=True,
                    counterfactual=False, **kw)


def _run(env, schedule=None, policy=None, seed=0):
    obs, info = env.reset(seed=seed)
    if policy is not None:
        policy.reset(seed)
    k, events = 0, []
    while True:
        a = policy.act(obs) if policy is not None else (schedule or {}).get(k, noop())
        obs, _, term, trunc, info = env.step(a)
        events += info.get("gait_events", [])
        k += 1
        if term or trunc:
            return info["scores"], events


def test_job_score_is_progress_only_when_standing():
    assert job_score(0.6, True) == 0.6
    assert job_score(0.6, False) == 0.0
    assert job_score(1.0, False) == 0.0


def test_stepping_in_place_completes_every_planned_step():
    """On a gently tilting deck the tripod gait alternates its groups every half cycle (T = 6 s, §5.1),
    the scenario's lifted legs first: every planned step completes, the score is 1."""
    s, events = _run(_env())
    dur = 1.0 + 5.0 / 2.0 + 0.5 + 4.0               # tilt start + ramp + hold: 8 s of episode
    assert s["job"] == "gait" and s["success"]
    # touchdowns at 3.0, 6.0 s (0.5 + 2.5 s swing, then every 3 s); 9.0 > the 8.0 s end
    assert s["job_steps_planned"] == int((dur - 0.13 - 3.0) // 3.0) + 1 == 2
    assert s["job_steps_done"] == 2 and s["job_progress"] == 1.0 and s["score"] == 1.0
    lifts = [e for e in events if e[0] == "liftoff"]
    assert sorted(e[1] for e in lifts[:3]) == [2, 4, 6]          # the lifted tripod swings first
    assert sorted(e[1] for e in lifts[3:6]) == [1, 3, 5]
    assert s["n_commands"] == 0 and s["t_first_command"] is None


def test_a_stop_at_the_first_tick_does_no_job():
    s, events = _run(_env(), {0: {**noop(), "gait": GAIT_STOP}})
    assert s["success"] and s["job_progress"] == 0.0 and s["score"] == 0.0
    assert s["n_commands"] == 1 and s["t_first_command"] == pytest.approx(0.5)
    assert not [e for e in events if e[0] == "touchdown"]        # the lifted legs hang where they were


def test_resume_restarts_the_gait_and_loses_only_the_pause():
    scenario = {**LEVEL, "hold_s": 10.0}                        # 14 s: touchdowns 3, 6, 9, 12 planned
    s_none, _ = _run(_env(scenario))
    stop, resume = 140, 300                                     # stop at 3.3 s (six legs down), resume at 6.5 s
    s, events = _run(_env(scenario), {stop: {**noop(), "gait": GAIT_STOP}, resume: {**noop(), "gait": GAIT_RESUME}})
    assert s_none["job_steps_done"] == s_none["job_steps_planned"] == 4
    assert s["n_resumes"] == 1 and s["success"]
    # one step before the stop; after the resume a six-leg window (0.5 s) and a 2.5 s swing: touchdowns at
    # 9.5 and 12.5 s (the end is 14 s) — two more; the pause cost one step of four
    assert s["job_steps_done"] == 3 and s["score"] == pytest.approx(0.75)
    kinds = [e[0] for e in events]
    assert kinds.index("gait_resumed") < len(kinds) - 1 and "gait_frozen" in kinds


def test_resume_refusals():
    env = _env()
    env.reset(seed=0)
    _, _, _, _, info = env.step({**noop(), "gait": GAIT_RESUME})
    assert info["resume"] == "rejected" and "not stopped" in info["action_rejected"]
    _, _, _, _, info = env.step({**noop(), "gait": GAIT_STOP})
    assert info["command"] == "accepted"
    # legs 2, 4, 6 hang and so would legs of the other tripod after a posture: a resume with a leg is refused
    _, _, _, _, info = env.step({**noop(), "recover": 1, "leg": 1, "gait": GAIT_RESUME})
    assert info["resume"] == "rejected" and "alone" in info["action_rejected"]
    hold = gym.make("hexatip_gym/HexapodTip-v0", scenario={"stance": "135"}, gait_action=True, counterfactual=False)
    hold.reset(seed=0)
    _, _, _, _, info = hold.step({**noop(), "gait": GAIT_STOP})
    assert info["command"] == "rejected" and "no running gait" in info["action_rejected"]
    _, _, _, _, info = hold.step({**noop(), "gait": GAIT_RESUME})
    assert info["resume"] == "rejected" and "job: hold" in info["action_rejected"]


def test_a_posture_change_waits_for_the_gait_to_stop():
    env = _env()
    env.reset(seed=0)
    crouch = {**noop(), "posture": 1, "shift": np.zeros(2, np.float32), "lower": np.array([0.3], np.float32),
              "posture_time": np.array([1.0], np.float32)}
    _, _, _, _, info = env.step(crouch)
    assert info["command"] == "rejected" and "gait stopped" in info["action_rejected"]
    _, _, _, _, info = env.step({**crouch, "gait": GAIT_STOP})
    assert info["command"] == "accepted" and info["gait"] == "stopped"


def test_the_held_tripod_has_a_complete_job():
    """paper6's held tripod (job: hold) keeps the paper's experiment: the score is the standing success."""
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="lateral-135", counterfactual=False)
    s, _ = _run(env)
    assert s["job"] == "hold" and s["job_progress"] == 1.0 and s["score"] == float(s["success"])


def test_walking_course_progress():
    """walk-flat: the course is the schedule's displacement (speed × time after the start-up half step);
    walking it all scores ≈ 1, stopping at the first lifted leg scores ≈ 0."""
    sc = {"name": "short", "walk_cycles": 2.0}
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario=sc, max_recoveries=3, counterfactual=False)
    s, _ = _run(env)
    g = env.unwrapped.driver.gait
    assert s["job"] == "course" and s["course_length_m"] == pytest.approx(g.speed * (env.unwrapped.t_end - g.move_start_s))
    assert s["success"] and s["job_progress"] == pytest.approx(1.0, abs=0.08)
    s2, _ = _run(env, policy=make_policy("stop-walking", env))
    assert s2["success"] and s2["n_commands"] == 1 and s2["job_progress"] < 0.05 and s2["score"] < 0.05


def test_trivial_rules_act_at_the_first_tick():
    env = _env()
    for name, n in (("legs-down-t0", 3), ("crouch-legs-t0", 3), ("stop-walking", 1)):
        s, _ = _run(env, policy=make_policy(name, env))
        assert s["n_commands"] == n and s["t_first_command"] == pytest.approx(0.5), name
        assert s["job_progress"] == 0.0, name
    s, _ = _run(env, policy=make_policy("crouch-t0", env))           # refused while the gait runs
    assert s["n_commands"] == 0 and s["score"] == 1.0


def test_oracle_any_never_ends_below_the_rules_it_replays():
    scenario = {**LEVEL, "tilt_peak_deg": 36.0, "tilt_rate_deg_s": 4.0, "tilt_azimuth_deg": 90.0, "hold_s": 6.0}
    env = _env(scenario)
    got = {name: _run(env, policy=make_policy(name, env))[0]["score"]
           for name in ("none", "paper", "legs-down-t0", "oracle-any")}
    assert got["oracle-any"] >= max(got["none"], got["paper"], got["legs-down-t0"]) - 1e-12, got
    assert got["none"] == 0.0                         # stepping on a 36° roll tips the tripod


def _rec(policy, fam, i, score, success, n_commands=0):
    return {"policy": policy, "suite": "s", "scenario": f"s-{fam}-{i:03d}", "family": fam, "score": score,
            "success": success, "job_progress": score if success else 0.5, "n_commands": n_commands,
            "t_first_command": 1.0 if n_commands else None}


def test_rescue_needless_harm_by_hand():
    recs = [_rec("none", "a", 0, 1.0, True), _rec("none", "a", 1, 0.0, False), _rec("none", "b", 0, 1.0, True),
            _rec("none", "b", 1, 0.0, False),
            _rec("m", "a", 0, 0.5, True, 1), _rec("m", "a", 1, 0.4, True, 1), _rec("m", "b", 0, 0.0, False, 1),
            _rec("m", "b", 1, 0.0, False, 2)]
    rows = {r["policy"]: r for r in stats.job_summary(recs)}
    m = rows["m"]
    assert m["rescue_rate"] == 0.5           # of the two episodes none loses, m saves one
    assert m["needless_rate"] == 1.0         # it commanded on both that none saves
    assert m["harm_rate"] == 0.5             # and lost one of them
    assert m["score_mean"] == pytest.approx(0.225) and m["score_a"] == pytest.approx(0.45) and m["score_b"] == 0.0
    assert m["score_mean_lo"] <= m["score_mean"] <= m["score_mean_hi"]
    assert rows["none"]["score_iqm"] == pytest.approx(0.5)
    d = stats.paired(recs, "m", "none")
    assert d["diff"] == pytest.approx(0.225 - 0.5) and d["wins"] == 1 and d["losses"] == 2
    # a saturated family leaves the aggregate, not the per-family table
    m2 = {r["policy"]: r for r in stats.job_summary(recs, saturated=("b",))}["m"]
    assert m2["score_mean"] == pytest.approx(0.45) and m2["score_b"] == 0.0 and m2["saturated"] == ["b"]


def test_a_stop_parks_the_legs_it_leaves_hanging():
    """Stopped mid-swing, the hanging legs rise to the parked pose (q_hold) within PARK_S instead of
    staying where the stop caught them (held low, a crouch would drive them into the deck)."""
    env = _env()
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    names = u.obs_names
    iq = np.array([[names.index(f"q_{j}{n}") for j in ("theta", "x", "z")] for n in range(1, 7)])
    for k in range(100):                       # legs 2, 4, 6 swing down from 0.5 s; at 2.5 s they are low
        obs, *_ = env.step(noop())
    low = np.asarray(obs)[iq][[1, 3, 5]]
    obs, _, _, _, info = env.step({**noop(), "gait": GAIT_STOP})
    assert info["gait"] == "stopped"
    assert np.abs(low - u.legs.q_hold[[1, 3, 5]]).max() > 0.05      # not parked when stopped
    for k in range(50):                        # 1 s: the 0.5 s park and the servo's settling
        obs, *_ = env.step(noop())
    assert np.abs(np.asarray(obs)[iq][[1, 3, 5]] - u.legs.q_hold[[1, 3, 5]]).max() < 0.02


def test_intervals_are_seeded_and_do_not_depend_on_the_other_methods():
    rng = np.random.default_rng(3)
    recs = [_rec(p, f, i, float(rng.random()), True) for p in ("none", "a", "b") for f in ("x", "y") for i in range(6)]
    one = {r["policy"]: r for r in stats.job_summary(recs)}
    again = {r["policy"]: r for r in stats.job_summary(recs)}
    alone = {r["policy"]: r for r in stats.job_summary([r for r in recs if r["policy"] == "a"])}
    for k in ("score_mean_lo", "score_mean_hi", "score_iqm_lo", "score_iqm_hi"):
        assert one["a"][k] == again["a"][k] == alone["a"][k], k
