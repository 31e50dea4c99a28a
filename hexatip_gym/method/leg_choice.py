"""Adjustment-leg selection when tipping — paper §2.2 (tipping axis) and §4.1 (Table II).

Everything is in the BODY frame {C} (x forward, y left, z up).  Legs 1, 2, 3 are left front → rear,
4, 5, 6 right front → rear (:class:`~hexatip_gym.params.RobotParams`).

* **Tipping axis (§2.2).**  "During destabilization, the robot rotates around the straight line formed
  by the feet of the two supporting legs – these two legs are the effective supporting legs.  The two
  effective support legs can be determined by the foot force in z direction": the two stance legs with
  the largest z force (:func:`hexatip_gym.method.fasm.effective_support_legs` computes them from forces).
* **Table II (§4.1)** maps a tipping axis of a tripod stance to the adjustment leg.  ERRATA E8: its
  labels a13, a35, a51 run counterclockwise but a24, a46, a62 clockwise for this layout, so an axis is
  an UNORDERED pair of legs here (``frozenset``).
* **The geometric rule** (:func:`geometric_leg`) generalises Table II to any stance set: among the swing
  legs, take the one whose reachable ground region (§4.2, :func:`reachable_region_for_leg`) holds a
  point lying farthest BEYOND the tipping axis — the largest signed in-plane distance on the far side
  of the axis from the support polygon.  That is the leg that can enlarge the support polygon most
  across the axis the body is rotating about, which is what Table II's choices do (the leg "opposite"
  the axis: the middle leg on the same side for a side axis, the corner leg outside a diagonal axis).
  For the side axes a13 / a46 the middle leg's *nominal* foothold lies 14–16 mm INSIDE the edge line
  (ERRATA, other facts: |y| 1.894 m vs 1.910 m for the corner feet), so "the swing leg whose foot is
  outside the edge" has no candidate; the reachable region of the middle leg still reaches beyond the
  edge (by ≈ 0.55 m for the default robot on level ground), so the largest signed distance — which may
  be small — decides, and it is the same leg as Table II.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hexatip_gym.method.foothold import axis_frame
from hexatip_gym.method.reachable import NoReachableGround, reachable_region_for_leg

__all__ = ["LegChoice", "TABLE_II", "choose_leg", "geometric_leg", "table_ii_leg",
           "tipping_axis_from_support"]

# Table II: tipping axis a_ij (unordered, ERRATA E8) → adjustment leg.
TABLE_II: dict[frozenset, int] = {
    frozenset({1, 3}): 2,
    frozenset({3, 5}): 6,
    frozenset({5, 1}): 4,
    frozenset({2, 4}): 1,
    frozenset({4, 6}): 5,
    frozenset({6, 2}): 3,
}

_LEGS = frozenset(range(1, 7))


def _leg(x, what: str = "leg") -> int:
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or int(x) not in _LEGS:
        raise ValueError(f"{what} must be an integer leg number in 1..6, got {x!r}")
    return int(x)


def _axis(tipping_axis) -> tuple[int, int]:
    try:
        legs = tuple(tipping_axis)
    except TypeError:
        raise ValueError(f"tipping axis must be a pair of legs, got {tipping_axis!r}") from None
    if len(legs) != 2:
        raise ValueError(f"tipping axis must be a pair of legs, got {tipping_axis!r}")
    i, j = (_leg(x, "tipping-axis leg") for x in legs)
    if i == j:
        raise ValueError(f"tipping axis needs two different legs, got {tipping_axis!r}")
    return i, j


def table_ii_leg(tipping_axis) -> int | None:
    """Table II adjustment leg for the axis (a pair of legs, either order — ERRATA E8), or ``None``
    when the axis is not in the table (non-tripod stances, or a pair that is not a tripod edge)."""
    return TABLE_II.get(frozenset(_axis(tipping_axis)))


def tipping_axis_from_support(effective_support_legs, stance_legs) -> tuple[int, int]:
    """§2.2: the tipping axis is the line through the feet of the two effective support legs.

    ``effective_support_legs``: either the two legs (e.g. from
    :func:`hexatip_gym.method.fasm.effective_support_legs`) or a mapping ``{leg: f_z}`` of stance-foot z
    forces, from which the two largest are taken (ties: the lower leg number).  Both must be stance
    legs, otherwise ``ValueError``.  Returns the pair sorted ascending (the axis is unordered, E8).
    """
    stance = {_leg(x, "stance leg") for x in stance_legs}
    if len(stance) < 2:
        raise ValueError(f"need at least two stance legs, got {stance_legs!r}")
    if isinstance(effective_support_legs, Mapping):
        fz = {_leg(k, "leg"): float(v) for k, v in effective_support_legs.items()}
        if len(fz) < 2 or not all(np.isfinite(list(fz.values()))):
            raise ValueError("need finite z forces of at least two legs")
        pair = tuple(sorted(fz, key=lambda k: (-fz[k], k))[:2])
    else:
        pair = effective_support_legs
    i, j = _axis(pair)
    missing = {i, j} - stance
    if missing:
        raise ValueError(f"effective support legs {sorted(missing)} are not stance legs {sorted(stance)}")
    return (i, j) if i < j else (j, i)


def _stance_feet(stance_feet_body) -> dict[int, np.ndarray]:
    if not isinstance(stance_feet_body, Mapping) or len(stance_feet_body) < 2:
        raise ValueError("stance_feet_body must map at least two stance legs to (3,) foot positions")
    out = {}
    for k, p in stance_feet_body.items():
        a = np.asarray(p, dtype=float).reshape(-1)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"foot of leg {k!r} must be a finite 3-vector, got {p!r}")
        out[_leg(k, "stance leg")] = a
    return out


def geometric_leg(stance_feet_body, swing_candidates, axis, robot, normal, point, rho, *,
                  interior_point=None) -> tuple[int, float]:
    """General adjustment-leg rule: the swing leg whose reachable region reaches farthest beyond the axis.

    ``stance_feet_body``: ``{leg: (3,)}`` stance feet (body frame); ``swing_candidates``: legs that may
    be adjusted (must not be stance legs); ``axis``: the tipping axis, a pair of stance legs (either
    order); ``robot``: :class:`~hexatip_gym.params.RobotParams`; ``normal``, ``point``: the fitted
    ground plane (e.g. :func:`hexatip_gym.method.ground.fit_plane` of the stance feet); ``rho``: the
    safety factor ϱ of eqs. (11)–(13); ``interior_point``: a point inside the support polygon that
    fixes "beyond" (default: the centroid of the stance feet — inside for any hull edge of a
    non-degenerate stance; pass the CoG for anything else).

    Score of a leg = max over its region's corners of the signed in-plane distance beyond the axis
    (the maximum of a linear function over the parallelogram region is at a corner), measured along
    the in-plane normal of the axis line pointing away from the interior, with the axis feet projected
    onto the plane along body z as in §4.2.  Legs with no reachable ground
    (:class:`NoReachableGround`) are skipped; if none is left, :class:`NoReachableGround` is raised.
    Ties (within 1e-9 m) go to the lower leg number.  Returns ``(leg, score)``.
    """
    feet = _stance_feet(stance_feet_body)
    i, j = _axis(axis)
    if i not in feet or j not in feet:
        raise ValueError(f"tipping axis {axis!r} must join two stance legs {sorted(feet)}")
    cands = [_leg(x, "swing candidate") for x in swing_candidates]
    if not cands:
        raise ValueError("no swing candidates")
    both = set(cands) & set(feet)
    if both:
        raise ValueError(f"swing candidates {sorted(both)} are stance legs")
    n = np.asarray(normal, dtype=float)
    q = np.asarray(point, dtype=float)
    g = (np.mean(np.stack(list(feet.values())), axis=0) if interior_point is None
         else np.asarray(interior_point, dtype=float))
    a, _, n_out = axis_frame(feet[i], feet[j], g, n, q)

    best_leg, best = None, -np.inf
    skipped = []
    for leg in sorted(set(cands)):
        try:
            region = reachable_region_for_leg(robot, leg, n, q, rho)
        except NoReachableGround as exc:
            skipped.append(f"leg {leg}: {exc}")
            continue
        s = float(np.max((region.corners() - a) @ n_out))
        if s > best + 1e-9:
            best_leg, best = leg, s
    if best_leg is None:
        raise NoReachableGround("no swing candidate reaches the ground: " + "; ".join(skipped))
    return best_leg, best


@dataclass(frozen=True)
class LegChoice:
    """Result of :func:`choose_leg`: the leg, the rule that actually decided ("table" or "geometric"),
    and the geometric score (signed distance beyond the axis, m; ``None`` when Table II decided)."""

    leg: int
    rule: str
    score: float | None = None
    helps: bool = True            # False: no swing leg can reach beyond the tipping edge ("no leg helps")


def choose_leg(rule: str, stance_feet_body, axis, robot, normal, point, rho, *,
               swing_candidates: Sequence[int] | None = None, interior_point=None) -> LegChoice:
    """Adjustment leg by ``rule``: "table" (Table II, §4.1) or "geometric" (:func:`geometric_leg`).

    ``swing_candidates`` defaults to every leg that is not in ``stance_feet_body``.  The "table" rule
    falls back to "geometric" when the axis is not in Table II (non-tripod stances, ERRATA E8 pairs
    aside) or when Table II's leg is not one of the swing candidates (e.g. it is in stance), because
    the table is only defined for the tripod gait; the returned ``rule`` says which one decided.
    """
    if rule not in ("table", "geometric"):
        raise ValueError(f"rule must be 'table' or 'geometric', got {rule!r}")
    feet = _stance_feet(stance_feet_body)
    i, j = _axis(axis)
    if i not in feet or j not in feet:
        raise ValueError(f"tipping axis {axis!r} must join two stance legs {sorted(feet)}")
    cands = (sorted(_LEGS - set(feet)) if swing_candidates is None
             else [_leg(x, "swing candidate") for x in swing_candidates])
    if rule == "table":
        leg = table_ii_leg((i, j))
        if leg is not None and leg in cands:
            return LegChoice(leg=leg, rule="table")
    leg, score = geometric_leg(feet, cands, (i, j), robot, normal, point, rho,
                               interior_point=interior_point)
    # every candidate's reachable ground lies on the support side of the tipping edge: moving a leg
    # cannot widen the support across it (e.g. stance {1,2,3,6} tipping about a13)
    return LegChoice(leg=leg, rule="geometric", score=score, helps=score > 0.0)
