# Issue #22: a learned "when to act" agent for the job score.  MaskablePPO on HexapodJobDecisionEnv
# (hexatip_gym/envs/job_decision.py): one step = one decision at a decision tick (the first tick, then
# 0.1 s into each six-leg window of the robot's gait, every 3 s) of an episode drawn from hard-job's
# distribution (plate families on HexapodTip-v0, the walking `cliff` family on HexapodWalk-v0, in the
# suite's proportions); action carry on / stop / stop + crouch / resume; reward = the episode's job score.
# Reproduce the committed models:
#   hexatip-train --config configs/ppo_job.yaml --seed S --out runs/jobppo-sS        # S = 0, 1, 2
#   models/job_ppo_sS.zip = runs/jobppo-sS/final_model.zip without policy.optimizer.pth (as v3's)
mdp: job
algo: maskable_ppo
seed: 0                     # env rank r is reset with train_seed_base + 1000*seed + r, which seeds its draws
train_seed_base: 300000     # training episodes: fresh draws of the hard-job distribution from that generator;
                            # the env refuses the evaluator's seeds of the suite's own draw, --seed 2 and --seed 101
total_steps: 896            # decisions: the budget ends the run (deterministic, whatever the machine's load);
                            # chosen from the measured throughput (docs/ppo/job/README.md)
max_minutes: 9              # a wall-time cap only, above the ≈ 6 min the budget takes
n_envs: 2                   # SubprocVecEnv: one process per env (2 cores)
checkpoint_freq: 256        # decisions
env:                        # HexapodJobDecisionEnv kwargs
  suite: hard-job           # its env_kwargs (max_recoveries 3, posture_action, gait_action) go to the inner env
action_bias:                # a prior on the initial logits [carry on, stop, stop + crouch, resume]: +2 on carry
                            # on, so the untrained policy carries on at p ≈ 0.79 of a running-gait decision
                            # (≈ 0.3 of the episodes never stop: the `none` reference's 0.48 is reachable from
                            # the start, and the stops spread over the episode's decision ticks instead of
                            # landing on the first), and +2 on resume: stopped, it resumes at p = 0.5 a tick
  [2.0, 0.0, 0.0, 2.0]
eval: null                  # no held-out callback (CPU): evaluate.py on the development draw afterwards
ppo:
  learning_rate: 1.0e-3
  n_steps: 64               # decisions per env per update: 128 per update with 2 envs, 7 updates in 896
  batch_size: 32
  n_epochs: 8
  gamma: 1.0                # ≤ 41 decisions per episode, sparse terminal reward = the score
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
