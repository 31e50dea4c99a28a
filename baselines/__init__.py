"""Scripted policies acting through HexapodTip-v0's recovery-command action (observation only)."""
from .policies import POLICIES, NonePolicy, RandomPolicy, ThresholdPolicy, make_policy

__all__ = ["POLICIES", "NonePolicy", "RandomPolicy", "ThresholdPolicy", "make_policy"]
