"""A plug-in policy: ``hexatip-evaluate --policy examples.custom_policy:make --suite paper6``.

``make(env, **kw)`` is the factory; it returns an object with ``reset(seed=None)`` and ``act(obs)``, the
interface of every built-in baseline.  This one is the simplest useful rule: when the robot's own FASM
estimate drops under 15°, swing the first swing-ready leg to the centre of its reachable region once.
"""
from __future__ import annotations

from hexatip_gym.commands import NOOP


class LowMarginPolicy:
    name = "low-margin"

    def __init__(self, env, margin_deg: float = 15.0):
        names = env.unwrapped.obs_names              # the observation's layout (hexatip_gym/envs/obs.py)
        self.i_margin = names.index("fasm_est_deg")
        self.i_stance = [names.index(f"stance{k}") for k in range(1, 7)]
        self.margin_deg = margin_deg
        self.done = False

    def reset(self, seed=None):
        self.done = False

    def act(self, obs):
        swing = [k for k, i in enumerate(self.i_stance) if obs[i] < 0.5]   # legs held up
        if self.done or obs[self.i_margin] >= self.margin_deg or not swing:
            return NOOP
        self.done = True                             # one adjustment, as in the paper
        return {"recover": 1, "leg": swing[0], "foothold": [0.0, 0.0], "swing_time": [0.8]}


def make(env, **kw):
    return LowMarginPolicy(env, **kw)
