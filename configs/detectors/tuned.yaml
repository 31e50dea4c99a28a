# Tuned thresholds of the built-in detectors (hexatip_gym.tuning; issue #25): ONE rule for every detector,
# the learned detector's: highest threshold whose timely rate over the training draw's recoverable falls is >= target.
# Written by: python -m hexatip_gym.tuning --target 0.95 --records docs/detection/v2/train/detect-v2-train_episodes.jsonl,docs/detection/v2/train/detect-v2-train@99178_episodes.jsonl
# Training draws only (never detect nor a test --seed draw).  `training`: the operating point on those episodes.
fasm:
  threshold:
    value: 20.0
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 0.95) on detect-v2-train (300 episodes), detect-v2-train@99178 (300 episodes): 189
      recoverable falls, 405 safe episodes'
  training:
    far: 0.160494
    timely: 0.978836
    auc: 0.925253
    target: 0.95
    episodes: 600
    safe: 405
    recoverable: 189
    default_threshold: 0.0
    default_far: 0.841975
    default_timely: 1.0
fasm-ttf:
  threshold:
    value: -0.0
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 0.95) on detect-v2-train (300 episodes), detect-v2-train@99178 (300 episodes): 189
      recoverable falls, 405 safe episodes'
  training:
    far: 0.246914
    timely: 0.984127
    auc: 0.871971
    target: 0.95
    episodes: 600
    safe: 405
    recoverable: 189
    default_threshold: -2.5
    default_far: 1.0
    default_timely: 1.0
tilt:
  threshold:
    value: 32.482446
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 0.95) on detect-v2-train (300 episodes), detect-v2-train@99178 (300 episodes): 189
      recoverable falls, 405 safe episodes'
  training:
    far: 0.441975
    timely: 0.952381
    auc: 0.784545
    target: 0.95
    episodes: 600
    safe: 405
    recoverable: 189
    default_threshold: 25.0
    default_far: 0.733333
    default_timely: 1.0
zmp:
  threshold:
    value: 1.0
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 0.95) on detect-v2-train (300 episodes), detect-v2-train@99178 (300 episodes): 189
      recoverable falls, 405 safe episodes'
  training:
    far: 0.251852
    timely: 0.984127
    auc: 0.871579
    target: 0.95
    episodes: 600
    safe: 405
    recoverable: 189
    default_threshold: 0.9
    default_far: 0.377778
    default_timely: 1.0
nesm:
  threshold:
    value: 0.000649
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 0.95) on detect-v2-train (300 episodes), detect-v2-train@99178 (300 episodes): 189
      recoverable falls, 405 safe episodes'
  training:
    far: 0.237037
    timely: 0.952381
    auc: 0.817095
    target: 0.95
    episodes: 600
    safe: 405
    recoverable: 189
    default_threshold: -0.05
    default_far: 0.540741
    default_timely: 1.0
