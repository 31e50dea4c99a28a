"""Tipping recovery, paper §4: adjustment-leg choice (§4.1, Table II), fitted ground, reachable region
and optimal foothold (§4.2, eqs. 10–14), eq. (15) timing, quintic swing."""
from hexatip_gym.method.foothold import (DEFAULT_ANGLE_THRESHOLD_DEG, FootholdChoice, axis_frame,
                                           optimal_foothold, segment_axis_angles_deg, side_of_axis,
                                           signed_distance_beyond_axis)
from hexatip_gym.method.ground import fit_plane, project_to_plane
from hexatip_gym.method.leg_choice import (TABLE_II, LegChoice, choose_leg, geometric_leg, table_ii_leg,
                                             tipping_axis_from_support)
from hexatip_gym.method.quintic import Quintic
from hexatip_gym.method.reachable import (NoReachableGround, ReachableRegion, reachable_region,
                                            reachable_region_for_leg)
from hexatip_gym.method.timing import adjustment_time, printed_eq15, time_to_zero_margin

__all__ = ["DEFAULT_ANGLE_THRESHOLD_DEG", "FootholdChoice", "axis_frame", "optimal_foothold",
           "segment_axis_angles_deg", "side_of_axis", "signed_distance_beyond_axis", "fit_plane",
           "project_to_plane", "TABLE_II", "LegChoice", "choose_leg", "geometric_leg", "table_ii_leg",
           "tipping_axis_from_support", "Quintic", "NoReachableGround", "ReachableRegion", "reachable_region",
           "reachable_region_for_leg", "adjustment_time", "printed_eq15", "time_to_zero_margin"]
