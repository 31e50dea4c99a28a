"""A native vector env: N HexapodTip-v0 (or HexapodWalk-v0) robots stepped in one process.

    envs = gymnasium.make_vec("hexatip_gym/HexapodTip-v0", num_envs=16, vectorization_mode="vector_entry_point",
                              scenario="random", info_level="lean")

Every robot is a full :class:`~hexatip_gym.envs.base.HexapodEnv` (same kwargs as ``gymnasium.make``);
one vector ``step`` runs, for all robots, the Python part of the tick before the physics (ground,
posture PD, QP per robot, swing targets), then **the physics of all N robots in C threads** (a pool of
``num_threads`` threads, each calling ``mujoco.mj_step`` — which releases the GIL — over its share of
the robots), then the sensor readings, measurement, scores and observations.  The compiled parts after
the physics (the checks, the readings, ground truth and estimate, the observations) run for all robots
in one kernel call each (:mod:`hexatip_gym.envs.vector_batch`, from ``BATCH_MIN`` robots
on), looping the single env's per-robot kernels.  Robot ``k`` computes exactly what a single env
computes, in the same order, so its episode is bit for bit the single env's.

Seeding: ``reset(seed=s)`` seeds robot ``k`` with ``s + k`` (a list seeds each robot itself); robot k's
episode is then the episode of ``gymnasium.make(...).reset(seed=s + k)``.

Autoreset: Gymnasium's ``AutoresetMode.NEXT_STEP`` (gymnasium/vector/vector_env.py): the step after a
robot's episode ends resets that robot (its action is ignored; reward 0, not terminated/truncated, the
info is the reset's); the final step's info holds the episode's ``scores`` (``info["scores"][key]``
with the mask ``info["scores"]["_" + key]``, Gymnasium's vector info convention).  The lazy
counterfactual rollout of a robot runs on its final step, in the main thread.

``info_level`` defaults to ``"lean"`` here (the per-robot info dicts are batched into arrays every step,
key by key: :class:`~hexatip_gym.envs.vector_batch.InfoBatch`; the full info costs more than the
physics); pass ``info_level="full"`` for every key.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hexatip_gym.commands import ACTION_KEYS, parse_action
from hexatip_gym.envs.vector_batch import BatchTick, InfoBatch, put_info_value
from hexatip_gym.kernel import warm
from hexatip_gym.sim.simulator import SimulationDiverged


# robots from which on a step runs their compiled numerics in one call per kernel (vector_batch.py): the
# batched calls cost about 0.1 ms a step more than they save below it (measured: N = 1 +0.1 ms a step,
# N = 4 even, N = 32 −35 µs a robot); a smaller block (a worker's share of a small vector) runs the single
# env's calls robot by robot.  Both run the same per-robot kernels: the same bits.
BATCH_MIN = 4
# what step() takes (the batched form is action_space.sample()'s)
VECTOR_LAYOUT = ("a dict of arrays recover ({n},), leg ({n},), foothold ({n}, 2), swing_time ({n}, 1), "
                 "or a sequence of {n} single-robot actions")


def _physics(sims: list) -> None:
    for sim in sims:
        sim.physics()


def _is_seed(s) -> bool:
    return isinstance(s, (int, np.integer)) and not isinstance(s, (bool, np.bool_)) and s >= 0


def robot_seeds(seed, n: int) -> list:
    """The robots' reset seeds: ``s + k`` for a vector seeded ``s`` (robot k is then the single env seeded
    s + k), None for all if unseeded, or a list of n seeds as given."""
    # checked here, for all robots, before any resets (True is an int to Python, 1.5 would fail in one robot)
    if seed is None or _is_seed(seed):
        return [None if seed is None else int(seed) + k for k in range(n)]
    try:
        seeds = list(seed)
    except TypeError:
        raise ValueError(f"seed must be a non-negative int, a list of {n} such ints (or None) or None, "
                         f"got {seed!r}") from None
    if len(seeds) != n:
        raise ValueError(f"got {len(seeds)} seeds for {n} envs")
    bad = [s for s in seeds if not (s is None or _is_seed(s))]
    if bad:
        raise ValueError(f"seeds must be non-negative ints or None, got {bad[0]!r}")
    return seeds


class HexapodVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, env_cls: type, num_envs: int, num_threads: int | None = None, **kwargs: Any):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        kwargs.pop("max_episode_steps", None)          # the episode length is the scenario's (truncated)
        kwargs.setdefault("info_level", "lean")
        if kwargs.get("render_mode") is not None:
            raise ValueError("the vector env does not render; make single envs to render")
        self.num_envs = int(num_envs)
        warm.start_helper(batch=self.num_envs >= BATCH_MIN)     # before the robots' envs start one without
        self.envs = [env_cls(**kwargs) for _ in range(self.num_envs)]
        e0 = self.envs[0]
        self.single_observation_space = e0.observation_space
        self.single_action_space = e0.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.obs_names = e0.obs_names
        n = min(self.num_envs, os.cpu_count() or 1) if num_threads is None else int(num_threads)
        if n < 1:
            raise ValueError(f"num_threads must be >= 1, got {num_threads!r}")
        self.num_threads = n
        self._pool = ThreadPoolExecutor(n, thread_name_prefix="hexatip-physics") if n > 1 else None
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._mask_keys: dict = {}          # info key -> "_key" (see InfoBatch)
        self._order = list(range(self.num_envs))
        self._tick = BatchTick(self.num_envs)
        self._obs = np.zeros((self.num_envs, *self.single_observation_space.shape), dtype=np.float32)

    # ------------------------------------------------------------------ gym.vector API
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        seeds = robot_seeds(seed, self.num_envs)
        infos = InfoBatch(self.num_envs, self._mask_keys, self._order)
        for k, (env, s) in enumerate(zip(self.envs, seeds)):
            self._obs[k], info = env.reset(seed=s, options=options)
            infos.add(info, k)
        self._autoreset[:] = False
        return self._obs.copy(), infos.build()

    def step(self, actions):
        # every robot's action is checked before any robot begins its step: a rejected one changes nothing
        cmds = parse_actions(actions, self.num_envs, self._autoreset)
        n = self.num_envs
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos = InfoBatch(n, self._mask_keys, self._order)
        batched = n >= BATCH_MIN
        live, pending = [], []
        for k, env in enumerate(self.envs):
            if self._autoreset[k]:
                self._obs[k], info = env.reset()
                infos.add(info, k)
                continue
            rw, ev = env._begin_step(cmds[k], parsed=True)
            if env.sim_error is None:           # (a divergence in reset is flagged: no physics then)
                try:
                    env.sim.apply(env._control(swing_active=True), env.servo)
                except SimulationDiverged as e:
                    env.sim_error = str(e)
                else:
                    live.append(k)
            pending.append((k, env, rw, ev))
        # after the threaded physics, every robot's check, sensor reading and measurement in one kernel
        # call each for all robots (vector_batch.py)
        tick = self._tick
        self._run_physics([self.envs[k].sim for k in live])
        measured = tick.run(self.envs, live) if batched else self._sense_each(live)
        going = []                              # measured above, episode not over: observed at once below
        for k, env, rw, ev in pending:
            m = measured[k]
            if isinstance(m, ValueError):       # a failed FASM: the single env's step raises it too
                raise m
            obs, rewards[k], terminated[k], truncated[k], info = env._end_step(rw, ev, m)
            if obs is None:
                going.append(k)
            else:
                self._obs[k] = obs
            infos.add(info, k)
        if going:
            tick.observe(self.envs, going, self._obs)
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos.build()

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------ internals
    def _sense_each(self, live: list) -> list:
        """The checks and sensor readings of the robots in ``live`` one by one (HexapodSim.check,
        SensorSuite.read: a block smaller than BATCH_MIN); each robot's _end_step then measures itself
        (None for each)."""
        for k in live:
            env = self.envs[k]
            try:
                env.sim.check()
                env.sensors.read(env.np_random)
            except SimulationDiverged as e:
                env.sim_error = str(e)
        return [None] * self.num_envs

    def _run_physics(self, sims: list) -> None:
        if self._pool is None or len(sims) < 2:
            _physics(sims)
            return
        m = min(self.num_threads, len(sims))
        chunks = [sims[i::m] for i in range(m)]
        futures = [self._pool.submit(_physics, c) for c in chunks[1:]]
        _physics(chunks[0])                         # the main thread takes a share too
        for f in futures:
            f.result()


def noop_mask(actions, n: int) -> np.ndarray | None:
    """For a batched Dict action of the four plain keys: the robots whose action is a valid no-op
    (recover 0, leg in 0..5, finite Box values of the right shape and a real dtype), for which
    ``parse_action`` returns None — found for the whole batch in a few numpy calls instead of a
    parse per robot; the other robots are parsed alone (same commands, same errors in the same
    order).  None for any other form of ``actions`` (every robot is then parsed alone)."""
    if not isinstance(actions, dict) or actions.keys() != ACTION_KEYS:
        return None
    rec, leg, fh, st = actions["recover"], actions["leg"], actions["foothold"], actions["swing_time"]
    if not (type(rec) is np.ndarray and type(leg) is np.ndarray and type(fh) is np.ndarray
            and type(st) is np.ndarray):
        return None
    if rec.shape != (n,) or leg.shape != (n,) or fh.shape != (n, 2) or st.shape != (n, 1):
        return None
    if rec.dtype.kind not in "iu" or leg.dtype.kind not in "iu" or fh.dtype.kind not in "iuf" \
            or st.dtype.kind not in "iuf":
        return None
    ok = (rec == 0) & (leg >= 0) & (leg < 6)
    if fh.dtype.kind == "f":
        ok &= np.isfinite(fh).all(axis=1)
    if st.dtype.kind == "f":
        ok &= np.isfinite(st).all(axis=1)
    return ok


def split_actions(actions, n: int) -> list:
    """Per-robot actions from a batched Dict action (dict of arrays), or a sequence of single actions;
    a wrongly shaped batch raises ``ValueError`` naming the expected layout."""
    if isinstance(actions, dict):
        # each key batched on a leading axis of num_envs; a single robot's action (NOOP) has none
        for key, v in actions.items():
            shape = np.shape(v)
            if shape[:1] != (n,):
                raise ValueError(f"vector action: {key!r} has shape {shape}, expected a leading axis of num_envs={n} "
                                 f"({VECTOR_LAYOUT.format(n=n)})")
        keys = list(actions)
        return [{key: actions[key][k] for key in keys} for k in range(n)]
    if isinstance(actions, (str, bytes)) or not hasattr(actions, "__len__"):
        raise ValueError(f"vector action: got {type(actions).__name__}, expected {VECTOR_LAYOUT.format(n=n)}")
    actions = list(actions)
    if len(actions) != n:
        raise ValueError(f"got {len(actions)} actions for {n} envs ({VECTOR_LAYOUT.format(n=n)})")
    return actions


def parse_actions(actions, n: int, skip: np.ndarray | None = None) -> list:
    """Every robot's command (:func:`parse_action`'s result, None for a no-op and for the robots in
    ``skip``, whose action is ignored: they autoreset on this step), all parsed before any robot steps,
    so that a rejected action raises with nothing changed in any robot (the sharded env checks the batch
    this way in its main process before any worker steps).  The first rejected robot's error is raised."""
    noop = noop_mask(actions, n)
    if noop is None:
        per = split_actions(actions, n)
        return [None if skip is not None and skip[k] else parse_action(a) for k, a in enumerate(per)]
    keys = list(actions)
    return [None if noop[k] or (skip is not None and skip[k]) else parse_action({key: actions[key][k] for key in keys})
            for k in range(n)]


def env_class(kind: str) -> type:
    if kind == "tip":
        from hexatip_gym.envs.tip_env import HexapodTipEnv
        return HexapodTipEnv
    if kind == "walk":
        from hexatip_gym.envs.walk_env import HexapodWalkEnv
        return HexapodWalkEnv
    raise ValueError(f"kind must be 'tip' or 'walk', got {kind!r}")


__all__ = ["HexapodVectorEnv", "env_class", "noop_mask", "parse_actions", "put_info_value", "robot_seeds", "split_actions"]
