"""``HexapodTipMultiDecisionEnv``: learning v2 (issue #13) — one step = one recovery decision, several per
episode (at the paper's trigger and again whenever the re-armed judgment fires after a command, up to the
suite's ``max_recoveries``), with "stop" and posture in the action.

Decision points, action, masks and features are :class:`~hexatip_gym.envs.multi_decision.MultiDecider`'s
(documented there; shared with ``evaluate.py --policy ppo:PATH`` for a v2 model, so the model acts at the
same ticks on the same features on HexapodTip-v0).  Between decisions the inner HexapodTip-v0 runs with
no-op actions.  An episode ends (``terminated=True``) at the scenario's end or a fall; the next call is
``reset()``.

Reward (sparse, the benchmark's own score; terms in ``info["reward_<name>"]``, summing to the reward):
on the last step ``success = w_success`` if the robot stands where it stood at the scenario's end
(evaluate.py's ``success``: not fallen, not slid, statically stable), ``margin = w_margin · clip(final true FASM margin / 45°, 0, 1)`` for a success (0 on a
fall), ``fall = −w_fall`` on a fall or a simulation failure; on every step ``command = −w_command`` per
command sent (default 0).  With few steps per episode (≤ 2·max_recoveries) ``gamma = 1`` is suitable.

Scenarios: distribution mode (default, ``suite="hard"``): the first ``reset(seed=s)`` (and any later
reset with a new seed) builds a pool of ``pool_draws`` draws of the suite — ``suite_scenarios(suite,
seed=pool_seed(s, d))`` for d < pool_draws, so the families keep the suite's proportions (its plate families;
a walking family such as hard's ``cliff`` only with ``walking=True``, then on an inner HexapodWalk-v0) — and every
episode picks a pool entry with the env's generator; entry i runs with inner seed ``pool_seed(s, 10**6 + i)``.
Training seeds s (``train_seed_base + 1000·seed + rank``) therefore never give the test draws (the suite's
own seed, ``evaluate.py --seed N`` for small N: refused as pool seeds).  ``scenarios=`` (a suite name)
walks that fixed list in order, each episode seeded as evaluate.py seeds it (held-out checks, tests);
``options={"index": i}`` picks one.  The state at the first decision of each entry is cached (``cache``,
default on): a revisit restores it exactly and costs only the rollouts after it (the reset's
``info["cached"]`` says which; the step infos leave it out, since it tells the env's history, not the
episode, and Gymnasium's determinism check wants equal step infos for equal seeds).  An entry that reaches no
decision (no trigger, nothing valid) is remembered and skipped; after ``max_tries`` such draws in a row
``RuntimeError``.  The suite's ``env_kwargs`` (hard: ``max_recoveries=3, posture_action=True``) are passed
to the inner env unless overridden.

``guard_decisions=True`` (learning v4, default off): the decider's missed-touchdown decisions on walking
episodes (:class:`~hexatip_gym.envs.multi_decision.MultiDecider`), one feature more.

Also :meth:`paper_action` (``(1, 0, 0)`` or stop: ``paper-repeat``), :meth:`posture_rule_action`
(``paper-posture``'s rule) for scripted references on the same decisions.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexatip_gym.commands import NOOP
from hexatip_gym.envs.decision_env import check_reset_options, fixed_scenarios, pool_seed, standing_only
from hexatip_gym.envs.decision_features import check_weights
from hexatip_gym.envs.multi_decision import MOVE_NONE, MOVE_PAPER, NVEC, MultiDecider, parse_action
from hexatip_gym.envs.tip_env import HexapodTipEnv
from hexatip_gym.envs.walk_env import HexapodWalkEnv
from hexatip_gym.scenarios import Scenario, load_suite_file, suite_label, suite_scenarios, suite_seed

_ENTRY_SEED_OFFSET = 10**6


class HexapodTipMultiDecisionEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, suite: str = "hard", scenarios: str | list | None = None, pool_draws: int = 2,
                 cache: bool = True, max_tries: int = 50, rate_ticks: int = 5, w_success: float = 1.0,
                 w_margin: float = 0.25, w_fall: float = 0.0, w_command: float = 0.0,
                 counterfactual: bool = False, paper_kwargs: dict | None = None, walking: bool = False,
                 guard_decisions: bool = False, **inner_kwargs: Any):
        if max_tries < 1 or pool_draws < 1:
            raise ValueError("max_tries and pool_draws must be >= 1")
        self.w = {"success": w_success, "margin": w_margin, "fall": w_fall, "command": w_command}
        check_weights(self.w)
        src = scenarios if isinstance(scenarios, str) else suite
        spec = load_suite_file(src)
        inner_kwargs = {**spec.get("env_kwargs", {}), **inner_kwargs}
        inner_kwargs.setdefault("info_level", "lean")
        self.max_tries, self.cache, self.pool_draws = max_tries, bool(cache), int(pool_draws)
        self.walking = bool(walking)
        self.guard_decisions = bool(guard_decisions)     # learning v4: MultiDecider's missed-touchdown decisions
        if scenarios is not None:
            self.label, scs = fixed_scenarios(scenarios, standing=not self.walking)
            self.fixed: list | None = scs
            self.pool: list = list(scs)
        else:
            if "distribution" not in spec:
                raise ValueError(f"suite must name a randomized suite (hard, random, ...), got {suite!r}")
            self.fixed, self.label, self.pool = None, suite_label(suite), []
        self.suite, self.suite_seed_own = suite, spec.get("seed")
        self._cursor = 0
        self._pool_base: int | None = None
        self._store: dict = {}
        first = self.pool[0] if self.pool else suite_scenarios(suite, episodes=1)[0]
        # one inner env (and its decider) per kind of scenario: HexapodTip-v0, and HexapodWalk-v0 for a
        # suite's walking families with ``walking=True``, made when the first such episode comes
        self._make = (counterfactual, inner_kwargs, rate_ticks, paper_kwargs or {})
        self._inners: dict = {}
        self._use(first)
        self.obs_names = self.decider.obs_names
        self.action_space = spaces.MultiDiscrete(NVEC)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.obs_names),), dtype=np.float32)
        self.render_mode = self.inner.render_mode
        self._ready = False
        self._ep: dict = {}

    def _use(self, sc) -> None:
        """Point ``inner`` / ``decider`` at the env of ``sc``'s kind (made on first use)."""
        kind = type(sc)
        if kind not in self._inners:
            counterfactual, inner_kwargs, rate_ticks, paper_kwargs = self._make
            cls = HexapodTipEnv if kind is Scenario else HexapodWalkEnv
            env = cls(scenario=sc, counterfactual=counterfactual, **inner_kwargs)
            self._inners[kind] = (env, MultiDecider(env, rate_ticks, guard_decisions=self.guard_decisions, **paper_kwargs))
        self.inner, self.decider = self._inners[kind]

    # ============================================================================== pool
    def _build_pool(self, base: int) -> None:
        seeds = [pool_seed(base, d) for d in range(self.pool_draws)]
        bad = {int(self.suite_seed_own or -1)} | set(range(1000))
        if any(s in bad for s in seeds):                     # never a test draw
            raise ValueError(f"pool seed collides with a test draw: {seeds}")
        draw = (lambda s: suite_scenarios(self.suite, seed=s)) if self.walking else \
            (lambda s: standing_only(suite_scenarios(self.suite, seed=s)))
        self.pool = [sc for s in seeds for sc in draw(s)]
        self._pool_base, self._store = base, {}

    def _entry_seed(self, key: int) -> int:
        if self.fixed is not None:
            return suite_seed(self.label, key)
        return pool_seed(self._pool_base, _ENTRY_SEED_OFFSET + key)

    # ============================================================================== gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        options = check_reset_options(self, options)
        super().reset(seed=seed)
        self._ready = False
        if self.fixed is not None:
            if "index" in options:
                self._cursor = int(options["index"]) % len(self.pool)
            elif seed is not None:
                self._cursor = int(seed) % len(self.pool)
        elif seed is not None or self._pool_base is None:
            base = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
            if base != self._pool_base:
                self._build_pool(base)
        skipped = []
        for tries in range(1, self.max_tries + 1):
            if self.fixed is not None:
                key = self._cursor
                self._cursor = (self._cursor + 1) % len(self.pool)
            else:
                alive = [k for k in range(len(self.pool)) if not isinstance(self._store.get(k), str)]
                if not alive:
                    break
                key = alive[int(self.np_random.integers(len(alive)))]
            cached = self._store.get(key) if self.cache else None
            if isinstance(cached, str):
                skipped.append((key, cached))
                continue
            sc, ep_seed = self.pool[key], self._entry_seed(key)
            self._use(sc)
            if cached is not None:           # the decision state, without re-running the reset's settle
                self.decider.reset()
                self._restore(cached, ep_seed, {"scenario": sc})
                why = None
            else:
                obs, _ = self.inner.reset(seed=ep_seed, options={"scenario": sc})
                self.decider.reset()
                why = self._run_to_decision(obs)
                if self.cache:
                    self._store[key] = why if why is not None else self._entry()
            if why is None:
                self._ready = True
                self._ep = {"key": key, "scenario_name": sc.name, "seed": ep_seed, "tries": tries,
                            "family": sc.name.split("-")[-2] if sc.name.count("-") >= 2 else sc.name}
                return self._obs(), {**self._ep, "action_mask": self.action_masks(), "skipped": skipped,
                                     "cached": cached is not None, "time": self.inner.sim.time}
            skipped.append((key, why))
        raise RuntimeError(f"HexapodTipMultiDecisionEnv: no decision in {self.max_tries} tries ({skipped[-10:]})")

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        d = self.decider
        requested = parse_action(action)     # raises on a malformed / out-of-space action (state unchanged)
        applied = d.pending.fallback(requested)
        cmd = d.command(applied)
        masked = {"action_masked": {"requested": list(requested), "applied": list(applied)}} if applied != requested else {}
        self._ready = False
        terms = dict.fromkeys(self.w, 0.0)
        inner = self.inner
        # once the decider has stopped it reads no more observations: those ticks skip them (step_unobserved)
        if d.stopped:
            term, trunc, info = inner.step_unobserved(cmd)
        else:
            obs, _, term, trunc, info = inner.step(cmd)
        if info.get("command") == "accepted":
            terms["command"] = -self.w["command"]
        d.log[-1]["accepted"] = info.get("command") if cmd is not NOOP else None
        while not (term or trunc):
            if d.stopped:
                term, trunc, info = inner.step_unobserved()
                continue
            if d.observe(obs):
                self._ready = True
                out = {**self._ep, "action_mask": self.action_masks(), "time": inner.sim.time, **masked}
                out.update({f"reward_{n}": v for n, v in terms.items()})
                return self._obs(), float(sum(terms.values())), False, False, out
            if d.stopped:
                continue
            obs, _, term, trunc, info = inner.step(NOOP)
        scores = dict(info.get("scores") or inner.episode_scores())
        scores.pop("qp_time_mean_us", None)
        fallen = bool(scores["fallen"] or scores["sim_error"] is not None)
        success = bool(scores["success"]) and not fallen
        fm = scores.get("final_margin")
        fm = float(fm) if fm is not None and np.isfinite(fm) else None
        terms["success"] = self.w["success"] if success else 0.0
        terms["margin"] = self.w["margin"] * float(np.clip(fm / 45.0, 0.0, 1.0)) if (success and fm is not None) else 0.0
        terms["fall"] = -self.w["fall"] if fallen else 0.0
        log = d.log
        out = {**self._ep, "success": success, "is_success": success, "fallen": fallen, "final_margin": fm,
               "post_recovery_margin_min": scores.get("post_recovery_margin_min"), "n_decisions": len(log),
               "n_commands": int(scores.get("n_commands", 0)), "stopped": bool(log and log[-1]["kind"] == "stop"),
               "n_paper": sum(e["kind"] == "paper" for e in log), "n_leg": sum(e["kind"] == "leg" for e in log),
               "n_posture": sum(e["posture"] > 0 for e in log), "decisions": [dict(e) for e in log],
               "scores": scores, "time": inner.sim.time, **masked}
        out.update({f"reward_{n}": v for n, v in terms.items()})
        return self._obs(), float(sum(terms.values())), True, False, out

    def action_masks(self) -> np.ndarray:
        if self.decider.pending is None:
            raise RuntimeError("action_masks() needs a pending decision: call reset() first")
        return self.decider.pending.action_masks()

    # ============================================================================== scripted references
    def paper_action(self) -> np.ndarray:
        """``paper-repeat`` at this decision: the paper's choice with no posture, or stop when it has none."""
        p = self.decider.pending
        return np.array([MOVE_PAPER if p.paper is not None else MOVE_NONE, 0, 0])

    def posture_rule_action(self) -> np.ndarray:
        """``paper-posture``'s rule: the paper's choice (or no leg) with the full posture."""
        p = self.decider.pending
        post = 2 if p.posture_on else 0
        return np.array([MOVE_PAPER if p.paper is not None else MOVE_NONE, 0, post])

    # ============================================================================== internals
    def _run_to_decision(self, obs) -> str | None:
        inner, d = self.inner, self.decider
        while not d.observe(obs):
            obs, _, term, trunc, _ = inner.step(NOOP)
            if term or trunc:
                return "no decision"
        return None

    def _entry(self) -> dict:
        return {"state": self.inner.save_state(), "rng": self.inner.np_random.bit_generator.state,
                "decider": self.decider.snapshot(), "settled": self.inner.settled_snapshot()}

    def _restore(self, e: dict, seed: int, options: dict) -> None:
        """The inner env exactly as ``inner.reset(seed, options)`` + the run-up left it at the decision
        (:meth:`HexapodEnv.reset_from_snapshot`: the reset's settle is not re-run)."""
        self.inner.reset_from_snapshot(e["state"], e["settled"], e["rng"], seed=seed, options=options)
        self.decider.restore(e["decider"])

    def _obs(self) -> np.ndarray:
        """The pending decision's features; after the last step the last decision's (terminal)."""
        p = self.decider.pending
        if p is not None:
            self._last_obs = p.features
        return self._last_obs.copy()

    def render(self):
        return self.inner.render()

    def close(self):
        for env, _ in self._inners.values():
            env.close()
