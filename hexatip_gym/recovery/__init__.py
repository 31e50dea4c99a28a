"""Tipping recovery geometry, paper §4.2: fitted ground, reachable region, eq. (15) timing, quintic."""
from hexatip_gym.recovery.ground import fit_plane, project_to_plane
from hexatip_gym.recovery.quintic import Quintic
from hexatip_gym.recovery.reachable import (NoReachableGround, ReachableRegion, reachable_region,
                                            reachable_region_for_leg)
from hexatip_gym.recovery.timing import adjustment_time, printed_eq15, time_to_zero_margin

__all__ = ["fit_plane", "project_to_plane", "Quintic", "NoReachableGround", "ReachableRegion",
           "reachable_region", "reachable_region_for_leg", "adjustment_time", "printed_eq15",
           "time_to_zero_margin"]
