"""The ``vector_entry_point`` of the ids (``gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point", num_workers=W, **env_kwargs)``): one process (vector.py) or W
worker processes, each stepping a block of the robots in vector.py's env (sharded.py)."""
from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv


def _make(kind: str, num_envs: int, num_workers: int, kwargs: dict) -> VectorEnv:
    if isinstance(num_workers, bool) or not isinstance(num_workers, (int, np.integer)) or num_workers < 1:
        raise ValueError(f"num_workers must be a positive integer, got {num_workers!r}")
    if num_workers > 1:
        from hexatip_gym.envs.sharded import HexapodShardedVectorEnv
        return HexapodShardedVectorEnv(kind, num_envs, num_workers, **kwargs)
    from hexatip_gym.envs.vector import HexapodVectorEnv, env_class
    return HexapodVectorEnv(env_class(kind), num_envs, **kwargs)


def make_tip_vec(num_envs: int = 1, num_workers: int = 1, **kwargs: Any) -> VectorEnv:
    """``vector_entry_point`` of hexatip_gym/HexapodTip-v0."""
    return _make("tip", num_envs, num_workers, kwargs)


def make_walk_vec(num_envs: int = 1, num_workers: int = 1, **kwargs: Any) -> VectorEnv:
    """``vector_entry_point`` of hexatip_gym/HexapodWalk-v0."""
    return _make("walk", num_envs, num_workers, kwargs)


__all__ = ["make_tip_vec", "make_walk_vec"]
