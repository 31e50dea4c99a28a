"""The §5.1 walking figures (issue #11 item 7): the true FASM over flat tripod walking and the five-leg
phase of cliff-paper, beside the paper's numbers.

    python scripts/walk_margins.py [--swing-loaded-gain 1]      # 1: the bare-PD swing servo (before issue #11)

Per flat walking scenario (walk-straight, walk-diagonal, walk-payload; no intervention): the true margin's
range while walking (t > 6 s), its mean on six legs, its mean over the 0.3 s after each switch to a
tripod, and its tripod minimum; the advance.  For cliff-paper: how long five legs support after leg 4's
void step before the other tripod lifts off.  Paper §5.1: 21–51°, six legs ≈ 48°, 31.41° after the
switch, tripod minimum ≈ 21° (11.91 s), five-leg phase ≈ 1 s (21.06 → 22.08 s).
"""
from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import hexatip_gym  # noqa: F401  (registers the envs)
from hexatip_gym.commands import NOOP


def trace(scenario: str, **kw):
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario=scenario, counterfactual=False, **kw)
    env.reset(seed=0)
    rows = []
    while True:
        _, _, term, trunc, info = env.step(NOOP)
        rows.append((info["time"], info["fasm_true_deg"], len(info["stance_legs"]), info["body_pos"][0], info["body_pos"][1]))
        if term or trunc:
            break
    env.close()
    return np.array(rows), info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--swing-loaded-gain", type=float, default=None)
    a = ap.parse_args()
    kw = {} if a.swing_loaded_gain is None else {"swing_loaded_gain": a.swing_loaded_gain}
    print("paper §5.1: 21–51°, six legs ≈ 48°, 31.41° after the switch, tripod minimum ≈ 21°, five-leg phase ≈ 1.02 s")
    for sc in ("walk-straight", "walk-diagonal", "walk-payload"):
        r, info = trace(sc, **kw)
        w = r[r[:, 0] > 6.0]
        t, m, n = w[:, 0], w[:, 1], w[:, 2]
        six, tri = m[n == 6], m[n == 3]
        switch = [k for k in range(1, len(n)) if n[k] == 3 and n[k - 1] > 3]
        after = [m[k:k + 15].mean() for k in switch]           # 0.3 s at 0.02 s per tick
        print(f"{sc:14s} margin {m.min():.1f}–{m.max():.1f}°, six legs {np.median(six):.1f}°, "
              f"after the switch {np.mean(after):.1f}° ({len(after)} switches), tripod minimum {tri.min():.1f}°, "
              f"advance 6 s → end {np.hypot(r[-1, 3] - np.interp(6.0, r[:, 0], r[:, 3]), r[-1, 4] - np.interp(6.0, r[:, 0], r[:, 4])):.3f} m (plan 4.750)")
    r, info = trace("cliff-paper", **kw)
    s = info["scores"]
    t, n = r[:, 0], r[:, 2]
    five = t[(t > s["t_void_step"]) & (n == 5)]
    print(f"cliff-paper   void step {s['t_void_step']:.2f} s (leg {s['void_leg']}), five-leg support "
          f"{five.min():.2f}–{five.max():.2f} s ({five.max() - five.min() + 0.02:.2f} s), then {int(n[t > five.max()][0])} stance legs; "
          f"fall {s['t_fall']:.2f} s ({s['fall_cause']})")


if __name__ == "__main__":
    main()
