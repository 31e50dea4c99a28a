"""Adjustment time of the swing leg, paper §4.2, eq. (15), with ERRATA E4.

Printed eq. (15)::

    t_s = ϰ (−v_s + √(v_s² − 4 a_s ξ_f)) / (2 a_s),   0 < ϰ < 1

It is the "+" root of ``a t² + v t + ξ = 0`` — a_s used as the t² coefficient (the kinematic model
is ``ξ + v t + ½ a t²``) and the root chosen by sign alone.  With the margin falling (v < 0) and its
fall decelerating (a < 0) it is negative; with a > 0 it is the later crossing or NaN (ERRATA E4).

Consistent reading (E4): the margin S(t) = ξ + Ṡ t + ½ S̈ t² is predicted to reach zero at the
*smallest positive root*; the leg gets a fraction ϰ of that time.  Units: degrees and seconds.
"""
from __future__ import annotations

import math

__all__ = ["time_to_zero_margin", "adjustment_time", "printed_eq15"]


def time_to_zero_margin(xi_deg: float, rate_deg_s: float, acc_deg_s2: float, eps: float = 1e-9) -> float:
    """Smallest t > 0 with ξ + Ṡ t + ½ S̈ t² = 0 (ERRATA E4).

    * ξ ≤ 0: the margin is already gone — 0.0 (no time left; the caller acts at once).
    * |S̈| ≤ eps: linear model, −ξ/Ṡ when Ṡ < 0, ∞ otherwise.
    * no positive real root (margin never predicted to reach zero): ∞.
    """
    xi, v, a = float(xi_deg), float(rate_deg_s), float(acc_deg_s2)
    if not all(math.isfinite(x) for x in (xi, v, a)):
        raise ValueError("time_to_zero_margin needs finite inputs")
    if xi <= 0.0:
        return 0.0
    if abs(a) <= eps:
        return -xi / v if v < 0.0 else math.inf
    half_a = 0.5 * a
    disc = v * v - 4.0 * half_a * xi          # = Ṡ² − 2 S̈ ξ
    if disc < 0.0:
        return math.inf
    # Numerically stable pair of roots of half_a t² + v t + xi (no cancellation).
    q = -0.5 * (v + math.copysign(math.sqrt(disc), v if v != 0.0 else 1.0))
    roots = [q / half_a]
    if q != 0.0:
        roots.append(xi / q)
    pos = [t for t in roots if t > 0.0]
    return min(pos) if pos else math.inf


def adjustment_time(xi: float, rate: float, acc: float, varkappa: float, t_min: float, t_max: float) -> float:
    """Eq. (15) as corrected (E4): ``clip(ϰ · time_to_zero_margin(ξ, Ṡ, S̈), t_min, t_max)``.

    ϰ ∈ (0, 1) as in the paper; the clip keeps the swing physically executable (t_min) and finite
    when the margin is not predicted to vanish (t_max).
    """
    k = float(varkappa)
    if not 0.0 < k < 1.0:
        raise ValueError(f"varkappa must lie in (0, 1) (eq. 15), got {varkappa}")
    if not (math.isfinite(t_min) and math.isfinite(t_max) and 0.0 <= t_min <= t_max):
        raise ValueError(f"need finite 0 <= t_min <= t_max, got {t_min}, {t_max}")
    t = k * time_to_zero_margin(xi, rate, acc)
    return float(min(max(t, t_min), t_max))


def printed_eq15(xi: float, rate: float, acc: float, varkappa: float = 1.0) -> float:
    """Eq. (15) exactly as printed (NaN for a negative discriminant, ±inf/NaN for a_s = 0).

    Kept only for the regression test that tells it from :func:`time_to_zero_margin` (ERRATA E4).
    """
    disc = rate * rate - 4.0 * acc * xi
    if disc < 0.0:
        return math.nan
    num = -rate + math.sqrt(disc)
    if acc == 0.0:
        return math.copysign(math.inf, num) * varkappa if num != 0.0 else math.nan
    return varkappa * num / (2.0 * acc)
