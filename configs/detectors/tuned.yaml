# Tuned thresholds of the built-in detectors (hexatip_gym.tuning; issue #25): ONE rule for every detector,
# the learned detector's: highest threshold whose timely rate over the training draw's recoverable falls is >= target.
# Written by: python -m hexatip_gym.tuning --records docs/detection/v2/detect-train/detection_episodes.jsonl
# Training draws only (never detect nor a test --seed draw).  `training`: the operating point on those episodes.
fasm:
  threshold:
    value: 14.175822
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 1 = fasm''s default timely rate) on detect-train (300 episodes): 19 recoverable falls,
      211 safe episodes'
  training:
    far: 0.298578
    timely: 1.0
    auc: 0.901347
    target: 1.0
    episodes: 300
    safe: 211
    recoverable: 19
    default_threshold: 0.0
    default_far: 0.725118
    default_timely: 1.0
fasm-ttf:
  threshold:
    value: -0.071963
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 1 = fasm''s default timely rate) on detect-train (300 episodes): 19 recoverable falls,
      211 safe episodes'
  training:
    far: 0.2891
    timely: 1.0
    auc: 0.889499
    target: 1.0
    episodes: 300
    safe: 211
    recoverable: 19
    default_threshold: -2.5
    default_far: 1.0
    default_timely: 1.0
tilt:
  threshold:
    value: 28.496332
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 1 = fasm''s default timely rate) on detect-train (300 episodes): 19 recoverable falls,
      211 safe episodes'
  training:
    far: 0.322275
    timely: 1.0
    auc: 0.886755
    target: 1.0
    episodes: 300
    safe: 211
    recoverable: 19
    default_threshold: 25.0
    default_far: 0.421801
    default_timely: 1.0
zmp:
  threshold:
    value: 0.84225
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 1 = fasm''s default timely rate) on detect-train (300 episodes): 19 recoverable falls,
      211 safe episodes'
  training:
    far: 0.2891
    timely: 1.0
    auc: 0.889499
    target: 1.0
    episodes: 300
    safe: 211
    recoverable: 19
    default_threshold: 0.9
    default_far: 0.251185
    default_timely: 0.947368
nesm:
  threshold:
    value: -0.016875
    source: 'tuned: highest threshold whose timely rate over the training draw''s recoverable falls is >= target (target 1 = fasm''s default timely rate) on detect-train (300 episodes): 19 recoverable falls,
      211 safe episodes'
  training:
    far: 0.265403
    timely: 1.0
    auc: 0.823148
    target: 1.0
    episodes: 300
    safe: 211
    recoverable: 19
    default_threshold: -0.05
    default_far: 0.364929
    default_timely: 1.0
