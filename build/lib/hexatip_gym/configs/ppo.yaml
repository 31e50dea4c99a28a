# PPO on HexapodTipDecisionEnv (issue #4: "a PPO agent can learn the leg and foothold choice").
# One env step = one recovery decision, so all step counts are decisions.  Training rolls out only to
# the end of the 2 s post-touchdown window (horizon: window, ≈ 100–210 ticks) — 3–10× cheaper than to the
# scenario's end (200–1500 ticks) — and the run-up to the trigger is paid once per pool entry (pool_size:
# the trigger state is cached).  The held-out evaluation uses the benchmark's own success (no fall to
# the scenario's end, horizon: episode), so the proxy is checked against the real score.
# Reproduce the committed models:  python train.py --seed S --out runs/ppo-sS   (S = 0, 1, 2)
algo: maskable_ppo          # maskable_ppo (sb3-contrib, falls back to ppo if not installed) | ppo
seed: 0                     # training seed; env rank r is seeded with train_seed_base + 1000*seed + r
train_seed_base: 100000     # training scenarios come from the random suite's DISTRIBUTION through this
                            # seed stream (each env's pool of scenario seeds derives from its reset seed);
                            # the held-out suite is the fixed list of configs/scenarios/random.yaml (its own
                            # seed 20241403), each episode seeded as evaluate.py seeds it
total_steps: 20000          # decisions (the wall-clock limit below usually ends the run first)
max_minutes: 28             # stop learning after this wall time (issue #4: a run within 30 min on 2 cores)
n_envs: 4                   # SubprocVecEnv workers, 2 per core (the committed models used 4): the vec env
                            # waits for its slowest env each step and decision times vary (a first visit
                            # adds the run-up). benchmarks/bench_train.py, warm pools: 1 → 2 → 4 envs =
                            # 3.8 → 7.1 → 7.8 decisions/s on a quiet machine (2 vs 4 reversed, 5.3 vs 4.1,
                            # in a run disturbed by other processes): 2 and 4 are close
env:                        # HexapodTipDecisionEnv kwargs (training)
  suite: random
  pool_size: 75             # scenario seeds per env; trigger states cached (≈ 50 decision contexts each)
  n_u: 5
  n_v: 5
  horizon: window           # window (touchdown + 2 s) | episode (to the scenario's end). Measured on the
                            # held-out episodes (docs/ppo/horizon_check.log, paper + random actions): every
                            # fall comes after the window (18 of 32 rollouts fall later, none inside),
                            # so the training signal is the window's margin — 0.52·45° mean for rollouts
                            # that survive to the end vs 0.35·45° for those that fall — not the fall term
  max_tries: 50
  w_margin: 1.0             # reward = margin/45° (post-touchdown window minimum, clipped to ±1)
  w_fall: 1.0               #        − 1 on a fall
  w_force: 0.0              #        − w_force · peak foot force / (m g)   (logged, off)
  w_time: 0.0               #        − w_time · adjustment time (s)       (logged, off: eq. 15 sets it)
eval:
  scenarios: random         # held-out: the random suite itself (40 episodes; those reaching a decision)
  episodes: null            # use only the first N suite scenarios (null = all)
  horizon: episode          # the real score: no fall until the scenario's end
  freq: 1024                # evaluate every `freq` decisions (summed over envs)
checkpoint_freq: 1024       # decisions (summed over envs)
ppo:                        # stable-baselines3 PPO / MaskablePPO kwargs
  learning_rate: 1.0e-3
  n_steps: 32               # per env → rollout of n_steps*n_envs = 128 decisions per update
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
