# PPO on HexapodTipDecisionEnv (issue #4: "a PPO agent can learn the leg and foothold choice").
# One env step = one recovery decision, so all step counts are decisions.  A decision costs the
# rollout from the FASM trigger to the end of the scenario (horizon: episode, ≈ 0.4–1.5 s CPU); the
# run-up to the trigger is paid once per pool entry (pool_size: the trigger state is cached).
# Reproduce the committed models:  python train.py --seed S --out runs/ppo-sS   (S = 0, 1, 2)
algo: maskable_ppo          # maskable_ppo (sb3-contrib, falls back to ppo if not installed) | ppo
seed: 0                     # training seed; env rank r is seeded with train_seed_base + 1000*seed + r
train_seed_base: 100000     # training scenarios come from the random suite's DISTRIBUTION through this
                            # seed stream (each env's pool of scenario seeds derives from its reset seed);
                            # the held-out suite is the fixed list of configs/scenarios/random.yaml (its own
                            # seed 20241403), each episode seeded as evaluate.py seeds it
total_steps: 6000           # decisions (the wall-clock limit below usually ends the run first)
max_minutes: 28             # stop learning after this wall time (issue #4: a run within 30 min on 2 cores)
n_envs: 2                   # SubprocVecEnv workers (this machine has 2 cores)
env:                        # HexapodTipDecisionEnv kwargs (training)
  suite: random
  pool_size: 150            # scenario seeds per env; trigger states cached (≈ 100 decision contexts each)
  n_u: 5
  n_v: 5
  horizon: episode          # episode (to the end: success is the benchmark's) | window (touchdown + 2 s;
                            # cheaper but blind to late falls — measured: it misses some)
  max_tries: 50
  w_margin: 1.0             # reward = margin/45° (post-touchdown window minimum, clipped to ±1)
  w_fall: 1.0               #        − 1 on a fall
  w_force: 0.0              #        − w_force · peak foot force / (m g)   (logged, off)
  w_time: 0.0               #        − w_time · adjustment time (s)       (logged, off: eq. 15 sets it)
eval:
  scenarios: random         # held-out: the random suite itself (40 episodes; those reaching a decision)
  episodes: null            # use only the first N suite scenarios (null = all)
  horizon: episode
  freq: 640                 # evaluate every `freq` decisions (summed over envs)
checkpoint_freq: 640        # decisions (summed over envs)
ppo:                        # stable-baselines3 PPO / MaskablePPO kwargs
  learning_rate: 1.0e-3
  n_steps: 64               # per env → rollout of n_steps*n_envs = 128 decisions per update
  batch_size: 64
  n_epochs: 10
  gamma: 0.0                # one-step episodes: no bootstrapping
  gae_lambda: 1.0
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [128, 128]
