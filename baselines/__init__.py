"""Scripted policies acting through HexapodTip-v0's recovery-command action (observation only; the
oracle is privileged: it uses the simulator's snapshots)."""
from .policies import (POLICIES, NonePolicy, RandomPolicy, ThresholdPolicy, available_policies, check_policy, is_known,
                       make_policy)

__all__ = ["POLICIES", "NonePolicy", "RandomPolicy", "ThresholdPolicy", "available_policies", "check_policy", "is_known",
           "make_policy"]
