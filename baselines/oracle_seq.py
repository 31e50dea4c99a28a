"""``oracle-seq``: an upper-bound estimate for multi-step recovery (issue #13), by beam search over
command *sequences* with exact state snapshots.

At the FASM trigger (estimated margin < ξ_f, as every baseline) it saves the env's exact state and its
noise generator's bit-generator state, and searches:

* a *decision point* is the trigger tick, or the tick after a commanded leg touched down (or after a
  posture-only command's ramp ended) while commands are left (the env's ``max_recoveries``);
* at each decision point the candidates are every swing leg × ``footholds`` × ``swing_times``, each
  with and without the posture ``away`` (the body shifted ``SHIFT_MAX`` away from the current true
  tipping edge and lowered ``LOWER_MAX``), and the posture alone (only with the env's posture action);
* a candidate is rolled out with no further command to the scenario's end (a fall ends it early); its
  score is (survived to the end, final true margin), compared lexicographically — not the 2 s window;
* the ``beam`` best candidates that reach a next decision point are expanded there (up to ``depth``
  commands in all), each from the snapshot taken at that point;
* the scripted rules (``paper``, ``paper-repeat`` and, with the posture action, ``paper-posture``, continued from their own state
  at the trigger) are rolled out too, as whole sequences, so the search never ends below them.

The best sequence found is then replayed command by command at the same ticks (rollouts skip the
counterfactual, which draws nothing from the episode's generator either).  The replay
is close to, not bit-for-bit, the searched rollout (measured: 0.04° of final margin on one episode; on
1 of 104 hard episodes it ended below a scripted rule).  Privileged: it needs the unwrapped env.

Cost: rollouts ≈ C₀ + beam · (C₁ + … + C_{depth−1}) + 2, with C_k ≈ (swing legs at step k) ·
|footholds| · |swing_times| · 2 + 1; with the defaults on a tripod (5 footholds, one time, beam 2,
depth 3) 31 + 2·21 + 2·11 + 2 = 97 at most, each at most the scenario's remaining time.  The search budget
is counted in rollouts (``max_rollouts``, default 120: above the 97, so the default search is complete),
never in wall time, so the result is the same on any machine and under any load (a wall-clock budget
made the episode's outcome depend on how busy the CPU was).
``rollouts`` counts them over the episode; ``search_s`` is the search's wall time.

``oracle-seq-first`` (``first_success=True``) runs the same search in the same order but stops at the
first sequence that survives to the scenario's end (the scripted rules come first).  A full search
finds a surviving sequence iff this one does (both explore the same rollouts up to that point), so its
*success* estimates the same upper bound at a fraction of the cost (most episodes are saved by the
first scripted rollout); its final and post-recovery margins are those of the first surviving sequence,
not the best, so they are no upper bound.

``oracle-seq-wide`` (``wide_swing_times``, ``wide_posture_times``, ``wide_max_rollouts``; the default
set is ``baselines.policies.ORACLE_SEQ_WIDE``): after the search above (stage 1, the narrow set, its own
``max_rollouts``) finds no surviving sequence — or always, without ``first_success`` — the same beam
search runs again (stage 2) over a wider set: at each decision point the narrow candidates in their own
order, then every leg × foothold of ``footholds + wide_footholds`` × swing time of
``swing_times + wide_swing_times`` without posture and
with ``away`` ramped in ``POSTURE_TIME_S`` or each of ``wide_posture_times``, then the posture alone with
each ramp time (each not already a narrow candidate).  Stage 2's root rollouts that stage 1 ran are
reused, not re-run.  **Invariant**: stage 1 is exactly the narrow search (same rollouts in the same
order, same budget), so with ``first_success`` the wide search returns the narrow one's plan — the same
episode, the same rollout count — wherever that one finds a survivor; it differs only where the narrow
search found none.  Stage 2's cost, with S swing times and P posture ramp times and L swing legs:
C_k = L_k · |footholds| · S · (1 + P) + P per decision point, ≤ C₀ + beam · (C₁ + C₂) (depth 3) less the
reused root rollouts; the default wide set (S = 5, P = 2) on a tripod (L = 3, 2, 1):
227 + 2·152 + 2·77 = 685, less 31 reused = 654, so 98 + 654 = 752 rollouts in all (measured: every lost
cliff and low-friction episode of hard / --seed 2 with a tripod ran exactly 752).  ``wide_max_rollouts``
(1,600) covers 5·C₀ for up to 4 swing legs (posture-only children keep L), so stage 2 is complete.

``oracle-seq-early`` (``lead_s`` > 0; a measurement of the headroom of *when*, not a policy): it keeps
the exact state of the last ``lead_s`` seconds of ticks (with the generator state and the scripted
rules' own state) and, when its trigger fires, rewinds the episode to the state ``lead_s`` before that
tick and runs the wide search from there (the record's ``steps`` then count the rewound ticks twice).
The wide variants' ``log`` (``policy_log`` in evaluate.py's record) holds the search tick, rollouts
(and those of stage 2), search time, whether a survivor was found and in which stage.
"""
from __future__ import annotations

import copy
import time
from collections import deque

import numpy as np

from hexatip_gym.commands import LOWER_MAX, NOOP
from hexatip_gym.envs.multi_decision import POSTURE_TIME_S

from .paper import PaperPolicy, PaperPosturePolicy, PaperRepeatPolicy, away_from_edge, posture_keys
from .simple import _Base

FOOTHOLDS = ((0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))
_LOSS = (False, -np.inf)


class OracleSeqPolicy(_Base):
    name = "oracle-seq"

    def __init__(self, obs_names, env, xi_f_deg: float = 20.0, beam: int = 2, depth: int | None = None,
                 footholds=FOOTHOLDS, swing_times=(0.8,), max_rollouts: int = 120, scripted: bool = True,
                 first_success: bool = False, wide_swing_times=(), wide_posture_times=(), wide_footholds=(),
                 wide_max_rollouts: int = 0, name: str | None = None, lead_s: float = 0.0,
                 lead_fallback: bool = False):
        super().__init__(obs_names, xi_f_deg)
        if beam < 1 or not footholds or not swing_times:
            raise ValueError("oracle-seq needs beam >= 1 and non-empty footholds and swing times")
        self.env = env.unwrapped
        u = self.env
        if max_rollouts < 1:
            raise ValueError("oracle-seq needs max_rollouts >= 1")
        self.beam, self.max_rollouts = int(beam), int(max_rollouts)
        self.first_success = bool(first_success)
        if self.first_success:
            self.name = "oracle-seq-first"
        if name is not None:
            self.name = name
        self.depth = int(depth) if depth is not None else u.max_recoveries
        self.footholds, self.swing_times = tuple(footholds), tuple(swing_times)
        self.posture = bool(u.posture_action)
        # the wide stage (run only after the narrow search found no survivor, or always without first_success)
        self.wide_swing_times = tuple(float(t) for t in wide_swing_times if float(t) not in self.swing_times)
        self.wide_posture_times = tuple(float(t) for t in wide_posture_times if float(t) != POSTURE_TIME_S) \
            if self.posture else ()
        self.wide_footholds = tuple(tuple(float(x) for x in f) for f in wide_footholds
                                    if tuple(float(x) for x in f) not in self.footholds)
        self.wide = bool(self.wide_swing_times or self.wide_posture_times or self.wide_footholds)
        if self.wide and wide_max_rollouts < 1:
            raise ValueError("oracle-seq's wide stage needs wide_max_rollouts >= 1")
        self.wide_max_rollouts = int(wide_max_rollouts)
        if self.wide:
            self.log: list[dict] = []           # evaluate.py records it as policy_log (the wide variants only)
        # oracle-seq-early (a measurement only): search from the exact state lead_s before the trigger tick
        self.lead_s = float(lead_s)
        if self.lead_s < 0:
            raise ValueError("oracle-seq needs lead_s >= 0")
        self.lead_fallback = bool(lead_fallback)
        if self.lead_fallback and self.lead_s <= 0:
            raise ValueError("oracle-seq's lead_fallback needs lead_s > 0")
        self._history = deque(maxlen=max(1, int(round(self.lead_s / u.dt)))) if self.lead_s > 0 else None
        self.subs = [cls(obs_names, u.robot, env_rho=u.rho, dt=u.dt) for cls in
                     ((PaperPolicy, PaperRepeatPolicy, PaperPosturePolicy) if self.posture else (PaperPolicy, PaperRepeatPolicy))] if scripted else []
        self.rollouts, self.search_s = 0, 0.0
        self.plan: list[tuple[float, dict]] = []
        self.best_score = _LOSS

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        for p in self.subs:
            p.reset(seed)
        self.plan, self.best_score = [], _LOSS
        if self.wide:
            self.log = []
        if self._history is not None:
            self._history.clear()

    # ------------------------------------------------------------------ acting
    def act(self, obs):
        env = self.env
        if self.done:
            if self.plan and abs(self.plan[0][0] - env.sim.time) < 0.5 * env.dt:
                return self.plan.pop(0)[1]
            return NOOP
        if not self.triggered(obs):
            if self._history is not None:   # this tick's exact state, before anything acts on it
                self._history.append((env.save_state(), env.np_random.bit_generator.state, np.array(obs, copy=True),
                                      copy.deepcopy(self.subs)))
            for p in self.subs:
                p.act(obs)                  # the scripted rules keep their own history (eq. 15's fit)
            return NOOP
        self.done = True
        t_trigger = float(env.sim.time)
        if self._history and not self.lead_fallback:   # rewind the episode to lead_s before the trigger (exact)
            obs = self._rewind()
        self.plan = self._logged_search(obs, t_trigger)
        if self.lead_fallback and self._history and not self.best_score[0]:
            # oracle-seq-ahead: no command from the trigger on survives; search again from lead_s earlier
            # (foresight: the oracle knows the future anyway) and keep that plan only if it survives
            trig, plan, score = (env.save_state(), env.np_random.bit_generator.state), self.plan, self.best_score
            obs0 = self._rewind()
            self.plan = self._logged_search(obs0, t_trigger)
            if not self.best_score[0]:      # no survivor either: back to the trigger and its plan
                env.load_state(trig[0])
                env.np_random.bit_generator.state = trig[1]
                self.plan, self.best_score = plan, score
        if self._history is not None:
            self._history.clear()            # (memory: nothing rewinds after the trigger)
        return self.act(obs)

    def _rewind(self) -> np.ndarray:
        """Put the episode back to the oldest kept tick (lead_s before the trigger); its observation."""
        env = self.env
        st, rng, obs, subs = self._history[0]
        env.load_state(st)
        env.np_random.bit_generator.state = rng
        self.subs = subs
        return obs

    def _logged_search(self, obs, t_trigger: float) -> list:
        t0 = time.perf_counter()
        n0 = self.rollouts
        plan = self._search(obs)
        self.search_s += time.perf_counter() - t0
        if self.wide:
            self.log.append({"t": float(self.env.sim.time), "kind": "trigger", "rollouts": self.rollouts - n0,
                             "rollouts_wide": self._n_wide, "search_s": time.perf_counter() - t0,
                             "survivor": bool(self.best_score[0]), "stage": self._stage,
                             **({"t_trigger": t_trigger} if self.lead_s > 0 else {})})
        return plan

    # ------------------------------------------------------------------ candidates
    def _candidates(self, wide: bool = False) -> list[dict]:
        """The candidates at the current state; ``wide``: the narrow ones (in their own order) then the
        wide stage's extra ones (the other swing times, the other posture ramp times)."""
        narrow = self._candidate_list(self.swing_times, (None,), self.footholds)
        if not wide:
            return narrow
        times = self.swing_times + self.wide_swing_times
        ptimes = (None,) + self.wide_posture_times
        return narrow + [a for a in self._candidate_list(times, ptimes, self.footholds + self.wide_footholds)
                         if not any(_same(a, b) for b in narrow)]

    def _candidate_list(self, swing_times, posture_times, footholds) -> list[dict]:
        """legs × footholds × swing_times × (no posture, then the posture ``away`` with each ramp time
        (None: the rule's own, POSTURE_TIME_S)), then the posture alone with each ramp time."""
        env = self.env
        legs = [int(i) for i in np.flatnonzero(~env.stance)
                if not (env.swing is not None and env.swing.leg == i and env.swing.in_air)]
        post = None
        if self.posture:
            tr, _ = env._last
            feet = env.sensors.last.feet
            stance_legs = [int(i) + 1 for i in np.flatnonzero(env.stance)]
            shift = away_from_edge(feet, stance_legs, tr["axis"])
            post = [posture_keys(shift, LOWER_MAX) if pt is None else posture_keys(shift, LOWER_MAX, pt)
                    for pt in posture_times]
        out = []
        for leg in legs:
            for u, v in footholds:
                for ts in swing_times:
                    a = {"recover": 1, "leg": leg, "foothold": np.array([u, v], np.float32),
                         "swing_time": np.array([ts], np.float32)}
                    out.append(a)
                    if post is not None:
                        out += [{**a, **p} for p in post]
        if post is not None:
            out += [{**NOOP, **p} for p in post]
        return out

    # ------------------------------------------------------------------ rollouts
    def _rollout(self, first: dict | None, policy=None, obs=None):
        """Apply ``first`` (or follow ``policy`` from ``obs``), then no command, to the end.

        Returns (score, commands [(t, action)], next decision point (state, rng state) or None)."""
        env = self.env
        self.rollouts += 1
        cmds, nxt = [], None
        action = first if policy is None else policy.act(obs)
        while True:
            t = env.sim.time
            obs, _, term, trunc, info = env.step(action)
            if info.get("command") == "accepted":
                cmds.append((t, action))
            elif action is first and policy is None:
                return _LOSS, cmds, None                 # rejected: not a candidate
            if term or trunc:
                ok = bool(info["scores"]["success"])        # standing, in place, statically stable
                return (ok, float(info["fasm_true_deg"]) if ok else -np.inf), cmds, nxt
            if (policy is None and nxt is None and env.book.n_commands < min(self.depth, env.max_recoveries)
                    and ("touchdown" in info or "posture_done" in info) and not env.book.posture.moving
                    and (env.swing is None or not env.swing.in_air)):
                nxt = (env.save_state(), env.np_random.bit_generator.state)
            action = NOOP if policy is None else policy.act(obs)

    def _search(self, obs) -> list[tuple[float, dict]]:
        env = self.env
        n0 = self.rollouts
        root = (env.save_state(), env.np_random.bit_generator.state)
        cf = env.counterfactual
        env.counterfactual = False            # the rollouts score survival themselves
        best_score, best_plan = _LOSS, []
        root_results: list = []               # stage 1's rollouts at the root, in candidate order (reused)
        self._n_wide, self._stage = 0, "scripted"

        def found():                          # oracle-seq-first: a surviving sequence ends the search
            return self.first_success and best_score[0]

        def restore(pt):
            env.load_state(pt[0])
            env.np_random.bit_generator.state = pt[1]

        def beam(wide: bool, start: int, budget: int) -> None:
            """One beam search from the root (the narrow candidates, or the wide ones), at most ``budget``
            rollouts counted from ``start``; stage 1's root rollouts are reused by the wide stage."""
            nonlocal best_score, best_plan
            frontier = [(root, [])]
            for depth in range(self.depth):
                children = []
                for point, prefix in frontier:
                    restore(point)
                    for k, a in enumerate(self._candidates(wide)):
                        if wide and depth == 0 and k < len(root_results):
                            score, cmds, nxt = root_results[k]       # the same rollout, already run
                        else:
                            if self.rollouts - start >= budget:
                                break
                            restore(point)
                            score, cmds, nxt = self._rollout(a)
                            if not wide and depth == 0:
                                root_results.append((score, cmds, nxt))
                        if not cmds:
                            continue
                        plan = prefix + cmds
                        if score > best_score:
                            best_score, best_plan = score, plan
                        if found():
                            break
                        if nxt is not None:
                            children.append((score, nxt, plan))
                    if found():
                        break
                if found():
                    break
                children.sort(key=lambda c: c[0], reverse=True)
                frontier = [(nxt, plan) for _, nxt, plan in children[:self.beam]]
                if not frontier or self.rollouts - start >= budget:
                    break

        try:
            for sub in self.subs:                   # the scripted sequences first: the floor
                restore(root)
                score, cmds, _ = self._rollout(None, copy.deepcopy(sub), obs)
                if score > best_score:
                    best_score, best_plan = score, cmds
                if found():
                    break
            if not found():
                self._stage = "narrow"
                beam(False, n0, self.max_rollouts)    # stage 1: the narrow search, exactly as without wide
            if self.wide and not found():
                self._stage = "wide"
                n1 = self.rollouts
                beam(True, n1, self.wide_max_rollouts)
                self._n_wide = self.rollouts - n1
        finally:
            restore(root)
            env.counterfactual = cf
        self.best_score = best_score
        return list(best_plan)


def _same(a: dict, b: dict) -> bool:
    """Two candidate commands are the same (keys and values)."""
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
