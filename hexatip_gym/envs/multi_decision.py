"""Learning v2 (issue #13): the recovery as a *multi-step* decision process on HexapodTip-v0.

:class:`MultiDecider` is the part shared by the training env
(:class:`~hexatip_gym.envs.multi_decision_env.HexapodTipMultiDecisionEnv`) and by the learned policy
acting on HexapodTip-v0 (``evaluate.py --policy ppo:PATH`` with a v2 model, :mod:`hexatip_gym.baselines.ppo`):
it watches the observation stream, says when a decision is due, builds its features and masks, and turns
an action into HexapodTip-v0's command — so a model acts at the same ticks on the same features in both.

Decision points (``paper-repeat``'s timing, issue #13):

* the first: the paper's judgment fires (§3, estimated margin S_est < ξ_f with a swing leg), or, in a
  stance with no swing leg (six legs), the first tick with S_est < ξ_f;
* after a command (the env's gate opens again: its leg has touched down or its search failed, and its
  posture ramp has ended) the judgment is re-armed, keeping its eq. (15) margin history (as
  ``paper-repeat``); the next decision is the first tick it fires again (S_est < ξ_f) while commands are
  left (the env's ``max_recoveries``) and the episode runs.  Nothing is decided while the margin stays
  above ξ_f.

Action ``MultiDiscrete([5, 5, 3])`` = (move, foothold, posture):

* move: 0 no leg · 1 **the paper's own choice** (Table II leg, the paper's foothold, eq. 15 time:
  ``paper``'s command at this decision) · 2, 3, 4 the k-th swing leg (ascending; k = move − 2) with
  ``foothold``;
* foothold (only for move ≥ 2): one of :data:`FOOTHOLDS` ((u, v) of the leg's reachable region: centre,
  front, rear, +y side, −y side — ``oracle-seq``'s set), swing time eq. (15);
* posture: 0 unchanged · 1, 2 the ``paper-posture`` rule's posture at :data:`POSTURE_LEVELS` (half, full):
  the body shifted ``level · SHIFT_MAX`` away from the estimated tipping edge (the paper decision's axis,
  else the estimated minimum-margin edge) towards the stance feet's centroid and lowered
  ``level · LOWER_MAX``, ramped over 1 s (a command of its own, or with the leg move);
* (move 0, posture 0) is **stop**: no further command, the episode runs to its end.

So ``(1, ·, 0)`` at every decision is ``paper-repeat``, ``(1, ·, 2)`` (and ``(0, ·, 2)`` with no swing leg)
is ``paper-posture``'s rule, and a learned policy is a refinement of the scripted ones.
Masks (:meth:`Pending.action_masks`, sb3-contrib's flat per-dimension layout): move 0 always; move 1 when
the paper's method found a leg among the valid candidates; move 2 + k when the k-th swing leg exists and has
reachable ground; every foothold; postures 1–2 when the env has the posture action.  A decision with
nothing but "stop" valid is not offered (the decider stops).  A masked part of an action (any
``action_space.sample()`` may hold one) falls back (:meth:`Pending.fallback`): a masked move to 0 (no leg
move), a masked posture to 0 (unchanged) — so a fully masked choice is stop (wait at a guard decision);
the env flags it in ``info["action_masked"] = {"requested": [...], "applied": [...]}``.

Features: the v1 decision features (:class:`~hexatip_gym.envs.decision_features.DecisionFeaturizer`,
computed also with no swing leg) and :data:`EXTRA_NAMES`: commands left, decisions so far, the current
posture offset, the posture rule's shift direction, the paper option (valid, its leg among the candidates,
its (u, v), ``helps``), the stance count, the time since the first decision and whether posture exists.

Guard decisions (learning v4, ``guard_decisions=True``; default off, which leaves everything above
bit-identical): on a walking episode (the inner env has a gait schedule, ``driver.gait``), while no command
has been sent, a decision is also due at the first tick of a **missed touchdown** — detected exactly as
``paper-guard``'s rule does (:func:`hexatip_gym.control.gait.missed_touchdown` on the robot's own schedule,
its tick clock counted from the reset observation and its contact estimate) — once per episode, on a tick
where no ordinary decision is due.  There the paper's own move is masked off (its judgment has not
fired); move 0 with posture 0 is **wait** (not stop: the ordinary decisions still come later); the missed
leg is the only valid leg candidate (it is a swing leg: not in stance), with every foothold and the rule's
swing time :data:`GUARD_SWING_S`; the posture levels shift the body away from the missed foot towards the
loaded feet's centroid (:func:`away_from_foot`, the rule's direction) — so ``(2 + k, 0, 2)`` is the rule's
own command.  One feature is appended, :data:`GUARD_NAME` (1.0 at a guard decision, else 0.0), only when
``guard_decisions`` is on.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexatip_gym.commands import LOWER_MAX, NOOP, SHIFT_MAX
from hexatip_gym.control.gait import MISSED_TOUCHDOWN_GRACE_S, missed_touchdown, reset_observation_time
from hexatip_gym.envs.decision_features import N_CAND, DecisionFeaturizer, candidate_mask, integer_triple
from hexatip_gym.envs.recovery import command_gate
from hexatip_gym.method import adjustment_time, fit_plane
from hexatip_gym.method.paper_method import RecoveryDecision

FOOTHOLDS = ((0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))
POSTURE_LEVELS = (0.5, 1.0)
POSTURE_TIME_S = 1.0
N_MOVE = 2 + N_CAND
NVEC = [N_MOVE, len(FOOTHOLDS), 1 + len(POSTURE_LEVELS)]
MOVE_NONE, MOVE_PAPER = 0, 1
EXTRA_NAMES = (["v2_cmds_left", "v2_decisions", "v2_posture_dx", "v2_posture_dy", "v2_posture_lower",
                "v2_away_dx", "v2_away_dy", "v2_paper_valid"] + [f"v2_paper_is{k}" for k in range(N_CAND)]
               + ["v2_paper_u", "v2_paper_v", "v2_paper_helps", "v2_n_stance", "v2_t_since_first", "v2_posture_on"])
GUARD_NAME = "v4_missed_touchdown"   # the one feature guard_decisions appends
GUARD_SWING_S = 0.8                  # s, the re-placing swing at a guard decision (paper-guard's)


def away_from_foot(feet_body: np.ndarray, stance: np.ndarray, leg: int) -> np.ndarray:
    """(dx, dy) of length SHIFT_MAX from the missed foot ``leg`` (1..6) towards the loaded feet's
    centroid (body x–y); zeros if they coincide (``paper-guard``'s posture direction)."""
    c = feet_body[np.flatnonzero(stance), :2].mean(axis=0)
    d = c - feet_body[leg - 1, :2]
    n = float(np.linalg.norm(d))
    return np.zeros(2) if n < 1e-6 else SHIFT_MAX * d / n


def away_from_edge(feet_body: np.ndarray, stance_legs: list[int], edge: tuple[int, int] | None) -> np.ndarray:
    """(dx, dy) of length SHIFT_MAX from the tipping edge towards the stance feet's centroid (body x–y);
    zeros when the edge is unknown or the centroid lies on it (the ``paper-posture`` rule's shift)."""
    if edge is None:
        return np.zeros(2)
    a, b = feet_body[edge[0] - 1, :2], feet_body[edge[1] - 1, :2]
    c = feet_body[[i - 1 for i in stance_legs], :2].mean(axis=0)
    e = b - a
    n = np.array([-e[1], e[0]]) / max(np.linalg.norm(e), 1e-9)
    side = float((c - a) @ n)
    if abs(side) < 1e-6:
        return np.zeros(2)
    return SHIFT_MAX * np.sign(side) * n


def posture_keys(shift: np.ndarray, lower: float = LOWER_MAX, posture_time: float = POSTURE_TIME_S) -> dict:
    """HexapodTip-v0's posture keys (absolute shift (dx, dy) and lowering, ramp time)."""
    return {"posture": 1, "shift": np.asarray(shift, np.float32), "lower": np.array([lower], np.float32),
            "posture_time": np.array([posture_time], np.float32)}


def paper_command(d: RecoveryDecision) -> dict:
    """HexapodTip-v0's recovery command for a paper-method decision (as the ``paper`` baseline sends it)."""
    u, v = (float(np.clip(x, -1.0, 1.0)) for x in d.uv)
    return {"recover": 1, "leg": d.leg - 1, "foothold": np.array([u, v], np.float32),
            "swing_time": np.array([d.adjust_time], np.float32)}


@dataclass
class Pending:
    """One decision: candidates, masks, the paper's option, the posture direction and the features."""

    candidates: list[int]           # swing legs (1..6), ascending
    leg_mask: np.ndarray            # (N_CAND,) the candidate exists and has reachable ground
    paper: RecoveryDecision | None  # the paper method's choice, when it is a valid candidate
    paper_k: int | None             # its index among the candidates
    away: np.ndarray                # (2,) the posture rule's full shift
    adjust_time: float              # eq. (15) swing time for move >= 2
    posture_on: bool
    features: np.ndarray
    guard_leg: int | None = None    # the missed leg at a guard decision (guard_decisions), else None

    def action_masks(self) -> np.ndarray:
        move = np.concatenate([[True, self.paper is not None], self.leg_mask])
        return np.concatenate([move, np.ones(NVEC[1], bool), [True] + [self.posture_on] * len(POSTURE_LEVELS)])

    def fallback(self, a) -> tuple[int, int, int]:
        """``a`` with each masked part replaced by 0 (move: none, posture: unchanged; footholds are never masked)."""
        m, f, p = a
        mm = self.action_masks()
        return (m if mm[m] else MOVE_NONE, f, p if mm[NVEC[0] + NVEC[1] + p] else 0)

    def valid(self, a) -> bool:
        m, f, p = a
        mm = self.action_masks()
        return bool(mm[m] and mm[NVEC[0] + f] and mm[NVEC[0] + NVEC[1] + p])


def parse_action(action) -> tuple[int, int, int]:
    m, f, p = integer_triple(action, "move, foothold, posture")
    if not all(0 <= x < n for x, n in zip((m, f, p), NVEC)):
        raise ValueError(f"action {[m, f, p]} out of MultiDiscrete({NVEC})")
    return m, f, p


class MultiDecider:
    """Decision points, features, masks and commands of the v2 MDP for one HexapodTip-v0 (``inner``:
    the unwrapped env, whose ``max_recoveries``/``posture_action`` and command gate it reads)."""

    def __init__(self, inner, rate_ticks: int = 5, max_decisions: int | None = None, guard_decisions: bool = False,
                 **method_kw):
        self.inner = inner
        self.featurizer = DecisionFeaturizer(inner, rate_ticks, **method_kw)
        self.reader = self.featurizer.reader
        self.method = self.featurizer.method
        self.guard_decisions = bool(guard_decisions)
        self.obs_names = list(self.featurizer.obs_names) + EXTRA_NAMES + ([GUARD_NAME] if self.guard_decisions else [])
        self.max_decisions = max_decisions
        # the guard's tick clock (paper-guard's rule_for): from the reset observation, after settle_s
        self._t0 = reset_observation_time(inner.control.settle_s, inner.dt) if self.guard_decisions else 0.0
        self.reset()

    # ------------------------------------------------------------------ episode state
    def reset(self) -> None:
        self.featurizer.reset()
        self.armed, self.stopped, self.fired = True, False, False
        self.n_decisions, self.t_first = 0, None
        self.pending: Pending | None = None
        self.log: list[dict] = []
        self._k, self._guard_done = 0, False      # guard_decisions: ticks observed, guard decision offered

    def snapshot(self) -> dict:
        return {"method": self.method.snapshot(), "margins": tuple(self.featurizer._margins),
                "armed": self.armed, "stopped": self.stopped, "fired": self.fired, "n": self.n_decisions,
                "t_first": self.t_first, "pending": self.pending, "log": [dict(x) for x in self.log],
                "guard": (self._k, self._guard_done)}

    def restore(self, s: dict) -> None:
        self.method.restore(s["method"])
        m = self.featurizer._margins
        m.clear()
        m.extend(s["margins"])
        self.armed, self.stopped, self.fired = s["armed"], s["stopped"], s["fired"]
        self.n_decisions, self.t_first, self.pending = s["n"], s["t_first"], s["pending"]
        self.log = [dict(x) for x in s["log"]]
        self._k, self._guard_done = s.get("guard", (0, False))

    @property
    def limit(self) -> int:
        return self.max_decisions if self.max_decisions is not None else 2 * self.inner.max_recoveries

    def _gate(self) -> str | None:
        u = self.inner
        return command_gate(u.book, u.max_recoveries, u.swing, u.sim.time, u.control)

    # ------------------------------------------------------------------ per tick
    def observe(self, obs) -> bool:
        """Feed one HexapodTip-v0 observation (every tick, from the reset's on); True when a decision is
        due on it (:attr:`pending` then holds it)."""
        if self.stopped:
            return False
        k = self._k
        self._k += 1
        m = self.method
        if not self.armed and self._gate() is None:
            self.armed, self.fired = True, False
            m.done = False                   # judge again (the eq. 15 history is kept), as paper-repeat
        was = m.done
        self.featurizer.observe(obs)         # the judgment's history (and it fires once per arming)
        if m.done and not was:
            self.fired = True
        if not self.armed:
            return False
        view = self.reader.read(obs)
        due = self.fired or (not view.swing_legs and view.margin_deg < m.cfg.xi_f_deg)
        if not due:
            return self.guard_decisions and self._guard_due(k, obs, view)
        why = self._gate()
        if why is not None:
            if self.inner.book.n_commands >= self.inner.max_recoveries:
                self.stopped = True
            return False                     # a leg in the air or a posture ramp: wait
        if self.n_decisions >= self.limit:
            self.stopped = True
            return False
        p = self._pending(obs, view)
        if not (p.paper is not None or p.leg_mask.any() or p.posture_on):
            self.stopped = True              # only "stop" is left
            return False
        self.pending = p
        return True

    def _guard_due(self, k: int, obs, view) -> bool:
        """guard_decisions: a decision at the first tick of a missed touchdown (walking, no command yet,
        once per episode), on a tick where no ordinary decision is due."""
        if self._guard_done or self.inner.book.n_commands > 0 or self._gate() is not None:
            return False
        gait = getattr(getattr(self.inner, "driver", None), "gait", None)
        if gait is None:
            return False
        leg = missed_touchdown(gait, self._t0 + k * self.inner.dt, view.stance, MISSED_TOUCHDOWN_GRACE_S)
        if leg is None:
            return False
        self._guard_done = True
        if self.n_decisions >= self.limit:
            return False
        p = self._pending(obs, view, guard_leg=leg)
        if not (p.leg_mask.any() or p.posture_on):
            return False
        self.pending = p
        return True

    def _pending(self, obs, view, guard_leg: int | None = None) -> Pending:
        u, m = self.inner, self.method
        cand = view.swing_legs
        stance_feet = view.feet_body[[s - 1 for s in view.stance_legs]]
        normal, point = fit_plane(stance_feet)
        mask = candidate_mask(u, cand, normal, point)
        rate, acc = m.margin_rate()
        d = m.decision if self.fired else None
        paper_k = None
        if guard_leg is not None:                # the paper's move is masked off; only the missed leg moves
            d = None
            mask = np.zeros(N_CAND, dtype=bool)
            if guard_leg in cand[:N_CAND]:
                mask[cand.index(guard_leg)] = True
        elif d is not None and d.leg in cand[:N_CAND] and mask[cand.index(d.leg)]:
            paper_k = cand.index(d.leg)
        else:
            d = None
        if guard_leg is not None:
            t_adj = GUARD_SWING_S
        elif d is not None:
            t_adj = float(np.float32(d.adjust_time))
        else:
            t_adj = adjustment_time(view.margin_deg, rate, acc, m.cfg.varkappa, m.cfg.t_min_s, m.cfg.t_max_s)
        if guard_leg is not None:
            away = away_from_foot(view.feet_body, view.stance, guard_leg)
        else:
            edge = m.decision.axis if (self.fired and m.decision is not None) else view.tipping_axis
            away = away_from_edge(view.feet_body, view.stance_legs, edge)
        posture_on = bool(u.posture_action)
        base = self.featurizer._features(obs, view, normal, point, rate, acc, t_adj, mask)
        t = u.sim.time
        t_first = self.t_first if self.t_first is not None else t
        off = u.book.posture.offset
        onehot = np.zeros(N_CAND)
        if paper_k is not None:
            onehot[paper_k] = 1.0
        uv = np.clip(d.uv, -1, 1) if d is not None else (0.0, 0.0)
        extra = [(u.max_recoveries - u.book.n_commands) / u.max_recoveries, self.n_decisions / u.max_recoveries,
                 off[0] / SHIFT_MAX, off[1] / SHIFT_MAX, -off[2] / LOWER_MAX, away[0] / SHIFT_MAX, away[1] / SHIFT_MAX,
                 float(d is not None), *onehot, uv[0], uv[1], float(d.helps) if d is not None else 0.0,
                 len(view.stance_legs) / 6.0, (t - t_first) / 5.0, float(posture_on)]
        if self.guard_decisions:
            extra.append(float(guard_leg is not None))
        feats = np.concatenate([base, np.asarray(extra, dtype=np.float32)]).astype(np.float32)
        return Pending(list(cand), mask, d, paper_k, away, t_adj, posture_on, feats, guard_leg)

    # ------------------------------------------------------------------ acting
    def command(self, action) -> dict:
        """HexapodTip-v0's action for ``action`` at the pending decision (NOOP for stop); books it."""
        p = self.pending
        if p is None:
            raise RuntimeError("no pending decision (observe() has not returned True)")
        a = parse_action(action)
        if not p.valid(a):
            raise ValueError(f"action {list(a)} is masked at this decision (mask {p.action_masks().astype(int).tolist()}, "
                             f"swing legs {p.candidates})")
        move, f, post = a
        if self.t_first is None:
            self.t_first = self.inner.sim.time
        self.n_decisions += 1
        self.pending = None
        entry = {"t": float(self.inner.sim.time), "move": move, "foothold": f, "posture": post,
                 "paper_leg": p.paper.leg if p.paper is not None else None, "candidates": p.candidates}
        if p.guard_leg is not None:
            entry["guard_leg"] = p.guard_leg     # a missed-touchdown decision (guard_decisions)
        if move == MOVE_NONE and post == 0 and p.guard_leg is not None:
            entry["kind"] = "wait"               # the ordinary decisions still come
            self.log.append(entry)
            return NOOP
        if move == MOVE_NONE and post == 0:
            self.stopped = True
            entry["kind"] = "stop"
            self.log.append(entry)
            return NOOP
        cmd = dict(NOOP)
        if move == MOVE_PAPER:
            cmd = paper_command(p.paper)
            entry["leg"] = p.paper.leg
        elif move > MOVE_PAPER:
            k = move - 2
            cmd = {"recover": 1, "leg": p.candidates[k] - 1, "foothold": np.array(FOOTHOLDS[f], np.float32),
                   "swing_time": np.array([p.adjust_time], np.float32)}
            entry["leg"] = p.candidates[k]
        if post > 0:
            lv = POSTURE_LEVELS[post - 1]
            cmd.update(posture_keys(lv * p.away, lv * LOWER_MAX))
        entry["kind"] = "paper" if move == MOVE_PAPER else ("leg" if move > MOVE_PAPER else "posture")
        self.log.append(entry)
        self.armed, self.fired = False, False
        return cmd
