"""``job-ppo:PATH``: the learned *when to act* agent for the job score (issue #22), trained by
``hexatip-train --config configs/ppo_job.yaml`` on :class:`~hexatip_gym.envs.job_decision.HexapodJobDecisionEnv`,
acting on the per-tick env (HexapodTip-v0 / HexapodWalk-v0 with the hard-job suite's ``gait_action``).

It does what the decision env does around the model: the same
:class:`~hexatip_gym.envs.job_decision.JobFeaturizer` is fed every tick's observation, says when a decision
tick comes (the first tick, then 0.1 s into each six-leg window of the robot's own gait schedule) and
builds its features and masks; there the model's deterministic masked action (carry on / stop / stop +
crouch / resume) becomes the command; every other tick is the no-op.  The weights are loaded as weights
only (baselines/ppo.py: JSON metadata + ``torch.load(weights_only=True)`` into a network built from the
known spaces; nothing in the file is unpickled).  ``log`` lists the decisions that sent a command.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hexatip_gym.commands import NOOP
from hexatip_gym.envs.job_decision import ACTIONS, FEATURES, JobFeaturizer, job_action

from .ppo import load_model, read_meta

ACTION_NAMES = ("carry_on", "stop", "stop_crouch", "resume")


class JobPPOPolicy:
    name = "job-ppo"

    def __init__(self, env, path: str | Path, model=None):
        u = env.unwrapped
        if not getattr(u, "gait_action", False):
            raise ValueError("job-ppo needs the gait action (gait_action=True: the hard-job suite's env_kwargs)")
        if model is None:
            meta = read_meta(path)
            if not meta["discrete"] or meta["nvec"] != [len(ACTIONS)] or meta["obs_dim"] != len(FEATURES):
                raise ValueError(f"{path}: not a job agent: it has {meta['obs_dim']} observations and action sizes "
                                 f"{meta['nvec']} ({'Discrete' if meta['discrete'] else 'MultiDiscrete'}); a job-ppo "
                                 f"model has {len(FEATURES)} and Discrete({len(ACTIONS)})")
            model = load_model(path)
        self.model, self.maskable = model
        self.featurizer = JobFeaturizer(u)
        self.log: list[dict] = []
        self.features: list[np.ndarray] = []       # every decision's features (tests compare them with the env's)

    def reset(self, seed: int | None = None) -> None:
        self.featurizer.reset()
        self.log, self.features = [], []

    def act(self, obs) -> dict:
        f = self.featurizer
        if not f.observe(obs):
            return NOOP
        x, mask = f.features(), f.action_masks()
        self.features.append(x)
        kw = {"action_masks": mask} if self.maskable else {}
        a, _ = self.model.predict(x, deterministic=True, **kw)
        a = int(np.asarray(a).reshape(-1)[0])
        if not mask[a]:                      # a plain-PPO network ignores the mask: carry on instead
            a = 0
        if a:
            self.log.append({"t": round(f.t, 4), "action": ACTION_NAMES[a]})
        return job_action(a)
