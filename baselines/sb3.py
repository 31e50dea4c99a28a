"""``sb3:PATH``: a per-tick SB3 agent (PPO or SAC) trained on ``BoxAction(gym.make("hexatip_gym/HexapodTip-v0"))``.

Every control tick the model maps the env's flat observation to a ``Box(-1, 1, (5,))`` action (its
deterministic action: PPO's Gaussian mean, SAC's squashed mean), which
:class:`hexatip_gym.wrappers.BoxAction` decodes into the recovery command.  ``examples/train_sb3_agent.py``
trains and saves one; ``hexatip-evaluate --policy sb3:PATH`` evaluates it beside the baselines.

The archive is read like ``ppo:PATH`` (:mod:`.ppo`): a few plain-JSON fields of SB3's ``data`` entry
(policy module, ``net_arch``, the two space shapes) and ``policy.pth`` through
``torch.load(weights_only=True)`` into a network built here from the env's own spaces.  Nothing else
in the file is deserialized (``data``'s cloudpickled ``:serialized:`` entries would run code).  Not
supported, and refused with a message: gSDE (``use_sde``), custom policy kwargs beyond ``net_arch``,
observation normalisation (VecNormalize statistics are not in the archive), image/dict observations.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .ppo import UntrustedModelError, read_archive, read_weights

# SB3's policy module → the algorithm whose policy class we rebuild (no class is taken from the file)
ALGOS = {"stable_baselines3.common.policies": "ppo", "stable_baselines3.sac.policies": "sac"}
ALLOWED_POLICY_KWARGS = {"net_arch", "use_sde"}


def _sizes(v) -> bool:
    return isinstance(v, list) and all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in v)


def read_meta(path: str | Path) -> dict:
    """What the network needs: algorithm, ``net_arch``, observation and action shapes (plain JSON only)."""
    p, data = read_archive(path, "sb3")
    try:
        module = data["policy_class"]["__module__"]
        kwargs = data.get("policy_kwargs") or {}
        obs_shape = tuple(int(x) for x in data["observation_space"]["_shape"])
        act_shape = tuple(int(x) for x in data["action_space"]["_shape"])
        act_type = str(data["action_space"].get(":type:", ""))
    except (KeyError, TypeError, ValueError) as e:
        raise UntrustedModelError(f"sb3:{p}: missing or malformed model metadata ({type(e).__name__}: {e})") from None
    if module not in ALGOS:
        raise UntrustedModelError(f"sb3:{p}: policy module {module!r} is not PPO's or SAC's ({sorted(ALGOS)})")
    if not isinstance(kwargs, dict) or ":serialized:" in kwargs or set(kwargs) - ALLOWED_POLICY_KWARGS:
        raise UntrustedModelError(f"sb3:{p}: policy_kwargs other than net_arch are not supported, got "
                                  f"{sorted(kwargs) if isinstance(kwargs, dict) else kwargs!r}")
    if data.get("use_sde") or kwargs.get("use_sde"):
        raise UntrustedModelError(f"sb3:{p}: gSDE models (use_sde=True) are not supported")
    net_arch = kwargs.get("net_arch")
    if not (net_arch is None or _sizes(net_arch)
            or (isinstance(net_arch, dict) and set(net_arch) <= {"pi", "vf", "qf"} and all(map(_sizes, net_arch.values())))):
        raise UntrustedModelError(f"sb3:{p}: policy_kwargs.net_arch must be layer sizes, got {net_arch!r}")
    if "Box" not in act_type:
        raise UntrustedModelError(f"sb3:{p}: action space {act_type} is not a Box (train on BoxAction(env))")
    return {"algo": ALGOS[module], "net_arch": net_arch, "obs_shape": obs_shape, "act_shape": act_shape, "path": p}


def build_policy(algo: str, observation_space, action_space, net_arch):
    """PPO's ActorCriticPolicy or SAC's SACPolicy from the env's spaces (no code from the file)."""
    kw = {} if net_arch is None else {"net_arch": net_arch}
    if algo == "sac":
        from stable_baselines3.sac.policies import SACPolicy as cls
    else:
        from stable_baselines3.common.policies import ActorCriticPolicy as cls
    return cls(observation_space, action_space, lr_schedule=lambda _: 0.0, **kw)


class SB3Policy:
    """The per-tick agent: ``act(obs)`` = BoxAction's decoding of the model's deterministic action."""

    name = "sb3"

    def __init__(self, env, path: str | Path):
        try:
            import torch
            torch.set_num_threads(1)             # one tick at a time; evaluate.py parallelises episodes
        except ImportError as e:
            raise ImportError("sb3:PATH needs the train extra: pip install -e '.[train]'") from e
        from hexatip_gym.wrappers import BoxAction
        self.box = BoxAction(env)                # the decoder; it also checks env has the recovery Dict action
        meta = read_meta(path)
        want_obs = tuple(env.observation_space.shape or ())
        if meta["obs_shape"] != want_obs:
            raise ValueError(f"sb3:{path}: model expects observations of shape {meta['obs_shape']}, "
                             f"{env.spec.id if env.spec else 'the env'} gives {want_obs}")
        if meta["act_shape"] != self.box.action_space.shape:
            raise ValueError(f"sb3:{path}: model acts in shape {meta['act_shape']}, BoxAction needs "
                             f"{self.box.action_space.shape}")
        self.policy = build_policy(meta["algo"], env.observation_space, self.box.action_space, meta["net_arch"])
        try:
            self.policy.load_state_dict(read_weights(meta["path"]))
        except RuntimeError as e:
            raise UntrustedModelError(f"sb3:{path}: weights do not fit the {meta['algo']} network "
                                      f"{meta['net_arch']}: {str(e).splitlines()[0]}") from None
        self.policy.set_training_mode(False)
        self.algo = meta["algo"]

    def reset(self, seed: int | None = None) -> None:
        pass                                     # a feed-forward policy: nothing carried between episodes

    def act(self, obs) -> dict:
        a, _ = self.policy.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return self.box.action(np.asarray(a, dtype=float).reshape(-1))
