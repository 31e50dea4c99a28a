"""Physical fidelity checks (issue #11): contact-force convergence, and how far a slow roll is held.

    python benchmarks/check_physics.py [--random 8] [--seed 123] [--max-s 60] [--baseline]
    python benchmarks/check_physics.py --roll [--mu 0.8] [--no-gravity-comp]

**Residual** (default mode): the robot's free-joint equation-of-motion residual on every control tick.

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

**Roll** (``--roll``): slow plate rolls (1°/s to 45°, no recovery) at friction ``--mu``; per scenario the
plate tilt at which a stance foot first slides (its contact point moves > 1 cm/s over 0.2 s on the plate;
MuJoCo's soft friction lets every loaded foot creep ≈ 1–2 mm per degree of tilt well inside the cone),
the body first rotates on the plate (> 1°) and the robot falls (env ``fallen``), the static margin
(:func:`hexatip_gym.method.fasm.static_margin`, true CoG over the contact hull) at those moments, and
each stance foot's friction ratio |F_t|/F_n (plate normal) on the last tick before the first of them.
Tips first if the static margin reaches 0 before a foot slides; slides first otherwise.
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
    from hexatip_gym.sim.model import free_joint_residual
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


ROLLS = {   # tilt axis / sign as in paper6 (ERRATA E9): azimuth 0 = roll about +x, negative drops the left side
    "lateral-135 (uphill foot 5)": dict(stance="135", tilt_azimuth_deg=0.0, tilt_peak_deg=-45.0),
    "lateral-135 (uphill 1, 3)": dict(stance="135", tilt_azimuth_deg=0.0, tilt_peak_deg=45.0),
    "lateral-246 (uphill foot 2)": dict(stance="246", tilt_azimuth_deg=0.0, tilt_peak_deg=45.0),
    "lateral-all": dict(stance="all", tilt_azimuth_deg=0.0, tilt_peak_deg=-45.0),
    "climb-135": dict(stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-45.0),
    "climb-all": dict(stance="all", tilt_azimuth_deg=90.0, tilt_peak_deg=-45.0),
}


def _static_margin(points, cog, mass, up):
    try:
        from hexatip_gym.method.fasm import static_margin
    except ImportError:                      # an install before issue #11: the same eqs. by hand
        from hexatip_gym.method.fasm import fasm

        def static_margin(p, c, m, up):
            return fasm(p, c, (0.0, 0.0, -m * G), (0.0, 0.0, 0.0), up=up)
    return static_margin(points, cog, mass, up=up).margin_deg


def roll_episode(sc: dict, mu: float, slide_m_s: float = 0.01, rot_deg: float = 1.0, window_s: float = 0.2,
                 **env_kw) -> dict:
    """One slow roll without recovery; see the module docstring (Roll)."""
    sc = dict(sc, tilt_rate_deg_s=1.0, tilt_start_s=1.0, hold_s=2.0, friction=mu, name="roll")
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, counterfactual=False, **env_kw)
    env.reset(seed=0)
    u = env.unwrapped
    sim = u.sim
    stance = np.flatnonzero(u.stance)
    ref = None
    hist: list = []                      # drift of each stance foot per tick (plate frame, m)
    win = max(1, int(round(window_s / u.dt)))
    ev: dict = {}
    last = None
    while True:
        _, _, term, trunc, info = env.step(NOOP)
        rot = sim.platform_rot()
        n = rot[:, 2]
        found, _, pos = sim.grf()
        local = (pos - sim.data.xpos[sim.platform_id]) @ rot
        if ref is None:
            ref = local.copy()
        F = info["foot_forces"][stance]
        fn = F @ n
        ft = np.linalg.norm(F - fn[:, None] * n, axis=1)
        ratio = np.where(fn > 1.0, ft / np.maximum(fn, 1e-9), np.nan)
        drift = np.linalg.norm((local - ref)[stance, :2], axis=1)
        hist.append(drift)
        speed = (drift - hist[-1 - win]) / (win * u.dt) if len(hist) > win else np.zeros_like(drift)
        on = np.flatnonzero(found)
        margin = _static_margin(pos[on], sim.cog(), sim.total_mass(), n) if len(on) >= 2 else float("nan")
        tilt, rel = info["platform_tilt_deg"], info["body_tilt_rel_platform_deg"]
        state = dict(tilt=tilt, margin=margin, ratio=ratio, fn=fn / (sim.total_mass() * G))
        for key, hit in (("slide", speed.max() > slide_m_s), ("rotate", rel > rot_deg),
                         ("fall", bool(info["fallen"]) or term)):
            if hit and key not in ev:
                ev[key] = dict(state, foot=int(stance[np.argmax(speed)]) + 1)
        if "held" not in ev and ("slide" in ev or "rotate" in ev):
            ev["held"] = last
        last = state
        if "fall" in ev or term or trunc:
            break
    ev.setdefault("held", last)
    ev["legs"] = [int(i) + 1 for i in stance]
    return ev


def roll_report(name: str, ev: dict, mu: float) -> str:
    def at(k):
        e = ev.get(k)
        return "   —   " if e is None else f"{e['tilt']:5.1f}° (static margin {e['margin']:+5.1f}°)"
    first = min((k for k in ("slide", "rotate") if k in ev), key=lambda k: ev[k]["tilt"], default=None)
    what = "holds" if first is None else ("slides" if ev.get("slide", {"tilt": 1e9})["tilt"] <= ev.get(
        "rotate", {"tilt": 1e9})["tilt"] and ev["slide"]["margin"] > 0 else "tips")
    h = ev["held"]
    ratios = "  ".join(f"{leg}:{r:.3f}" for leg, r in zip(ev["legs"], h["ratio"]))
    loads = "  ".join(f"{leg}:{f:.2f}" for leg, f in zip(ev["legs"], h["fn"]))
    return (f"{name:<28} {what:<6} | slide {at('slide')} foot {ev.get('slide', {}).get('foot', '-')} | rotate {at('rotate')} | fall {at('fall')} "
            f"| atan μ {np.degrees(np.arctan(mu)):.1f}°\n{'':<28} last held tick at {h['tilt']:.1f}°: "
            f"|F_t|/F_n {ratios}   F_n/(m g) {loads}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--random", type=int, default=4, help="held-out random episodes")
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--max-s", type=float, default=60.0, help="longest episode, simulated s")
    ap.add_argument("--bound", type=float, default=0.002, help="max force residual, fraction of m g")
    ap.add_argument("--baseline", action="store_true",
                    help="undo the solver-tolerance correction (sim.model.solver_tolerance_without_plate): "
                         "MuJoCo's compiled tolerance, as before issue #11")
    ap.add_argument("--roll", action="store_true", help="slow plate rolls: slide / tip angles")
    ap.add_argument("--no-gravity-comp", action="store_true",
                    help="--roll: with stance_gravity_comp=False (the default, true, puts the stance legs' own weight "
                         "in the joint forces)")
    ap.add_argument("--mu", type=float, default=0.8, help="--roll: plate friction")
    ap.add_argument("--only", default="", help="--roll: comma-separated subset of the roll names (prefix)")
    args = ap.parse_args(argv)
    if args.roll:
        for name, sc in ROLLS.items():
            if args.only and not any(name.startswith(p) for p in args.only.split(",")):
                continue
            kw = {"stance_gravity_comp": False} if args.no_gravity_comp else {}
            print(roll_report(name, roll_episode(sc, args.mu, **kw), args.mu), flush=True)
        return 0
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
