"""Per-call cost of hexatip_gym.method.fasm's hot path, as the env calls it every control tick.

    python benchmarks/bench_fasm.py [--repeats 7] [--number 2000] [--module PATH] [--baseline PATH]

Prints µs per call — the median (and the best) over ``--repeats`` timing runs of ``--number`` calls,
each run cycling through slightly different inputs as a simulation would, including the ~0.05 µs of a
Python-level wrapper call — of

* ``fasm(points, cog, f_r, n_r)`` with up = +z (the robot's body-frame estimate), k = 3, 4, 6;
* the same with a tilted ``up`` that changes on every call (ground truth in the world frame: more
  distinct ``up`` vectors than the plane-basis cache holds, so every call is a cache miss);
* ``net_wrench_from_contacts(points, forces, cog)`` for k = 3, 4, 6;
* ``support_polygon`` and ``effective_support_legs`` for reference.

Inputs are float64 numpy arrays shaped like the env's (``up`` a strided column of a rotation matrix).
``--module PATH`` times another copy of fasm.py instead; ``--baseline PATH`` times a second copy (e.g. the
previous implementation) in the same run, its repeats interleaved with the first's. Machines here are
shared and noisy: compare numbers from the same run.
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
        import hexatip_gym.method.fasm as mod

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


def time_interleaved(calls: list, args_lists: list[list[tuple]], number: int, repeats: int) -> list[tuple]:
    """(median, best) µs per call of each ``calls[i]`` cycling through ``args_lists[i]``. The repeats of
    the different calls alternate, so that a noisy (shared) machine slows them alike."""
    runs: list[list[float]] = [[] for _ in calls]
    for _ in range(repeats):
        for fn, args_list, out in zip(calls, args_lists, runs):
            m = len(args_list)
            loops = max(1, number // m)
            t0 = time.perf_counter()
            for _ in range(loops):
                for a in args_list:
                    fn(*a)
            out.append((time.perf_counter() - t0) / (loops * m) * 1e6)
    return [(statistics.median(r), min(r)) for r in runs]


def rows_for(mods: list) -> list[tuple[str, int, list, list]]:
    """(row name, k, one callable per module, argument tuples) for every benchmark row."""
    rng = np.random.default_rng(0)
    z = np.array([0.0, 0.0, 1.0])
    rows = []
    for k in (3, 4, 6):
        for tilted in (False, True):
            cs = cases(k, tilted, rng)
            tag = "tilted up, new each call" if tilted else "up = +z"
            fas = [(P, cog, *mods[0].net_wrench_from_contacts(P, F, cog), up) for P, F, cog, up in cs]
            with_up = [lambda P, c, f, n, u, m=m: m.fasm(P, c, f, n, u) for m in mods]
            rows.append((f"fasm ({tag})", k, with_up, fas))
            if not tilted:
                no_up = [lambda P, c, f, n, u, m=m: m.fasm(P, c, f, n) for m in mods]
                rows.append(("fasm (up omitted)", k, no_up, fas))
            nw = [m.net_wrench_from_contacts for m in mods]
            rows.append((f"net_wrench_from_contacts ({tag})", k, nw, [(P, F, cog) for P, F, cog, _ in cs]))
            sp = [m.support_polygon for m in mods]
            rows.append((f"support_polygon ({tag})", k, sp, [(P, up) for P, _, _, up in cs]))
            if not tilted:
                esl = [m.effective_support_legs for m in mods]
                labels = tuple(range(1, k + 1))
                rows.append(("effective_support_legs", k, esl, [(F, z, labels) for _, F, _, _ in cs]))
    return rows


def cpu_ticks() -> list[int] | None:
    """Aggregate /proc/stat CPU ticks (Linux), to report how busy the machine was during the run."""
    try:
        with open("/proc/stat") as fh:
            return [int(v) for v in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--number", type=int, default=2000)
    ap.add_argument("--module", default=None, help="another fasm.py to time instead of the package's")
    ap.add_argument("--baseline", default=None, help="a second fasm.py, timed alongside (interleaved)")
    args = ap.parse_args()
    mods = [load(args.module)] + ([load(args.baseline)] if args.baseline else [])
    for i, mod in enumerate(mods):
        print(f"[{i}] {mod.__file__}")
    t0 = cpu_ticks()
    table: dict[str, dict[int, list]] = {}
    for name, k, calls, argl in rows_for(mods):
        argls = [argl] * len(calls)
        table.setdefault(name, {})[k] = time_interleaved(calls, argls, args.number, args.repeats)
    w = 14  # "median (best)" cell
    head = "".join(f"{f'k={k}':>{w * len(mods) + 2}}" for k in (3, 4, 6))
    print(f"\n{'µs per call, median (best) of --repeats':<50}{head}")
    if len(mods) > 1:
        print(f"{'':<50}" + ("  " + "".join(f"{f'[{i}]':>{w}}" for i in range(len(mods)))) * 3)
    for name, r in table.items():
        cells = ""
        for k in (3, 4, 6):
            cells += "  " + "".join(f"{med:>7.1f} ({best:>5.1f})" for med, best in r[k])
        print(f"{name:<50}{cells}")
    t1 = cpu_ticks()
    if t0 and t1 and len(t0) >= 8:
        d = [b - a for a, b in zip(t0, t1)]
        total = sum(d[:8]) or 1
        busy = 1.0 - (d[3] + d[4]) / total  # all but idle and iowait, over all CPUs
        print(f"\nmachine during the run: {busy:.0%} of all CPUs busy (this process included), "
              f"{d[7] / total:.0%} stolen by the hypervisor; numbers from a busier machine read higher")


if __name__ == "__main__":
    main()
