"""Fitted ground plane, paper §4.2: "The terrain is fitted using a linear least squares method [34]".

Everything is in the BODY frame {C} (x forward, y left, z up), as the paper does for §4.2.

The plane is fitted as the graph ``z = a x + b y + c`` (linear least squares over the contact
points, ref. [34]); its unit normal is ``(−a, −b, 1)/‖·‖`` so that ``normal·z > 0`` always — the
ground lies "below" the robot and a point is projected onto it along body z (§4.2: "B_i is
projected onto the ground along the z axis of the body frame to determine point H").

Degenerate input — exactly two points, or points whose (x, y) projections are collinear, so that
``[x y 1]`` has rank 2 and the least-squares slope across the line is undetermined — falls back to
the plane that *contains* the (least-squares) line through the points and whose normal is closest to
+z, i.e. the plane that is level across the line.  For two points it contains both exactly.  This is
the minimum-gradient member of the family of least-squares solutions; it is what "assume the ground
is level where we have no information" means.  Fewer than two distinct (x, y) locations cannot fix
any plane with ``normal·z > 0`` and raise ``ValueError``.
"""
from __future__ import annotations

import math

import numpy as np

from hexatip_gym._np import ALL
from hexatip_gym.kernel.stance import plane_lsq

Z_AXIS = np.array([0.0, 0.0, 1.0])

# Relative threshold on the second singular value of the centred (x, y) cloud below which the cloud
# is treated as collinear (rank-deficient [x y 1]).
_COLLINEAR_RTOL = 1e-9


def _normal_from_gradient(a: float, b: float) -> np.ndarray:
    n = np.array([-a, -b, 1.0])
    return n / math.sqrt(n.dot(n))      # = np.linalg.norm(n) (its own formula), without its wrapper


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane ``z = a x + b y + c`` through ``points`` (k, 3), k ≥ 2.

    Returns ``(normal, point_on_plane)``: ``normal`` is unit with ``normal·z > 0``; the point is the
    centroid's (x, y) lifted onto the plane (for a least-squares fit with intercept the centroid lies
    on the plane, so this is the centroid itself up to rounding).  See the module docstring for the
    two-point / collinear fallback.
    """
    p = points if type(points) is np.ndarray and points.dtype == np.float64 else np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (k, 3), got shape {p.shape}")
    k = p.shape[0]
    if k >= 3:
        # Fast path (every control tick): the centred 2×2 normal equations in closed form, when the
        # (x, y) cloud is clearly not collinear — the same least-squares solution as the general path
        # below (compiled: hexatip_gym.kernel.stance.plane_lsq; it declines non-finite points too)
        if not p.flags.c_contiguous:
            p = np.ascontiguousarray(p)
        out = np.empty(6)
        if plane_lsq(p, out):
            return out[:3], out[3:]
    if k < 2:
        raise ValueError("fit_plane needs at least 2 points")
    if not ALL(np.isfinite(p), None):
        raise ValueError("points must be finite")
    # p.mean(axis=0) without its Python wrapper: numpy's mean is this sum / k
    centroid = np.add.reduce(p, axis=0)
    centroid /= k
    d = p - centroid
    dxy = d[:, :2]
    # Singular values of the centred (x, y) cloud decide whether [x y 1] has full column rank.
    _, sv, vt = np.linalg.svd(dxy, full_matrices=False)
    scale = max(sv[0], 1e-300)
    if sv[0] <= 1e-12 * max(1.0, float(np.abs(p[:, :2]).max())):
        raise ValueError("all points share one (x, y) location: no plane with normal·z > 0 fits them")
    if p.shape[0] >= 3 and sv.shape[0] >= 2 and sv[1] > _COLLINEAR_RTOL * scale:
        # Regular case: centred normal equations of z = a x + b y + c (the intercept is eliminated
        # by centring, which also makes the result independent of the order of the points).
        grad, *_ = np.linalg.lstsq(dxy, d[:, 2], rcond=None)
        a, b = float(grad[0]), float(grad[1])
    else:
        # Degenerate: (x, y) collinear along the unit direction e.  Fit z = m t + c along the line
        # (least squares in the vertical plane holding the points) and take the plane through that
        # line that is level across it: gradient m e, i.e. normal closest to +z.
        e = vt[0]
        t = dxy @ e
        m = float(t @ d[:, 2] / (t @ t))
        a, b = m * float(e[0]), m * float(e[1])
    z0 = centroid[2]  # = a x̄ + b ȳ + c for the centred fit
    return _normal_from_gradient(a, b), np.array([centroid[0], centroid[1], z0])


def project_to_plane(p: np.ndarray, normal: np.ndarray, point: np.ndarray,
                     along: np.ndarray = Z_AXIS) -> np.ndarray:
    """Project ``p`` ((3,) or (k, 3)) onto the plane (normal, point) along the direction ``along``.

    §4.2 projects along the body z axis (the default), not along the plane normal.  Raises
    ``ValueError`` when ``along`` is parallel to the plane.
    """
    n = np.asarray(normal, dtype=float)
    q = np.asarray(point, dtype=float)
    w = np.asarray(along, dtype=float)
    denom = float(n @ w)
    if abs(denom) < 1e-12 * np.linalg.norm(n) * np.linalg.norm(w):
        raise ValueError("projection direction is parallel to the plane")
    pp = np.asarray(p, dtype=float)
    t = ((q - pp) @ n) / denom
    return pp + np.multiply.outer(t, w) if pp.ndim > 1 else pp + t * w
