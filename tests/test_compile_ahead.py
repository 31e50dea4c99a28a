"""Compiling ahead (hexatip_gym/kernel/warm.py): on a cold numba cache the first env starts one helper
process, a pool's parent compiles everything before its workers start, and ``ENTRY`` covers every
kernel the envs call from Python, with their argument types.

The checks run in fresh processes on an empty NUMBA_CACHE_DIR: compile everything (this process's part
and the helper's), then run every env kind and record numba's compile events, which must name no kernel;
and the episodes must be byte-equal to those of a process on the suite's own cache (bits do not depend
on which process compiled the code)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hexatip_gym.kernel import warm

WORKLOAD = r"""
import hashlib, json, sys
import numpy as np
from numba.core import event

compiled = []


class Compiles(event.Listener):
    def on_start(self, ev):
        d = ev.data["dispatcher"]
        if d.py_func.__module__.startswith("hexatip_gym"):
            compiled.append(f"{d.py_func.__module__}.{d.py_func.__name__}{tuple(ev.data['args'])}")

    def on_end(self, ev):
        pass


event.register("numba:compile", Compiles())
import gymnasium as gym
import hexatip_gym
from hexatip_gym.commands import GAIT_RESUME, GAIT_STOP, NOOP
from hexatip_gym.kernel import warm

cold = warm.cold_cache()
h = hashlib.sha256()
REC = {"recover": 1, "leg": 5, "foothold": np.zeros(2, np.float32), "swing_time": np.array([0.5], np.float32)}
# every tick, a recovery with its cone window and the counterfactual (tip); the gait and its recovery
# (walk); the decision features (the decision env)
for env_id, sc in (("HexapodTip-v0", "climb-135"), ("HexapodWalk-v0", "walk-straight")):
    env = gym.make("hexatip_gym/" + env_id, scenario=sc)
    obs, _ = env.reset(seed=3)
    h.update(obs.tobytes())
    for t in range(40):
        a = NOOP if t != 5 else REC if env_id.endswith("Tip-v0") else dict(NOOP, gait=GAIT_STOP)
        obs, r, term, trunc, info = env.step(dict(NOOP, gait=GAIT_RESUME) if t == 20 and "Walk" in env_id else a)
        assert t != 5 or info.get("command") == "accepted", (env_id, info)
        h.update(obs.tobytes() + np.float64(r).tobytes())
    env.close()
d = gym.make("hexatip_gym/HexapodTipDecision-v0")
obs, _ = d.reset(seed=3)
obs2, r, *_ = d.step(np.zeros(3, np.int64))
h.update(obs.tobytes() + obs2.tobytes() + np.float64(r).tobytes())
d.close()
# the batch kernels: a vector env of 4 robots, its full info
v = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=4, vectorization_mode="vector_entry_point",
                 scenario="climb-135", info_level="full")
obs, _ = v.reset(seed=3)
for t in range(10):
    obs, r, term, trunc, info = v.step([NOOP] * 4)
    h.update(obs.tobytes() + r.tobytes())
v.close()
listed = {}
for d, args in warm.entries():
    listed.setdefault(d, []).append(args)
unused = [f"{d.py_func.__name__}: called {d.signatures}, listed {a}" for d, a in listed.items()
          if sorted(map(str, d.signatures)) != sorted(map(str, a))]
print(json.dumps({"cold": cold, "compiled": compiled, "digest": h.hexdigest(), "not_as_listed": unused}))
"""

FIRST = r"""
import json
from hexatip_gym.kernel import warm
first = warm.compile_before_workers(batch=True)    # this process and the helper, until both are done
print(json.dumps({"first": first, "again": warm.compile_before_workers(), "helper": warm.start_helper()}))
"""


def _python(code: str, cache: str | None, **env) -> tuple[dict, str]:
    e = dict(os.environ, **env)
    if cache is not None:
        e["NUMBA_CACHE_DIR"] = cache
    else:
        e.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


def _cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@pytest.mark.skipif(_cpus() < 2, reason="the helper starts only with two usable CPUs")
def test_compiled_before_workers_entry_covers_every_call(tmp_path):
    cache = str(tmp_path / "numba")
    first, err = _python(FIRST, cache, HEXATIP_GYM_COMPILE_AHEAD="1")     # whatever the caller's setting
    assert first == {"first": True, "again": False, "helper": False}     # once per process
    assert "compiling the kernels once" in err and "compiled in" in err
    run, _ = _python(WORKLOAD, cache)
    assert run["cold"] is False                      # the probe is cached with the kernels
    assert run["compiled"] == [], f"kernels outside ENTRY (or other argument types): {run['compiled']}"
    assert run["not_as_listed"] == [], f"ENTRY kernels this workload did not call as listed: {run['not_as_listed']}"
    # the suite's own cache (whoever compiled it): the same bytes
    same, _ = _python(WORKLOAD, os.environ.get("NUMBA_CACHE_DIR"), HEXATIP_GYM_COMPILE_AHEAD="0")
    assert same["digest"] == run["digest"]
    warm_again, err = _python(FIRST, cache, HEXATIP_GYM_COMPILE_AHEAD="1")                              # a warm cache: nothing to do
    assert warm_again == {"first": False, "again": False, "helper": False} and "compiling" not in err


@pytest.mark.skipif(_cpus() < 2, reason="the helper starts only with two usable CPUs")
def test_an_env_process_starts_one_helper_on_a_cold_cache(tmp_path):
    """(The helper then stops after its first kernel: this process has exited.)"""
    code = "from hexatip_gym.kernel import warm; print(warm.start_helper(), warm.start_helper())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), HEXATIP_GYM_COMPILE_AHEAD="1"))
    assert out.stdout.split() == ["True", "False"], out.stderr[-2000:]


CHILD = """
import multiprocessing as mp
from hexatip_gym.kernel import warm


def child(q):
    q.put(warm.start_helper())


if __name__ == "__main__":
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=child, args=(q,))
    p.start()
    print(q.get(timeout=120))
    p.join()
"""


def test_no_helper_when_switched_off_or_in_a_worker(tmp_path):
    """Both on a cold cache, where a plain process would start one."""
    off = subprocess.run([sys.executable, "-c", "from hexatip_gym.kernel import warm; print(warm.start_helper())"],
                         capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "a"), HEXATIP_GYM_COMPILE_AHEAD="0"))
    assert off.stdout.split() == ["False"], off.stderr[-2000:]
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    worker = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                            env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "b"), HEXATIP_GYM_COMPILE_AHEAD="1"))
    assert worker.stdout.split() == ["False"], worker.stderr[-2000:]


def test_helper_order_is_entry_reordered():
    for batch in (False, True):
        listed = warm.ENTRY if batch else warm.SINGLE
        order = warm.helper_order(batch)
        assert sorted(order, key=repr) == sorted(listed, key=repr)
        assert order[0][1] == "ground_truth"


def test_cli_compiles_every_entry(capsys):
    assert warm.main(["--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert f"{len(warm.ENTRY)} kernels compiled or loaded" in out
    with pytest.raises(SystemExit):
        warm.main(["--jobs", "3"])
