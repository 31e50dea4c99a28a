"""The recovery command: the action of HexapodTip-v0 / HexapodWalk-v0, its space, its parsing, and the
one no-op command.

``Dict(recover=Discrete(2), leg=Discrete(6), foothold=Box(-1, 1, (2,)), swing_time=Box(0.2, 4.0, (1,)))``:
``recover = 1`` swings leg ``leg + 1`` to the foothold ``(u, v)`` of its reachable region on the fitted
ground (§4.2) along a quintic in ``swing_time`` seconds; ``recover = 0`` does nothing.
"""
from __future__ import annotations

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
    leg: int                      # 0..5 (leg leg + 1)
    foothold: np.ndarray          # (u, v) ∈ [-1, 1]²
    swing_time: float             # s
    clipped: tuple[str, ...] = ()  # Box fields that were out of range and clipped (Gymnasium's Box convention)


def _index(name: str, x, n: int) -> int:
    """A Discrete(n) value: a Python or numpy integer, or a one-element integer array."""
    if isinstance(x, np.ndarray):
        if x.size != 1 or x.dtype.kind not in "iu":
            raise ValueError(f"action[{name!r}] must be an integer in 0..{n - 1}, got {x!r}")
        x = x.reshape(()).item()
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)):
        raise ValueError(f"action[{name!r}] must be an integer in 0..{n - 1}, got {x!r} ({type(x).__name__})")
    if not 0 <= x < n:
        raise ValueError(f"action[{name!r}] = {x} out of range 0..{n - 1}")
    return int(x)


def _box(name: str, x, shape: tuple[int, ...], lo: float, hi: float) -> tuple[np.ndarray, bool]:
    """A Box value of exactly ``shape``, real and finite; out-of-range values are clipped (and flagged)."""
    try:
        a = np.asarray(x)
    except Exception as e:                  # noqa: BLE001 — ragged sequences and the like
        raise ValueError(f"action[{name!r}] is not an array: {e}") from None
    if a.dtype.kind not in "iuf":
        raise ValueError(f"action[{name!r}] must be real numbers, got dtype {a.dtype} ({x!r})")
    if a.shape != shape:
        raise ValueError(f"action[{name!r}] must have shape {shape}, got {a.shape}")
    a = a.astype(float)
    if not np.isfinite(a).all():
        raise ValueError(f"action[{name!r}] contains NaN/inf: {x!r}")
    c = np.clip(a, lo, hi)
    return c, bool((c != a).any())


def parse_action(action) -> RecoveryCommand | None:
    """The command in ``action``, or ``None`` for ``recover = 0``.

    Wrong keys, types, shapes or NaN raise ``ValueError``; finite values outside a Box are clipped to it
    (Gymnasium's convention for Box actions) and named in :attr:`RecoveryCommand.clipped`."""
    if not isinstance(action, dict) or set(action) != ACTION_KEYS:
        raise ValueError(f"action must be a dict with keys {sorted(ACTION_KEYS)}, got {action!r}")
    rec = _index("recover", action["recover"], 2)
    leg = _index("leg", action["leg"], 6)
    uv, c1 = _box("foothold", action["foothold"], (2,), -1.0, 1.0)
    ts, c2 = _box("swing_time", action["swing_time"], (1,), *SWING_TIME_RANGE)
    if rec == 0:
        return None
    clipped = tuple(n for n, c in (("foothold", c1), ("swing_time", c2)) if c)
    return RecoveryCommand(leg, uv, float(ts[0]), clipped)
