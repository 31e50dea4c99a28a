"""Compiling the kernels before their first call, in two processes.

numba compiles a kernel when it is first called, one kernel after another in one process: the first env
of an install spends 20–35 s there on this project's 2-core machines (docs/numerics.md). What it compiles
goes to numba's cache (kernel/__init__.py), which every later process loads. So the first env of an
install starts **one helper process** that compiles the second half of the same kernels while the env's
own process compiles the first as it calls them; each process loads from the cache what the other has
finished. The machine code is the same whichever
process compiled it (one LLVM, one CPU, no fastmath), so the bits are.

``ENTRY`` lists every kernel that Python code calls, with the argument types the envs pass, in the order
a first episode calls them (callees compile inside their callers). ``tests/test_compile_ahead.py``
checks that after :func:`compile_all` an episode of every env compiles nothing, which fails as soon as a
call site's types and this list part.

    hexatip-compile                 # compile every kernel now, in two processes (say, before a cluster job)
    HEXATIP_GYM_COMPILE_AHEAD=0     # never start the helper (each process compiles what it calls)
"""
from __future__ import annotations

import argparse
import importlib
import multiprocessing
import os
import subprocess
import sys
import threading
import time

from numba import types as T

from hexatip_gym.kernel._jit import njit

f8, i8, i4, b1, f4 = T.float64, T.int64, T.int32, T.boolean, T.float32
List = T.ListType

# (module in hexatip_gym.kernel, function, argument types): every tick of a single env calls these, in
# this order, from the first; the walking env's gait two more; the recovery's cone window (§4.3) and the
# counterfactual / decision features the last four, when their event comes ...
SINGLE = (
    ("sense", "sensor_read", (f8[::1], i8[::1], f8[::1], i8, f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[:, ::1],
                              f8[:, ::1], f8[::1], f8, f8[:, ::1], f8[:, ::1], f8[::1])),
    ("sense", "set_platform_state", (f8[::1], f8[::1], i8, i8, f8[:, ::1], f8[::1])),
    ("stance", "stance_pre", (f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], b1,
                              i8[::1], f8[:, ::1], f8[::1], b1, f8[::1], i8, f8[::1])),
    ("stance", "stance_post", (f8[::1], f8[::1], i8, i8, f8, f8[:, ::1], f8[::1], f8[:, :, ::1], i8[::1], f8[::1],
                               f8[:, ::1])),
    ("gravity", "add_stance_gravity", (f8[:, ::1], b1[::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[::1])),
    ("sense", "apply_controls", (f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], i8[::1], i8[::1])),
    ("sense", "post_step", (i4[:], i8[::1], f8[::1], f8[::1], f8, f8[::1], i8, f8, b1[::1], b1[::1], b1)),
    ("fasm", "ground_truth", (b1[::1], f8[:, :], f8[:, :], f8, f8[::1], f8[:, ::1], f8[:, ::1], f8[::1], f8, f8, b1, b1,
                              f8, f8[:, ::1], b1[::1], b1[::1], f8[:, ::1], f8[::1], i8[::1])),
    ("fasm", "estimate", (f8[:, ::1], f8[:, ::1], f8[::1], f8, f8, b1[::1])),
    ("sense", "build_obs", (i8, i8[::1], f8[::1], f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8, b1[::1],
                            b1[::1], b1[::1], i8, f8, i8, i8, b1, f8, f8[::1], f8, b1[::1])),
    ("sense_gait", "gait_update", (f8, f8[::1], f8[::1], f8[:, ::1], i8[::1], f8[::1], f8[::1], f8[:, ::1], f8, f8,
                                   f8[::1], f8[:, ::1], b1)),
    ("sense_gait", "gait_after", (f8, f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], i8[::1], f8[::1], f8[::1], f8[::1],
                                  f8[:, ::1], b1[::1], f8[:, :, ::1], f8[:, ::1], b1, f8[::1], f8[:, ::1])),
    ("stance_cone", "cone_rows", (f8[:, ::1], i8[::1], f8[::1], f8, b1, b1, f8[::1], f8[:, ::1])),
    ("stance", "put_rows", (f8[::1], i8, i8, f8[:, ::1], f8[::1], i8, f8)),
    ("sense", "cog_from_q", (f8[:, ::1], f8[::1], f8[::1], b1, f8[::1])),
    ("sense_gait", "foot_reference", (f8, f8[::1], f8[::1], f8[:, ::1], f8[:, ::1])),
)
# ... and a vector env of N >= 4 robots these after them (kernel/batch.py: its typed lists and loops)
BATCH = (
    ("batch", "new_list", (f8[::1],)),
    ("batch", "new_list", (f8[:, ::1],)),
    ("batch", "new_list", (i4[:],)),
    ("batch", "new_list", (b1[::1],)),
    ("batch", "list_put", (List(f8[::1]), i8, f8[::1])),
    ("batch", "list_put", (List(f8[:, ::1]), i8, f8[:, ::1])),
    ("batch", "list_put", (List(b1[::1]), i8, b1[::1])),
    ("batch", "list_put", (List(i4[:]), i8, i4[:])),
    ("batch", "check_all", (b1[::1], List(i4[:]), List(f8[::1]), List(b1[::1]), i8[::1], i8[:, ::1], f8[:, ::1],
                            b1[::1], i8[::1])),
    ("batch", "sense_all", (b1[::1], List(f8[::1]), List(f8[:, ::1]), i8[:, ::1], f8[:, ::1], i8[:, ::1], f8[:, ::1],
                            f8, f8, i8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1],
                            f8[:, :, ::1], f8[:, ::1], f8[::1], f8[:, :, ::1], f8[:, :, ::1], b1[:, ::1], f8[:, ::1],
                            b1[:, ::1], f8[:, :, ::1], f8[:, ::1], i8[:, ::1], b1[::1], i8[:, ::1], f8[:, ::1],
                            b1[:, ::1], i8[:, ::1], f8[::1])),
    ("batch", "obs_all", (b1[::1], f4[:, ::1], i8[::1], f8[:, ::1], f8[::1], b1[:, ::1], b1[:, ::1], b1[:, ::1], i8[::1],
                          f8[::1], i8[:, :], b1, f8[:], f8[:, :], f8[:], b1[:, ::1])),
)
ENTRY = SINGLE + BATCH
# The helper's order. The env compiles SINGLE from its front as it calls it: the sensor and stance
# kernels before ground_truth take about half of a single env's compile. So the helper takes the rest of
# the every-tick kernels first, forward (the env needs them next, and the hull under both ground_truth
# and estimate is then compiled in one process), then the batch kernels, the gait and the event kernels,
# and last the sensor and stance kernels from the end, which the env has compiled by then.
_NAMES = [name for _, name, _ in SINGLE]
_H, _K = _NAMES.index("ground_truth"), _NAMES.index("gait_update")


def helper_order(batch: bool) -> tuple:
    """ENTRY (SINGLE without ``batch``) in the helper's order."""
    return SINGLE[_H:_K] + (BATCH if batch else ()) + SINGLE[_K:] + SINGLE[:_H][::-1]


ENV_SWITCH = "HEXATIP_GYM_COMPILE_AHEAD"


@njit
def _probe():
    # compiled with the kernels' one setting into the same cache: a miss here means a cold cache (a new
    # install, a new numba, another NUMBA_CACHE_DIR), when every kernel misses too
    return 1


def entries(batch: bool = True, helper: bool = False) -> list:
    """[(dispatcher, argument types)] of ENTRY (SINGLE only when ``batch`` is False), in the helper's
    order when ``helper``."""
    out = []
    for mod, name, args in (helper_order(batch) if helper else ENTRY if batch else SINGLE):
        out.append((getattr(importlib.import_module(f"hexatip_gym.kernel.{mod}"), name), args))
    return out


def compile_all(batch: bool = True, helper: bool = False, parent: int | None = None, log=None) -> int:
    """Compile (or load from the cache) every entry kernel; return how many. ``helper``: in the helper's
    order. ``parent``: stop early once that process is gone (the helper of an env that has exited).
    ``log``: a file to which each kernel's name and seconds are written."""
    todo = entries(batch, helper)
    t0 = time.perf_counter()
    for k, (disp, args) in enumerate(todo):
        if parent is not None and os.getppid() != parent:
            return k
        t = time.perf_counter()
        disp.compile(args)
        if log is not None:
            print(f"{time.perf_counter() - t0:7.2f} s  {time.perf_counter() - t:6.2f} s  "
                  f"{disp.py_func.__module__.rsplit('.', 1)[1]}.{disp.py_func.__name__}", file=log, flush=True)
    return len(todo)


_cold: bool | None = None


def cold_cache() -> bool:
    """Whether this process found the kernels' cache cold (it compiles the probe on a miss); the answer
    of its first call, also after the cache has been filled."""
    global _cold
    if _cold is None:
        _probe()
        _cold = sum(_probe.stats.cache_hits.values()) == 0
    return _cold


def _usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:          # macOS, Windows
        return os.cpu_count() or 1


def _spawn(batch: bool, parent: int, verbose: bool = False) -> subprocess.Popen:
    """``python -m hexatip_gym.kernel.warm --helper``, importing this very package (its path first) and
    compiling into the same cache (the environment is inherited)."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ)
    if os.path.basename(root) not in ("site-packages", "dist-packages"):   # a source tree on sys.path
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    cmd = [sys.executable, "-m", "hexatip_gym.kernel.warm", "--helper", "--parent", str(parent)]
    cmd += ["--batch"] * batch + ["--verbose"] * verbose
    return subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=None if verbose else subprocess.DEVNULL, close_fds=True)


_started = False


def _may_start() -> bool:
    """Once per process, not switched off, not a multiprocessing child, on a cold cache."""
    global _started
    if _started:
        return False
    _started = True
    return (os.environ.get(ENV_SWITCH, "1") != "0" and multiprocessing.parent_process() is None
            and bool(sys.executable) and cold_cache())


def start_helper(batch: bool = False) -> bool:
    """Called by every env before its first kernel call; on a cold cache, once per process, start the
    helper that compiles its part of ENTRY (:func:`helper_order`; True when started). Not in a multiprocessing child (a
    vector env's or trainer's worker: its parent starts one), on one usable CPU, or with
    ``HEXATIP_GYM_COMPILE_AHEAD=0``. The helper stops when this process exits; a failure in it costs
    nothing but time (this process then compiles what it calls, as without it)."""
    if not _may_start() or _usable_cpus() < 2:
        return False
    try:
        proc = _spawn(batch, os.getpid())
    except OSError:
        return False
    threading.Thread(target=proc.wait, name="hexatip-compile-helper", daemon=True).start()  # reaps it
    return True


def _compile_with_helper(batch: bool, helper: bool = True, verbose: bool = False) -> int:
    """Every entry kernel compiled (or loaded) here, with the helper beside this process when ``helper``;
    return how many. The helper, whose last kernels are cache loads once this process
    is done, is then waited for at most 120 s, and killed rather than waited for longer."""
    proc = None
    if helper:
        try:
            proc = _spawn(batch, os.getpid(), verbose)
        except OSError:
            proc = None
    n = compile_all(batch=batch, log=sys.stdout if verbose else None)
    if proc is not None:
        try:
            proc.wait(timeout=120.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return n


def compile_before_workers(batch: bool = False) -> bool:
    """Called before a pool of worker processes starts (evaluate's and the detection track's ``--workers``,
    the trainer's env workers, a vector env's ``num_workers``): on a cold cache, once per process,
    compile every kernel here and now, in this process and the helper, so that the workers load them
    instead of each compiling all of them, the same kernels at once (True when it did); ``batch``: the
    vector env's batch kernels too. Says so on stderr: it takes seconds. Not in a multiprocessing child
    or with ``HEXATIP_GYM_COMPILE_AHEAD=0``."""
    if not _may_start():
        return False
    print("hexatip_gym: compiling the kernels once into numba's cache (a cold cache; "
          "HEXATIP_GYM_COMPILE_AHEAD=0 leaves it to each process) ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    _compile_with_helper(batch, helper=_usable_cpus() >= 2)
    print(f"hexatip_gym: compiled in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    return True


def main(argv: list | None = None) -> int:
    p = argparse.ArgumentParser(prog="hexatip-compile", description=(
        "Compile hexatip_gym's numba kernels into numba's cache now (in two processes, each taking its part "
        "of the list), so that the first env, vector-env worker or cluster job starts from a warm cache."))
    p.add_argument("--jobs", type=int, default=2, choices=(1, 2), help="processes (default 2)")
    p.add_argument("--verbose", action="store_true", help="print each kernel's time (since start, its own)")
    p.add_argument("--helper", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--batch", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--parent", type=int, default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.helper:                  # the helper's part, in its order
        compile_all(batch=a.batch, helper=True, parent=a.parent, log=sys.stderr if a.verbose else None)
        return 0
    t0 = time.perf_counter()
    n = _compile_with_helper(True, helper=a.jobs == 2, verbose=a.verbose)
    _probe()
    from numba.core.config import CACHE_DIR
    where = CACHE_DIR or "numba's default: __pycache__ beside each kernel module, else the user cache"
    print(f"hexatip-compile: {n} kernels compiled or loaded in {time.perf_counter() - t0:.1f} s "
          f"({a.jobs} process{'es' if a.jobs == 2 else ''}; cache: {where})")
    return 0


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":    # run as hexatip_gym.kernel.warm, not as __main__: one _probe, one cache entry
    from hexatip_gym.kernel.warm import main as _main
    sys.exit(_main())
