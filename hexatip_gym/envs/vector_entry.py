"""The ``vector_entry_point`` of the ids (``gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point", num_workers=W, **env_kwargs)``): one process (vector.py) or W
processes, each stepping a block of the robots in vector.py's env (sharded.py): the calling process the
first block and W − 1 spawned workers the others (``caller_steps=True``, the default; ``False``: W spawned
workers and a parent that only waits, 7 % slower at N = 64 and 18 % at N = 16 with W = 2, docs/speed.md).

``num_workers > 1`` *spawns* workers (fork is unsafe with MuJoCo's and numpy's threads), and a spawned
process imports the main script again: a script must create the vector env under
``if __name__ == "__main__":`` (Python's rule for the spawn start method).  Without it each worker would
try to start workers of its own; it stops instead with one line saying so, and the parent's error says
where to look."""
from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv


MAIN_GUARD = ("num_workers > 1 spawns worker processes, which import the main script again: create the "
              "vector env under `if __name__ == \"__main__\":`")


def _make(kind: str, num_envs: int, num_workers: int, kwargs: dict) -> VectorEnv:
    if isinstance(num_workers, bool) or not isinstance(num_workers, (int, np.integer)) or num_workers < 1:
        raise ValueError(f"num_workers must be a positive integer, got {num_workers!r}")
    if num_workers == 1 and "caller_steps" in kwargs:       # one process steps every robot anyway
        if not isinstance(kwargs.pop("caller_steps"), bool):
            raise ValueError("caller_steps must be True or False")
    if num_workers > 1:
        from hexatip_gym.envs.sharded import HexapodShardedVectorEnv
        try:
            return HexapodShardedVectorEnv(kind, num_envs, num_workers, **kwargs)
        except RuntimeError as e:
            if "bootstrapping phase" in str(e):
                # we are a spawned worker re-running an unguarded main script: one line instead of
                # multiprocessing's page-long traceback in every worker (exit status 1)
                raise SystemExit(f"hexatip_gym: {MAIN_GUARD} (this worker process re-ran the script's make_vec)") from None
            if "did not start" in str(e) and "exited" in str(e):   # not a timeout: a worker that died at start
                raise RuntimeError(f"{e}; a script must create it under if __name__ == '__main__': "
                                   "(see the workers' messages above)") from None
            raise
    from hexatip_gym.envs.vector import HexapodVectorEnv, env_class
    return HexapodVectorEnv(env_class(kind), num_envs, **kwargs)


def make_tip_vec(num_envs: int = 1, num_workers: int = 1, **kwargs: Any) -> VectorEnv:
    """``vector_entry_point`` of hexatip_gym/HexapodTip-v0."""
    return _make("tip", num_envs, num_workers, kwargs)


def make_walk_vec(num_envs: int = 1, num_workers: int = 1, **kwargs: Any) -> VectorEnv:
    """``vector_entry_point`` of hexatip_gym/HexapodWalk-v0."""
    return _make("walk", num_envs, num_workers, kwargs)


__all__ = ["make_tip_vec", "make_walk_vec"]
