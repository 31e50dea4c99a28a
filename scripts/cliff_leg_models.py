"""The cliff-paper timeline under two swing-leg models (issue #11, item 2), beside the paper's §5.1 times.

    python scripts/cliff_leg_models.py

Runs HexapodWalk-v0 on ``cliff-paper`` without intervention with the loaded-servo model (the default,
``swing_loaded_gain`` 25) and with the bare PD (``swing_loaded_gain=1``, the model before), each with the
env's fall criterion (body tilt > 10°) and with a 60° window (``fall_tilt_deg=60``: when the episode
stops, not the physics) to follow the motion to its end.  Prints, per run: the void step, the first ξ_f
crossing of the true FASM, the first tick with a static margin ≤ 0, the fall and its cause, the body's
largest tilt and drop, the largest load on the just-lifted legs 1 and 5, and the torso contact.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np

import hexatip_gym  # noqa: F401  (registers the envs)
from hexatip_gym.commands import NOOP

PAPER = {"void step": "21.06", "S < ξ_f": "22.08", "S = 0": "22.36", "fall": "torso hits, controller stops"}


def run(gain: float | None, window: float | None) -> dict:
    kw = {} if gain is None else {"swing_loaded_gain": gain}
    if window is not None:
        kw["fall_tilt_deg"] = window
    env = gym.make("hexatip_gym/HexapodWalk-v0", scenario="cliff-paper", counterfactual=False, **kw)
    env.reset(seed=0)
    xi = env.unwrapped.control.xi_f_deg
    out = {"xi": None, "static0": None, "tilt": 0.0, "t_tilt": None, "z0": None, "zmin": np.inf, "f15": 0.0}
    while True:
        _, _, term, trunc, info = env.step(NOOP)
        t = info["time"]
        if t >= 21.5:
            if out["z0"] is None:
                out["z0"] = info["body_pos"][2]
            out["zmin"] = min(out["zmin"], info["body_pos"][2])
            if out["xi"] is None and info["fasm_true_deg"] < xi:
                out["xi"] = t
            if out["static0"] is None and info["fasm_static_deg"] <= 0:
                out["static0"] = t
            if info["body_tilt_rel_platform_deg"] > out["tilt"]:
                out["tilt"], out["t_tilt"] = info["body_tilt_rel_platform_deg"], t
            out["f15"] = max(out["f15"], float(np.linalg.norm(info["foot_forces"][[0, 4]], axis=1).max()))
        if term or trunc:
            break
    s = info["scores"]
    env.close()
    return dict(out, s=s, end=t, term=term)


def main() -> None:
    print("paper §5.1:", ", ".join(f"{k} {v}" for k, v in PAPER.items()))
    for name, gain in (("loaded servo (default, gain 25)", None), ("bare PD (gain 1, before)", 1.0)):
        for window in (None, 60.0):
            r = run(gain, window)
            s = r["s"]
            print(f"{name:32s} window {window or 10:>4}°: void step {s['t_void_step']:.2f} s (leg {s['void_leg']}), "
                  f"S < ξ_f {r['xi']:.2f} s, static ≤ 0 {r['static0'] if r['static0'] is None else round(r['static0'], 2)} s, "
                  f"fallen {s['fallen']} at {s['t_fall']} ({s['fall_cause']}), max tilt {r['tilt']:.1f}° at {r['t_tilt']:.2f} s, "
                  f"body drop {r['z0'] - r['zmin']:.3f} m, legs 1/5 peak {r['f15'] / 1e3:.1f} kN, ended {r['end']:.2f} s")


if __name__ == "__main__":
    main()
