"""A plug-in detector: ``hexatip-evaluate --detectors examples.custom_detector:make,fasm --suite paper6``
(the detection track), or ``--policy "detect:examples.custom_detector:make+paper"`` (it triggers the
paper's recovery).

``make(obs_names, robot, dt, **kw)`` is the factory — the call the built-in detectors get — and returns an
object with the protocol of :class:`hexatip_gym.detectors.Detector`: ``name``, ``threshold``, ``reset()``,
``update(obs) -> score`` (higher = tipping more likely; it fires on the first tick with score >= threshold)
and optionally ``time_to_fall()``.  This one fires on a fast-falling margin estimate: the score is the
drop of the FASM estimate over the last ``window`` ticks, in degrees per second.
"""
from __future__ import annotations

from collections import deque


class MarginRateDetector:
    name = "margin-rate"

    def __init__(self, obs_names, robot, dt, threshold: float = 8.0, window: int = 10):
        self.i_margin = list(obs_names).index("fasm_est_deg")
        self.dt, self.threshold = float(dt), float(threshold)
        self.history = deque(maxlen=window)

    def reset(self):
        self.history.clear()

    def update(self, obs) -> float:
        self.history.append(float(obs[self.i_margin]))
        if len(self.history) < 2:
            return 0.0
        return (self.history[0] - self.history[-1]) / ((len(self.history) - 1) * self.dt)


def make(obs_names, robot, dt, **kw):
    return MarginRateDetector(obs_names, robot, dt, **kw)
