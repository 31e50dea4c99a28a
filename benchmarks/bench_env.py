"""Speed of HexapodTip-v0 on one core, against Gymnasium's Ant-v5 measured in the same run.

    python benchmarks/bench_env.py [--steps 1500] [--repeats 3]

Reports env steps/s, the real-time factor (simulated s per wall s), the ratio of a control tick to
its own physics (10 × mj_step) and to an Ant-v5 step, and the split of a tick into physics / QP /
FASM (the env's measurement: measure.ground_truth, the true FASM with the static margin and slip,
+ measure.estimate, the estimated FASM) / sensors / the rest (Python glue).  Machines here are shared
and noisy: read the ratios, not the absolute numbers; each figure is the best of ``--repeats``.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import hexatip_gym  # noqa: E402,F401
from hexatip_gym.commands import NOOP

SCEN = dict(name="bench", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-12.0, tilt_rate_deg_s=1.0,
            tilt_start_s=1.0, hold_s=60.0)


class AntReference:
    """A Gymnasium Ant-v5 env (gym.make's wrappers, as for the hexapod), warmed up, float32 actions from
    its own space; :meth:`block` times ``steps`` steps, its TimeLimit's resets (every 1000 steps) not
    counted.  Kept alive, it gives the paired blocks of bench_paired.py; :func:`bench_ant` makes one."""

    def __init__(self):
        self.env = gym.make("Ant-v5")
        self.env.reset(seed=0)
        self.a = np.zeros(self.env.action_space.shape, dtype=self.env.action_space.dtype)
        for _ in range(50):
            self.env.step(self.a)

    def block(self, steps: int) -> tuple[float, float]:
        """(wall, CPU) seconds per step over ``steps`` steps (``time.process_time``)."""
        wall = proc = 0.0
        done = 0
        while done < steps:
            t0, c0 = time.perf_counter(), time.process_time()
            n, end = 0, False
            while done + n < steps and not end:
                _, _, term, trunc, _ = self.env.step(self.a)
                n += 1
                end = term or trunc
            wall += time.perf_counter() - t0
            proc += time.process_time() - c0
            done += n
            if end:
                self.env.reset(seed=0)
        return wall / steps, proc / steps

    def close(self) -> None:
        self.env.close()


def bench_ant(steps: int, cpu: bool = False):
    """Seconds per Ant-v5 ``step`` of a fresh :class:`AntReference` (``cpu=True``: (wall, CPU) seconds
    per step; bench_ratio.py)."""
    ref = AntReference()
    wall, proc = ref.block(steps)
    ref.close()
    return (wall, proc) if cpu else wall


def bench_hexapod(steps: int, solver: str) -> dict:
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=SCEN, qp_solver=solver, counterfactual=False)
    u = env.unwrapped
    env.reset(seed=0)
    # instrument the pieces of one tick without changing what they compute
    timers = {"physics": 0.0, "qp": 0.0, "fasm": 0.0, "sensors": 0.0}
    # "fasm": the env's measurement of a tick, measure.ground_truth + measure.estimate (the true FASM,
    # static margin, slip and tilts; the estimated FASM) — each one compiled call since numerics v2
    sensors, measure = u.sensors, __import__("hexatip_gym.envs.measure", fromlist=["measure"])

    def timed(key, fn):
        def wrapper(*a, **k):
            t = time.perf_counter()
            out = fn(*a, **k)
            timers[key] += time.perf_counter() - t
            return out
        return wrapper
    orig_step = mujoco.mj_step
    import hexatip_gym.sim.simulator as simmod     # (the simulator's module global; the mujoco module is shared)
    simmod.mujoco.mj_step = timed("physics", orig_step)
    qp = u.controller.qp
    qp.solve = timed("qp", qp.solve)
    orig_meas = measure.ground_truth, measure.estimate
    measure.ground_truth, measure.estimate = timed("fasm", orig_meas[0]), timed("fasm", orig_meas[1])
    sensors.read = timed("sensors", sensors.read)
    # "qp" is the stance controller's whole compute (posture fit, eq. 16 wrench, ground fit, the QP's build
    # and solve, −Jᵀf): since numerics v2 it builds and solves in kernels and calls ForceQP.solve (timed
    # above too) only on its rare Python path (collinear or non-finite feet)
    ctl = u.controller
    ctl.compute = timed("qp", ctl.compute)
    try:
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(NOOP)
        wall = time.perf_counter() - t0
    finally:
        simmod.mujoco.mj_step = orig_step
        measure.ground_truth, measure.estimate = orig_meas
    per = {k: v / steps for k, v in timers.items()}
    per["total"] = wall / steps
    per["other"] = per["total"] - sum(per[k] for k in ("physics", "qp", "fasm", "sensors"))
    return per


def bench_physics_only(steps: int) -> float:
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=SCEN, counterfactual=False)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.physics()            # what a tick runs: mj_step × frame_skip, the sensors on the last substep only
    return (time.perf_counter() - t0) / steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    ant = min(bench_ant(args.steps) for _ in range(args.repeats))
    phys = min(bench_physics_only(args.steps) for _ in range(args.repeats))
    rows = {}
    for solver in ("osqp", "daqp"):
        runs = [bench_hexapod(args.steps, solver) for _ in range(args.repeats)]
        rows[solver] = min(runs, key=lambda r: r["total"])
    ant_again = min(bench_ant(args.steps) for _ in range(args.repeats))
    ant = min(ant, ant_again)
    print(f"Ant-v5 step (reference, same run):      {ant * 1e6:8.1f} µs   ({1 / ant:7.0f} steps/s)")
    print(f"hexapod physics only (10 × mj_step):    {phys * 1e6:8.1f} µs")
    for solver, r in rows.items():
        tot = r["total"]
        print(f"\nHexapodTip-v0 tick, qp_solver={solver}:   {tot * 1e6:8.1f} µs   ({1 / tot:7.0f} steps/s, "
              f"real-time factor {0.02 / tot:5.1f}×)")
        print(f"  tick / own physics = {tot / phys:4.2f}   (target ≤ 2)")
        print(f"  tick / Ant-v5 step = {tot / ant:4.2f}   (target ≤ 1.5)")
        for k in ("physics", "qp", "fasm", "sensors", "other"):
            print(f"    {k:8s} {r[k] * 1e6:8.1f} µs  {100 * r[k] / tot:5.1f} %")


if __name__ == "__main__":
    main()
