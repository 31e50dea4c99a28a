"""How often a lifted (non-stance) leg touches the plate before a no-intervention fall (issue #11, item 2).

    python scripts/lifted_leg_contacts.py --suite hard --episodes 30

For every episode of the suite that falls without intervention it reports whether, before the fall,
a leg outside the commanded stance carried load (|F| > 1 kN, its contact force from ground truth), the
largest such load as a share of the robot's weight, and whether the fall was a `tip` — the lifted legs'
position servos are soft in z (they act as springs when the body rotates onto them), which is what item 2
of the issue says to remodel.
"""
from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import hexatip_gym  # noqa: F401  (registers the envs)
from hexatip_gym.commands import NOOP
from hexatip_gym.scenarios import suite_scenarios, suite_seed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suite", default="hard")
    ap.add_argument("--episodes", type=int, default=None)
    a = ap.parse_args()
    rows = []
    for i, sc in enumerate(suite_scenarios(a.suite, episodes=a.episodes)):
        env = gym.make(sc.env_id, scenario=sc, counterfactual=False)
        env.reset(seed=suite_seed(a.suite, i))
        u = env.unwrapped
        weight = u.weight
        peak, t_first = 0.0, None
        while True:
            _, _, term, trunc, info = env.step(NOOP)
            lifted = [k for k in range(6) if (k + 1) not in info["stance_legs"]]
            f = np.linalg.norm(info["foot_forces"][lifted], axis=1) if lifted else np.zeros(0)
            if f.size and f.max() > 1e3:
                t_first = info["time"] if t_first is None else t_first
                peak = max(peak, float(f.max()) / weight)
            if term or trunc:
                break
        s = info["scores"]
        if s["fallen"]:
            rows.append((sc.name, s["fall_cause"], t_first, s["t_fall"], peak))
        env.close()
    for r in rows:
        print(f"{r[0]:28s} cause {r[1]:9s} lifted leg loaded from {r[2]} s, fall {r[3]:.2f} s, "
              f"peak lifted-leg load {100 * r[4]:.1f} % m g" if r[2] is not None else
              f"{r[0]:28s} cause {r[1]:9s} no lifted leg loaded before the fall at {r[3]:.2f} s")
    n = len(rows)
    k = sum(r[2] is not None for r in rows)
    print(f"{n} falls; a lifted leg carried > 1 kN before the fall in {k}")


if __name__ == "__main__":
    main()
