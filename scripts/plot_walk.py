"""Fig. 5-style figure of one HexapodWalk-v0 episode (paper §5.1): CoG and margin, foot z forces, snapshots.

    MUJOCO_GL=egl python scripts/plot_walk.py --scenario cliff-paper --fall-tilt-deg 60 --out docs/figures/fig5_cliff.png

Panels: (a) the whole-robot CoG in the body frame (x, y, z; the paper's Fig. 5(a) is periodic in x and z,
so it is drawn in the body frame) and the true and estimated FASM margin with ξ_f; (b) the z force on
every foot; (c) rendered frames at the marked instants (default: the paper's 3, 9.4, 9.7, 11.91, 21.06,
22.08 and 22.36 s, those inside the episode), also marked as vertical lines in (a) and (b).
``--fall-tilt-deg`` widens the env's fall criterion (default 10°) so that the tip can be followed to
the end, as in the paper's figure; it changes when the episode stops, not the physics.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import hexatip_gym  # noqa: F401  (registers the envs, picks a headless GL backend)

PAPER_INSTANTS = (3.0, 9.4, 9.7, 11.91, 21.06, 22.08, 22.36)


def run_walk_episode(scenario: str, policy: str = "none", seed: int = 0, instants=PAPER_INSTANTS,
                     fall_tilt_deg: float | None = None, width: int = 320, height: int = 240, camera: str = "iso",
                     render: bool = True) -> tuple[dict, list, dict]:
    """Run one episode; returns (trace, [(t, frame)], final info)."""
    import gymnasium as gym

    from hexatip_gym.baselines import make_policy
    kw = {} if fall_tilt_deg is None else {"fall_tilt_deg": fall_tilt_deg}
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario=scenario, render_mode="rgb_array" if render else None,
                   width=width, height=height, camera=camera, **kw)
    obs, info = env.reset(seed=seed)
    pol = make_policy(policy, env)
    pol.reset(seed)
    u = env.unwrapped
    trace = {k: [] for k in ("t", "cog_body", "cog_world", "margin_true", "margin_est", "fz", "stance")}
    pending = sorted(t for t in instants)
    frames = []
    try:
        while True:
            obs, _, term, trunc, info = env.step(pol.act(obs))
            t = info["time"]
            rot, pos = u.sim.torso_rot(), u.sim.torso_pos()
            trace["t"].append(t)
            trace["cog_world"].append(info["cog"].tolist())
            trace["cog_body"].append((rot.T @ (info["cog"] - pos)).tolist())
            trace["margin_true"].append(info["fasm_true_deg"])
            trace["margin_est"].append(info["fasm_est_deg"])
            trace["fz"].append(np.asarray(info["foot_forces"])[:, 2].tolist())
            trace["stance"].append(info["stance_legs"])
            while pending and t >= pending[0] - 1e-9:
                frames.append((pending.pop(0), env.render() if render else None))
            if term or trunc:
                break
    finally:
        env.close()
    return trace, frames, info


def plot_walk(trace: dict, frames: list, path: Path, title: str = "", xi_f: float = 20.0, marks=None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(trace["t"])
    cog = np.array(trace["cog_body"]) * 1e3
    fz = np.array(trace["fz"]) / 1e3
    marks = [m for m, _ in frames] if marks is None else marks
    n_img = max(len(frames), 1)
    fig = plt.figure(figsize=(max(10, 2.0 * n_img), 9))
    gs = fig.add_gridspec(3, n_img, height_ratios=[1.2, 1.0, 0.9])
    ax = fig.add_subplot(gs[0, :])
    for k, (lab, c) in enumerate(zip("xyz", ("C0", "C2", "C1"))):
        ax.plot(t, cog[:, k] - (cog[0, k] if lab != "y" else 0.0), color=c, lw=1, label=f"CoG {lab} (body frame)" + ("" if lab == "y" else " − initial"))
    ax.set_ylabel("CoG [mm]")
    ax.set_xlabel("time [s]")
    ax2 = ax.twinx()
    ax2.plot(t, trace["margin_true"], "k", lw=1.2, label="FASM true")
    ax2.plot(t, trace["margin_est"], "m--", lw=0.8, label="FASM estimated")
    ax2.axhline(xi_f, color="r", lw=0.8, ls=":", label="ξ_f = 20°")
    ax2.axhline(0, color="k", lw=0.5)
    ax2.set_ylim(-10, 60)
    ax2.set_ylabel("stability margin [deg]")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="lower left", fontsize=7, ncol=3)
    ax.set_title("(a) CoG position and stability margin", fontsize=9)
    bx = fig.add_subplot(gs[1, :], sharex=ax)
    for i in range(6):
        bx.plot(t, fz[:, i], lw=0.9, label=f"leg {i + 1}")
    bx.set_ylabel("foot z force [kN]")
    bx.set_xlabel("time [s]")
    bx.legend(loc="upper left", fontsize=7, ncol=6)
    bx.set_title("(b) z foot forces", fontsize=9)
    for a in (ax, bx):
        for m in marks:
            a.axvline(m, color="0.5", lw=0.6, ls="--")
    for k, (tm, img) in enumerate(frames):
        cx = fig.add_subplot(gs[2, k])
        if img is not None:
            cx.imshow(img)
        cx.set_axis_off()
        cx.set_title(f"t = {tm:g} s", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="cliff-paper", help="a walking scenario name (walk-straight, cliff-paper, …)")
    ap.add_argument("--policy", default="none")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--instants", default=",".join(f"{x:g}" for x in PAPER_INSTANTS), help="comma-separated times of the snapshots")
    ap.add_argument("--fall-tilt-deg", type=float, default=None, help="the env's fall criterion (default 10°)")
    ap.add_argument("--camera", default="iso", choices=["iso", "side", "front", "wide"])
    ap.add_argument("--no-render", action="store_true", help="skip the snapshots (no OpenGL needed)")
    ap.add_argument("--out", type=Path, default=Path("docs/figures/fig5_walk.png"))
    a = ap.parse_args(argv)
    instants = [float(x) for x in a.instants.split(",") if x.strip()]
    trace, frames, info = run_walk_episode(a.scenario, a.policy, a.seed, instants, a.fall_tilt_deg, camera=a.camera,
                                           render=not a.no_render)
    s = info["scores"]
    tv = s.get('t_void_step')
    title = (f"{a.policy} · {a.scenario} · void step {'none' if tv is None else '%.2f s' % tv} (leg {s.get('void_leg')}) · "
             f"{'FELL at %.2f s' % s['t_fall'] if s['fallen'] else 'no fall'}")
    plot_walk(trace, frames, a.out, title=title)
    print(f"wrote {a.out}; {title}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
