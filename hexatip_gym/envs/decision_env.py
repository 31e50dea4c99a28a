"""``HexapodTipDecisionEnv``: one step = one recovery *decision* (leg + foothold) of HexapodTip-v0.

The paper's judgment decides WHEN (§3: the estimated FASM margin, the observation's ``fasm_est_deg``,
falls below ξ_f = 20°); the agent decides only WHICH swing leg and WHERE it lands; the swing time is
the paper's eq. (15) (:func:`hexatip_gym.method.paper_method.decide`, ERRATA E4, ``configs/method/paper.yaml``).
So a learned policy and the scripted ones (:meth:`paper_action`, :meth:`oracle_action`) act in the same
space on identically seeded episodes.

Episode = one decision:

* ``reset()`` resets the inner :class:`~hexatip_gym.envs.tip_env.HexapodTipEnv` and runs it with no-op
  actions, feeding every observation to a :class:`~hexatip_gym.method.paper_method.PaperMethod` (which keeps the margin
  history for eq. 15) until the paper's trigger fires.  An episode gives no decision — the robot has
  no swing leg (stance ``"all"``: skipped right after the inner reset, without simulating), the episode
  ends without a trigger, or no candidate leg has reachable ground — and is then *discarded*: a new
  scenario is drawn (distribution mode) or the next suite scenario is taken (suite mode), up to
  ``max_tries`` times, after which ``RuntimeError`` is raised.  ``info["tries"]`` counts the draws.
* ``step(action)`` commands that leg/foothold with the eq. (15) swing time, then runs the inner env
  with no-ops until ``horizon``:

  - ``"episode"`` (default): to the end of the scenario (fall, or its last tick); success is the
    benchmark's own ``scores["success"]`` (standing at the end: not fallen, not slid, statically stable) — costs the whole remaining episode;
  - ``"window"``: until ``post_window_s`` (the inner env's, default 2 s) after touchdown, or a fall, or
    the inner env's missed-touchdown event; "fallen" is then the fall check at that moment (cheaper,
    but a fall after the window is not seen).

  It returns ``terminated=True``; the next call must be ``reset()``.

Action: ``MultiDiscrete([3, n_u, n_v])`` = (k, i, j): the k-th of the current swing legs sorted
ascending (tripods: always 3 candidates), foothold ``u = -1 + 2 i/(n_u-1)``, ``v = -1 + 2 j/(n_v-1)`` of
the leg's reachable region on the fitted ground (HexapodTip-v0's (u, v): u −1 rear … +1 front, v −1
the −y side … +1 the +y side).  :meth:`action_masks` (sb3-contrib ``MaskablePPO``) marks the valid
candidates: k < number of swing legs and the leg has reachable ground.  An out-of-space or malformed
action raises ``ValueError``; a masked leg candidate (any ``action_space.sample()`` may be one) is replaced
by the first valid candidate, the foothold kept — the fallback ``ppo:PATH`` applies to a plain PPO's
choice — and flagged in ``info["action_masked"] = {"requested": [k, i, j], "applied": [k', i, j]}``, as
HexapodTip-v0 flags a clipped Box in ``info["action_clipped"]``.

Reward (each term ``info["reward_<name>"]``, summing to the reward; weights are kwargs):

* ``margin = w_margin · clip(S_post_min / 45°, −1, 1)``, S_post_min the true FASM minimum over the
  post-touchdown window (scores' ``post_recovery_margin_min``); −w_margin when there is none (no touchdown);
* ``fall = −w_fall`` if the robot fell (or the simulation failed);
* ``force = −w_force · peak foot force after the decision / (m g)`` (nominal m, no payload);
* ``time = −w_time · adjust time (s)`` (constant per decision: the agent does not choose it).

Observation (flat float32, names in :attr:`obs_names`), only what the robot senses at the decision:

* the inner observation's sensor part: ``imu_q*``, ``gyro_*`` (rad/s), ``acc_*_g`` (m/s² / 9.81),
  joint ``q_*`` and ``qd_*``, ``force_*`` (body frame, units of m g), ``contact*``, ``stance*``, and
  ``fasm_est_d45`` (estimated margin / 45°);
* ``foot_{x,y,z}{n}``: foot positions in the body frame from the encoders (eq. 1, nominal geometry);
* ``edge_{i}{j}_d45`` / ``is_edge_{i}{j}`` for the 15 leg pairs i<j: the estimated FASM angle of each
  support-polygon edge (recomputed with :mod:`hexatip_gym.method.fasm` from the contact feet, their forces and
  the kinematic CoG estimate) / 45°, 0 with flag 0 when the pair is not an edge;
* ``tip_{i}{j}``: one-hot of the minimum edge (estimated tipping axis) over the 15 pairs;
* ``eff_support{n}``: the two effective support legs (§2.2, largest z forces of the stance legs);
* ``ground_n{x,y,z}``, ``ground_z``: the fitted ground plane through the stance feet (§4.2);
* ``margin_rate_fd_d45`` (finite difference over the last ``rate_ticks`` ticks), ``margin_rate_fit_d45``
  and ``margin_acc_fit_d45`` (eq. 15's quadratic fit over the paper's 0.4 s window), per second / 45°;
* ``adjust_time_s``: the eq. (15) swing time that will be used;
* ``leg_valid{k}``: the action mask of the three candidates.

Trigger-state cache (training speed: the run-up to the trigger is ~half of a decision's CPU):
``pool_size=N`` (distribution mode) draws every episode from a fixed pool of N scenario seeds derived from
the first ``reset(seed=...)`` (a new seed starts a new pool), and ``cache=True`` (either mode; implied by
``pool_size``) keeps the state at the trigger of each pool entry / suite index after its first run-up:
later visits re-create the scenario (inner ``reset`` with its seed) and restore the saved physics,
controller, scorer and noise-generator state, so a revisit gives the same decision bit for bit as the
first run (tested) at the cost of only the rollout.  Entries that reach no decision are remembered and
not drawn again.

Scenarios: ``suite="random"`` (default) samples every episode from that suite's distribution
(``configs/scenarios/random.yaml``) with the inner env's generator, seeded by ``reset(seed=...)``.
``scenarios=`` (a suite name such as ``"random"``/``"paper6"`` or a list of :class:`Scenario`) instead
walks that fixed list in order, each seeded exactly as ``evaluate.py`` seeds it (held-out evaluation);
``reset(seed=s)`` then starts at position ``s`` mod the list length, ``options={"index": i}`` picks one.
``indices=`` restricts the list (e.g. to :meth:`scan`'s decision episodes).  The inner env's
counterfactual rollout is off by default (``counterfactual=False``): it only feeds lead-time /
false-alarm scores and would double the cost, but it also draws from the noise generator, so with it
off the post-trigger sensor noise differs from ``evaluate.py``'s episodes of the same seed.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexatip_gym._np import MAX
from hexatip_gym.scenarios import Scenario, load_suite_file, suite_label, suite_scenarios, suite_seed  # noqa: F401
from hexatip_gym.envs.decision_features import (N_CAND, PAIRS, Decision, DecisionFeaturizer,  # noqa: F401
                                                check_weights, integer_triple)
from hexatip_gym.envs.tip_env import HexapodTipEnv
from hexatip_gym.commands import NOOP

HORIZONS = ("episode", "window")


def standing_only(scs: list) -> list:
    """The plate (standing) episodes of a suite, for the envs built on HexapodTip-v0: a suite's walking
    families (e.g. hard's ``cliff``) come after its plate ones, so their indices and seeds are unchanged."""
    n = sum(isinstance(sc, Scenario) for sc in scs)
    if not all(isinstance(sc, Scenario) for sc in scs[:n]):
        raise ValueError("a suite's walking families must come after its plate families")
    return scs[:n]


def fixed_scenarios(scenarios: str | list, standing: bool = True) -> tuple[str, list]:
    """(label, scenarios) of a fixed list: a suite name (seeded as evaluate.py seeds it) or Scenario/dicts;
    ``standing``: the suite's plate episodes only (its walking families come after them)."""
    if isinstance(scenarios, str):
        scs = suite_scenarios(scenarios)
        label, scs = suite_label(scenarios), standing_only(scs) if standing else scs
        if not scs:
            raise ValueError(f"suite {scenarios!r} has no plate episodes (walking ones need walking=True, "
                             f"HexapodTipMultiDecision-v0)")
    else:
        label, scs = "custom", [s if isinstance(s, Scenario) else Scenario(**s) for s in scenarios]
    if not scs:
        raise ValueError("scenarios is empty")
    return label, scs


def _peak(f: np.ndarray) -> float:
    """``float(np.linalg.norm(f, axis=1).max())``: numpy's own formula for it, without its wrapper."""
    return float(MAX(np.sqrt(np.add.reduce(f * f, axis=1))))


DECISION_RESET_OPTIONS = ("index",)


def check_reset_options(env, options) -> dict:
    """The decision envs' reset options (only ``index``, with a fixed scenario list) as a dict; anything
    else raises ``ValueError`` — an option that is silently ignored would run another episode than asked."""
    name = type(env).__name__
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"{name}.reset(options=...) must be a dict (keys {list(DECISION_RESET_OPTIONS)}) or None, got {options!r}")
    unknown = sorted(set(options) - set(DECISION_RESET_OPTIONS))
    if unknown:
        raise ValueError(f"{name}: unknown reset option(s) {unknown}; valid: {list(DECISION_RESET_OPTIONS)} "
                         "(a scenario is chosen with the constructor's scenarios=/suite=)")
    if "index" in options and getattr(env, "fixed", None) is None:
        raise ValueError(f"{name}: reset(options={{'index': ...}}) needs a fixed scenario list (scenarios=...)")
    return options


def pool_seed(base: int, entry: int) -> int:
    """Inner-env seed of pool entry ``entry`` of the pool started by ``reset(seed=base)``."""
    return int(np.random.SeedSequence([int(base), int(entry)]).generate_state(1)[0])


class HexapodTipDecisionEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, suite: str = "random", scenarios: str | list | None = None, indices: list[int] | None = None,
                 n_u: int = 5, n_v: int = 5, horizon: str = "episode", max_tries: int = 20, rate_ticks: int = 5,
                 w_margin: float = 1.0, w_fall: float = 1.0, w_force: float = 0.0, w_time: float = 0.0,
                 pool_size: int | None = None, cache: bool = False,
                 counterfactual: bool = False, paper_kwargs: dict | None = None, **inner_kwargs: Any):
        if n_u < 2 or n_v < 2:
            raise ValueError(f"n_u and n_v must be >= 2 (grid on [-1, 1]), got {n_u}, {n_v}")
        if horizon not in HORIZONS:
            raise ValueError(f"horizon must be one of {HORIZONS}, got {horizon!r}")
        if max_tries < 1 or rate_ticks < 1:
            raise ValueError("max_tries and rate_ticks must be >= 1")
        if pool_size is not None and (int(pool_size) != pool_size or pool_size < 1):
            raise ValueError(f"pool_size must be a positive integer or None, got {pool_size!r}")
        inner_kwargs.setdefault("info_level", "lean")   # the rollouts read only lean keys (issue #14)
        self.n_u, self.n_v, self.horizon, self.max_tries = n_u, n_v, horizon, max_tries
        self.w = {"margin": w_margin, "fall": w_fall, "force": w_force, "time": w_time}
        check_weights(self.w)
        self.u_grid, self.v_grid = np.linspace(-1.0, 1.0, n_u), np.linspace(-1.0, 1.0, n_v)
        if scenarios is not None:            # fixed list (held-out evaluation)
            if pool_size is not None:
                raise ValueError("pool_size is for distribution mode (suite=...); with scenarios= use cache=True")
            self.label, scs = fixed_scenarios(scenarios)
            self.fixed: list[Scenario] | None = scs
            self.indices = list(range(len(scs))) if indices is None else [int(i) for i in indices]
            if not self.indices or not all(0 <= i < len(scs) for i in self.indices):
                raise ValueError(f"indices must be a non-empty subset of 0..{len(scs) - 1}, got {indices}")
            self._cursor = 0
            self.inner = HexapodTipEnv(scenario=scs[self.indices[0]], counterfactual=counterfactual, **inner_kwargs)
        else:
            if "distribution" not in load_suite_file(suite):
                raise ValueError(f"suite must name a randomized suite (random, random-small, ...), got {suite!r}; "
                                 "for a fixed list pass scenarios=")
            self.fixed, self.label = None, suite
            self.inner = HexapodTipEnv(scenario=suite, counterfactual=counterfactual, **inner_kwargs)
        self.pool_size = None if pool_size is None else int(pool_size)
        self.cache = bool(cache or pool_size is not None)
        self._store: dict = {}               # key -> cached trigger entry, or the reason it gives no decision
        self._pool_base: int | None = None
        self.featurizer = DecisionFeaturizer(self.inner, rate_ticks, **(paper_kwargs or {}))
        self.reader = self.featurizer.reader
        self.dt = self.inner.dt
        self.render_mode = self.inner.render_mode      # frames are the inner env's (rgb_array)

        self.action_space = spaces.MultiDiscrete([N_CAND, n_u, n_v])
        self.obs_names = self.featurizer.obs_names
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.obs_names),), dtype=np.float32)
        self._ready = False
        self._dec: Decision | None = None

    # ============================================================================== gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        options = check_reset_options(self, options)
        super().reset(seed=seed)
        self._ready = False
        if self.fixed is not None:
            if "index" in options:
                self._cursor = self.indices.index(int(options["index"]))
            elif seed is not None:
                self._cursor = int(seed) % len(self.indices)
        elif self.pool_size is not None and (seed is not None or self._pool_base is None):
            base = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
            if base != self._pool_base:
                self._pool_base, self._store = base, {}
        skipped = []
        for tries in range(1, self.max_tries + 1):
            idx = None
            if self.fixed is not None:
                idx = self.indices[self._cursor]
                self._cursor = (self._cursor + 1) % len(self.indices)
                key, ep_seed, opts = idx, suite_seed(self.label, idx), {"scenario": self.fixed[idx]}
            elif self.pool_size is not None:
                alive = [p for p in range(self.pool_size) if not isinstance(self._store.get(p), str)]
                if not alive:
                    break
                key = alive[int(self.np_random.integers(len(alive)))]
                ep_seed, opts = pool_seed(self._pool_base, key), None
            else:
                key, opts = None, None
                ep_seed = seed if tries == 1 else None      # later draws continue the seeded stream
            cached = self._store.get(key) if self.cache and key is not None else None
            if isinstance(cached, str):                      # known to give no decision
                skipped.append((idx if idx is not None else key, cached))
                continue
            if cached is not None:           # the trigger state, without re-running the reset's settle
                self._restore(cached, ep_seed, opts)
                info, why = {"scenario_name": self.inner.active.name}, None
            else:
                obs, info = self.inner.reset(seed=ep_seed, options=opts)
                why = self._run_to_trigger(obs)
                if self.cache and key is not None:
                    self._store[key] = why if why is not None else self._entry()
            if why is None:
                self._ready = True
                out = {"tries": tries, "skipped": skipped, "scenario": self.inner.active, "scenario_name": info["scenario_name"],
                       "suite_index": idx, "pool_entry": key if self.pool_size is not None else None, "seed": ep_seed,
                       "cached": cached is not None, "time": self.inner.sim.time,
                       "candidates": list(self.candidates), "action_mask": self.action_masks(),
                       "paper_decision": self._dec.paper_decision.as_dict() if self._dec.paper_decision else {}, "adjust_time": self.adjust_time}
                return self._obs.copy(), out
            skipped.append((idx if idx is not None else (key if key is not None else self.inner.active.name), why))
        raise RuntimeError(f"HexapodTipDecisionEnv: no decision in {self.max_tries} tries ({skipped[-10:]}); the scenario "
                           "distribution rarely triggers the FASM judgment — raise max_tries / pool_size or change the suite")

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step() (one decision per episode)")
        k, i, j = self._parse(action)
        masked = not self._mask[k]
        if masked:
            k_req, k = k, int(np.flatnonzero(self._mask)[0])      # a decision always has a valid candidate
        self._ready = False
        terms, info = self._rollout(k, i, j)
        if masked:
            info["action_masked"] = {"requested": [k_req, i, j], "applied": [k, i, j]}
        info.update({f"reward_{n}": v for n, v in terms.items()})
        return self._obs.copy(), float(sum(terms.values())), True, False, info

    def _need_decision(self, what: str) -> None:
        if getattr(self, "_dec", None) is None:
            raise RuntimeError(f"{what} needs a pending decision: call reset() first")

    def action_masks(self) -> np.ndarray:
        """Flattened per MultiDiscrete dimension: [3 leg candidates, n_u, n_v] (sb3-contrib layout)."""
        self._need_decision("action_masks()")
        return np.concatenate([self._mask, np.ones(self.n_u + self.n_v, dtype=bool)])

    # ============================================================================== scripted policies
    def paper_action(self) -> np.ndarray:
        """The action closest to the paper baseline's decision at this trigger (its leg; the grid point
        nearest its (u, v)); when the paper finds no reachable leg: the first valid candidate, centre."""
        self._need_decision("paper_action()")
        d = self._dec.paper_decision
        if d is not None and d.leg in self.candidates and self._mask[self.candidates.index(d.leg)]:
            k = self.candidates.index(d.leg)
            u, v = (float(np.clip(x, -1.0, 1.0)) for x in d.uv)
            return np.array([k, int(np.abs(self.u_grid - u).argmin()), int(np.abs(self.v_grid - v).argmin())])
        return np.array([int(np.flatnonzero(self._mask)[0]), self.n_u // 2, self.n_v // 2])

    def oracle_action(self) -> tuple[np.ndarray, dict]:
        """The valid action with the best reward, found by exact rollouts from the saved state (privileged;
        costs 3·n_u·n_v rollouts of ``horizon``).  Returns (action, {action tuple: reward})."""
        if not self._ready:
            raise RuntimeError("oracle_action() needs a pending decision: call reset() first")
        inner = self.inner
        st, rng = inner.save_state(), inner.np_random.bit_generator.state
        scores = {}
        for k in np.flatnonzero(self._mask):
            for i in range(self.n_u):
                for j in range(self.n_v):
                    terms, _ = self._rollout(int(k), i, j)
                    scores[(int(k), i, j)] = float(sum(terms.values()))
                    inner.load_state(st)
                    inner.np_random.bit_generator.state = rng
        best = max(scores, key=scores.get)
        return np.array(best), scores

    def scan(self) -> list[int]:
        """Suite mode: the suite indices whose episode reaches a decision (each run to its trigger)."""
        if self.fixed is None:
            raise RuntimeError("scan() needs a fixed scenario list (scenarios=...)")
        keep = []
        for idx in self.indices:
            if len(self.fixed[idx].stance_legs) == 6:
                continue
            obs, _ = self.inner.reset(seed=suite_seed(self.label, idx), options={"scenario": self.fixed[idx]})
            why = self._run_to_trigger(obs)
            if self.cache:                   # the scan's run-ups are the cache's first visits
                self._store[idx] = why if why is not None else self._entry()
            if why is None:
                keep.append(idx)
        self._ready = False
        return keep

    # ============================================================================== internals
    def _run_to_trigger(self, obs) -> str | None:
        """No-ops until the paper's trigger; fills the decision state. Returns why not, or None."""
        inner, feat = self.inner, self.featurizer
        feat.reset()
        self._dec = None
        if len(inner.active.stance_legs) == 6:
            return "no swing leg"
        while not feat.observe(obs):
            obs, _, term, trunc, _ = inner.step(NOOP)
            if term or trunc:
                return "no trigger"
        dec = feat.decide(obs)
        if isinstance(dec, str):
            return dec
        self._dec = dec
        return None

    def _entry(self) -> dict:
        """What a revisit needs to continue from this trigger exactly (see ``cache``)."""
        return {"state": self.inner.save_state(), "rng": self.inner.np_random.bit_generator.state, "decision": self._dec,
                "paper": self.featurizer.method.snapshot(), "settled": self.inner.settled_snapshot()}

    def _restore(self, e: dict, seed: int, options: dict | None) -> None:
        """The inner env exactly as ``inner.reset(seed, options)`` + the run-up left it at the trigger
        (:meth:`HexapodEnv.reset_from_snapshot`: the reset's settle is not re-run)."""
        self.inner.reset_from_snapshot(e["state"], e["settled"], e["rng"], seed=seed, options=options)
        self.featurizer.method.restore(e["paper"])
        self._dec = e["decision"]

    # the pending decision (read-only views kept for callers of the earlier attribute names)
    @property
    def candidates(self) -> list[int]:
        return self._dec.candidates

    @property
    def adjust_time(self) -> float:
        return self._dec.adjust_time

    @property
    def _mask(self) -> np.ndarray:
        return self._dec.mask

    @property
    def _obs(self) -> np.ndarray:
        return self._dec.features

    def _parse(self, action) -> tuple[int, int, int]:
        k, i, j = integer_triple(action, "leg candidate, u index, v index")
        if not (0 <= k < N_CAND and 0 <= i < self.n_u and 0 <= j < self.n_v):
            raise ValueError(f"action {[k, i, j]} out of MultiDiscrete([{N_CAND}, {self.n_u}, {self.n_v}])")
        return k, i, j

    def _rollout(self, k: int, i: int, j: int) -> tuple[dict, dict]:
        inner = self.inner
        leg = self.candidates[k]
        uv = np.array([self.u_grid[i], self.v_grid[j]], dtype=np.float32)
        # the same command as baselines/ppo.py; the rollout reads no observation and only the scores'
        # true FASM (step_unobserved, scored)
        term, trunc, info = inner.step_unobserved(self._dec.command(k, uv), scored=True)
        command = info.get("command")
        peak, ticks, missed = 0.0, 1, False
        while not (term or trunc):
            peak = max(peak, _peak(info["foot_forces"]))
            if self.horizon == "window":
                td = inner.scorer.t_touchdown
                if inner.scorer.post_window_done(inner.sim.time) or "touchdown_failed" in info:
                    missed = td is None
                    break
            term, trunc, info = inner.step_unobserved(scored=True)
            ticks += 1
        peak = max(peak, _peak(info["foot_forces"]))
        scores = dict(info.get("scores") or inner.episode_scores())
        scores.pop("qp_time_mean_us", None)      # wall-clock: would make info differ between identical runs
        fallen = bool(scores["fallen"] or scores["sim_error"] is not None)
        pmin = scores["post_recovery_margin_min"]
        terms = {"margin": self.w["margin"] * (float(np.clip(pmin / 45.0, -1.0, 1.0)) if pmin is not None else -1.0),
                 "fall": -self.w["fall"] if fallen else 0.0,
                 "force": -self.w["force"] * peak / inner.weight,
                 "time": -self.w["time"] * self.adjust_time}
        out = {"leg": leg, "foothold_uv": uv.tolist(), "adjust_time": self.adjust_time, "command": command,
               "paper_leg": self._dec.paper_decision.leg if self._dec.paper_decision else None, "success": bool(scores["success"] and not missed),
               "is_success": bool(scores["success"] and not missed),        # SB3 EvalCallback's success rate
               "fallen": fallen, "post_recovery_margin_min": pmin, "peak_force_mg": peak / inner.weight,
               "ticks": ticks, "time": inner.sim.time, "scores": scores, "scenario_name": inner.active.name}
        return terms, out

    def render(self):
        """The inner HexapodTip-v0 frame at the current decision (or after the last rollout)."""
        return self.inner.render()

    def close(self):
        self.inner.close()
