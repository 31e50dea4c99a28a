"""First-use compile time of the compiled kernels (hexatip_gym/kernel) and the cached start after it.

    python benchmarks/bench_compile.py              # one pair of first starts, then cached starts
    python benchmarks/bench_compile.py --pairs 3    # three pairs, alternating which goes first
    python benchmarks/bench_compile.py --vector     # the start of a vector env with num_workers=2 instead

Each measurement is a fresh Python process (``NUMBA_CACHE_DIR`` pointed at one new, empty directory): it
imports the package, makes HexapodTip-v0 and HexapodWalk-v0, resets and steps each (a recovery command
included, so the swing kernels run too) and prints its wall time. A first start compiles the kernels and
writes the cache: as a user gets it (the env starts the helper process of kernel/warm.py, which compiles
the second half of the kernels beside it) and with ``HEXATIP_GYM_COMPILE_AHEAD=0`` (one process compiles
everything), alternated, each on its own empty cache. Cached starts then load one of those caches.
Reported beside an Ant-v5 step before and after (the host's speed: on these shared machines it moves by
1.5× between hours); the CPU figures are the process's and its children's that it waited for.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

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


CHILD_VECTOR = r"""
import time
t0 = time.perf_counter()
import gymnasium as gym
import hexatip_gym
from hexatip_gym.commands import NOOP
t_import = time.perf_counter() - t0
if __name__ == "__main__":
    v = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=16, vectorization_mode="vector_entry_point",
                     num_workers=2, scenario="climb-135")
    v.reset(seed=0)
    for t in range(20):
        v.step([NOOP] * 16)
    v.close()
    print(round(time.perf_counter() - t0, 2), round(t_import, 2))
"""


def child(cache: str, ahead: bool = True, code: str = CHILD) -> tuple[float, float, float]:
    """(wall s, import wall s, CPU s) of one fresh process (its CPU: user + system, from getrusage, so a
    machine shared with other jobs shows what the start costs beside how long it waited). ``ahead``:
    the default start (the helper on a cold cache); False: HEXATIP_GYM_COMPILE_AHEAD=0."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, OMP_NUM_THREADS="1", HEXATIP_GYM_COMPILE_AHEAD="1" if ahead else "0")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    wait_helpers()
    total, imp = out.split()[-2:]
    return float(total), float(imp), round(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime, 2)


def wait_helpers(timeout: float = 120.0) -> None:
    """Until no compile helper (``hexatip_gym.kernel.warm --helper``) runs: one outlives its env by at
    most the kernel it is compiling, and must not share the cores with the next measurement."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        busy = False
        for pid in os.listdir("/proc") if os.path.isdir("/proc") else []:
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    busy = busy or b"hexatip_gym.kernel.warm" in f.read()
            except OSError:
                continue
        if not busy:
            return
        time.sleep(0.2)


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
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=1, help="first-start pairs (helper / one process), alternated")
    ap.add_argument("--vector", action="store_true", help="the start of a vector env of 16 robots with "
                    "num_workers=2 instead (its parent compiles before the worker starts)")
    a = ap.parse_args()
    code = CHILD_VECTOR if a.vector else CHILD
    ant0 = ant_us()
    ahead, serial, cached = [], [], []
    with tempfile.TemporaryDirectory() as root:
        for k in range(a.pairs):
            for mode in ((True, False) if k % 2 == 0 else (False, True)):
                cache = os.path.join(root, f"{k}-{int(mode)}")
                (ahead if mode else serial).append(child(cache, mode, code))
        cached = [child(os.path.join(root, "0-1"), True, code) for _ in range(3)]
    res = {"load": round(os.getloadavg()[0], 2), "ant_step_us_before": ant0, "ant_step_us_after": ant_us(),
           "first_call_s": [f[0] for f in ahead], "first_call_cpu_s": [f[2] for f in ahead],
           "first_call_one_process_s": [f[0] for f in serial], "first_call_one_process_cpu_s": [f[2] for f in serial],
           "cached_start_s": min(c[0] for c in cached), "cached_start_cpu_s": min(c[2] for c in cached),
           "cached_starts_s": [c[0] for c in cached], "import_s_first": [f[1] for f in ahead],
           "import_s_cached": min(c[1] for c in cached)}
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
