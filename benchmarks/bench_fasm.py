"""Per-call cost of hexatip_gym.fasm's hot path, as the env calls it every control tick.

    python benchmarks/bench_fasm.py [--repeats 7] [--number 2000] [--module PATH]

Prints the median µs per call (median over ``--repeats`` timing runs of ``--number`` calls, each run
cycling through a few slightly different inputs as a simulation would) of

* ``fasm(points, cog, f_r, n_r)`` with up = +z (the robot's body-frame estimate), k = 3, 4, 6;
* the same with a tilted ``up`` that changes on every call (ground truth in the world frame: more
  distinct ``up`` vectors than the plane-basis cache holds, so every call is a cache miss);
* ``net_wrench_from_contacts(points, forces, cog)`` for k = 3, 4, 6;
* ``support_polygon`` and ``effective_support_legs`` for reference.

Inputs are float64 numpy arrays shaped like the env's (``up`` a strided column of a rotation matrix).
``--module PATH`` times another copy of fasm.py (e.g. the previous implementation) instead.
Machines here are shared and noisy: compare numbers from the same run/machine.
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import statistics
import sys
import time

import numpy as np

HEX = np.array(
    [
        [2.44, 1.91, -1.75],
        [0.0, 1.894, -1.75],
        [-2.44, 1.91, -1.75],
        [2.44, -1.91, -1.75],
        [0.0, -1.894, -1.75],
        [-2.44, -1.91, -1.75],
    ]
)
LEGS = {3: [0, 2, 4], 4: [0, 2, 3, 5], 6: list(range(6))}
MG = 5000.0 * 9.81
N_VARIANTS = 16
N_TILTED = 1024  # > the 256-entry cache of the plane basis: a new `up` on every call, as in the sim


def load(path: str | None):
    if path is None:
        import hexatip_gym.fasm as mod

        return mod
    spec = importlib.util.spec_from_file_location("fasm_under_test", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses looks the module up
    spec.loader.exec_module(mod)
    return mod


def rot(ax: float, ay: float) -> np.ndarray:
    cx, sx, cy, sy = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return rx @ ry


def cases(k: int, tilted: bool, rng: np.random.Generator) -> list[tuple]:
    out = []
    for _ in range(N_TILTED if tilted else N_VARIANTS):
        P = HEX[LEGS[k]] + rng.normal(0.0, 0.01, (k, 3))
        cog = np.array([0.05, 0.0, 0.0]) + rng.normal(0.0, 0.01, 3)
        F = np.zeros((k, 3))
        F[:, 2] = MG / k * (1.0 + rng.normal(0.0, 0.1, k))
        F[:, :2] = rng.normal(0.0, 0.02 * MG / k, (k, 2))
        up = np.array([0.0, 0.0, 1.0])
        if tilted:
            R = rot(*rng.normal(0.0, 0.15, 2))
            P = P @ R.T + np.array([1.0, -2.0, 0.3])
            cog = R @ cog + np.array([1.0, -2.0, 0.3])
            F = F @ R.T
            up = R[:, 2]  # a strided view, as in the env (rot[:, 2])
        out.append((P, F, cog, up))
    return out


def time_calls(fn, args_list: list[tuple], number: int, repeats: int) -> float:
    """Median over repeats of µs per call, cycling through args_list."""
    m = len(args_list)
    loops = max(1, number // m)
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(loops):
            for a in args_list:
                fn(*a)
        runs.append((time.perf_counter() - t0) / (loops * m) * 1e6)
    return statistics.median(runs)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--number", type=int, default=2000)
    ap.add_argument("--module", default=None, help="path of another fasm.py to time")
    args = ap.parse_args()
    mod = load(args.module)
    rng = np.random.default_rng(0)
    print(f"module: {mod.__file__}")
    print(f"{'call':<44}{'k=3':>9}{'k=4':>9}{'k=6':>9}   (median µs per call)")

    rows: dict[str, dict[int, float]] = {}
    for k in (3, 4, 6):
        for tilted in (False, True):
            cs = cases(k, tilted, rng)
            fas = [(P, cog, *mod.net_wrench_from_contacts(P, F, cog), up) for P, F, cog, up in cs]
            tag = "tilted up, changing" if tilted else "up = +z"
            rows.setdefault(f"fasm ({tag})", {})[k] = time_calls(
                lambda P, c, f, n, u: mod.fasm(P, c, f, n, u), fas, args.number, args.repeats
            )
            if not tilted:
                rows.setdefault("fasm (up default)", {})[k] = time_calls(
                    lambda P, c, f, n, u: mod.fasm(P, c, f, n), fas, args.number, args.repeats
                )
            rows.setdefault(f"net_wrench_from_contacts ({tag})", {})[k] = time_calls(
                mod.net_wrench_from_contacts, [(P, F, cog) for P, F, cog, _ in cs], args.number, args.repeats
            )
            rows.setdefault(f"support_polygon ({tag})", {})[k] = time_calls(
                mod.support_polygon, [(P, up) for P, _, _, up in cs], args.number, args.repeats
            )
            if not tilted:
                z = np.array([0.0, 0.0, 1.0])
                rows.setdefault("effective_support_legs", {})[k] = time_calls(
                    mod.effective_support_legs,
                    [(F, z, tuple(range(1, k + 1))) for _, F, _, _ in cs],
                    args.number,
                    args.repeats,
                )
    for name, r in rows.items():
        print(f"{name:<44}" + "".join(f"{r[k]:>9.2f}" for k in (3, 4, 6)))


if __name__ == "__main__":
    main()
