"""Train a per-tick SB3 agent on HexapodTip-v0 and evaluate it with ``hexatip-evaluate --policy sb3:PATH``.

    python examples/train_sb3_agent.py --timesteps 20000 --out runs/sb3_ppo.zip       # a few minutes
    hexatip-evaluate --policy sb3:runs/sb3_ppo.zip,paper --suite paper6

The agent acts every control tick (0.02 s) through :class:`hexatip_gym.wrappers.BoxAction`, which encodes
the recovery command in ``Box(-1, 1, (5,))`` for SB3; ``--algo sac`` trains SAC instead of PPO.  Scenarios
are the randomized ``random`` draw (each reset a new one).  A few minutes of training do not give a good
policy — this shows the path from training to the benchmark's table, not a result.  Needs the train extra.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import gymnasium as gym

import hexatip_gym  # noqa: F401  (registers the ids)
from hexatip_gym.wrappers import BoxAction


def train(algo: str, timesteps: int, out: Path, seed: int = 0) -> Path:
    from stable_baselines3 import PPO, SAC
    env = BoxAction(gym.make("hexatip_gym/HexapodTip-v0", scenario="random", info_level="lean"))
    if algo == "sac":
        model = SAC("MlpPolicy", env, seed=seed, learning_starts=min(100, timesteps // 2), buffer_size=50_000,
                    policy_kwargs={"net_arch": [64, 64]}, device="cpu")
    else:
        n_steps = max(32, min(1024, timesteps))
        model = PPO("MlpPolicy", env, seed=seed, n_steps=n_steps, batch_size=min(64, n_steps),
                    policy_kwargs={"net_arch": [64, 64]}, device="cpu")
    model.learn(total_timesteps=timesteps)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)                       # SB3 appends .zip when the name lacks it
    env.close()
    return out if out.suffix == ".zip" else out.with_name(out.name + ".zip")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    ap.add_argument("--timesteps", type=int, default=20_000, help="control ticks of training (default: %(default)s)")
    ap.add_argument("--out", type=Path, default=Path("runs/sb3_agent.zip"))
    ap.add_argument("--suite", default="paper6", help="the suite to evaluate on afterwards (default: %(default)s)")
    ap.add_argument("--episodes", type=int, default=None, help="evaluate on the first N scenarios only")
    args = ap.parse_args(argv)
    path = train(args.algo, args.timesteps, args.out)
    print(f"saved {path}")
    cmd = [sys.executable, "-m", "hexatip_gym.cli.evaluate", "--policy", f"sb3:{path},none", "--suite", args.suite,
           "--workers", "1"] + (["--episodes", str(args.episodes)] if args.episodes else [])
    print("$", " ".join(cmd))
    return subprocess.call(cmd)


if __name__ == "__main__":
    sys.exit(main())
