# Learning v4: configs/ppo_v3.yaml + env.guard_decisions: true — NOTHING ELSE CHANGED (algorithm, budget
# total_steps 1200, prior, pool, reward as v3).  On walking episodes the decider also offers a decision at the
# first tick of a missed touchdown (paper-guard's detection; hexatip_gym/envs/multi_decision.py): wait, or
# re-place the missed leg (5 footholds, 0.8 s swing) and/or posture away from the missed foot; one feature more.
# Reproduce the committed models:  python train.py --config configs/ppo_v4.yaml --seed S --out runs/ppo4-sS
#
# (v3's header:)
# Learning v3 (issue #13): learning v2's algorithm, budget and prior on hard v3's WHOLE distribution, its
# walking `cliff` family included (env.walking: true: those episodes run on an inner HexapodWalk-v0; v2
# trained on the plate families only).  Everything else is configs/ppo_v2.yaml, unchanged.
# Reproduce the committed models:  python train.py --config configs/ppo_v3.yaml --seed S --out runs/ppo3-sS
#
# (v2's header:) Learning v2 (issue #13): MaskablePPO on HexapodTipMultiDecisionEnv — several decisions per episode (the
# paper's trigger, then each time the re-armed judgment fires after a command, up to max_recoveries = 3),
# action (move, foothold, posture) with "stop", the paper's own choice as an option and the posture rule's
# posture at two levels (hexatip_gym/envs/multi_decision.py).  One env step = one decision.
mdp: multi
algo: maskable_ppo
seed: 0                     # env rank r is reset with train_seed_base + 1000*seed + r, which seeds its pool
train_seed_base: 300000     # training scenarios: pool_draws draws of the HARD suite's distribution (its
                            # families in the suite's proportions) from suite_scenarios(hard, seed=pool_seed(
                            # base, d)) — never the test draws (the suite's own seed 20261216, --seed 2):
                            # the env refuses pool seeds < 1000 or equal to the suite's seed
total_steps: 1200           # decisions: the budget ends the run (deterministic, whatever the machine's load)
max_minutes: 110            # a wall-time cap only (≈ 37 min per seed with 3 seeds on 2 loaded cores)
n_envs: 1                   # DummyVecEnv (one process: the machine is shared)
checkpoint_freq: 512        # decisions
env:                        # HexapodTipMultiDecisionEnv kwargs
  suite: hard               # its env_kwargs (max_recoveries 3, posture_action) go to the inner env
  pool_draws: 2             # 2 × 144 scenarios per env; the state at each entry's first decision is cached
  walking: true             # the walking `cliff` family too (on an inner HexapodWalk-v0)
  guard_decisions: true     # v4: the missed-touchdown decisions (the only change from v3)
  cache: true
  max_tries: 50
  w_success: 1.0            # reward (last step) = 1 if standing at the scenario's end (evaluate.py's success)
  w_margin: 0.25            #   + 0.25 · clip(final true margin / 45°, 0, 1) on a success
  w_fall: 0.0               #   − w_fall on a fall (0: success already says it)
  w_command: 0.0            #   − w_command per command (off)
action_bias:                # a prior on the initial logits (added to the action head's bias; the weights keep
                            # SB3's init): move [no leg, PAPER'S CHOICE, leg k0, k1, k2], foothold ×5, posture
                            # [none, half, full].  +2 on the paper's choice: the untrained policy picks it with
                            # p ≈ 0.65, so ~900 episodes per seed are spent refining the scripted method (posture,
                            # leg, stop) rather than rediscovering Table II; every other logit starts level
  [0.0, 2.0, 0.0, 0.0, 0.0,  0.0, 0.0, 0.0, 0.0, 0.0,  0.0, 0.0, 0.0]
eval: null                  # no held-out callback (CPU): evaluate.py on hard and hard --seed 2 afterwards
ppo:
  learning_rate: 1.0e-3
  n_steps: 64               # decisions per update (one env): ≈ 19 updates in 1,200 decisions
  batch_size: 32
  n_epochs: 8
  gamma: 1.0                # ≤ 6 decisions per episode, sparse terminal reward
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [128, 128]
