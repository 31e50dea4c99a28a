"""``oracle-any``: an upper-bound estimate for the job score (issue #22) by a policy that may act at
*any* time — at the first tick, later, never, and resume — with exact state snapshots (privileged: it
needs the unwrapped env and rolls the episode's own future out).

At the episode's first tick it saves the exact state and the noise generator's state and searches, each
candidate rolled out to the scenario's end and scored by the episode's own score (``scores["score"]``,
then the final static margin to break ties):

1. **never act** (one rollout; it also saves the exact state at every *decision time*: 0.1 s into each
   of the gait's six-leg windows — every leg then stands, so a stop leaves none hanging — and the first
   tick);
2. **stop** (``gait = 1``) at a decision time, alone or with the crouch (the posture action's lowering
   ``LOWER_MAX``), from the latest decision time back; the job done by then bounds what a stop there can
   score, so the search ends where that bound falls to the best score found;
3. **stop, then resume** (``gait = 2``) 1 or 2 half-cycles later or at the first decision time after the
   platform's motion ends, in the order of their bound (the job done before the stop plus the scheduled
   time after the resume), at most ``max_resumes`` of them;
4. the **scripted methods replayed** (``paper``, ``paper-posture``, ``paper-guard``, ``legs-down-t0``,
   each continued from the first tick as a whole), so the oracle never ends below them on an episode.

The best plan is then played tick by tick (the rollouts skip the counterfactual, which draws nothing
from the episode's generator, so the replay is the searched episode).  Its ``log`` (evaluate.py's
``policy_log``) holds the plan, the rollouts and the searched score.

Where it is incomplete: it stops only in six-leg windows or at the first tick; its commands are stop,
crouch, resume and the scripted methods' (no search over legs and footholds — ``oracle-seq`` does that
from the paper's trigger); at most two resumes per stop time, one stop-resume pair per plan.  Its
budget is counted in rollouts, never in wall time, so the plan is the same on any machine.  On an
episode without a gait (``job: hold``) only the scripted replays and "never" are candidates.
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.commands import GAIT_RESUME, GAIT_STOP, LOWER_MAX, NOOP

SCRIPTED = ("paper", "paper-posture", "paper-guard", "legs-down-t0")
INTO_WINDOW_S = 0.1       # s into a six-leg window: the landing legs have loaded by then (≤ 0.10 s)


def _stop(crouch: bool) -> dict:
    a = {**NOOP, "gait": GAIT_STOP}
    if crouch:
        a.update(posture=1, shift=np.zeros(2, np.float32), lower=np.array([LOWER_MAX], np.float32),
                 posture_time=np.array([1.0], np.float32))
    return a


RESUME = {**NOOP, "gait": GAIT_RESUME}


class OracleAnyPolicy:
    name = "oracle-any"

    def __init__(self, obs_names, env, make_policy=None, scripted=SCRIPTED, max_resumes: int = 12):
        """``make_policy(name, env)``: how the scripted methods are built (the registry's, passed in)."""
        self.env = env.unwrapped
        self.make_policy = make_policy
        if not getattr(self.env, "gait_action", False):
            raise ValueError("oracle-any needs the gait action (gait_action=True: the hard-job suite's env_kwargs)")
        self.scripted, self.max_resumes = tuple(scripted), int(max_resumes)
        self.rollouts = 0
        self.log: list[dict] = []

    def reset(self, seed: int | None = None) -> None:
        self.seed = seed
        self.plan: dict[int, dict] | None = None
        self.k = 0
        self.log = []

    def act(self, obs) -> dict:
        if self.plan is None:
            self.plan = self._search(obs)
        a = self.plan.get(self.k, NOOP)
        self.k += 1
        return a

    # ------------------------------------------------------------------ search
    def _save(self):
        e = self.env
        return e.save_state(), e.np_random.bit_generator.state

    def _restore(self, pt) -> None:
        self.env.load_state(pt[0])
        self.env.np_random.bit_generator.state = pt[1]

    def _run(self, start, k0: int, schedule: dict[int, dict], policy=None, obs=None, marks=()):
        """From ``start`` (at tick ``k0``), play ``schedule`` (or ``policy``) to the end: (key, plan, saved)."""
        env = self.env
        self._restore(start)
        self.rollouts += 1
        k, plan, saved = k0, {}, {}
        marks = set(marks)
        while True:
            if k in marks:
                saved[k] = (self._save(), env.driver.job_scores(env.t_end, env.sim)["job_progress"])
            a = policy.act(obs) if policy is not None else schedule.get(k, NOOP)
            obs, _, term, trunc, info = env.step(a)
            if policy is not None and (info.get("command") == "accepted" or info.get("resume") == "accepted"):
                plan[k] = a
            k += 1
            if term or trunc:
                s = info["scores"]
                fm = s.get("final_static_margin")
                return (float(s["score"]), float(fm) if fm is not None and np.isfinite(fm) else -np.inf), \
                    (plan if policy is not None else dict(schedule)), saved

    def _decision_ticks(self) -> list[int]:
        env = self.env
        g, dt, t0 = env.driver.gait, env.dt, env.sim.time
        if g is None:
            return []
        times = [w0 + INTO_WINDOW_S for w0, _ in g.six_leg_windows(env.t_end) if w0 + INTO_WINDOW_S >= t0]
        ks = sorted({0, *(int(round((t - t0) / dt)) for t in times)})
        return [k for k in ks if t0 + k * dt < env.t_end - 1e-9]

    def _search(self, obs) -> dict[int, dict]:
        env = self.env
        root, n0 = self._save(), self.rollouts
        cf, env.counterfactual = env.counterfactual, False
        try:
            ticks = self._decision_ticks()
            best, best_plan, saved = self._run(root, 0, {}, marks=ticks)
            # 2. stops, latest first, while the job done by the stop can still beat the best
            for k in sorted(saved, reverse=True):
                pt, progress = saved[k]
                if progress <= best[0]:
                    break
                for crouch in (False, True):
                    key, plan, _ = self._run(pt, k, {k: _stop(crouch)})
                    if key > best:
                        best, best_plan = key, plan
            # 3. stop then resume, by bound
            best, best_plan = self._resumes(saved, best, best_plan)
            # 4. the scripted methods, whole
            if best[0] < 1.0 and self.make_policy is not None:
                for name in self.scripted:
                    pol = self.make_policy(name, env)
                    pol.reset(self.seed)
                    key, plan, _ = self._run(root, 0, {}, policy=pol, obs=obs)
                    if key > best:
                        best, best_plan = key, plan
        finally:
            self._restore(root)
            env.counterfactual = cf
        self.log.append({"searched_score": best[0], "rollouts": self.rollouts - n0,
                         "plan": {int(k): {kk: (v.tolist() if hasattr(v, "tolist") else v) for kk, v in a.items()}
                                  for k, a in best_plan.items()}})
        return best_plan

    def _resumes(self, saved: dict, best, best_plan):
        """Stop at a decision time, resume at a later one, in the order of the bound (the job done by the
        stop + the share of the scheduled time left after the resume)."""
        env = self.env
        ks = sorted(saved)
        if len(ks) < 2:
            return best, best_plan
        t_root = env.sim.time
        span = max(env.t_end - t_root, 1e-9)
        motion_end = getattr(env.active, "motion_end_s", 0.0) or 0.0
        cands = []
        for a, k in enumerate(ks):
            later = ks[a + 1:]
            js = set(later[:2])                  # a pause of one or two half-cycles
            after = [j for j in later if t_root + j * env.dt >= motion_end]
            if after:                            # or until the platform's motion has ended
                js.add(after[0])
            for j in sorted(js):
                bound = saved[k][1] + (env.t_end - (t_root + j * env.dt)) / span
                cands.append((bound, k, j))
        cands.sort(reverse=True)
        for bound, k, j in cands[:self.max_resumes]:
            if bound <= best[0]:
                break
            key, plan, _ = self._run(saved[k][0], k, {k: _stop(False), j: RESUME})
            if key > best:
                best, best_plan = key, plan
        return best, best_plan
