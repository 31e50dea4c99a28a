"""``HexapodTipDecisionEnv``: one step = one recovery *decision* (leg + foothold) of HexapodTip-v0.

The paper's judgment decides WHEN (§3: the estimated FASM margin, the observation's ``fasm_est_deg``,
falls below ξ_f = 20°); the agent decides only WHICH swing leg and WHERE it lands; the swing time is
the paper's eq. (15) (:meth:`baselines.paper.PaperPolicy.decide`, ERRATA E4, ``configs/method/paper.yaml``).
So a learned policy and the scripted ones (:meth:`paper_action`, :meth:`oracle_action`) act in the same
space on identically seeded episodes.

Episode = one decision:

* ``reset()`` resets the inner :class:`~hexatip_gym.envs.tip_env.HexapodTipEnv` and runs it with no-op
  actions, feeding every observation to a :class:`~baselines.paper.PaperPolicy` (which keeps the margin
  history for eq. 15) until the paper's trigger fires.  An episode gives no decision — the robot has
  no swing leg (stance ``"all"``: skipped right after the inner reset, without simulating), the episode
  ends without a trigger, or no candidate leg has reachable ground — and is then *discarded*: a new
  scenario is drawn (distribution mode) or the next suite scenario is taken (suite mode), up to
  ``max_tries`` times, after which ``RuntimeError`` is raised.  ``info["tries"]`` counts the draws.
* ``step(action)`` commands that leg/foothold with the eq. (15) swing time, then runs the inner env
  with no-ops until ``horizon``:

  - ``"episode"`` (default): to the end of the scenario (fall, or its last tick); success is the
    benchmark's own ``scores["success"]`` (not fallen at the end) — costs the whole remaining episode;
  - ``"window"``: until ``post_window_s`` (the inner env's, default 2 s) after touchdown, or a fall, or
    the inner env's missed-touchdown event; "fallen" is then the fall check at that moment (cheaper,
    but a fall after the window is not seen).

  It returns ``terminated=True``; the next call must be ``reset()``.

Action: ``MultiDiscrete([3, n_u, n_v])`` = (k, i, j): the k-th of the current swing legs sorted
ascending (tripods: always 3 candidates), foothold ``u = -1 + 2 i/(n_u-1)``, ``v = -1 + 2 j/(n_v-1)`` of
the leg's reachable region on the fitted ground (HexapodTip-v0's (u, v): u −1 rear … +1 front, v −1
the −y side … +1 the +y side).  :meth:`action_masks` (sb3-contrib ``MaskablePPO``) marks the valid
candidates: k < number of swing legs and the leg has reachable ground.  A masked or out-of-space
action raises ``ValueError``.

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
  support-polygon edge (recomputed with :mod:`hexatip_gym.fasm` from the contact feet, their forces and
  the kinematic CoG estimate) / 45°, 0 with flag 0 when the pair is not an edge;
* ``tip_{i}{j}``: one-hot of the minimum edge (estimated tipping axis) over the 15 pairs;
* ``eff_support{n}``: the two effective support legs (§2.2, largest z forces of the stance legs);
* ``ground_n{x,y,z}``, ``ground_z``: the fitted ground plane through the stance feet (§4.2);
* ``margin_rate_fd_d45`` (finite difference over the last ``rate_ticks`` ticks), ``margin_rate_fit_d45``
  and ``margin_acc_fit_d45`` (eq. 15's quadratic fit over the paper's 0.4 s window), per second / 45°;
* ``adjust_time_s``: the eq. (15) swing time that will be used;
* ``leg_valid{k}``: the action mask of the three candidates.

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

import itertools
import math
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .. import fasm as fasm_mod
from ..recovery import adjustment_time, fit_plane, reachable_region_for_leg
from ..scenarios import Scenario, suite_label, suite_scenarios
from .tip_env import HexapodTipEnv

N_CAND = 3                              # most swing legs of any stance set (a tripod leaves three)
PAIRS = list(itertools.combinations(range(1, 7), 2))     # the 15 leg pairs (i < j)
_PAIR_IX = {p: k for k, p in enumerate(PAIRS)}
NOOP = {"recover": 0, "leg": 0, "foothold": np.zeros(2, dtype=np.float32), "swing_time": np.array([1.0], dtype=np.float32)}
HORIZONS = ("episode", "window")


def hash_suite(name: str) -> int:
    """evaluate.py's stable suite hash (the per-episode seed is 1000·(hash % 100000) + index)."""
    return sum((i + 1) * ord(c) for i, c in enumerate(name))


def suite_seed(label: str, index: int) -> int:
    return 1000 * (hash_suite(label) % 100000) + index


class HexapodTipDecisionEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, suite: str = "random", scenarios: str | list | None = None, indices: list[int] | None = None,
                 n_u: int = 5, n_v: int = 5, horizon: str = "episode", max_tries: int = 20, rate_ticks: int = 5,
                 w_margin: float = 1.0, w_fall: float = 1.0, w_force: float = 0.0, w_time: float = 0.0,
                 counterfactual: bool = False, paper_kwargs: dict | None = None, **inner_kwargs: Any):
        from baselines import make_policy      # the paper's judgment and eq. (15) live in baselines/

        if n_u < 2 or n_v < 2:
            raise ValueError(f"n_u and n_v must be >= 2 (grid on [-1, 1]), got {n_u}, {n_v}")
        if horizon not in HORIZONS:
            raise ValueError(f"horizon must be one of {HORIZONS}, got {horizon!r}")
        if max_tries < 1 or rate_ticks < 1:
            raise ValueError("max_tries and rate_ticks must be >= 1")
        self.n_u, self.n_v, self.horizon, self.max_tries, self.rate_ticks = n_u, n_v, horizon, max_tries, rate_ticks
        self.w = {"margin": w_margin, "fall": w_fall, "force": w_force, "time": w_time}
        self.u_grid, self.v_grid = np.linspace(-1.0, 1.0, n_u), np.linspace(-1.0, 1.0, n_v)
        if scenarios is not None:            # fixed list (held-out evaluation)
            if isinstance(scenarios, str):
                self.label, scs = suite_label(scenarios), suite_scenarios(scenarios)
            else:
                self.label, scs = "custom", [s if isinstance(s, Scenario) else Scenario(**s) for s in scenarios]
            if not scs:
                raise ValueError("scenarios is empty")
            self.fixed: list[Scenario] | None = scs
            self.indices = list(range(len(scs))) if indices is None else [int(i) for i in indices]
            if not self.indices or not all(0 <= i < len(scs) for i in self.indices):
                raise ValueError(f"indices must be a non-empty subset of 0..{len(scs) - 1}, got {indices}")
            self._cursor = 0
            self.inner = HexapodTipEnv(scenario=scs[self.indices[0]], counterfactual=counterfactual, **inner_kwargs)
        else:
            if not suite.startswith("random"):
                raise ValueError(f"suite must name a randomized suite (random, random-small, ...), got {suite!r}; "
                                 "for a fixed list pass scenarios=")
            self.fixed, self.label = None, suite
            self.inner = HexapodTipEnv(scenario=suite, counterfactual=counterfactual, **inner_kwargs)
        self.paper = make_policy("paper", self.inner, **(paper_kwargs or {}))
        self.reader = self.paper.reader
        self.dt = self.inner.dt

        self.action_space = spaces.MultiDiscrete([N_CAND, n_u, n_v])
        inner_names = self.inner.obs_names
        self._i_sensor = np.arange(inner_names.index("contact1"))           # IMU .. forces (64)
        self._i_flags = np.arange(inner_names.index("contact1"), inner_names.index("swinging1"))   # contact, stance
        self._i_acc = [inner_names.index(f"acc_{a}") for a in "xyz"]
        names = [n if not n.startswith("acc_") else n + "_g" for n in inner_names[:len(self._i_sensor)]]
        names += [inner_names[i] for i in self._i_flags] + ["fasm_est_d45"]
        names += [f"foot_{a}{n}" for n in range(1, 7) for a in "xyz"]
        names += [f"edge_{i}{j}_d45" for i, j in PAIRS] + [f"is_edge_{i}{j}" for i, j in PAIRS]
        names += [f"tip_{i}{j}" for i, j in PAIRS] + [f"eff_support{n}" for n in range(1, 7)]
        names += ["ground_nx", "ground_ny", "ground_nz", "ground_z"]
        names += ["margin_rate_fd_d45", "margin_rate_fit_d45", "margin_acc_fit_d45", "adjust_time_s"]
        names += [f"leg_valid{k}" for k in range(N_CAND)]
        self.obs_names = names
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(names),), dtype=np.float32)
        self._ready = False
        self._margins: deque = deque(maxlen=rate_ticks + 1)

    # ============================================================================== gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        self._ready = False
        if self.fixed is not None:
            if "index" in options:
                self._cursor = self.indices.index(int(options["index"]))
            elif seed is not None:
                self._cursor = int(seed) % len(self.indices)
        skipped = []
        for tries in range(1, self.max_tries + 1):
            if self.fixed is not None:
                idx = self.indices[self._cursor]
                self._cursor = (self._cursor + 1) % len(self.indices)
                sc = self.fixed[idx]
                ep_seed = suite_seed(self.label, idx)
                obs, info = self.inner.reset(seed=ep_seed, options={"scenario": sc})
            else:
                idx = None
                ep_seed = seed if tries == 1 else None      # later draws continue the seeded stream
                obs, info = self.inner.reset(seed=ep_seed)
            why = self._run_to_trigger(obs)
            if why is None:
                self._ready = True
                out = {"tries": tries, "skipped": skipped, "scenario": self.inner.active, "scenario_name": info["scenario"],
                       "suite_index": idx, "seed": ep_seed, "time": self.inner.sim.time,
                       "candidates": list(self.candidates), "action_mask": self.action_masks(),
                       "paper_decision": dict(self.paper.decision), "adjust_time": self.adjust_time}
                return self._obs.copy(), out
            skipped.append((idx if idx is not None else self.inner.active.name, why))
        raise RuntimeError(f"HexapodTipDecisionEnv: no decision in {self.max_tries} tries ({skipped}); the scenario "
                           "distribution rarely triggers the FASM judgment — raise max_tries or change the suite")

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step() (one decision per episode)")
        k, i, j = self._parse(action)
        self._ready = False
        terms, info = self._rollout(k, i, j)
        info.update({f"reward_{n}": v for n, v in terms.items()})
        return self._obs.copy(), float(sum(terms.values())), True, False, info

    def action_masks(self) -> np.ndarray:
        """Flattened per MultiDiscrete dimension: [3 leg candidates, n_u, n_v] (sb3-contrib layout)."""
        return np.concatenate([self._mask, np.ones(self.n_u + self.n_v, dtype=bool)])

    # ============================================================================== scripted policies
    def paper_action(self) -> np.ndarray:
        """The action closest to the paper baseline's decision at this trigger (its leg; the grid point
        nearest its (u, v)); when the paper finds no reachable leg: the first valid candidate, centre."""
        d = self.paper.decision
        if d and d["leg"] in self.candidates and self._mask[self.candidates.index(d["leg"])]:
            k = self.candidates.index(d["leg"])
            u, v = (float(np.clip(x, -1.0, 1.0)) for x in d["uv"])
            return np.array([k, int(np.abs(self.u_grid - u).argmin()), int(np.abs(self.v_grid - v).argmin())])
        return np.array([int(np.flatnonzero(self._mask)[0]), self.n_u // 2, self.n_v // 2])

    def oracle_action(self) -> tuple[np.ndarray, dict]:
        """The valid action with the best reward, found by exact rollouts from the saved state (privileged;
        costs 3·n_u·n_v rollouts of ``horizon``).  Returns (action, {action tuple: reward})."""
        if not self._ready:
            raise RuntimeError("oracle_action() needs a pending decision: call reset() first")
        inner = self.inner
        st, rng = inner.save_state(), inner.np_random.bit_generator.state
        obs, scores = self._obs.copy(), {}
        for k in np.flatnonzero(self._mask):
            for i in range(self.n_u):
                for j in range(self.n_v):
                    terms, _ = self._rollout(int(k), i, j)
                    scores[(int(k), i, j)] = float(sum(terms.values()))
                    inner.load_state(st)
                    inner.np_random.bit_generator.state = rng
        self._obs = obs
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
            if self._run_to_trigger(obs) is None:
                keep.append(idx)
        self._ready = False
        return keep

    # ============================================================================== internals
    def _run_to_trigger(self, obs) -> str | None:
        """No-ops until the paper's trigger; fills the decision state. Returns why not, or None."""
        inner, paper = self.inner, self.paper
        paper.reset()
        self._margins.clear()
        if len(inner.active.stance_legs) == 6:
            return "no swing leg"
        i_margin = inner.obs_names.index("fasm_est_deg")
        while True:
            self._margins.append(float(obs[i_margin]))
            a = paper.act(obs)                       # appends the margin history, fires at S_est < ξ_f
            if paper.done:
                break
            obs, _, term, trunc, _ = inner.step(NOOP)
            if term or trunc:
                return "no trigger"
        view = self.reader.read(obs)
        self.candidates = view.swing_legs
        if not self.candidates:
            return "no swing leg"
        stance = view.stance_legs
        normal, point = fit_plane(view.feet_body[[s - 1 for s in stance]])
        self._mask = np.zeros(N_CAND, dtype=bool)
        for k, leg in enumerate(self.candidates[:N_CAND]):
            try:
                self._mask[k] = reachable_region_for_leg(inner.robot, leg, normal, point, inner.rho) is not None
            except ValueError:
                pass
        if not self._mask.any():
            return "no reachable ground"
        rate, acc = paper.margin_rate()
        if a["recover"] == 1:
            self.adjust_time = float(a["swing_time"][0])
        else:                                        # paper.decide found nothing: eq. (15) directly
            self.adjust_time = adjustment_time(view.margin_deg, rate, acc, paper.varkappa, paper.t_min, paper.t_max)
        self._obs = self._features(obs, view, normal, point, rate, acc)
        return None

    def _features(self, obs, view, normal, point, rate, acc) -> np.ndarray:
        obs = np.asarray(obs, dtype=float)
        sensor = obs[self._i_sensor].copy()
        sensor[self._i_acc] /= 9.81
        edges, is_edge, tip = np.zeros(15), np.zeros(15), np.zeros(15)
        contact = np.flatnonzero(obs[self._i_flags[:6]] > 0.5)
        if len(contact) >= 2:
            feet, forces = view.feet_body[contact], view.forces_body[contact]
            cog = self.inner.sensors.cog_body(obs[self.reader.i_q])
            fr, nr = fasm_mod.net_wrench_from_contacts(feet, forces, cog)
            res = fasm_mod.fasm(feet, cog, fr, nr)
            order = [int(contact[o]) + 1 for o in res.order]
            for e, ang in enumerate(res.edges_deg):
                p = tuple(sorted((order[e], order[(e + 1) % len(order)])))
                edges[_PAIR_IX[p]], is_edge[_PAIR_IX[p]] = ang / 45.0, 1.0
            tip[_PAIR_IX[tuple(sorted(int(contact[x]) + 1 for x in res.min_edge))]] = 1.0
        eff = np.zeros(6)
        eff[[leg - 1 for leg in view.effective_support_legs()]] = 1.0
        m = np.asarray(self._margins)
        fd = (m[-1] - m[0]) / ((len(m) - 1) * self.dt) if len(m) > 1 else 0.0
        parts = [sensor, obs[self._i_flags], [view.margin_deg / 45.0], view.feet_body.ravel(), edges, is_edge, tip, eff,
                 normal, [point[2]], [fd / 45.0, rate / 45.0, acc / 45.0, self.adjust_time], self._mask]
        return np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts]).astype(np.float32)

    def _parse(self, action) -> tuple[int, int, int]:
        try:
            a = np.asarray(action).reshape(-1)
            if a.shape != (3,) or not np.all(np.isfinite(a.astype(float))) or np.any(a != np.round(a)):
                raise ValueError
            k, i, j = (int(x) for x in a)
        except (TypeError, ValueError):
            raise ValueError(f"action must be 3 integers (leg candidate, u index, v index), got {action!r}") from None
        if not (0 <= k < N_CAND and 0 <= i < self.n_u and 0 <= j < self.n_v):
            raise ValueError(f"action {a.tolist()} out of MultiDiscrete([{N_CAND}, {self.n_u}, {self.n_v}])")
        if not self._mask[k]:
            why = "no such swing leg" if k >= len(self.candidates) else "no reachable ground"
            raise ValueError(f"leg candidate {k} is masked ({why}); swing legs {self.candidates}, "
                             f"mask {self._mask.tolist()} — see action_masks()")
        return k, i, j

    def _rollout(self, k: int, i: int, j: int) -> tuple[dict, dict]:
        inner = self.inner
        leg = self.candidates[k]
        uv = np.array([self.u_grid[i], self.v_grid[j]], dtype=np.float32)
        cmd = {"recover": 1, "leg": leg - 1, "foothold": uv, "swing_time": np.array([self.adjust_time], np.float32)}
        obs, _, term, trunc, info = inner.step(cmd)
        command = info.get("command")
        peak, ticks, missed = 0.0, 1, False
        while not (term or trunc):
            peak = max(peak, float(np.linalg.norm(info["foot_forces"], axis=1).max()))
            if self.horizon == "window":
                td = inner.scorer.t_touchdown
                if inner.scorer.post_window_done(inner.sim.time) or "touchdown_failed" in info:
                    missed = td is None
                    break
            obs, _, term, trunc, info = inner.step(NOOP)
            ticks += 1
        peak = max(peak, float(np.linalg.norm(info["foot_forces"], axis=1).max()))
        scores = dict(info.get("scores") or inner.scorer.summary(fallen_at_end=inner.fallen))
        scores.pop("qp_time_mean_us", None)      # wall-clock: would make info differ between identical runs
        fallen = bool(scores["fallen"] or scores["sim_error"] is not None)
        pmin = scores["post_recovery_margin_min"]
        terms = {"margin": self.w["margin"] * (float(np.clip(pmin / 45.0, -1.0, 1.0)) if pmin is not None else -1.0),
                 "fall": -self.w["fall"] if fallen else 0.0,
                 "force": -self.w["force"] * peak / inner.weight,
                 "time": -self.w["time"] * self.adjust_time}
        out = {"leg": leg, "foothold_uv": uv.tolist(), "adjust_time": self.adjust_time, "command": command,
               "paper_leg": self.paper.decision.get("leg"), "success": bool(scores["success"] and not missed),
               "is_success": bool(scores["success"] and not missed),        # SB3 EvalCallback's success rate
               "fallen": fallen, "post_recovery_margin_min": pmin, "peak_force_mg": peak / inner.weight,
               "ticks": ticks, "time": inner.sim.time, "scores": scores, "scenario_name": inner.active.name}
        return terms, out
