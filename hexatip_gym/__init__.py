"""hexatip_gym: tip-over detection and recovery of a 5 t hexapod on a tilting Stewart platform.

Importing the package registers the Gymnasium ids (nothing else happens here).
"""
from gymnasium.envs.registration import register

__version__ = "0.1.0"

register(id="hexatip_gym/HexapodTip-v0", entry_point="hexatip_gym.envs:HexapodTipEnv")
