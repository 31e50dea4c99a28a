"""The job's trade-off on one episode: the score of "stop the gait at time t" for every decision time t
(0.1 s into each six-leg window, and the first tick), beside the no-intervention margin — stopping early
costs the job, stopping late costs the robot.

    python scripts/job_figure.py [--suite hard-job --seed 101 --scenario hard-job@101-oblique-003] --out docs/job/tradeoff.png

Each point is an exact rollout from the no-intervention episode's state at that tick (with the crouch
and without; the better is drawn), as oracle-any searches them; the development draw (``--seed 101``).
"""
from __future__ import annotations

import argparse

import gymnasium as gym

import hexatip_gym  # noqa: F401
from hexatip_gym.baselines.oracle_any import OracleAnyPolicy, _stop
from hexatip_gym.commands import NOOP
from hexatip_gym.scenarios import load_suite_file, suite_label, suite_scenarios, suite_seed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="hard-job")
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--scenario", default=None, help="a scenario name of the draw (default: the first that none "
                                                     "loses where a late stop fails too)")
    ap.add_argument("--out", default="docs/job/tradeoff.png")
    args = ap.parse_args(argv)
    label = f"{suite_label(args.suite)}@{args.seed}"
    scs = suite_scenarios(args.suite, seed=args.seed)
    kw = {**load_suite_file(args.suite).get("env_kwargs", {}), "counterfactual": False}
    picks = [(i, s) for i, s in enumerate(scs) if s.kind == "tilt" and (args.scenario in (None, s.name))]
    for i, sc in picks:
        env = gym.make(sc.env_id, scenario=sc, **kw)
        u = env.unwrapped
        env.reset(seed=suite_seed(label, i))
        oracle = OracleAnyPolicy(u.obs_names, env)
        t_root = u.sim.time
        root = oracle._save()
        ticks = oracle._decision_ticks()
        none_key, _, saved = oracle._run(root, 0, {}, marks=ticks)
        if args.scenario is None and none_key[0] > 0:
            continue                                    # the figure wants an episode that none loses
        # the no-intervention margin
        oracle._restore(root)
        t, m = [], []
        while True:
            _, _, term, trunc, info = env.step(NOOP)
            t.append(info["time"])
            m.append(info["fasm_static_deg"])
            if term or trunc:
                break
        pts = []
        for k, (pt, progress) in sorted(saved.items()):
            best = max(oracle._run(pt, k, {k: _stop(c)})[0][0] for c in (False, True))
            pts.append((k, progress, best))
        if args.scenario is None and all(b >= p - 1e-9 for _, p, b in pts):
            continue                    # the figure wants an episode where a late stop no longer saves it
        xs = [t_root + k * u.dt for k, _, _ in pts]
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1.4]})
        ax[0].plot(xs, [p[1] for p in pts], "o--", color="0.6", label="job done by the stop (its bound)")
        ax[0].plot(xs, [p[2] for p in pts], "o-", color="tab:green", label="score of stopping then (best of crouch / not)")
        ax[0].axhline(none_key[0], color="tab:red", lw=1, label=f"never act: {none_key[0]:.2f}")
        ax[0].set_ylabel("episode score")
        ax[0].set_ylim(-0.05, 1.05)
        ax[0].legend(fontsize=8, loc="upper left")
        ax[1].plot(t, m, color="k", lw=1)
        ax[1].axhline(0, color="k", lw=0.5)
        ax[1].set_ylabel("static margin, no action [deg]")
        ax[1].set_xlabel("time the gait is stopped [s]")
        fig.suptitle(f"{sc.name}: stopping early costs the job, stopping late the robot", fontsize=10)
        fig.tight_layout()
        fig.savefig(args.out, dpi=90)
        print(f"wrote {args.out} ({sc.name}; {len(pts)} stop times, {oracle.rollouts} rollouts)")
        for x, (k, prog, best) in zip(xs, pts):
            print(f"  stop at {x:5.2f} s: job done {prog:.2f}, score {best:.2f}")
        return 0
    print("no such episode")
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
