"""The native vector env on several cores: N robots in W worker processes.

    envs = gymnasium.make_vec("hexatip_gym/HexapodTip-v0", num_envs=64, vectorization_mode="vector_entry_point",
                              num_workers=2, scenario="random")

Why processes: in one process the Python half of a robot's tick (controller, QP set-up, FASM, sensors)
is serial under the GIL, and only the physics runs in threads (vector.py), so one process cannot use
more than about one core for it.  Here each worker process steps a contiguous block of the robots as a
:class:`~hexatip_gym.envs.vector.HexapodVectorEnv` (robots ``[a, b)``; blocks as even as possible), and
one vector ``step`` is one message to each worker and one reply, so the messaging is paid per worker,
not per robot (Gymnasium's ``AsyncVectorEnv`` pays it per robot).  By default (``caller_steps=True``) the
calling process steps the first block itself while ``num_workers − 1`` spawned workers step theirs: on W
cores W processes then step robots, and no core waits on a parent that only sends, receives and merges
(7 % faster at N = 64 and 18 % at N = 16 with W = 2 than W spawned workers, ``caller_steps=False``).

Every robot runs the same code as in one process, so robot ``k`` of a vector seeded ``s`` is still the
episode of ``gymnasium.make(...).reset(seed=s + k)``, bit for bit, for any ``num_workers`` (tested
against the one-process vector env, which is tested against single envs).  Autoreset, the vector info
(arrays with ``"_key"`` masks, ``info["scores"]`` on a robot's final step) and the errors of a bad
action are the one-process env's: every robot's action is checked here before any worker steps, so a
rejected batch raises with no robot moved (as in one process).  A vector dropped without ``close()``
ends its workers when it is garbage-collected or at interpreter exit.

A worker that dies (killed, out of memory) or does not answer within ``worker_timeout_s`` does not take
the vector down: its robots' episodes end on that step, truncated, with ``info["worker_lost"]`` (a
string saying what happened) and their last observation; a new worker is started and those robots begin
new episodes on the next step (NEXT_STEP autoreset).  Those new episodes are seeded from the robots'
last reset seeds and the number of the restart (so a rerun that loses the same worker at the same step
repeats them), not the episodes the robots would have played next.

A step or reset interrupted before every reply was taken (Ctrl-C while the workers run) leaves the
vector out of step: the next ``step()`` raises ``RuntimeError`` until ``reset()``, which takes the
unread replies and starts every robot afresh (never another step's replies returned as this one's).
"""
from __future__ import annotations

import multiprocessing as mp
import pickle
import traceback
import weakref
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hexatip_gym.envs.vector import (BATCH_MIN, HexapodVectorEnv, env_class, parse_actions, put_info_value,
                                     robot_seeds)
from hexatip_gym.kernel import warm


def _portable(exc: BaseException) -> BaseException:
    """The worker's exception as it can cross the pipe: itself (with its traceback as a note) or, if it
    cannot be pickled, a RuntimeError that names it."""
    tb = "".join(traceback.format_exception(exc)).rstrip()
    try:
        exc.add_note("in a hexatip_gym vector-env worker:\n" + tb)
        pickle.dumps(exc)
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc} (in a hexatip_gym vector-env worker)\n{tb}")


def _run(env: HexapodVectorEnv, cmd: str, arg):
    """One command of the parent on a block's vector env (a worker's, or the caller's own block)."""
    if cmd == "reset":
        return env.reset(seed=arg[0], options=arg[1])
    if cmd == "step":
        return env.step(arg)
    raise ValueError(f"unknown command {cmd!r}")


def _hello(env: HexapodVectorEnv) -> tuple:
    return env.single_observation_space, env.single_action_space, env.obs_names


def _worker(conn, kind: str, n: int, kwargs: dict) -> None:
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)       # Ctrl-C goes to the parent, which closes the workers
    try:
        env = HexapodVectorEnv(env_class(kind), n, **kwargs)
    except BaseException as e:
        conn.send(("error", _portable(e)))
        conn.close()
        return
    conn.send(("ok", _hello(env)))
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, OSError):                    # the parent is gone
            break
        if cmd == "close":
            break
        try:
            out = _run(env, cmd, arg)
        except Exception as e:
            conn.send(("error", _portable(e)))
        else:
            conn.send(("ok", out))
    env.close()
    conn.close()


class _CallerBlock:
    """The first block stepped in the calling process (``caller_steps=True``, the default), behind a worker pipe's
    interface: ``send`` keeps the command, ``recv`` runs it.  Why: the step sends every spawned worker
    its actions first and then takes the replies in block order, so this block runs while they run, and
    on W cores W processes step robots instead of W workers and a parent that only waits (whose wake-ups
    and message handling otherwise sit between the workers' steps)."""

    def __init__(self, kind: str, n: int, kwargs: dict):
        self.env = HexapodVectorEnv(env_class(kind), n, **kwargs)
        self._out = ("ok", _hello(self.env))
        self._cmd = None

    def send(self, msg) -> None:
        if msg[0] == "close":
            self.close()
        else:
            self._cmd = msg

    def poll(self, timeout=None) -> bool:
        return True

    def recv(self):
        if self._cmd is not None:
            (cmd, arg), self._cmd = self._cmd, None
            try:
                self._out = ("ok", _run(self.env, cmd, arg))
            except Exception as e:
                self._out = ("error", e)
        out, self._out = self._out, None
        return out

    def drop(self) -> None:
        """Forget a command and reply that an interrupted step left (reset() follows)."""
        self._cmd = self._out = None

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None


def _end_workers(procs: list, conns: list) -> None:
    """Ask each worker to close, kill the ones that do not end, close the pipes (close(), or the env's
    finalizer when it is dropped unclosed or at interpreter exit)."""
    for conn in conns:
        if conn is not None:
            try:
                conn.send(("close", None))
            except (OSError, ValueError):
                pass
    for p in procs:
        if p is not None:
            p.join(5.0)
            if p.is_alive():
                p.kill()
                p.join(5.0)
    for conn in conns:
        if conn is not None:
            conn.close()


START_TIMEOUT_S = 60.0


class _Lost(Exception):
    """A worker died or did not answer in time (internal: turned into truncated, flagged episodes)."""


def _merge_info(out: dict, part: dict, a: int, n: int) -> dict:
    """Put a worker's vector info (robots ``[a, a + len)``) into the N-robot vector info ``out``: the
    arrays, dtypes, masks and key order that the one-process env builds (first seen, key then its mask)."""
    for key, val in part.items():
        if key[:1] == "_" and key[1:] in part:
            continue                                   # a mask: written with its key below
        mask = part.get("_" + key)
        if isinstance(val, dict):
            sub = _merge_info(out.get(key, {}), val, a, n)
        else:
            sub = out.get(key)
            if sub is None:
                sub = (np.full((n, *val.shape[1:]), None, dtype=object) if val.dtype == object
                       else np.zeros((n, *val.shape[1:]), dtype=val.dtype))
            if sub.dtype == val.dtype and sub.shape[1:] == val.shape[1:]:
                sub[a:a + len(val)] = val
            else:                       # kinds differ between workers: the one-process env's value by value
                for i in np.flatnonzero(mask if mask is not None else np.ones(len(val), dtype=bool)).tolist():
                    x = val[i]
                    sub = put_info_value(sub, a + i, x.item() if isinstance(x, np.generic) else x)
        m = out.get("_" + key)
        if m is None:
            m = np.zeros(n, dtype=np.bool_)
        if mask is not None:
            m[a:a + len(mask)] = mask
        out[key], out["_" + key] = sub, m
    return out


class HexapodShardedVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, kind: str, num_envs: int, num_workers: int, *, context: str = "spawn",
                 worker_timeout_s: float = 120.0, caller_steps: bool = True, **kwargs: Any):
        for name, v in (("num_envs", num_envs), ("num_workers", num_workers)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        env_class(kind)                                 # 'tip' or 'walk', checked here rather than in every worker
        if not (isinstance(worker_timeout_s, (int, float)) and worker_timeout_s > 0):
            raise ValueError(f"worker_timeout_s must be a positive number of seconds, got {worker_timeout_s!r}")
        if kwargs.get("render_mode") is not None:
            raise ValueError("the vector env does not render; make single envs to render")
        if not isinstance(caller_steps, bool):
            raise ValueError(f"caller_steps must be True or False, got {caller_steps!r}")
        self.caller_steps = caller_steps
        kwargs.pop("max_episode_steps", None)
        kwargs.setdefault("info_level", "lean")
        kwargs.setdefault("num_threads", 1)             # each worker has its share of the cores
        self.num_envs = int(num_envs)
        w = min(int(num_workers), self.num_envs)
        self.num_workers = w
        sizes = [self.num_envs // w + (j < self.num_envs % w) for j in range(w)]
        starts = np.cumsum([0] + sizes).tolist()
        self._blocks = [(starts[j], starts[j + 1]) for j in range(w)]
        warm.compile_before_workers(batch=max(sizes) >= BATCH_MIN)   # a cold cache: compiled here once
        self._kind, self._kwargs, self._timeout = kind, kwargs, float(worker_timeout_s)
        # a start (spawn, imports, building the robots) takes seconds on a loaded machine: a short step
        # timeout would call a slow start a lost worker (and end the vector), so a start gets at least this
        self._start_timeout = max(self._timeout, START_TIMEOUT_S)
        self._ctx = mp.get_context(context)
        self._procs: list = [None] * w
        self._conns: list = [None] * w
        self._fresh: list = [None] * w        # a restarted worker's reset (obs, info), returned on the next step
        self._owed: set = set()               # blocks sent a command whose reply is not taken yet (see _drain)
        self._restarts = [0] * w
        self._seeds: list = [None] * self.num_envs
        self._ended = np.zeros(self.num_envs, dtype=bool)   # robots that autoreset on the next step
        self._closed_workers = False
        # a vector dropped without close() (or still open at interpreter exit) ends its workers and
        # pipes all the same; the finalizer holds the lists, not self, so it does not keep self alive
        self._finalizer = weakref.finalize(self, _end_workers, self._procs, self._conns)
        try:
            for j in sorted(range(w), key=lambda j: j == 0 and caller_steps):   # the spawns first: they start
                self._start(j)                                                    # while the caller builds its own
            hello = [self._reply(j, self._start_timeout) for j in range(w)]
        except _Lost as e:
            self._shutdown()
            raise RuntimeError(f"a vector-env worker did not start: {e}") from None
        except BaseException:
            self._shutdown()
            raise
        obs_space, act_space, self.obs_names = hello[0]
        self.single_observation_space, self.single_action_space = obs_space, act_space
        self.observation_space = batch_space(obs_space, self.num_envs)
        self.action_space = batch_space(act_space, self.num_envs)
        self._obs = np.zeros((self.num_envs, *obs_space.shape), dtype=obs_space.dtype)

    # ------------------------------------------------------------------ gym.vector API
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        self._check_open()
        self._drain()
        seeds = robot_seeds(seed, self.num_envs)
        self._seeds = seeds
        for j, (a, b) in enumerate(self._blocks):
            self._send(j, ("reset", (seeds[a:b], options)), restart=True)
        infos: dict = {}
        for j, (a, b) in enumerate(self._blocks):
            try:
                obs, info = self._reply(j)
            except _Lost as e:              # a lost worker is restarted once; a second loss is an error
                self._restart(j)
                self._send(j, ("reset", (seeds[a:b], options)), restart=False)
                try:
                    obs, info = self._reply(j)
                except _Lost:
                    self._shutdown()                # the other workers' replies would be out of step: end them
                    raise RuntimeError(f"vector-env worker {j} was lost twice in reset: {e}") from None
            self._obs[a:b] = obs
            infos = _merge_info(infos, info, a, self.num_envs)
        self._fresh = [None] * self.num_workers
        self._ended[:] = False
        return self._obs.copy(), infos

    def step(self, actions):
        self._check_open()
        if self._owed:
            raise RuntimeError("the last step() or reset() of this vector env was interrupted before every "
                               "worker's reply was taken, so its robots are not in step: call reset()")
        parts = self._split(actions)
        n = self.num_envs
        # every robot's action is checked here, before any worker steps: a rejected batch raises with
        # all robots where they were (a worker's own check would come after the others had stepped)
        parse_actions(actions, n, self._ended)
        for j, part in enumerate(parts):
            if self._fresh[j] is None:
                self._send(j, ("step", part), restart=False)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: dict = {}
        error = None
        for j, (a, b) in enumerate(self._blocks):
            if self._fresh[j] is not None:      # restarted last step: its robots' reset is this step's result
                obs, info = self._fresh[j]
                self._fresh[j] = None
                self._obs[a:b] = obs
                infos = _merge_info(infos, info, a, n)
                continue
            try:
                obs, r, te, tr, info = self._reply(j)
            except _Lost as e:
                truncated[a:b] = True           # their episodes end here, flagged; the last obs stands
                infos = _merge_info(infos, {"worker_lost": np.full(b - a, str(e), dtype=object),
                                            "_worker_lost": np.ones(b - a, dtype=bool)}, a, n)
                self._restart(j)
                self._fresh[j] = self._reset_restarted(j)
                continue
            except Exception as e:              # the worker's own error (a bad action): raised after all replies
                error = error or e
                continue
            self._obs[a:b], rewards[a:b], terminated[a:b], truncated[a:b] = obs, r, te, tr
            infos = _merge_info(infos, info, a, n)
        if error is not None:
            raise error
        self._ended = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    @property
    def worker_pids(self) -> list[int]:
        """The worker processes' ids, in robot-block order (for monitoring; a restarted worker has a new one);
        with ``caller_steps`` the first block's is not among them (it is this process)."""
        return [p.pid for p in self._procs if p is not None]

    def close_extras(self, **kwargs: Any) -> None:
        self._shutdown()

    def __getstate__(self):
        raise TypeError("a sharded vector env holds worker processes: it cannot be copied or pickled "
                        "(make a new one with the same kwargs and seed)")

    # ------------------------------------------------------------------ workers
    def _check_open(self) -> None:
        if self._closed_workers:
            raise RuntimeError("this vector env is closed (its worker processes have ended)")

    def _start(self, j: int) -> None:
        a, b = self._blocks[j]
        if j == 0 and self.caller_steps:
            self._procs[0], self._conns[0] = None, _CallerBlock(self._kind, b - a, self._kwargs)
            return
        parent, child = self._ctx.Pipe()
        p = self._ctx.Process(target=_worker, args=(child, self._kind, b - a, self._kwargs),
                              name=f"hexatip-vec-{j}", daemon=True)
        p.start()
        child.close()
        self._procs[j], self._conns[j] = p, parent

    def _reply(self, j: int, timeout: float | None = None):
        """The reply of worker j: its value, or its exception raised here; _Lost if it is gone."""
        conn, p = self._conns[j], self._procs[j]
        timeout = self._timeout if timeout is None else timeout
        try:
            if not conn.poll(timeout):
                self._owed.discard(j)
                raise _Lost(f"worker {j} (robots {self._blocks[j][0]}..{self._blocks[j][1] - 1}) did not answer "
                            f"within {timeout:g} s")
            tag, val = conn.recv()
        except (EOFError, OSError):
            self._owed.discard(j)
            p.join(1.0)
            raise _Lost(f"worker {j} (robots {self._blocks[j][0]}..{self._blocks[j][1] - 1}) exited "
                        f"(exit code {p.exitcode})") from None
        self._owed.discard(j)                  # (an interrupt before this line leaves the reply owed)
        if tag == "error":
            raise val
        return val

    def _send(self, j: int, msg, restart: bool) -> None:
        self._owed.add(j)
        try:
            self._conns[j].send(msg)
        except (OSError, ValueError):          # the worker is gone: _reply then reports it as lost
            if restart:
                self._restart(j)
                self._conns[j].send(msg)

    def _drain(self) -> None:
        """Take the replies that an interrupted step() or reset() left unread (a KeyboardInterrupt while
        the workers ran, or any exception out of the caller's own block): each worker's next reply is
        then the one to its next command again, and reset() starts every robot afresh.  A worker that
        does not answer, is gone, or whose message the interrupt tore is replaced."""
        for j in sorted(self._owed):
            conn = self._conns[j]
            if isinstance(conn, _CallerBlock):
                conn.drop()
                continue
            try:
                if not conn.poll(self._timeout):
                    raise _Lost(f"worker {j} did not answer within {self._timeout:g} s")
                conn.recv()
            except Exception:
                self._restart(j)
        self._owed.clear()

    def _restart(self, j: int) -> None:
        p, conn = self._procs[j], self._conns[j]
        if p is not None and p.is_alive():
            p.kill()
        if p is not None:
            p.join(5.0)
        if conn is not None:
            conn.close()
        self._restarts[j] += 1
        self._start(j)
        try:
            self._reply(j, self._start_timeout)
        except _Lost as e:
            self._shutdown()                # the other workers' replies would be out of step: end them
            raise RuntimeError(f"vector-env worker {j} could not be restarted: {e}") from None

    def _reset_restarted(self, j: int):
        """Reset a restarted worker's robots: seeded from (their last reset seed, the restart number)."""
        a, b = self._blocks[j]
        seeds = [None if s is None else int(np.random.SeedSequence([int(s), self._restarts[j]]).generate_state(1)[0])
                 for s in self._seeds[a:b]]
        self._send(j, ("reset", (seeds, None)), restart=False)
        try:
            return self._reply(j)
        except _Lost as e:
            self._shutdown()                # the other workers' replies would be out of step: end them
            raise RuntimeError(f"vector-env worker {j} was lost again right after its restart: {e}") from None

    def _shutdown(self) -> None:
        if getattr(self, "_closed_workers", True):
            return
        self._closed_workers = True
        self._finalizer()

    def _split(self, actions) -> list:
        """Per-worker slices of a batched Dict action (dict of arrays) or of a sequence of single actions;
        the batch's length is checked here, every robot's action by its worker (parse_action)."""
        n = self.num_envs
        if isinstance(actions, dict):
            for key, v in actions.items():
                if not hasattr(v, "__len__") or len(v) != n:
                    raise ValueError(f"action {key!r} must have one row per env ({n}), got {v!r}")
            return [{key: v[a:b] for key, v in actions.items()} for a, b in self._blocks]
        actions = list(actions)
        if len(actions) != n:
            raise ValueError(f"got {len(actions)} actions for {n} envs")
        return [actions[a:b] for a, b in self._blocks]


__all__ = ["HexapodShardedVectorEnv"]
