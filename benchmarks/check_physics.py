"""Contact-force convergence: the robot's free-joint equation-of-motion residual on every control tick.

    python benchmarks/check_physics.py [--random 4] [--seed 123] [--max-s 40]

For the free joint ``root`` (the robot's 6 dofs) the constraint solver's result must satisfy Newton–Euler
for the whole robot:  ``M q̈ + c − τ_passive − τ_actuator − τ_applied − J_cᵀ f_c = 0``  (rows of the 6
root dofs; with ``f_c`` the contact forces this is "net contact force = m (a − g)").  After a tick
(``mj_step`` × 10) MuJoCo's ``qM``, ``qacc``, ``qfrc_*`` all belong to the last substep's forward pass, so
the residual is exactly the part of that substep's dynamics the solver left unconverged.

Reported per tick: the force part (N, world) as a fraction of the robot's weight m g (payload
included) and the moment part (N·m) over m g·1 m (i.e. the centre-of-pressure error in metres).  The
scenarios: climb-135 (paper6) with no-ops, and ``--random`` held-out episodes of the random suite
(``suite_scenarios("random", seed)``).  Physics time per tick (µs, the 10 substeps of ``HexapodSim.tick``)
is the median over all ticks.  Exits 1 if the force residual exceeds ``--bound`` (default 0.2 %).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import hexatip_gym  # noqa: E402,F401
from hexatip_gym.commands import NOOP  # noqa: E402
from hexatip_gym.params import G  # noqa: E402
from hexatip_gym.sim.model import free_joint_residual  # noqa: E402


class TickTimer:
    """Wraps ``sim.tick`` to time the physics of each control tick (perf_counter, µs)."""

    def __init__(self, sim):
        self.times: list[float] = []
        self._tick = sim.tick

        def tick(motor, servo):
            t0 = time.perf_counter()
            self._tick(motor, servo)
            self.times.append((time.perf_counter() - t0) * 1e6)
        sim.tick = tick


def run_episode(env, options: dict, max_s: float) -> dict:
    env.reset(seed=0, options=options)
    u = env.unwrapped
    sim = u.sim
    m, d = sim.model, sim.data
    vadr = sim.root_vadr
    timer = TickTimer(sim)
    mg = sim.total_mass() * G
    f_res, t_res, iters = [], [], []
    steps = int(round(max_s / u.dt))
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(NOOP)
        r = free_joint_residual(m, d, vadr)
        f_res.append(np.linalg.norm(r[:3]) / mg)
        t_res.append(np.linalg.norm(r[3:]) / mg)
        iters.append(int(d.solver_niter[0]))
        if term or trunc:
            break
    sim.tick = timer._tick
    return dict(f=np.array(f_res), t=np.array(t_res), iters=np.array(iters), us=np.array(timer.times))


def summary(name: str, r: dict, bound: float) -> str:
    f, t = 100 * r["f"], r["t"]
    return (f"{name:<18} ticks {len(f):5d} | force residual % of m g: max {f.max():.4f}  p99.9 "
            f"{np.percentile(f, 99.9):.4f}  p99 {np.percentile(f, 99):.4f}  p50 {np.median(f):.1e}  "
            f"ticks > {100 * bound:g} %: {int((r['f'] > bound).sum()):3d} | moment / m g: max {t.max():.1e} m "
            f"| Newton iters max {r['iters'].max():3d} | physics µs/tick p50 {np.median(r['us']):.0f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--random", type=int, default=4, help="held-out random episodes")
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--max-s", type=float, default=60.0, help="longest episode, simulated s")
    ap.add_argument("--bound", type=float, default=0.002, help="max force residual, fraction of m g")
    ap.add_argument("--baseline", action="store_true",
                    help="undo the solver-tolerance correction (sim.model.solver_tolerance_without_plate): "
                         "MuJoCo's compiled tolerance, as before issue #11")
    args = ap.parse_args(argv)
    from hexatip_gym.scenarios import suite_scenarios

    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135", counterfactual=False)
    runs = [("climb-135", {})]
    runs += [(sc.name, {"scenario": sc}) for sc in suite_scenarios("random", seed=args.seed)[:args.random]]
    allr: dict = {}
    sim = env.unwrapped.sim
    m = sim.model
    if args.baseline:
        m.opt.tolerance = mujoco.MjModel.from_xml_string(sim.xml).opt.tolerance
    print(f"MuJoCo {mujoco.__version__}: tr(M) at qpos0 {m.dof_M0.sum():.4g}, tolerance {m.opt.tolerance:.3g}, "
          f"iterations {m.opt.iterations}, solver {mujoco.mjtSolver(m.opt.solver).name}"
          f"{' (baseline)' if args.baseline else ''}")
    for name, opts in runs:
        r = run_episode(env, opts, args.max_s)
        print(summary(name, r, args.bound), flush=True)
        for k in r:
            allr.setdefault(k, []).append(r[k])
    allr = {k: np.concatenate(v) for k, v in allr.items()}
    print(summary("ALL", allr, args.bound))
    f = allr["f"]
    ok = f.max() < args.bound
    print(f"max force residual {100 * f.max():.4f} % of m g  ({'OK' if ok else 'ABOVE'} the {100 * args.bound:g} % bound)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
