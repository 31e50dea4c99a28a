"""Design probe for paper-guard: per planned touchdown, the latency until the gait sets the leg in stance (no commands). Usage: python scripts/guard_touchdown_latency.py SUITE [SEED|-] [INDEX ...]"""
import sys, numpy as np, gymnasium as gym
import hexatip_gym  # noqa
from hexatip_gym.scenarios import suite_scenarios, suite_seed, suite_label, load_suite_file
from hexatip_gym.observation import ObservationReader
suite = sys.argv[1]; seed = None if len(sys.argv) < 3 or sys.argv[2] == '-' else int(sys.argv[2])
idx = [int(x) for x in sys.argv[3:]] if len(sys.argv) > 3 else None
label = suite_label(suite) if seed is None else f"{suite_label(suite)}@{seed}"
scs = suite_scenarios(suite, seed=seed)
kw = load_suite_file(suite).get("env_kwargs", {})
for i, sc in enumerate(scs):
    if idx is not None and i not in idx: continue
    if sc.env_id.endswith("Tip-v0"): continue
    env = gym.make(sc.env_id, scenario=sc, counterfactual=False, **kw)
    obs, info = env.reset(seed=suite_seed(label, i))
    u = env.unwrapped; r = ObservationReader(u.obs_names, u.robot)
    g = u.driver.gait
    lat = []; seen = set(); pending = {}; fall=None; maxfz_lag = []
    while True:
        t_obs = u.sim.time
        v = r.read(obs)
        # planned stance at this obs time
        for leg in range(1, 7):
            td = g.last_touchdown_s(leg, t_obs)
            if td is None or g.swing_interval(leg, t_obs) is not None: continue
            key = (leg, round(td, 3))
            if key in seen: continue
            if v.stance[leg-1]:
                lat.append((key, t_obs - td, float(v.forces_body[leg-1, 2]))); seen.add(key)
            elif t_obs - td > 0.6:
                lat.append((key, 99.0, float(v.forces_body[leg-1, 2]))); seen.add(key)
        obs, rew, term, trunc, info = env.step({"recover": 0, "leg": 0, "foothold": np.zeros(2), "swing_time": np.array([1.0])})
        if info.get("fallen") and fall is None: fall = info["time"]
        if term or trunc: break
    sc_ = info["scores"]
    lats = [l for _, l, _ in lat]
    from collections import Counter
    hist = Counter(round(l, 2) for l in lats)
    late = [(k, round(l, 3), round(f, 3)) for k, l, f in lat if l > 0.085]
    print(sc.name, "void", sc_.get("t_void_step"), sc_.get("void_leg"), "fall", fall, "n_td", len(lat),
          "max_lat", round(max(lats), 3) if lats else None, "hist", sorted(hist.items()), "late:", late[:8], flush=True)
    env.close()
