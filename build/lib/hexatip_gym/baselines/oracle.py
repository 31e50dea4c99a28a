"""Oracle: the upper bound a learned leg/foothold choice is judged against.

At the FASM trigger (the same estimated-margin test as the paper's judgment, §3) it saves the exact
simulator state and tries every swing leg on a grid of footholds of its reachable region and a few
swing times, each rolled out to the end of the env's post-touchdown window (``post_window_s``); it keeps the command with the best
*ground-truth* post-recovery margin (minimum over the window; a fall or a missed touchdown scores
−∞).  It is privileged: it needs the unwrapped env for its snapshots.  Cost per triggered episode:
``len(swing legs) × len(grid)² × len(swing_times)`` rollouts (default 3 × 9 × 2 = 54).
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from hexatip_gym.commands import NOOP

from .simple import _Base


class OraclePolicy(_Base):
    name = "oracle"

    def __init__(self, obs_names, env, xi_f_deg: float = 20.0, grid: tuple[float, ...] = (-1.0, 0.0, 1.0),
                 swing_times: tuple[float, ...] = (0.6, 1.2)):
        super().__init__(obs_names, xi_f_deg)
        if not grid or not swing_times:
            raise ValueError("oracle needs a non-empty grid and swing times")
        self.env = env.unwrapped      # candidates are scored on the env's own post-recovery window
        self.grid, self.swing_times = tuple(grid), tuple(swing_times)
        self.rollouts = 0
        self.last_scores: dict = {}

    def _score(self, action: dict) -> float:
        """Min true margin over the scorer's own post-touchdown window (−∞: fall or no touchdown)."""
        env = self.env
        _, _, term, trunc, info = env.step(action)
        if info.get("command") != "accepted":
            return -math.inf
        sc = env.scorer
        t_stop = env.sim.time + float(action["swing_time"][0]) + 2.0 + sc.window_s
        while not (term or trunc or sc.post_window_done(env.sim.time)) and env.sim.time < t_stop:
            _, _, term, trunc, info = env.step(NOOP)
        margins = sc.post_margins
        if term or info.get("fallen") or not margins:
            return -math.inf
        return float(min(margins))

    def act(self, obs):
        if not self.triggered(obs) or not self.swing_legs(obs):
            return NOOP
        self.done = True
        env = self.env
        state = env.save_state()
        rng_state = env.np_random.bit_generator.state
        cf = env.counterfactual
        env.counterfactual = False
        best, best_score = None, -math.inf
        self.last_scores = {}
        try:
            for leg, u, v, ts in itertools.product(self.swing_legs(obs), self.grid, self.grid, self.swing_times):
                action = {"recover": 1, "leg": leg, "foothold": np.array([u, v], np.float32),
                          "swing_time": np.array([ts], np.float32)}
                score = self._score(action)
                self.rollouts += 1
                self.last_scores[(leg + 1, u, v, ts)] = score
                if score > best_score:
                    best, best_score = action, score
                env.load_state(state)
                env.np_random.bit_generator.state = rng_state
        finally:
            env.counterfactual = cf
        if best is None:       # every candidate fails: still act with the first one (documented)
            leg = self.swing_legs(obs)[0]
            best = {"recover": 1, "leg": leg, "foothold": np.zeros(2, np.float32),
                    "swing_time": np.array([self.swing_times[0]], np.float32)}
        return best
