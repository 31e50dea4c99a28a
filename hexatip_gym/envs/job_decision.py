"""``HexapodJobDecisionEnv`` (``hexatip_gym/HexapodJobDecision-v0``): a learned *when to act* agent for the
job score (issue #22) — one step = one decision at the next *decision tick* of an episode drawn from the
hard-job distribution.

**Decision ticks** (:meth:`JobFeaturizer.observe`): the episode's first tick and 0.1 s into each six-leg
window of the robot's own gait schedule (``driver.gait``, the plan the robot itself walks; every leg then
stands, so a stop leaves none hanging) — oracle-any's decision times (baselines/oracle_any.py,
``_decision_ticks``).  The schedule is read at each tick, so after a resume the ticks follow the restarted
gait; while the gait is stopped they keep the frozen schedule's rhythm (every 3 s), where a resume is
decided.  The clock is the robot's own: control ticks counted from the reset observation
(:func:`~hexatip_gym.control.gait.reset_observation_time`), as paper-guard's rule counts them.

**Action** ``Discrete(4)`` (:data:`ACTIONS`): 0 carry on (no command), 1 stop the gait (``gait = 1``),
2 stop + crouch (the stop with the posture action's lowering ``LOWER_MAX`` over 1 s: oracle-any's
crouch), 3 resume (``gait = 2``).  :meth:`action_masks`: carry on always; the stops only while the gait
runs and a command is left (``max_recoveries``: a stop is a command) and no posture ramp is moving; resume
only while the gait is stopped, no recovery leg is in the air (the ``swinging`` flags) and the posture is
still.  A masked action (``action_space.sample()``) is played as carry on, flagged ``info["masked"]``.
Between decisions the inner env steps the no-op.

**Observation** (float32, :data:`FEATURES`; the robot's own sensing and its own controller state only:
no ground truth, no rollout): the estimated FASM (``fasm_est_deg``) now, its minimum over the last 3 s and
its drop over the last 3 s (/45°); the IMU's roll, pitch and tilt from vertical (rad /(π/4)) and the tilt's
maximum over 3 s; the gyro (rad/s /0.2) and the largest gyro norm over 3 s; the stance flags; the gait
running / stopped flags; t/t_end (the job's scheduled end); the job progress estimate (the time the gait
has run over the time it was scheduled to run: the robot knows when it stepped, not the score's steps or
distance); the time stopped (/6 s, the gait cycle, clipped at 2); the commands left (/max_recoveries);
a walking flag (1 on HexapodWalk-v0's course, 0 on the deck).  One function makes them for both this env
and ``job-ppo:PATH`` (baselines/job_ppo.py) on the per-tick env: :class:`JobFeaturizer`.

**Reward**: the episode's final ``scores["score"]`` (job progress if standing where it stood, else 0) on
the last step, 0 on every other (with γ = 1 the return is the benchmark's score).

**Scenarios**: ``reset(seed=s)`` seeds the env's generator; every episode picks the walking family with
probability ∝ its episodes in the suite (hard-job: 8 of 56; HexapodWalk-v0) else a plate family (∝ theirs;
HexapodTip-v0), drawn by :func:`~hexatip_gym.scenarios.sample_suite_episode` from that generator, and its
inner seed from the same generator.  Training seeds only: a reset seed, an episode's inner seed or a draw's
scenario seed equal to one the evaluator uses on the suite's own draw, ``--seed 2`` or the development
``--seed 101`` (:data:`HELD_OUT_SEEDS`; ``suite_seed`` of those draws and their scenarios' ``seed``) is
refused: a reset seed raises ``ValueError``, an episode is redrawn.  ``options={"scenario": sc}`` plays one
given scenario (tests); any other option raises.  The suite's ``env_kwargs`` go to the inner env.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexatip_gym.commands import GAIT_RESUME, GAIT_STOP, LOWER_MAX, NOOP
from hexatip_gym.control.gait import reset_observation_time
from hexatip_gym.scenarios import (Scenario, WalkScenario, family_of, load_suite_file, sample_suite_episode, suite_label,
                                   suite_scenarios, suite_seed)

INTO_WINDOW_S = 0.1        # s into a six-leg window (oracle-any's: the landing legs have loaded by then)
HISTORY_S = 3.0            # s of history behind the "over the last 3 s" features (one half gait cycle)
CARRY_ON, STOP, STOP_CROUCH, RESUME = range(4)
HELD_OUT_DRAWS = (None, 2, 101)    # the suite's own draw and --seed 2 (test), --seed 101 (development)

FEATURES = ("fasm_now", "fasm_min_3s", "fasm_drop_3s", "roll", "pitch", "tilt", "tilt_max_3s",
            "gyro_x", "gyro_y", "gyro_z", "gyro_max_3s", *(f"stance{n}" for n in range(1, 7)),
            "gait_running", "gait_stopped", "t_frac", "progress_est", "stopped_for", "commands_left", "walk")
_CROUCH = {"posture": 1, "shift": np.zeros(2, np.float32), "lower": np.array([LOWER_MAX], np.float32),
           "posture_time": np.array([1.0], np.float32)}
ACTIONS = (NOOP, {**NOOP, "gait": GAIT_STOP}, {**NOOP, "gait": GAIT_STOP, **_CROUCH}, {**NOOP, "gait": GAIT_RESUME})
_CLIP = 5.0                # features are clipped to ±5 (a NaN estimate, e.g. no support polygon, reads 0)


def job_action(a) -> dict:
    """The HexapodTip-v0 / HexapodWalk-v0 action of decision ``a`` (0..3)."""
    return ACTIONS[int(a)]


class JobFeaturizer:
    """The decision ticks, features and masks of the job agent, fed every tick's observation.

    ``observe(obs)`` (every tick, the reset observation first) records the history and says whether this
    tick is a decision tick; ``features()`` and ``action_masks()`` then describe it.  Reads the observation
    and, of the unwrapped env, only the robot's own plan and controller state: ``driver.gait`` (its gait
    schedule), ``driver.gait_running``, ``book.n_commands`` / ``max_recoveries`` (its commands so far) and
    ``book.posture.moving`` (its posture ramp), ``t_end`` (the job's scheduled end)."""

    def __init__(self, env):
        u = self.env = env.unwrapped
        names = list(u.obs_names)
        ix = {n: i for i, n in enumerate(names)}
        self.i_fasm = ix["fasm_est_deg"]
        self.i_quat = [ix[n] for n in ("imu_qw", "imu_qx", "imu_qy", "imu_qz")]
        self.i_gyro = [ix[n] for n in ("gyro_x", "gyro_y", "gyro_z")]
        self.i_stance = [ix[f"stance{n}"] for n in range(1, 7)]
        self.i_swinging = [ix[f"swinging{n}"] for n in range(1, 7)]
        self.dt = float(u.dt)
        self.t0 = reset_observation_time(u.control.settle_s, u.dt)
        self.walk = u.driver.env_name == "HexapodWalk-v0"
        self.reset()

    def reset(self) -> None:
        n = int(round(HISTORY_S / self.dt)) + 1
        self.k = 0
        self.fasm, self.tilt, self.gyro = deque(maxlen=n), deque(maxlen=n), deque(maxlen=n)
        self.run_ticks = 0
        self.stop_k: int | None = None
        self.last = None
        g = self.env.driver.gait
        self.t_gait0 = float(g.stand_s) if g is not None else self.t0

    @property
    def t(self) -> float:
        """The robot's clock at the last observed tick."""
        return self.t0 + (self.k - 1) * self.dt

    def is_decision_time(self, t: float, first: bool = False) -> bool:
        """A decision tick at time ``t`` under the robot's current gait schedule (``first``: the reset tick)."""
        u = self.env
        if t >= u.t_end - 1e-9:
            return False
        if first:
            return True
        g = u.driver.gait
        if g is None or g.six_leg_s <= 0:
            return False
        half = 0.5 * g.cycle_s
        m = round((t - g.stand_s - INTO_WINDOW_S) / half)
        return m >= 0 and g.stand_s + m * half < u.t_end and abs(t - (g.stand_s + INTO_WINDOW_S + m * half)) < 0.5 * self.dt

    def observe(self, obs) -> bool:
        """Record this tick's observation; True on a decision tick."""
        o = np.asarray(obs, dtype=float)
        self.last = o
        f = float(o[self.i_fasm])
        self.fasm.append(f if math.isfinite(f) else 0.0)
        qw, qx, qy, qz = (float(o[i]) for i in self.i_quat)
        # the body z axis's angle from vertical: R[2,2] = 1 − 2(qx² + qy²)
        self.tilt.append(math.acos(min(max(1.0 - 2.0 * (qx * qx + qy * qy), -1.0), 1.0)))
        self.gyro.append(math.sqrt(sum(float(o[i]) ** 2 for i in self.i_gyro)))
        running = self.env.driver.gait_running
        if running:
            self.run_ticks += 1
            self.stop_k = None
        elif self.stop_k is None:
            self.stop_k = self.k
        self.k += 1
        return self.is_decision_time(self.t, first=self.k == 1)

    def features(self) -> np.ndarray:
        u, o = self.env, self.last
        qw, qx, qy, qz = (float(o[i]) for i in self.i_quat)
        roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        pitch = math.asin(min(max(2.0 * (qw * qy - qz * qx), -1.0), 1.0))
        g = u.driver.gait
        running = bool(u.driver.gait_running)
        stopped = g is not None and not running
        span = max(u.t_end - self.t_gait0, self.dt)
        cycle = g.cycle_s if g is not None else 6.0
        q = math.pi / 4
        v = [self.fasm[-1] / 45.0, min(self.fasm) / 45.0, (self.fasm[0] - self.fasm[-1]) / 45.0,
             roll / q, pitch / q, self.tilt[-1] / q, max(self.tilt) / q,
             *(float(o[i]) / 0.2 for i in self.i_gyro), max(self.gyro) / 0.2,
             *(float(o[i] > 0.5) for i in self.i_stance),
             float(running), float(stopped), self.t / u.t_end, self.run_ticks * self.dt / span,
             min((self.k - 1 - self.stop_k) * self.dt / cycle, 2.0) if self.stop_k is not None else 0.0,
             (u.max_recoveries - u.book.n_commands) / u.max_recoveries, float(self.walk)]
        return np.clip(np.nan_to_num(np.array(v, dtype=np.float32), nan=0.0), -_CLIP, _CLIP)

    def action_masks(self) -> np.ndarray:
        u, o = self.env, self.last
        g, running, moving = u.driver.gait, bool(u.driver.gait_running), bool(u.book.posture.moving)
        can_stop = running and u.book.n_commands < u.max_recoveries and not moving
        in_air = any(o[i] > 0.5 for i in self.i_swinging)
        can_resume = g is not None and not running and not in_air and not moving
        return np.array([True, can_stop, can_stop, can_resume])


def held_out_seeds(suite: str) -> tuple[set[int], set[int]]:
    """(env seeds, scenario seeds) of the evaluator's draws of ``suite`` (:data:`HELD_OUT_DRAWS`)."""
    env_seeds, sc_seeds = set(), set()
    for s in HELD_OUT_DRAWS:
        scs = suite_scenarios(suite, seed=s)
        label = suite_label(suite) if s is None else f"{suite_label(suite)}@{int(s)}"
        env_seeds |= {suite_seed(label, i) for i in range(len(scs))}
        sc_seeds |= {int(sc.seed) for sc in scs if getattr(sc, "seed", None) is not None}
    return env_seeds, sc_seeds


def _family(name: str, suite: str) -> str:
    """The family of a drawn scenario: sample_suite_episode names it ``<suite>-<family>``."""
    head = f"{suite_label(suite)}-"
    return name[len(head):] if name.startswith(head) else family_of(name)


class HexapodJobDecisionEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, suite: str = "hard-job", max_redraws: int = 20, **inner_kwargs: Any):
        spec = load_suite_file(suite)
        if "families" not in spec:
            raise ValueError(f"suite must name a randomized suite with families (hard-job), got {suite!r}")
        self.suite, self.max_redraws = suite, int(max_redraws)
        fams = spec["families"]
        n_walk = sum(int(f["episodes"]) for f in fams if f.get("env") == "walk")
        self.p_walk = n_walk / sum(int(f["episodes"]) for f in fams)
        self.inner_kwargs = {**spec.get("env_kwargs", {}), "counterfactual": False, "info_level": "lean", **inner_kwargs}
        self.held_env_seeds, self.held_sc_seeds = held_out_seeds(suite)
        self._inners: dict = {}
        self.inner, self.feat = self._use(Scenario)
        self.obs_names = list(FEATURES)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(FEATURES),), dtype=np.float32)
        self._ready = False
        self._ep: dict = {}
        self._f = np.zeros(len(FEATURES), np.float32)

    def _use(self, kind: type):
        """The inner env of a scenario kind (HexapodTip-v0 / HexapodWalk-v0) and its featurizer, made once."""
        if kind not in self._inners:
            from hexatip_gym.envs.tip_env import HexapodTipEnv
            from hexatip_gym.envs.walk_env import HexapodWalkEnv
            cls = HexapodTipEnv if kind is Scenario else HexapodWalkEnv
            env = cls(**self.inner_kwargs)       # its default scenario: every reset passes the drawn one
            self._inners[kind] = (env, JobFeaturizer(env))
        self.inner, self.feat = self._inners[kind]
        return self.inner, self.feat

    def _draw(self):
        """(scenario, inner seed) from the env's generator, redrawn while it meets a held-out draw."""
        rng = self.np_random
        for _ in range(self.max_redraws):
            kind = WalkScenario if rng.random() < self.p_walk else Scenario
            sc = sample_suite_episode(self.suite, rng, kind)
            seed = int(rng.integers(2**31 - 1))
            if seed not in self.held_env_seeds and int(sc.seed) not in self.held_sc_seeds:
                return sc, seed
        raise RuntimeError(f"{self.max_redraws} draws in a row met the held-out draws")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        options = dict(options or {})
        unknown = set(options) - {"scenario"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: ['scenario']")
        if seed is not None and int(seed) in self.held_env_seeds:
            raise ValueError(f"reset seed {seed} is a held-out episode's seed (test or development draw): "
                             f"train on seeds of their own (train_seed_base + 1000·seed + rank)")
        super().reset(seed=seed)
        if "scenario" in options:
            sc = options["scenario"]
            if not isinstance(sc, (Scenario, WalkScenario)):
                raise ValueError(f"options['scenario'] must be a Scenario or WalkScenario, got {type(sc).__name__}")
            if sc.seed is not None and int(sc.seed) in self.held_sc_seeds:
                raise ValueError(f"scenario {sc.name} is a held-out draw")
            ep_seed = int(self.np_random.integers(2**31 - 1))
        else:
            sc, ep_seed = self._draw()
        inner, feat = self._use(type(sc))
        obs, _ = inner.reset(seed=ep_seed, options={"scenario": sc})
        feat.reset()
        if not feat.observe(obs):            # the first tick is always a decision tick
            raise RuntimeError("the reset tick is not a decision tick")
        self._ready = True
        self._ep = {"scenario_name": sc.name, "family": _family(sc.name, self.suite), "seed": ep_seed,
                    "env": inner.driver.env_name, "scenario": sc}
        self._f = feat.features()
        return self._f.copy(), {**self._info_base(), "action_mask": feat.action_masks()}

    def _info_base(self) -> dict:
        return {k: v for k, v in self._ep.items() if k != "scenario"}

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step() (the episode has ended)")
        a = int(np.asarray(action).reshape(()))
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"action must be in 0..{len(ACTIONS) - 1}, got {action!r}")
        feat, inner = self.feat, self.inner
        masked = not bool(feat.action_masks()[a])
        cmd = NOOP if masked else job_action(a)
        accepted = None
        while True:
            obs, _, term, trunc, info = inner.step(cmd)
            if cmd is not NOOP:
                accepted = info.get("command") or info.get("resume")
            cmd = NOOP
            if term or trunc:
                break
            if feat.observe(obs):
                self._f = feat.features()
                out = {**self._info_base(), "action_mask": feat.action_masks(), "masked": masked,
                       "accepted": accepted, "time": inner.sim.time}
                return self._f.copy(), 0.0, False, False, out
        self._ready = False
        s = info["scores"]
        score = float(s["score"])
        out = {**self._info_base(), "masked": masked, "accepted": accepted, "time": inner.sim.time,
               "score": score, "success": bool(s["success"]), "job_progress": float(s["job_progress"]),
               "n_commands": int(s["n_commands"]), "n_resumes": int(s.get("n_resumes", 0)), "scores": s}
        return self._f.copy(), score, True, False, out

    def action_masks(self) -> np.ndarray:
        if not self._ready:
            raise RuntimeError("action_masks() needs a pending decision: call reset() first")
        return self.feat.action_masks()

    def render(self):
        return self.inner.render()

    def close(self):
        for env, _ in self._inners.values():
            env.close()
