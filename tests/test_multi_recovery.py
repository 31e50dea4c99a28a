"""Issue #13: several leg adjustments per episode, posture commands, paper-repeat, oracle-seq, and the
paper's single adjustment unchanged (max_recoveries=1)."""
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.commands import NOOP, parse_action
from hexatip_gym.scenarios import load_suite_file, suite_scenarios, suite_seed

DATA = Path(__file__).parent / "data"


def make(scenario="climb-135", **kw):
    return gym.make("hexatip_gym/HexapodTip-v0", scenario=scenario, counterfactual=False, **kw)


def leg_cmd(leg, **extra):
    return {**NOOP, "recover": 1, "leg": leg, **extra}


def run_until(env, key, n=200):
    for _ in range(n):
        _, _, term, trunc, info = env.step(NOOP)
        if key in info or term or trunc:
            return info
    raise AssertionError(f"no {key!r} within {n} steps")


def test_multi_recovery_acceptance_rules():
    env = make(max_recoveries=2)
    env.reset(seed=0)
    assert env.step(leg_cmd(0))[-1]["action_rejected"] == "leg 1 is a stance leg"
    info = env.step(leg_cmd(1, swing_time=np.array([0.6], np.float32)))[-1]
    assert info["command"] == "accepted" and info["commands_left"] == 1
    assert "not touched down" in env.step(leg_cmd(3))[-1]["command"]
    info = run_until(env, "touchdown")
    assert info["touchdown"] == 2 and info["stance_legs"] == [1, 2, 3, 5]
    assert env.step(leg_cmd(1))[-1]["action_rejected"] == "leg 2 is a stance leg"
    assert env.step(leg_cmd(3, swing_time=np.array([0.6], np.float32)))[-1]["command"] == "accepted"
    run_until(env, "touchdown")
    assert "all 2 commands" in env.step(leg_cmd(5))[-1]["command"]
    assert [c["leg"] for c in env.unwrapped.scorer.commands] == [2, 4]
    # the default keeps today's rule and message
    env = make()
    env.reset(seed=0)
    env.step(leg_cmd(1, swing_time=np.array([0.6], np.float32)))
    run_until(env, "touchdown")
    assert env.step(leg_cmd(3))[-1]["command"] == "ignored: a recovery was already commanded this episode"


def test_posture_command_moves_the_cog_and_stays_reachable():
    env = make(max_recoveries=2, posture_action=True)
    assert "shift" in env.action_space.spaces
    _, info0 = env.reset(seed=0)
    want = np.array([0.3, -0.2], np.float32)
    info = env.step({**NOOP, "posture": 1, "shift": want, "lower": np.array([0.2], np.float32),
                     "posture_time": np.array([0.6], np.float32)})[-1]
    assert info["command"] == "accepted" and info["posture_scale"] == 1.0
    info = run_until(env, "posture_done")
    for _ in range(25):
        _, _, _, _, info = env.step(NOOP)
    d = info["cog"] - info0["cog"]
    assert d[0] > 0.2 and d[1] < -0.12 and d[2] < -0.12      # moved as commanded (world ≈ body on a level plate)
    # an out-of-reach request is scaled down to what the stance legs reach (and reported)
    u = env.unwrapped
    info = env.step({**NOOP, "posture": 1, "shift": np.array([0.5, 0.5], np.float32),
                     "lower": np.array([0.3], np.float32)})[-1]
    assert 0.0 <= info["posture_scale"] <= 1.0
    run_until(env, "posture_done")
    legs = u.legs
    for i in np.flatnonzero(u.stance):
        q = legs.joints_for(int(i), u.controller.p_ref[i])
        assert np.all(q >= legs.q_lo - 1e-6) and np.all(q <= legs.q_hi + 1e-6)
    # the optional keys parse, default, and are checked like the others
    c = parse_action({**NOOP, "posture": 1, "shift": [0.1, 0.0]})
    assert c.leg is None and c.posture.tolist() == [0.1, 0.0, -0.0]
    assert parse_action({**NOOP, "posture": 0, "shift": [0.1, 0.0]}) is None
    with pytest.raises(ValueError, match="shift"):
        parse_action({**NOOP, "posture": 1, "shift": [np.nan, 0.0]})


def _hard_small(i):
    scs = suite_scenarios("hard-small")
    return scs[i], suite_seed("hard-small", i), load_suite_file("hard-small")["env_kwargs"]


def test_paper_repeat_fires_again_after_a_touchdown():
    sc, seed, kw = _hard_small(0)
    env = gym.make(sc.env_id, scenario=sc, counterfactual=False, **kw)
    obs, _ = env.reset(seed=seed)
    pol = make_policy("paper-repeat", env)
    pol.reset(seed)
    accepted, touched = [], False
    for _ in range(2000):
        obs, _, term, trunc, info = env.step(pol.act(obs))
        touched = touched or "touchdown" in info
        if info.get("command") == "accepted":
            accepted.append((info["time"], touched))
        if len(accepted) == 2 or term or trunc:
            break
    assert len(accepted) == 2 and accepted[1][1], accepted      # the second came after a touchdown


def _episode(name, sc, seed, kw, **pkw):
    env = gym.make(sc.env_id, scenario=sc, counterfactual=True, **kw)
    obs, _ = env.reset(seed=seed)
    pol = make_policy(name, env, **pkw)
    pol.reset(seed)
    while True:
        obs, _, term, trunc, info = env.step(pol.act(obs))
        if term or trunc:
            return info["scores"], pol


def test_oracle_seq_beats_or_equals_paper_on_a_mini_suite():
    sc, seed, kw = _hard_small(1)
    paper, _ = _episode("paper", sc, seed, kw)
    seq, pol = _episode("oracle-seq", sc, seed, kw, footholds=((0.0, 0.0),), depth=1, beam=1)
    assert pol.rollouts >= 4 and seq["n_commands"] >= 1
    assert (seq["success"], seq["final_margin"]) >= (paper["success"], paper["final_margin"] - 0.5)
    assert pol.best_score[0] == seq["success"]                   # the replay reaches what the search found


# Records committed to tests/data/ were written on another machine: its numpy/BLAS/MuJoCo build may round a
# sum or a norm one ulp differently, and that ulp shows in the last digit of a float (a fresh install here
# differs by 1 ulp in one field).  A change of behaviour moves these scores by far more than 1e-9 relative,
# so that is the tolerance for committed data; bit-identity is asserted only between runs of one process
# and machine (test_multi_decision's same-seed tests, test_vector_workers).  Everything that is not a float
# (legs, flags, counts, names) must still be equal.
COMMITTED_REL = 1e-9


# the physics settings of numerics 1 (the records made before numerics 2)
NUMERICS1 = {"stance_gravity_comp": False, "swing_loaded_gain": 1.0}


def _close(got, want) -> bool:
    if isinstance(want, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        return got == pytest.approx(want, rel=COMMITTED_REL, abs=1e-12, nan_ok=True)
    if isinstance(want, list) and isinstance(got, (list, tuple)):
        return len(got) == len(want) and all(_close(g, w) for g, w in zip(got, want))
    return got == want


def test_committed_record_tolerance_sees_a_real_change_and_nothing_smaller():
    assert _close(0.1 + 0.2, 0.3) and _close([1, [2.0, 0.30000000000000004]], [1, [2.0, 0.3]])
    assert not _close(1.0 + 1e-7, 1.0) and not _close([1.0], [1.0, 2.0]) and not _close(float("nan"), 1.0)
    assert not _close("135", "246") and not _close(None, 0.0)


def test_max_recoveries_1_reproduces_the_records_from_before_issue_13():
    """tests/data/random_small_paper_pre13.json: evaluate.py records of `paper` on random-small made by the
    code just before the multi-recovery merge (same physics; the controller was then told the true mass,
    hence known_payload=True). Numerics 1's physics settings (no stance gravity compensation, the bare-PD
    swing servo), the defaults before numerics 2, to the committed-record tolerance."""
    ref = json.loads((DATA / "random_small_paper_pre13.json").read_text())
    scs = suite_scenarios("random-small")
    for i, r in enumerate(ref):
        scores, _ = _episode("paper", scs[i], suite_seed("random-small", i), {"max_recoveries": 1,
                                                                                "known_payload": True, **NUMERICS1})
        for k, v in r.items():
            if k in scores:
                assert _close(scores[k], v), (r["scenario"], k, v, scores[k])
        # issue #13's extended fields stay out (n_commands is issue #22's job field, in every record now)
        assert "commands" not in scores and "final_margin" not in scores and r["success"] == scores["success"]


def test_oracle_seq_first_success_equals_the_full_search_success_with_fewer_rollouts():
    sc, seed, kw = _hard_small(1)
    small = dict(footholds=((0.0, 0.0), (1.0, 0.0)), depth=2, beam=1)
    full, pf = _episode("oracle-seq", sc, seed, kw, **small)
    first, p1 = _episode("oracle-seq-first", sc, seed, kw, **small)
    assert p1.best_score[0] == pf.best_score[0]          # a surviving sequence exists for both or neither
    assert first["success"] == full["success"]
    assert p1.rollouts <= pf.rollouts
    if pf.best_score[0]:
        assert p1.best_score[1] <= pf.best_score[1]      # the first survivor, not the best margin


def test_oracle_seq_wide_runs_the_narrow_search_first_then_a_wider_one():
    """oracle-seq-wide's invariant: its first rollouts are the narrow search's (same order, same budget),
    so with first_success it returns the narrow search's plan wherever that one finds a survivor; the wide
    stage (other swing / posture ramp times) only runs after it, and a full wide search is never worse."""
    from hexatip_gym.baselines.policies import ORACLE_SEQ_WIDE
    assert ORACLE_SEQ_WIDE["first_success"] and 0.8 not in ORACLE_SEQ_WIDE["wide_swing_times"]
    sc, seed, kw = _hard_small(1)
    small = dict(footholds=((0.0, 0.0),), depth=1, beam=1)
    wide = dict(wide_swing_times=(0.8, 0.3), wide_posture_times=(0.4,), wide_max_rollouts=50)
    narrow, pn = _episode("oracle-seq-first", sc, seed, kw, **small)
    first, pw = _episode("oracle-seq-wide", sc, seed, kw, **small, **wide)
    assert pw.name == "oracle-seq-wide" and pw.wide_swing_times == (0.3,)      # 0.8 is the narrow set's
    if pn.best_score[0]:                           # the narrow search succeeds: the same rollouts, the same episode
        assert pw.rollouts == pn.rollouts and pw.log[0]["rollouts_wide"] == 0
        assert {k: v for k, v in first.items() if k != "qp_time_mean_us"} == \
            {k: v for k, v in narrow.items() if k != "qp_time_mean_us"}             # (a timing)
    else:
        assert pw.rollouts > pn.rollouts
    full_n, fn = _episode("oracle-seq", sc, seed, kw, **small, scripted=False)
    full_w, fw = _episode("oracle-seq", sc, seed, kw, **small, **wide, scripted=False)
    n_narrow = 3 * 1 * 1 * 2 + 1                   # swing legs (tripod) · footholds · times · (±posture) + posture
    n_wide = 3 * 1 * 2 * 3 + 2                     # 2 swing times, (none, away@1.0, away@0.4), 2 posture-only
    assert fn.rollouts == n_narrow and fw.rollouts == n_narrow + (n_wide - n_narrow)   # root rollouts reused
    assert fw.best_score >= fn.best_score


def test_oracle_seq_early_searches_from_the_state_lead_s_before_the_trigger():
    sc, seed, kw = _hard_small(1)
    small = dict(footholds=((0.0, 0.0),), depth=1, beam=1, wide_max_rollouts=20)
    scores, pol = _episode("oracle-seq-early", sc, seed, kw, **small)
    log = pol.log[0]
    assert pol.name == "oracle-seq-early" and abs(log["t_trigger"] - log["t"] - 0.5) < 1e-6
    if scores["n_commands"]:      # the plan replayed from the rewound tick (a scripted rule: at its own trigger)
        assert scores["t_detect"] >= log["t"] - 1e-6


def test_oracle_seq_ahead_searches_earlier_only_where_the_trigger_search_fails():
    """oracle-seq-ahead = oracle-seq-wide at the trigger; only where no command from the trigger on survives
    does it search again from the state 0.5 s before (hard-cliff-005: a foot over the void at 39.0 s, the
    trigger at 39.52 s after the gait lifted the other tripod; a leg command at 39.02 s freezes the gait)."""
    scs = suite_scenarios("hard")
    i = next(k for k, s in enumerate(scs) if s.name == "hard-cliff-005")
    sc, seed, kw = scs[i], suite_seed("hard", i), load_suite_file("hard")["env_kwargs"]
    small = dict(footholds=((0.0, 0.0),), depth=1, beam=1, scripted=False, wide_swing_times=(0.3,),
                 wide_posture_times=(), wide_max_rollouts=20)
    wide, _ = _episode("oracle-seq-wide", sc, seed, kw, **small)
    ahead, pol = _episode("oracle-seq-ahead", sc, seed, kw, **small)
    assert not wide["success"] and ahead["success"]
    at_trigger, before = pol.log
    assert not at_trigger["survivor"] and before["survivor"]
    assert abs(at_trigger["t"] - before["t"] - 0.5) < 1e-6 and at_trigger["t"] == before["t_trigger"]
    # where the trigger-time search survives, nothing is rewound: the wide oracle's episode
    sc, seed, kw = _hard_small(1)
    small = dict(footholds=((0.0, 0.0),), depth=1, beam=1, wide_max_rollouts=20)
    w, pw = _episode("oracle-seq-wide", sc, seed, kw, **small)
    a, pa = _episode("oracle-seq-ahead", sc, seed, kw, **small)
    assert pw.best_score[0]                        # (this episode's trigger-time search survives)
    assert len(pa.log) == 1 and {k: v for k, v in a.items() if k != "qp_time_mean_us"} == \
        {k: v for k, v in w.items() if k != "qp_time_mean_us"}
