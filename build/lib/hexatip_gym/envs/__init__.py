from hexatip_gym.envs.tip_env import HexapodTipEnv

__all__ = ["HexapodTipEnv"]
