"""hexatip_gym: tip-over detection and recovery of a 5 t hexapod on a tilting Stewart platform.

Importing the package registers the Gymnasium ids and, on a headless machine, picks an OpenGL backend
for MuJoCo's renderer (it must be chosen before ``mujoco`` is first imported).
"""
import os as _os

from hexatip_gym._gl import choose_headless_gl as _choose_headless_gl

_choose_headless_gl(_os.environ)

from gymnasium.envs.registration import register  # noqa: E402

__version__ = "0.1.0"

# step limits: a tick is 0.02 s (§5.1) and an episode lasts at most max_duration_s = 120 s; the env
# itself truncates (with its scores) at the limit, so an outer TimeLimit never cuts an episode short
MAX_EPISODE_STEPS = 6000
register(id="hexatip_gym/HexapodTip-v0", entry_point="hexatip_gym.envs:HexapodTipEnv",
         vector_entry_point="hexatip_gym.envs.vector_entry:make_tip_vec", max_episode_steps=MAX_EPISODE_STEPS)
register(id="hexatip_gym/HexapodWalk-v0", entry_point="hexatip_gym.envs.walk_env:HexapodWalkEnv",
         vector_entry_point="hexatip_gym.envs.vector_entry:make_walk_vec", max_episode_steps=MAX_EPISODE_STEPS)
register(id="hexatip_gym/HexapodTipDecision-v0", entry_point="hexatip_gym.envs.decision_env:HexapodTipDecisionEnv",
         max_episode_steps=1)      # one step = one recovery decision
register(id="hexatip_gym/HexapodTipMultiDecision-v0",
         entry_point="hexatip_gym.envs.multi_decision_env:HexapodTipMultiDecisionEnv",
         max_episode_steps=16)     # learning v2 (issue #13): one step = one decision, <= 2·max_recoveries
register(id="hexatip_gym/HexapodJobDecision-v0", entry_point="hexatip_gym.envs.job_decision:HexapodJobDecisionEnv",
         max_episode_steps=64)     # issue #22: one step = one decision tick (every 3 s; episodes <= 120 s -> <= 41)
