"""Issue #14: the vector env on several cores (``num_workers`` processes, envs/sharded.py)."""
from __future__ import annotations

import copy
import os
import signal
import time

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
import hexatip_gym.envs.vector_entry  # noqa: F401  (imported here: see the dropped-env test)
from hexatip_gym.commands import NOOP

SHORT = dict(name="short", stance="135", tilt_azimuth_deg=90.0, tilt_peak_deg=-6.0, tilt_rate_deg_s=6.0,
             tilt_start_s=0.2, hold_s=0.2, noise_gyro=0.01, noise_force_frac=0.01)


WALL_CLOCK = {"qp_time_mean_us"}       # the QP's measured solve time: a clock, not a result


def _vec(n, env_id="hexatip_gym/HexapodTip-v0", **kw):
    """The vector env; with workers, W spawned ones (``caller_steps=False``: the tests below stop and kill
    them by index) unless a test asks for the default layout (the caller steps the first block)."""
    if kw.get("num_workers", 1) > 1:
        kw.setdefault("caller_steps", False)
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def _same(x, y, path="", mask=None):
    """Vector infos equal: keys and their order, dtypes, shapes, masks, and the values the masks set."""
    if isinstance(x, dict):
        assert isinstance(y, dict) and list(x) == list(y), (path, list(x), list(y))
        for key in x:
            if key not in WALL_CLOCK:
                _same(x[key], y[key], f"{path}/{key}", x.get("_" + key))
        return
    assert x.dtype == y.dtype and x.shape == y.shape, path
    if x.dtype == object:
        for k, (p, q) in enumerate(zip(x, y)):
            if mask is None or mask[k]:
                assert (p is q) or (type(p) is type(q) and np.array_equal(p, q)), (path, k, p, q)
    else:
        assert x.tobytes() == y.tobytes(), path


def _actions(n, t, rng):
    acts = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    k = t % 23                                   # a recovery command now and then, robot by robot
    if k < n and t % 7 == 0:
        acts["recover"][k], acts["leg"][k] = 1, 1 + k % 6
        acts["foothold"][k] = rng.uniform(-1, 1, 2)
        acts["swing_time"][k] = 0.5
    return acts


@pytest.mark.parametrize("workers,caller", [(2, False), (3, False), (2, True), (3, True)])
def test_workers_step_the_one_process_vector_env_bit_for_bit(workers, caller):
    """Robot k of N = 5 robots in 2 or 3 processes (blocks 3+2, 2+2+1; with ``caller_steps`` the first
    block in this process) is robot k of the one-process vector env (tested against single envs seeded
    s + k): obs bytes, rewards, flags and every info array, mask and key order, over whole episodes, the
    scores of their final steps and the autoresets after."""
    n = 5
    a = _vec(n, num_workers=workers, scenario=SHORT, counterfactual=True, caller_steps=caller)
    assert len(a.worker_pids) == workers - caller
    b = _vec(n, scenario=SHORT, counterfactual=True)
    assert a.num_envs == n and a.single_observation_space == b.single_observation_space
    assert a.single_action_space == b.single_action_space and a.observation_space == b.observation_space
    oa, ia = a.reset(seed=11)
    ob, ib = b.reset(seed=11)
    assert oa.tobytes() == ob.tobytes()
    _same(ia, ib)
    rng_a, rng_b = np.random.default_rng(0), np.random.default_rng(0)
    ends = scored = 0
    for t in range(260):
        ra, rb = a.step(_actions(n, t, rng_a)), b.step(_actions(n, t, rng_b))
        assert ra[0].tobytes() == rb[0].tobytes(), t
        for x, y in zip(ra[1:4], rb[1:4]):
            assert np.array_equal(x, y), t
        _same(ra[4], rb[4])
        ends += int((ra[2] | ra[3]).sum())
        scored += "scores" in ra[4]
    assert ends >= 2 * n and scored >= 2             # whole episodes, their scores and the resets after
    a.close()
    b.close()


def test_walk_env_with_workers_is_the_one_process_walk_vector_env():
    kw = dict(scenario="walk-straight")
    a = _vec(3, "hexatip_gym/HexapodWalk-v0", num_workers=2, **kw)
    b = _vec(3, "hexatip_gym/HexapodWalk-v0", **kw)
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    act = {k: np.stack([np.asarray(NOOP[k])] * 3) for k in NOOP}
    for _ in range(40):
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        assert oa.tobytes() == ob.tobytes() and np.array_equal(ra, rb)
    a.close()
    b.close()


def _kill_worker_at_step_5(seed):
    a = _vec(2, num_workers=2, scenario=SHORT)
    a.reset(seed=seed)
    act = {k: np.stack([np.asarray(NOOP[k])] * 2) for k in NOOP}
    for _ in range(5):
        a.step(act)
    os.kill(a.worker_pids[1], signal.SIGKILL)
    time.sleep(0.2)
    out = [a.step(act)[0] for _ in range(6)]
    a.close()
    return np.array(out)


def test_the_episodes_after_a_lost_worker_repeat_with_the_seed():
    """The restarted robots' new episodes are seeded from their last reset seeds and the restart count:
    the same loss at the same step gives the same episodes."""
    assert _kill_worker_at_step_5(8).tobytes() == _kill_worker_at_step_5(8).tobytes()


def test_a_killed_worker_truncates_its_robots_and_the_vector_goes_on():
    """SIGKILL one of two workers mid-episode: its robots' episodes end on that step, truncated and flagged
    (``info["worker_lost"]``), with their last observation; the other robots go on exactly as before; a
    new worker starts and its robots begin new episodes on the next step (NEXT_STEP autoreset)."""
    n = 4
    a = _vec(n, num_workers=2, scenario=SHORT)
    ref = _vec(n, scenario=SHORT)
    a.reset(seed=2)
    ref.reset(seed=2)
    act = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    for _ in range(5):
        last, *_ = a.step(act)
        ref.step(act)
    pids = a.worker_pids
    os.kill(pids[1], signal.SIGKILL)
    time.sleep(0.2)
    obs, r, term, trunc, info = a.step(act)
    ro, rr, rte, rtr, _ = ref.step(act)
    assert obs[:2].tobytes() == ro[:2].tobytes() and np.array_equal(r[:2], rr[:2])
    assert np.array_equal(trunc, [False, False, True, True]) and not term.any()
    assert obs[2:].tobytes() == last[2:].tobytes() and np.array_equal(r[2:], [0.0, 0.0])
    assert np.array_equal(info["_worker_lost"], [False, False, True, True])
    assert all("exited" in s for s in info["worker_lost"][2:])
    assert a.worker_pids[0] == pids[0] and a.worker_pids[1] != pids[1]
    obs, r, term, trunc, info = a.step(act)            # robots 2, 3: the new episodes' first observation
    ro, *_ = ref.step(act)
    assert obs[:2].tobytes() == ro[:2].tobytes()
    assert not (term | trunc).any() and np.array_equal(r[2:], [0.0, 0.0]) and info["_time"].all()
    assert obs in a.observation_space
    for _ in range(5):                                  # and every robot steps on
        obs, r, term, trunc, _ = a.step(act)
        ro, rr, *_ = ref.step(act)
        assert obs[:2].tobytes() == ro[:2].tobytes() and np.isfinite(obs).all()
    a.close()
    ref.close()


def test_with_caller_steps_a_killed_worker_truncates_only_its_robots():
    """caller_steps=True: robots 0, 1 step in this process, robots 2, 3 in the one spawned worker; killing
    it ends robots 2, 3 flagged, the caller's robots go on as the one-process env's; errors and close as
    without it."""
    n = 4
    a = _vec(n, num_workers=2, scenario=SHORT, caller_steps=True)
    ref = _vec(n, scenario=SHORT)
    a.reset(seed=2)
    ref.reset(seed=2)
    act = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    for _ in range(5):
        a.step(act)
        ref.step(act)
    (pid,) = a.worker_pids
    assert pid != os.getpid()
    os.kill(pid, signal.SIGKILL)
    time.sleep(0.2)
    obs, r, term, trunc, info = a.step(act)
    ro, rr, *_ = ref.step(act)
    assert obs[:2].tobytes() == ro[:2].tobytes() and np.array_equal(r[:2], rr[:2])
    assert np.array_equal(trunc, [False, False, True, True]) and not term.any()
    assert np.array_equal(info["_worker_lost"], [False, False, True, True])
    for _ in range(3):
        obs, *_ = a.step(act)
        ro, *_ = ref.step(act)
        assert obs[:2].tobytes() == ro[:2].tobytes()
    bad = {k: v.copy() for k, v in act.items()}
    bad["leg"][0] = 6                                   # the caller's own robot: refused, nothing moved
    with pytest.raises(ValueError):
        a.step(bad)
    obs, *_ = a.step(act)
    ro, *_ = ref.step(act)
    assert obs[:2].tobytes() == ro[:2].tobytes()
    (pid,) = a.worker_pids
    a.close()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    with pytest.raises(RuntimeError, match="closed"):
        a.step(act)
    ref.close()


@pytest.mark.parametrize("caller", [False, True])
def test_an_interrupted_step_is_refused_until_reset_never_another_steps_replies(caller):
    """A KeyboardInterrupt while the workers step (Ctrl-C; here a SIGALRM handler raising it): the next
    step() raises rather than return the replies the interrupt left unread (another step's), and reset()
    takes those replies and starts every robot as a new vector env seeded the same."""
    n = 4
    v = _vec(n, num_workers=2, scenario=SHORT, caller_steps=caller)
    act = {k: np.stack([np.asarray(NOOP[k])] * n) for k in NOOP}
    v.reset(seed=1)

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        with pytest.raises(KeyboardInterrupt):
            for _ in range(10**6):
                v.step(act)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    try:
        v.step(act)
    except RuntimeError as e:                  # the usual case: the interrupt fell inside a step
        assert "interrupted" in str(e) and "reset()" in str(e)
    ref = _vec(n, scenario=SHORT)
    obs, _ = v.reset(seed=7)
    assert obs.tobytes() == ref.reset(seed=7)[0].tobytes()
    for _ in range(40):                        # through the episodes' ends and autoresets
        o, r, te, tr, _ = v.step(act)
        ro, rr, rte, rtr, _ = ref.step(act)
        assert o.tobytes() == ro.tobytes() and np.array_equal(r, rr) and np.array_equal(te | tr, rte | rtr)
    v.close()
    ref.close()


def test_caller_steps_must_be_a_bool_and_means_nothing_in_one_process():
    with pytest.raises(ValueError, match="caller_steps"):
        _vec(2, num_workers=2, scenario=SHORT, caller_steps="yes")
    one = _vec(2, num_workers=1, scenario=SHORT, caller_steps=True)   # one process: it steps every robot
    ref = _vec(2, scenario=SHORT)
    assert one.reset(seed=3)[0].tobytes() == ref.reset(seed=3)[0].tobytes()
    one.close()
    ref.close()


def test_a_worker_that_stops_answering_is_lost_after_the_timeout_not_a_hang():
    a = _vec(2, num_workers=2, scenario=SHORT, worker_timeout_s=2.0)
    a.reset(seed=0)
    act = {k: np.stack([np.asarray(NOOP[k])] * 2) for k in NOOP}
    a.step(act)
    stopped = a.worker_pids[0]
    os.kill(stopped, signal.SIGSTOP)                   # alive, never answers
    t = time.perf_counter()
    _, _, term, trunc, info = a.step(act)
    assert time.perf_counter() - t < 30
    assert np.array_equal(trunc, [True, False]) and not term.any()
    assert "did not answer within 2 s" in info["worker_lost"][0]
    assert a.worker_pids[0] != stopped
    with pytest.raises(ProcessLookupError):            # the stopped worker was killed, not left behind
        for _ in range(50):
            os.kill(stopped, 0)
            time.sleep(0.1)
    a.step(act)
    a.close()


def test_worker_errors_reach_the_caller_and_close_ends_the_workers():
    with pytest.raises(ValueError, match="num_workers"):
        _vec(2, num_workers=0, scenario=SHORT)
    with pytest.raises(ValueError, match="rho"):            # the env's own check, raised in its worker
        _vec(2, num_workers=2, scenario=SHORT, rho="0.9")
    a = _vec(3, num_workers=2, scenario=SHORT)
    a.reset(seed=0)
    bad = {k: np.stack([np.asarray(NOOP[k])] * 3) for k in NOOP}
    bad["leg"] = np.array([0, 0, 6])
    with pytest.raises(ValueError):                         # parse_action's error, as in one process
        a.step(bad)
    with pytest.raises(ValueError, match="one row per env"):
        a.step({k: v[:2] for k, v in bad.items()})
    with pytest.raises(TypeError, match="cannot be copied"):
        copy.deepcopy(a)
    pids = a.worker_pids
    a.close()
    a.close()
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    with pytest.raises(RuntimeError, match="closed"):
        a.step(bad)


def _plain(scores: dict) -> str:
    """An episode's scores as one comparable string: numpy scalars as Python values, the clock left out."""
    val = lambda v: v.tolist() if isinstance(v, (np.ndarray, np.generic)) else v  # noqa: E731
    return repr(sorted((k, val(v)) for k, v in scores.items() if k not in WALL_CLOCK))


def _rejected_run(n, workers, steps=140):
    """A vector run of n robots where some steps are rejected (a NaN or an out-of-range leg in one
    robot's action): per robot, the (obs bytes, reward, terminated, truncated, scores) of each accepted
    step, and the number of rejected steps (each must raise ValueError)."""
    env = _vec(n, num_workers=workers, scenario=SHORT, counterfactual=False)
    env.reset(seed=5)
    rng = np.random.default_rng(1)
    out, rejected = [[] for _ in range(n)], 0
    for t in range(steps):
        acts = _actions(n, t, rng)
        if t % 9 == 4:                               # robot t % n sends a bad action: the whole step is refused
            bad = {k: v.copy() for k, v in acts.items()}
            if t % 2:
                bad["foothold"] = bad["foothold"].astype(float)
                bad["foothold"][t % n] = np.nan
            else:
                bad["leg"][t % n] = 6
            with pytest.raises(ValueError):
                env.step(bad)
            rejected += 1
        obs, r, te, tr, info = env.step(acts)
        for k in range(n):
            sc = info.get("scores", {})
            scores = {key: v[k] for key, v in sc.items() if not key.startswith("_") and sc["_" + key][k]}
            out[k].append((obs[k].tobytes(), float(r[k]), bool(te[k]), bool(tr[k]), _plain(scores)))
    env.close()
    return out, rejected


def _single_runs(n, steps=140):
    """The same accepted actions played by single envs seeded 5 + k, with the vector's NEXT_STEP autoreset."""
    rng = np.random.default_rng(1)
    envs = [gym.make("hexatip_gym/HexapodTip-v0", scenario=SHORT, counterfactual=False, info_level="lean")
            for _ in range(n)]
    for k, e in enumerate(envs):
        e.reset(seed=5 + k)
    ended = [False] * n
    out = [[] for _ in range(n)]
    for t in range(steps):
        acts = _actions(n, t, rng)
        for k, e in enumerate(envs):
            if ended[k]:
                obs, _ = e.reset()
                r, te, tr, scores = 0.0, False, False, {}
            else:
                obs, r, te, tr, info = e.step({key: v[k] for key, v in acts.items()})
                scores = info.get("scores", {}) if (te or tr) else {}
            ended[k] = te or tr
            out[k].append((obs.tobytes(), float(r), bool(te), bool(tr), _plain(scores)))
    for e in envs:
        e.close()
    return out


def test_a_rejected_step_changes_nothing_in_any_worker():
    """Issue #26.1: a bad action in one robot is refused before any worker steps, with 1, 2 or 3 workers
    (blocks 3, 2+1, 1+1+1): every robot's accepted steps are its single env's, byte for byte, including
    the scores of the episodes that end and the autoresets after."""
    n = 3
    want = _single_runs(n)
    assert sum(step[2] or step[3] for robot in want for step in robot) >= n     # episodes end in the run
    for workers in (1, 2, 3):
        got, rejected = _rejected_run(n, workers)
        assert rejected >= 10
        for k in range(n):
            for t, (g, w) in enumerate(zip(got[k], want[k])):
                assert g == w, (workers, k, t)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_bad_seed_is_refused_before_any_robot_resets(workers):
    """Issue #26.8: seed=True was taken as 1 (bool is an int to Python); now one ValueError, for any workers."""
    env = _vec(2, num_workers=workers, scenario=SHORT)
    try:
        for seed in (True, np.bool_(False), -1, 1.5, "7", [0, True], [0, 2.0], [0, -3]):
            with pytest.raises(ValueError, match="seed"):
                env.reset(seed=seed)
        env.reset(seed=[3, None])                   # a good one still works
    finally:
        env.close()


def test_a_dropped_sharded_env_ends_its_workers():
    """Issue #26.6: a sharded vector env garbage-collected without close() ends its worker processes
    (as Gymnasium's AsyncVectorEnv does), and its finalizer does not keep it alive.  (The entry-point
    module is imported at the top of this file: the first import of it loads PyOpenGL, which keeps its
    ImportError for OpenGL_accelerate, and with it the frames of that first make_vec and the env in them.)"""
    import gc
    import weakref
    env = _vec(2, num_workers=2, scenario=SHORT)
    pids, ref = env.worker_pids, weakref.ref(env)
    fds = len(os.listdir("/proc/self/fd"))
    del env
    gc.collect()
    assert ref() is None
    deadline = time.time() + 15
    alive = list(pids)
    while alive and time.time() < deadline:
        alive = [p for p in alive if _alive(p)]
        time.sleep(0.05)
    assert not alive
    assert len(os.listdir("/proc/self/fd")) <= fds - 2          # its two pipes are closed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_the_default_worker_timeout_is_minutes_not_a_quarter_hour():
    """Issue #26.8: a hung worker is given up on after 120 s by default (was 900 s)."""
    import inspect

    from hexatip_gym.envs.sharded import HexapodShardedVectorEnv
    assert inspect.signature(HexapodShardedVectorEnv).parameters["worker_timeout_s"].default == 120.0


def test_a_short_step_timeout_does_not_fail_a_slow_worker_start():
    """A worker's start (spawn, imports, robots) takes seconds; with a 2 s step timeout a loaded machine
    made that 'a worker did not start'.  Starts get at least START_TIMEOUT_S, steps their own timeout."""
    from hexatip_gym.envs.sharded import START_TIMEOUT_S
    assert START_TIMEOUT_S >= 30
    a = _vec(2, num_workers=2, scenario=SHORT, worker_timeout_s=0.05)     # no start takes only 50 ms
    assert len(a.worker_pids) == 2
    a.close()
