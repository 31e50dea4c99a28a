"""The recovery command: the action of HexapodTip-v0 / HexapodWalk-v0, its space, its parsing, and the
one no-op command.

``Dict(recover=Discrete(2), leg=Discrete(6), foothold=Box(-1, 1, (2,)), swing_time=Box(0.2, 4.0, (1,)))``:
``recover = 1`` swings leg ``leg + 1`` to the foothold ``(u, v)`` of its reachable region on the fitted
ground (§4.2) along a quintic in ``swing_time`` seconds; ``recover = 0`` does nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

SWING_TIME_RANGE = (0.2, 4.0)
ACTION_KEYS = frozenset({"recover", "leg", "foothold", "swing_time"})


def action_space() -> spaces.Dict:
    return spaces.Dict({
        "recover": spaces.Discrete(2),
        "leg": spaces.Discrete(6),
        "foothold": spaces.Box(-1.0, 1.0, (2,), dtype=np.float32),
        "swing_time": spaces.Box(*SWING_TIME_RANGE, (1,), dtype=np.float32),
    })


def noop() -> dict:
    """A fresh no-op action (``recover = 0``; the other fields are ignored)."""
    return {"recover": 0, "leg": 0, "foothold": np.zeros(2, dtype=np.float32),
            "swing_time": np.array([1.0], dtype=np.float32)}


NOOP = noop()   # shared read-only instance for policies that return it as is


@dataclass(frozen=True)
class RecoveryCommand:
    leg: int                 # 0..5 (leg leg + 1)
    foothold: np.ndarray     # (u, v) ∈ [-1, 1]²
    swing_time: float        # s


def parse_action(action) -> RecoveryCommand | None:
    """The command in ``action``, or ``None`` for ``recover = 0``; a malformed action raises ``ValueError``."""
    try:
        if set(action) != ACTION_KEYS:
            raise KeyError
        rec = action["recover"]
        leg = action["leg"]
        rec = int(rec) if isinstance(rec, (int, np.integer)) else int(np.asarray(rec).item())
        leg = int(leg) if isinstance(leg, (int, np.integer)) else int(np.asarray(leg).item())
        uv = np.asarray(action["foothold"], dtype=float).reshape(2)
        ts = float(np.asarray(action["swing_time"], dtype=float).reshape(1)[0])
    except KeyError:
        raise ValueError(f"action must be a dict with keys {sorted(ACTION_KEYS)}, got {action!r}") from None
    except (TypeError, ValueError, AttributeError) as e:
        raise ValueError(f"malformed action {action!r}: {e}") from None
    u, v = float(uv[0]), float(uv[1])
    if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(ts)):
        raise ValueError(f"action contains NaN/inf: {action!r}")
    if rec not in (0, 1) or not 0 <= leg <= 5:
        raise ValueError(f"action out of range: recover={rec} (0|1), leg={leg} (0..5)")
    if abs(u) > 1 + 1e-6 or abs(v) > 1 + 1e-6 or not SWING_TIME_RANGE[0] - 1e-6 <= ts <= SWING_TIME_RANGE[1] + 1e-6:
        raise ValueError(f"action out of range: foothold {uv} must lie in [-1,1]², swing_time {ts} in {SWING_TIME_RANGE}")
    if rec == 0:
        return None
    return RecoveryCommand(leg, uv, ts)
