"""Fixed (non-tilting) terrains for the walking experiment of §5.1: flat ground and the unilateral cliff.

A terrain is a set of axis-aligned boxes whose top faces are the walking surface (pure numpy here;
:func:`hexatip_gym.sim.model.build_mjcf` turns them into static box geoms of one body ``terrain``).

* ``flat``: one slab, top at z = 0.
* ``cliff`` (§5.1, "unilateral cliff terrain"): the ground ends on one side only.  Seen from above,
  the world is split at ``y = cliff_y``; on the cliff ``side`` ("right" = the −y side of a robot walking
  along +x, "left" = +y) the ground stops at ``x = cliff_x`` and continues ``cliff_depth`` lower; the
  other side is flat everywhere.  So a right leg that reaches beyond ``cliff_x`` steps into the void
  while the left legs keep their ground.  The paper gives neither the edge position nor the depth:
  both are scenario values (``configs/scenarios/cliff*.yaml``, provenance there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

X_RANGE = (-15.0, 60.0)   # assumed: ground extent along x (m): ≥ 60 s of walking at either step meaning
Y_HALF = 30.0             # assumed: ground half-width (m)
SLAB = 1.0                # assumed: slab thickness (m)
SIDES = ("right", "left")


@dataclass(frozen=True)
class Terrain:
    kind: str = "flat"
    cliff_x: float = 4.5
    cliff_side: str = "right"
    cliff_depth: float = 2.0
    cliff_y: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("flat", "cliff"):
            raise ValueError(f"Terrain.kind must be 'flat' or 'cliff', got {self.kind!r}")
        for name in ("cliff_x", "cliff_depth", "cliff_y"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"Terrain.{name} must be a finite number, got {v!r}")
        if self.cliff_side not in SIDES:
            raise ValueError(f"Terrain.cliff_side must be one of {SIDES}, got {self.cliff_side!r}")
        if self.kind == "cliff":
            if self.cliff_depth <= 0:
                raise ValueError(f"Terrain.cliff_depth must be > 0, got {self.cliff_depth}")
            if not X_RANGE[0] + 1.0 < self.cliff_x < X_RANGE[1] - 1.0:
                raise ValueError(f"Terrain.cliff_x must lie in ({X_RANGE[0] + 1}, {X_RANGE[1] - 1}) m, got {self.cliff_x}")
            if not abs(self.cliff_y) < Y_HALF - 1.0:
                raise ValueError(f"|Terrain.cliff_y| must be < {Y_HALF - 1} m, got {self.cliff_y}")

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """[(centre (3,), half-size (3,))] of the static boxes; top faces are the ground."""
        x0, x1 = X_RANGE

        def box(xa, xb, ya, yb, top):
            c = np.array([(xa + xb) / 2, (ya + yb) / 2, top - SLAB / 2])
            h = np.array([(xb - xa) / 2, (yb - ya) / 2, SLAB / 2])
            return c, h
        if self.kind == "flat":
            return [box(x0, x1, -Y_HALF, Y_HALF, 0.0)]
        yc = self.cliff_y
        if self.cliff_side == "right":
            safe, void = (yc, Y_HALF), (-Y_HALF, yc)
        else:
            safe, void = (-Y_HALF, yc), (yc, Y_HALF)
        return [box(x0, x1, *safe, 0.0),                        # the side that does not end
                box(x0, self.cliff_x, *void, 0.0),               # the cliff side, up to the edge
                box(self.cliff_x, x1, *void, -self.cliff_depth)]  # below the edge

    def height_at(self, x: float, y: float) -> float:
        """Ground height under (x, y) (world); −inf off the terrain."""
        best = -math.inf
        for c, h in self.boxes():
            if abs(x - c[0]) <= h[0] and abs(y - c[1]) <= h[1]:
                best = max(best, c[2] + h[2])
        return best

    def in_void(self, x: float, y: float) -> bool:
        """True where the ground lies below the top level (beyond the cliff edge)."""
        return self.height_at(x, y) < -1e-9
