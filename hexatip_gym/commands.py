"""The recovery command: the action of HexapodTip-v0 / HexapodWalk-v0, its space, its parsing, and the
one no-op command.

``Dict(recover=Discrete(2), leg=Discrete(6), foothold=Box(-1, 1, (2,)), swing_time=Box(0.2, 4.0, (1,)))``:
``recover = 1`` swings leg ``leg + 1`` to the foothold ``(u, v)`` of its reachable region on the fitted
ground (§4.2) along a quintic in ``swing_time`` seconds; ``recover = 0`` does nothing.

Posture extension (optional keys, issue #13; ``action_space(posture=True)`` advertises them, and
:func:`parse_action` accepts them in either space; absent keys take the defaults of :data:`POSTURE_DEFAULTS`):

* ``posture = Discrete(2)``: 1 changes the stance controller's posture reference (eq. 16) to the body
  offset given by the two keys below, ramped smoothly (quintic) over ``posture_time`` seconds;
* ``shift = Box(-SHIFT_MAX, SHIFT_MAX, (2,))``: the body (and with it the CoG) moved over the stance
  feet by (dx, dy) metres in the body frame (absolute, relative to the episode's start posture);
* ``lower = Box(0, LOWER_MAX, (1,))``: the body lowered by this many metres (absolute);
* ``posture_time = Box(0.2, 4.0, (1,))``: the ramp's duration (s).

A posture command may come alone (``recover = 0, posture = 1``) or with a leg move (both); the env
scales the offset down to the largest fraction that keeps every stance foot reachable.

Gait extension (optional key, issue #22; ``action_space(gait=True)`` advertises it, :func:`parse_action`
accepts it in either space): ``gait = Discrete(3)``: 0 carries on, 1 (:data:`GAIT_STOP`) stops the
robot's gait where it stands (a command: it counts against ``max_recoveries`` and is the episode's
trigger if it comes first; swinging legs hold where they are), 2 (:data:`GAIT_RESUME`) restarts a
stopped gait from the stance the robot stands in (not a command against tipping: counted apart, as
``n_resumes``).  A leg command stops the gait too.  Where the robot has no gait (``job: hold``) both are
refused (``info["action_rejected"]``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

SWING_TIME_RANGE = (0.2, 4.0)
ACTION_KEYS = frozenset({"recover", "leg", "foothold", "swing_time"})
SHIFT_MAX = 0.5        # m; assumed: within the feet's ±0.6 m x travel (qx_range) and the θ range sideways
LOWER_MAX = 0.3        # m; assumed: held swing feet (0.5 m above the ground) keep 0.2 m of clearance
POSTURE_TIME_RANGE = (0.2, 4.0)
POSTURE_KEYS = frozenset({"posture", "shift", "lower", "posture_time"})
GAIT_KEY = "gait"
GAIT_KEEP, GAIT_STOP, GAIT_RESUME = 0, 1, 2
_ALL_KEYS = ACTION_KEYS | POSTURE_KEYS | {GAIT_KEY}


def posture_defaults() -> dict:
    return {"posture": 0, "shift": np.zeros(2, dtype=np.float32), "lower": np.zeros(1, dtype=np.float32),
            "posture_time": np.array([1.0], dtype=np.float32)}


POSTURE_DEFAULTS = posture_defaults()


def action_space(posture: bool = False, gait: bool = False) -> spaces.Dict:
    d = {
        "recover": spaces.Discrete(2),
        "leg": spaces.Discrete(6),
        "foothold": spaces.Box(-1.0, 1.0, (2,), dtype=np.float32),
        "swing_time": spaces.Box(*SWING_TIME_RANGE, (1,), dtype=np.float32),
    }
    if posture:
        d.update({"posture": spaces.Discrete(2),
                  "shift": spaces.Box(-SHIFT_MAX, SHIFT_MAX, (2,), dtype=np.float32),
                  "lower": spaces.Box(0.0, LOWER_MAX, (1,), dtype=np.float32),
                  "posture_time": spaces.Box(*POSTURE_TIME_RANGE, (1,), dtype=np.float32)})
    if gait:
        d[GAIT_KEY] = spaces.Discrete(3)
    return spaces.Dict(d)


def noop() -> dict:
    """A fresh no-op action (``recover = 0``; the other fields are ignored)."""
    return {"recover": 0, "leg": 0, "foothold": np.zeros(2, dtype=np.float32),
            "swing_time": np.array([1.0], dtype=np.float32)}


NOOP = noop()   # shared read-only instance for policies that return it as is


@dataclass(frozen=True)
class RecoveryCommand:
    leg: int | None               # 0..5 (leg leg + 1); None: a posture-only command
    foothold: np.ndarray          # (u, v) ∈ [-1, 1]²
    swing_time: float             # s
    clipped: tuple[str, ...] = ()  # Box fields that were out of range and clipped (Gymnasium's Box convention)
    posture: np.ndarray | None = None   # (3,) body offset over the feet (dx, dy, dz = −lower), m; None: unchanged
    posture_time: float = 1.0     # s
    gait: int = GAIT_KEEP         # GAIT_STOP / GAIT_RESUME (issue #22)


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
    vals, clipped = _box_values(name, x, shape, lo, hi)
    return np.array(vals, dtype=float).reshape(shape), clipped


def _box_values(name: str, x, shape: tuple[int, ...], lo: float, hi: float) -> tuple[list, bool]:
    """:func:`_box`'s checks and clipping on Python floats (a Box here has 1 or 2 entries: numpy's
    per-call overhead would be most of a no-op tick's parsing): (the clipped values, clipped?)."""
    try:
        a = x if type(x) is np.ndarray else np.asarray(x)
    except Exception as e:                  # noqa: BLE001 — ragged sequences and the like
        raise ValueError(f"action[{name!r}] is not an array: {e}") from None
    if a.dtype.kind not in "iuf":
        raise ValueError(f"action[{name!r}] must be real numbers, got dtype {a.dtype} ({x!r})")
    if a.shape != shape:
        raise ValueError(f"action[{name!r}] must have shape {shape}, got {a.shape}")
    vals = [float(v) for v in a.ravel().tolist()]      # exactly a.astype(float)
    out, clipped = [], False
    for v in vals:
        if not math.isfinite(v):
            raise ValueError(f"action[{name!r}] contains NaN/inf: {x!r}")
        c = min(max(v, lo), hi)             # np.clip on a finite value
        clipped = clipped or c != v
        out.append(c)
    return out, clipped


def parse_action(action) -> RecoveryCommand | None:
    """The command in ``action``, or ``None`` for ``recover = 0``.

    Wrong keys, types, shapes or NaN raise ``ValueError``; finite values outside a Box are clipped to it
    (Gymnasium's convention for Box actions) and named in :attr:`RecoveryCommand.clipped`.  The posture
    keys (:data:`POSTURE_KEYS`) are optional."""
    keys = set(action) if isinstance(action, dict) else None
    if keys is None or not ACTION_KEYS <= keys <= _ALL_KEYS:
        raise ValueError(f"action must be a dict with keys {sorted(ACTION_KEYS)} (and optionally "
                         f"{sorted(POSTURE_KEYS)}, {GAIT_KEY!r}), got {action!r}")
    rec = _index("recover", action["recover"], 2)
    leg = _index("leg", action["leg"], 6)
    if rec == 0 and len(keys) == 4:
        # the no-op of (nearly) every tick: the same checks, without building the unused arrays
        _box_values("foothold", action["foothold"], (2,), -1.0, 1.0)
        _box_values("swing_time", action["swing_time"], (1,), *SWING_TIME_RANGE)
        return None
    uv, c1 = _box("foothold", action["foothold"], (2,), -1.0, 1.0)
    ts, c2 = _box("swing_time", action["swing_time"], (1,), *SWING_TIME_RANGE)
    flags = [("foothold", c1), ("swing_time", c2)]
    posture, pt = None, 1.0
    if POSTURE_KEYS & keys:
        a = {**POSTURE_DEFAULTS, **action}
        if _index("posture", a["posture"], 2):
            sh, c3 = _box("shift", a["shift"], (2,), -SHIFT_MAX, SHIFT_MAX)
            lo, c4 = _box("lower", a["lower"], (1,), 0.0, LOWER_MAX)
            tp, c5 = _box("posture_time", a["posture_time"], (1,), *POSTURE_TIME_RANGE)
            posture, pt = np.array([sh[0], sh[1], -lo[0]]), float(tp[0])
            flags += [("shift", c3), ("lower", c4), ("posture_time", c5)]
    gait = _index(GAIT_KEY, action[GAIT_KEY], 3) if GAIT_KEY in keys else GAIT_KEEP
    if rec == 0 and posture is None and gait == GAIT_KEEP:
        return None
    clipped = tuple(n for n, c in flags if c)
    return RecoveryCommand(leg if rec else None, uv, float(ts[0]), clipped, posture, pt, gait)
