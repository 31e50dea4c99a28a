"""paper-guard (baselines/guard.py): fires on a missed touchdown, not in ordinary walking, and is
paper-posture on the standing env."""
import gymnasium as gym
import numpy as np

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines import make_policy
from hexatip_gym.baselines.policies import is_known
from hexatip_gym.commands import NOOP


def _run(scenario, ticks, name="paper-guard"):
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario=scenario, counterfactual=False)
    obs, _ = env.reset(seed=0)
    pol = make_policy(name, env)
    pol.reset(0)
    u = env.unwrapped
    for _ in range(ticks):
        a = pol.act(obs)
        if a is not NOOP and a["recover"] == 1:
            return pol, u.sim.time, a
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    return pol, None, None


def test_registry_name():
    assert is_known("paper-guard")


def test_fires_on_missed_touchdown_cliff_paper():
    # leg 4 steps into the void at 21.00 s (planned touchdown); the guard fires 0.14 s later, before the
    # other tripod's lift at 21.50 s, on leg 4 with the posture away from it
    pol, t, a = _run("cliff-paper", 1100)
    assert t is not None and 21.12 < t < 21.2
    assert a["leg"] == 3 and a["posture"] == 1 and a["shift"][0] < 0 and a["shift"][1] > 0
    assert pol.log == [{"t": 21.14, "rule": "missed_touchdown", "leg": 4}]
    assert abs(pol.log[0]["t"] - t) < 1e-6               # the policy's own tick clock is the env's time


def test_silent_on_flat_walking():
    pol, t, _ = _run("walk-straight", 900)      # 18 s: five planned touchdowns of each tripod
    assert t is None and pol.log == []


def test_standing_env_is_paper_posture():
    """On HexapodTip-v0 (no gait) every action is paper-posture's, over a whole episode with commands."""
    acts = []
    for name in ("paper-posture", "paper-guard"):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135", counterfactual=False,
                       max_recoveries=3, posture_action=True)
        obs, _ = env.reset(seed=3)
        pol = make_policy(name, env)
        pol.reset(3)
        seq = []
        while True:
            a = pol.act(obs)
            seq.append({k: np.asarray(v).tolist() for k, v in a.items()})
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        acts.append(seq)
    assert acts[0] == acts[1]
    assert sum(a["recover"] == 1 for a in acts[0]) >= 1            # the episode has commands to compare


def test_guard_prefix_composes_the_rule_with_any_policy():
    """guard:paper-posture is paper-guard (the same actions on cliff-paper, where the rule fires), and the
    prefix is known only in front of a known policy."""
    assert is_known("guard:paper") and is_known("guard:ppo:models/x.zip") and not is_known("guard:nope")
    acts = []
    for name in ("paper-guard", "guard:paper-posture"):
        env = gym.make("hexatip_gym/HexapodWalk-v0", scenario="cliff-paper", counterfactual=False)
        obs, _ = env.reset(seed=0)
        pol = make_policy(name, env)
        pol.reset(0)
        seq = []
        for _ in range(1200):
            a = pol.act(obs)
            seq.append({k: np.asarray(v).tolist() for k, v in a.items()})
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        acts.append((seq, pol.log))
    assert acts[0] == acts[1]
    assert acts[0][1] == [{"t": 21.14, "rule": "missed_touchdown", "leg": 4}]
