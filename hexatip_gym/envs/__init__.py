from .tip_env import HexapodTipEnv

__all__ = ["HexapodTipEnv"]
