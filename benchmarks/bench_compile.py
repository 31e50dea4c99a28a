"""First-use compile time of the compiled kernels (hexatip_gym/kernel) and the cached start after it.

    python benchmarks/bench_compile.py            # a fresh, empty numba cache in a temporary directory

Each measurement is a fresh Python process (``NUMBA_CACHE_DIR`` pointed at one new, empty directory): it
imports the package, makes HexapodTip-v0 and HexapodWalk-v0, resets and steps each (a recovery command
included, so the swing and cone kernels run too) and prints its wall time. The first process compiles
every kernel and writes the cache; the second loads it. Reported next to a process that does the same
work with the cache warm twice more (the rest of the start: imports, model compile, settle), so the
kernels' own share is the difference.
"""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile

CHILD = r"""
import time
t0 = time.perf_counter()
import gymnasium as gym, numpy as np
import hexatip_gym
from hexatip_gym.commands import NOOP
t_import = time.perf_counter() - t0
for env_id, sc in (("hexatip_gym/HexapodTip-v0", "climb-135"), ("hexatip_gym/HexapodWalk-v0", "walk-straight")):
    env = gym.make(env_id, scenario=sc, counterfactual=False)
    env.reset(seed=0)
    for t in range(30):
        a = NOOP
        if t == 5 and env_id.endswith("Tip-v0"):
            a = {"recover": 1, "leg": 5, "foothold": np.zeros(2, np.float32), "swing_time": np.array([0.5], np.float32)}
        env.step(a)
    env.close()
print(round(time.perf_counter() - t0, 2), round(t_import, 2))
"""


def child(cache: str) -> tuple[float, float, float]:
    """(wall s, import wall s, CPU s) of one fresh process (its CPU: user + system, from getrusage, so a
    machine shared with other jobs shows what the start costs beside how long it waited)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, OMP_NUM_THREADS="1")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True).stdout
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    total, imp = out.split()[-2:]
    return float(total), float(imp), round(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime, 2)


def ant_us() -> float | None:
    """An Ant-v5 step (µs, bench_env's reference) measured here, to read the host's speed beside the
    seconds (on these shared machines it moves by 1.5× between hours); None without gymnasium's Ant."""
    try:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from bench_env import bench_ant
        return round(bench_ant(2000) * 1e6, 1)
    except Exception:
        return None


def main() -> int:
    ant0 = ant_us()
    with tempfile.TemporaryDirectory() as cache:
        first = child(cache)
        cached = [child(cache) for _ in range(3)]
    res = {"load": round(os.getloadavg()[0], 2), "ant_step_us_before": ant0, "ant_step_us_after": ant_us(), "first_call_s": first[0], "first_call_cpu_s": first[2],
           "cached_start_s": min(c[0] for c in cached), "cached_start_cpu_s": min(c[2] for c in cached),
           "cached_starts_s": [c[0] for c in cached], "import_s_first": first[1],
           "import_s_cached": min(c[1] for c in cached),
           "compile_s (first − cached)": round(first[0] - min(c[0] for c in cached), 2)}
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
