# PPO on HexapodTipDecisionEnv (issue #4: "a PPO agent can learn the leg and foothold choice").
# One env step = one recovery decision (≈ 0.5–1.5 s of CPU: the run-up to the FASM trigger plus the
# rollout to the end of the episode), so "total_steps" counts decisions.
algo: maskable_ppo          # maskable_ppo (sb3-contrib, falls back to ppo if not installed) | ppo
seed: 0                     # training seed; env rank r is seeded with train_seed_base + 1000*seed + r
train_seed_base: 100000     # training draws fresh scenarios from the random suite's DISTRIBUTION with
                            # this seed stream (inner env generator); the held-out suite below is the
                            # fixed list drawn from configs/scenarios/random.yaml's own seed (20241403)
                            # and seeded per episode as evaluate.py does (1000*hash("random")+index)
total_steps: 100000         # decisions
n_envs: 8
env:                        # HexapodTipDecisionEnv kwargs (training)
  suite: random
  n_u: 5
  n_v: 5
  horizon: episode          # episode (run to the end: measures success) | window (touchdown + 2 s)
  max_tries: 20
  w_margin: 1.0
  w_fall: 1.0
  w_force: 0.0
  w_time: 0.0
eval:
  scenarios: random         # held-out: the random suite itself (40 episodes, decision ones only)
  episodes: null            # use only the first N suite scenarios (null = all)
  horizon: episode
  freq: 2048                # evaluate every `freq` decisions (summed over envs)
checkpoint_freq: 4096       # decisions (summed over envs)
ppo:                        # stable-baselines3 PPO / MaskablePPO kwargs
  learning_rate: 3.0e-4
  n_steps: 128              # per env → rollout of n_steps*n_envs decisions
  batch_size: 256
  n_epochs: 10
  gamma: 0.0                # one-step episodes: no bootstrapping
  gae_lambda: 1.0
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [128, 128]
