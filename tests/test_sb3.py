"""sb3:PATH — a per-tick SB3 PPO/SAC agent on BoxAction, read weights-only (baselines/sb3.py)."""
import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from hexatip_gym.baselines import make_policy  # noqa: E402
from hexatip_gym.baselines.ppo import UntrustedModelError  # noqa: E402
from hexatip_gym.wrappers import BoxAction  # noqa: E402

ID = "hexatip_gym/HexapodTip-v0"


@pytest.fixture(scope="module", params=["PPO", "SAC"])
def saved(request, tmp_path_factory):
    """(algorithm, path, the SB3 model itself) after a few updates, so the weights are not the initial ones."""
    env = BoxAction(gym.make(ID, scenario="climb-135", info_level="lean"))
    if request.param == "PPO":
        model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0,
                        policy_kwargs={"net_arch": [16, 16]}, device="cpu")
        model.learn(64)
    else:
        model = sb3.SAC("MlpPolicy", env, learning_starts=16, buffer_size=100, batch_size=16, seed=0,
                        policy_kwargs={"net_arch": [16, 16]}, device="cpu")
        model.learn(32)
    path = tmp_path_factory.mktemp("sb3") / f"{request.param.lower()}.zip"
    model.save(path)
    env.close()
    return request.param, path, model


def test_sb3_policy_acts_like_the_model_deterministically(saved):
    algo, path, model = saved
    env = gym.make(ID, scenario="climb-135")
    obs, _ = env.reset(seed=3)
    pol = make_policy(f"sb3:{path}", env)
    pol.reset(3)
    assert pol.algo == algo.lower()
    for _ in range(20):
        want, _ = model.predict(obs, deterministic=True)
        cmd = pol.act(obs)
        assert _same(cmd, BoxAction(env).action(want))
        assert _same(cmd, pol.act(obs))                       # deterministic
        obs, *_ = env.step(cmd)
    env.close()


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(np.asarray(a[k]), np.asarray(b[k])) for k in a)


def test_sb3_refuses_a_model_for_other_spaces(saved):
    _, path, _ = saved
    env = gym.make(ID, scenario="climb-135", privileged=True)        # more observations than it was trained on
    with pytest.raises(ValueError, match=r"expects observations of shape \(89,\)"):
        make_policy(f"sb3:{path}", env)
    dec = gym.make("hexatip_gym/HexapodTipDecision-v0")
    with pytest.raises((ValueError, TypeError)):
        make_policy(f"sb3:{path}", dec)                              # not a per-tick recovery-command env


def test_sb3_refuses_a_multidiscrete_ppo_model_and_code_in_the_file(tmp_path):
    env = gym.make(ID, scenario="climb-135")
    with pytest.raises(UntrustedModelError, match="maskable.policies. is not PPO.s or SAC.s"):
        make_policy("sb3:models/ppo_v3_s0.zip", env)                  # a ppo: decision model
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("data", json.dumps({"policy_class": {"__module__": "os"}, "observation_space": {"_shape": [89]},
                                       "action_space": {"_shape": [5], ":type:": "Box"}}))
        z.writestr("policy.pth", b"")
    with pytest.raises(UntrustedModelError, match="not PPO's or SAC's"):
        make_policy(f"sb3:{bad}", env)
    other = tmp_path / "four.zip"                                      # a Box agent of another action shape
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("data", json.dumps({"policy_class": {"__module__": "stable_baselines3.common.policies"},
                                       "observation_space": {"_shape": [89]},
                                       "action_space": {"_shape": [4], ":type:": "<class 'gymnasium.spaces.box.Box'>"}}))
        z.writestr("policy.pth", b"")
    with pytest.raises(ValueError, match=r"acts in shape \(4,\), BoxAction needs \(5,\)"):
        make_policy(f"sb3:{other}", env)


def test_the_train_sb3_agent_example_trains_saves_and_evaluates(tmp_path, capsys):
    """examples/train_sb3_agent.py with a few hundred ticks, then hexatip-evaluate --policy sb3:PATH."""
    import runpy
    mod = runpy.run_path("examples/train_sb3_agent.py")
    path = mod["train"]("ppo", 128, tmp_path / "agent")
    assert path.is_file()
    import evaluate
    assert evaluate.main(["--policy", f"sb3:{path}", "--suite", "paper6", "--episodes", "1", "--workers", "1",
                          "--out", str(tmp_path / "out"), "--no-counterfactual"]) == 0
    (rec,) = [json.loads(line) for line in open(tmp_path / "out" / "episodes.jsonl")]
    assert rec["policy"] == f"sb3:{path}" and rec["error"] is None and rec["steps"] > 10
