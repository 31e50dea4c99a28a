"""Optimal foothold of the adjustment leg on its reachable region — paper §4.2, text after eq. (13)
and eq. (14).

Everything is in the BODY frame {C} (x forward, y left, z up), like §4.2.  The region is a
:class:`~hexatip_gym.method.reachable.ReachableRegion` (points H, L, R, A, B, C, D on the fitted
plane, boundary A-B-C-D in cyclic order).

The paper's rule, and how it is read here
-----------------------------------------
"The angle between the foot's reachable space boundary and the tipping axis is calculated.  If the
angle falls below the threshold value, the R or L point – whichever offers a shorter adjustment time
and a more considerable stability margin – [is] the target footing point.  Conversely, when the angle
exceeds the threshold, the distance from each boundary point of the reachable space to the tipping
axis is calculated, and the point with the largest distance becomes the chosen footing point.
Additionally, if point H lies on the tipping axis, the distances from points B and D, A and C, and L
and R to the tipping axis are equal.  In such cases, we prioritize selecting the point on the right
side of the tipping axis" (eq. 14).

1. **Tipping axis in the plane.**  The axis feet P_i, P_j are projected onto the fitted plane along
   body z (§4.2: "^cP_i represent the foot position projection onto the fitted terrain"; H is found
   along body z too), giving P'_i, P'_j.  Distances are measured *in the plane*, along the in-plane
   normal of the line P'_i P'_j (:func:`signed_distance_beyond_axis`).
2. **Distance = signed distance beyond the axis** (default ``metric="signed"``): positive on the far
   side of the axis from ``interior_point`` (the CoG / support polygon), negative inside.  The paper
   says just "distance to the tipping axis"; taken literally (unsigned) a point deep *inside* the
   polygon would win over one just outside it, which can never enlarge the support polygon (the
   purpose of §4.2: "maximizing the lever arm" against the tipping wrench).  The literal reading is
   kept as ``metric="unsigned"`` for comparison.  On the side axes a13 / a46 the whole region of the
   middle leg can lie almost inside the edge line (ERRATA, other facts: the nominal middle foothold is
   14–16 mm inside), so the largest signed distance may be small or negative — it is still the best
   available and is chosen.
3. **Angle test.**  The angle between each boundary segment (AB, BC, CD, DA) and the axis line is the
   acute angle between the two lines, in [0°, 90°].  "The" boundary of the rule is read as the
   *relevant* segment: the one lying farthest beyond the axis (largest signed distance of its
   midpoint; ties → the smaller angle).  Zero-length segments (a collapsed region side) are skipped.
4. **Angle below the threshold → R or L.**  "Shorter adjustment time and a more considerable
   stability margin" is implemented as: the one with the larger (signed) distance beyond the axis
   (stability margin), ties (within ``tol``) broken by the shorter straight-line swing distance from
   ``current_foot`` (adjustment time).  R and L lie on the line through H at zero x stroke, which is
   why they are the "fast" choice when a whole region side runs nearly parallel to the axis (then its
   end points A/B or C/D gain almost nothing in distance but cost x travel).
5. **Otherwise → the boundary point (A, B, C, D, L, R) with the largest distance.**  (A linear
   function over the parallelogram peaks at a corner, so L and R only win ties.)
6. **Ties and the right side, eq. (14).**  Ties in distance (within ``tol``) are broken by preferring
   the point on the RIGHT of the axis, Θ > 0 of :func:`side_of_axis`, then by the shorter swing
   distance, then by the label order A, B, C, D, L, R.  With the axis oriented counterclockwise
   (interior on the left, §2.2) the right side *is* the outside, so with the signed metric the
   paper's preference is automatically satisfied: in the symmetric case (H on the axis) the paired
   points B/D, A/C, L/R have equal *unsigned* distances, and the one the signed metric ranks first is
   exactly the one with Θ > 0.  With ``metric="unsigned"`` the pairs really tie and eq. (14) decides.

Eq. (14) — the side test
------------------------
Printed: ``Θ = r_{P'_i A} × r_{P'_j C} · z_C`` (the second vector's subscripts are garbled in the
source; "C" there is the frame superscript ^C).  A side test of A against the directed line
P'_i → P'_j with "Θ > 0 → right" is, exactly,

    Θ(p) = ((p − P'_i) × (P'_j − P'_i)) · z_C

(for p = (0, −1, 0) and the axis (0,0,0) → (1,0,0), i.e. p to the right when facing +x: Θ = +1).
P'_i is "the first support leg ... along the counterclockwise tipping axis": :func:`optimal_foothold`
orders the two axis feet so that ``interior_point`` is on the left (Θ(interior) < 0) before using it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hexatip_gym.method.ground import Z_AXIS, project_to_plane
from hexatip_gym.method.reachable import ReachableRegion

__all__ = ["DEFAULT_ANGLE_THRESHOLD_DEG", "FootholdChoice", "axis_frame", "optimal_foothold",
           "segment_axis_angles_deg", "side_of_axis", "signed_distance_beyond_axis"]

# The paper gives no value.  All six §5.2 target footholds lie at x = the coxa's x, i.e. on the L–R
# line through H (the "R or L" branch).  For the fore/aft axes a35, a51, a24, a62 of the default robot
# on level ground the relevant region side makes 32.1°–33.2° with the axis, so the paper's threshold
# must exceed ≈ 33.2° there; side axes give 0°.  45° ("closer to parallel than to perpendicular")
# reproduces the paper's R/L choice in all six cases.
DEFAULT_ANGLE_THRESHOLD_DEG = 45.0

_LABELS = ("A", "B", "C", "D", "L", "R")
_SEGMENTS = (("A", "B"), ("B", "C"), ("C", "D"), ("D", "A"))


def _vec(x, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be a finite 3-vector, got {x!r}")
    return a


def side_of_axis(p, p_i, p_j, z=Z_AXIS) -> float:
    """Eq. (14) side test: ``Θ = ((p − P_i) × (P_j − P_i)) · z``.

    Θ > 0: p lies to the RIGHT of the directed axis P_i → P_j seen from +z (the outside when the axis
    runs counterclockwise around the support polygon); Θ < 0: left; 0: on the line.  Θ is twice the
    signed area of the triangle (P_i, P_j, p) projected along z, i.e. ‖P_j − P_i‖ × (distance of p to
    the right of the line).  See the module docstring for the reading of the printed formula.
    """
    p, a, b, zz = (_vec(v, n) for v, n in ((p, "p"), (p_i, "p_i"), (p_j, "p_j"), (z, "z")))
    return float(np.cross(p - a, b - a) @ zz)


def axis_frame(p_i, p_j, interior_point, normal, plane_point) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project the axis feet and the interior point onto the plane (along body z) and return
    ``(P'_i, P'_j, n_out)`` with the axis ordered counterclockwise (interior on the left, seen from
    the plane normal's side) and ``n_out`` the unit in-plane normal of the axis line pointing AWAY from
    the interior.  Raises ``ValueError`` for a zero-length axis or an interior point on the axis line.
    """
    n = _vec(normal, "normal")
    n = n / np.linalg.norm(n)
    if n[2] < 0.0:
        n = -n
    q = _vec(plane_point, "plane_point")
    a, b, g = (project_to_plane(_vec(v, w), n, q) for v, w in
               ((p_i, "p_i"), (p_j, "p_j"), (interior_point, "interior_point")))
    d = b - a
    length = float(np.linalg.norm(d))
    if length < 1e-12:
        raise ValueError("the tipping axis has zero length (its two feet coincide on the plane)")
    d /= length
    left = np.cross(n, d)                      # in-plane, 90° counterclockwise from d about n
    s = float((g - a) @ left)
    if abs(s) < 1e-12:
        raise ValueError("interior_point lies on the tipping axis line: 'beyond' is undefined")
    if s < 0.0:                                # interior on the right: reverse to counterclockwise
        a, b, left = b, a, -left
    return a, b, -left


def signed_distance_beyond_axis(p, p_i, p_j, interior_point, normal, plane_point) -> float:
    """Signed in-plane distance of ``p`` from the tipping-axis line: > 0 beyond the axis (the side away
    from ``interior_point``), < 0 inside.  The axis and the interior point are projected onto the plane
    (``normal``, ``plane_point``) along body z; the distance is measured along the in-plane normal of
    the axis line (a point off the plane is measured by its in-plane component)."""
    a, _, n_out = axis_frame(p_i, p_j, interior_point, normal, plane_point)
    return float((_vec(p, "p") - a) @ n_out)


def _line_angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    c = abs(float(u @ v)) / (float(np.linalg.norm(u)) * float(np.linalg.norm(v)))
    return math.degrees(math.acos(min(1.0, c)))


def segment_axis_angles_deg(region: ReachableRegion, p_i, p_j, tol: float = 1e-12) -> dict[str, float]:
    """Acute angle (degrees, [0, 90]) between each boundary segment AB, BC, CD, DA and the axis line
    P_i P_j (both taken in the plane of the region; the axis is projected along body z).  A segment
    shorter than ``tol`` gets NaN."""
    n, q = region.normal, region.H
    a = project_to_plane(_vec(p_i, "p_i"), n, q)
    b = project_to_plane(_vec(p_j, "p_j"), n, q)
    d = b - a
    if np.linalg.norm(d) < 1e-12:
        raise ValueError("the tipping axis has zero length (its two feet coincide on the plane)")
    pts = _points(region)
    out = {}
    for s, e in _SEGMENTS:
        seg = pts[e] - pts[s]
        out[s + e] = math.nan if np.linalg.norm(seg) < tol else _line_angle_deg(seg, d)
    return out


def _points(region: ReachableRegion) -> dict[str, np.ndarray]:
    return {k: np.asarray(getattr(region, k), dtype=float) for k in _LABELS}


@dataclass(frozen=True, eq=False)
class FootholdChoice:
    """Result of :func:`optimal_foothold`.

    ``point`` (3,) body frame, on the region; ``label`` one of A, B, C, D, L, R; ``uv`` (2,) the
    region's (u, v) of the point (:meth:`ReachableRegion.uv`); ``distance_beyond_axis`` its signed
    in-plane distance beyond the axis (> 0 outside the polygon).  Diagnostics: ``branch`` ("LR" when
    the relevant segment was below the angle threshold, else "boundary"), ``segment`` and
    ``segment_angle_deg`` (the relevant segment and its angle with the axis), ``angles_deg`` (all four
    segments), ``theta`` (eq. (14) for the point, > 0 = right of the counterclockwise axis),
    ``distances`` (signed distance of every labelled point), ``axis`` (P'_i, P'_j counterclockwise).
    """

    point: np.ndarray
    label: str
    uv: np.ndarray
    distance_beyond_axis: float
    branch: str = ""
    segment: str = ""
    segment_angle_deg: float = math.nan
    angles_deg: dict = field(default_factory=dict)
    theta: float = math.nan
    distances: dict = field(default_factory=dict)
    axis: tuple = ()


def optimal_foothold(region: ReachableRegion, axis_p_i, axis_p_j, interior_point, current_foot,
                     angle_threshold_deg: float = DEFAULT_ANGLE_THRESHOLD_DEG, *,
                     metric: str = "signed", z=Z_AXIS, tol: float = 1e-9) -> FootholdChoice:
    """The §4.2 optimal foothold of the adjustment leg on ``region`` (see the module docstring).

    ``axis_p_i``, ``axis_p_j``: the two effective support feet (tipping axis, either order — ERRATA E8;
    they are projected onto the region's plane and ordered counterclockwise around
    ``interior_point``); ``interior_point``: a point inside the support polygon (e.g. the CoG or the
    stance-feet centroid) that says which side is "inside"; ``current_foot``: the adjustment foot's
    present position (only for the swing-distance tie-break); ``angle_threshold_deg``: the angle test
    (paper: "the threshold value", no number given; default 45°, see
    :data:`DEFAULT_ANGLE_THRESHOLD_DEG`); ``metric``: "signed" (default, distance beyond the axis) or
    "unsigned" (the paper's literal "distance to the tipping axis"); ``z``: z_C of eq. (14);
    ``tol``: distance tie tolerance [m].
    """
    if metric not in ("signed", "unsigned"):
        raise ValueError(f"metric must be 'signed' or 'unsigned', got {metric!r}")
    thr = float(angle_threshold_deg)
    if not (math.isfinite(thr) and 0.0 <= thr <= 90.0):
        raise ValueError(f"angle_threshold_deg must lie in [0, 90], got {angle_threshold_deg!r}")
    cur = _vec(current_foot, "current_foot")
    zz = _vec(z, "z")
    a, b, n_out = axis_frame(axis_p_i, axis_p_j, interior_point, region.normal, region.H)
    pts = _points(region)
    sd = {k: float((p - a) @ n_out) for k, p in pts.items()}
    theta = {k: side_of_axis(p, a, b, zz) for k, p in pts.items()}
    swing = {k: float(np.linalg.norm(p - cur)) for k, p in pts.items()}
    score = sd if metric == "signed" else {k: abs(v) for k, v in sd.items()}

    angles = segment_axis_angles_deg(region, a, b)
    # Relevant segment: farthest beyond the axis (signed distance of its midpoint), ties → smaller angle.
    segs = [(s + e, 0.5 * (sd[s] + sd[e]), angles[s + e]) for s, e in _SEGMENTS
            if not math.isnan(angles[s + e])]
    if segs:
        best = max(m for _, m, _ in segs)
        seg_name, _, seg_angle = min((x for x in segs if x[1] >= best - tol), key=lambda x: x[2])
    else:                                       # the region collapsed to a point
        seg_name, seg_angle = "", math.nan

    if segs and seg_angle < thr:
        branch, cands = "LR", ("L", "R")
    else:
        branch, cands = "boundary", _LABELS

    # Rank: larger score; ties (tol) → right side by eq. (14) → shorter swing → label order.
    top = max(score[k] for k in cands)
    tied = [k for k in cands if score[k] >= top - tol]
    label = min(tied, key=lambda k: (0 if theta[k] > 0.0 else 1, swing[k], _LABELS.index(k)))

    p = pts[label].copy()
    u, v, _ = region.uv(p)
    return FootholdChoice(point=p, label=label, uv=np.array([u, v]), distance_beyond_axis=sd[label],
                          branch=branch, segment=seg_name, segment_angle_deg=seg_angle,
                          angles_deg=angles, theta=theta[label], distances=sd, axis=(a, b))
