"""Render one episode of a policy on a scenario to an animated GIF (headless).

    python scripts/render_episode.py --policy paper --scenario climb-135 --out docs/climb-135_paper.gif

Every ``--every``-th control tick is drawn (default 10 → 5 frames per simulated second); the title bar
shows time, the true FASM margin, the stance legs and the platform tilt.  Rendering on a CPU machine
(Mesa llvmpipe) runs at ≈ 10 frames/s, so a 30 s episode takes about 30 s.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
from PIL import Image, ImageDraw

import hexatip_gym  # noqa: F401  (registers the env, picks a headless GL backend)
from hexatip_gym.baselines import POLICIES, make_policy


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", default="paper", choices=sorted(POLICIES))
    ap.add_argument("--scenario", default="climb-135", help="a paper6 scenario name")
    ap.add_argument("--out", type=Path, default=Path("episode.gif"))
    ap.add_argument("--every", type=int, default=10, help="draw every N-th control tick")
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--camera", default="iso", choices=["iso", "side", "front", "wide"])
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.every < 1:
        ap.error("--every must be >= 1")
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=a.scenario, render_mode="rgb_array",
                   width=a.width, height=a.height, camera=a.camera, counterfactual=False)
    obs, info = env.reset(seed=a.seed)
    pol = make_policy(a.policy, env)
    pol.reset(a.seed)
    frames, k = [], 0
    try:
        while True:
            obs, _, term, trunc, info = env.step(pol.act(obs))
            if k % a.every == 0 or term or trunc:
                img = Image.fromarray(env.render())
                d = ImageDraw.Draw(img)
                d.rectangle([0, 0, a.width, 18], fill=(0, 0, 0))
                d.text((4, 3), f"{a.policy} {a.scenario}  t={info['time']:5.2f}s  FASM={info['fasm_true_deg']:5.1f}deg  "
                               f"stance={info['stance_legs']}  tilt={info['platform_tilt_deg']:4.1f}deg",
                       fill=(255, 255, 255))
                frames.append(img)
            k += 1
            if term or trunc:
                break
    finally:
        env.close()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(a.out, save_all=True, append_images=frames[1:], duration=int(1000 * 0.02 * a.every), loop=0,
                   optimize=True)
    s = info["scores"]
    print(f"wrote {a.out} ({len(frames)} frames); success={s['success']} leg={s['chosen_leg']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
