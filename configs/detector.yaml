# python train.py --task detector [--config configs/detector.yaml] [--data A.npz,B.npz] — the learned tip-over
# detector v4 (issue #25: detect-v2 labels, a time-to-fall head; v3's recipe otherwise unchanged).  Keys:
# hexatip_gym.detectors.train_learned.train_learned_detector's keyword arguments (+ threads).
out_path: models/detector_cnn.pt
suite: detect-v2-train     # the training twin of detect-v2 (t_last with paper+paper-posture), never a test draw
# Draws: null = detect-v2-train's own seed (99177); 99178 = a --seed re-draw of it.  Training-only seeds are
# taken from 99173 up (99175, 99176: development draws, not trained on); the test draws are detect-v2 (seed
# 20261224) and detect-v2 --seed 1 (and detect, detect --seed N of the v1 track).
seeds: [null, 99178]
episodes: [300, 300]       # per draw (null = the suite's count)
data: null                 # or one .npz per draw (train_learned.save_data): loaded if present, else collected and saved there
workers: 1                 # collection processes (the machine shares 2 cores)
threads: 1                 # torch threads
seed: 0                    # folds, early-stopping splits, initialisation, batches, augmentation noise
# Labels (train_learned.tick_labels): t_last-aware.  A recoverable fall is positive on [t_last − pre_s, t_last]
# (the detector must fire before the reference recovery stops saving the robot) and, down-weighted, after
# t_last; a fall that no recovery saves is positive on its last horizon_s, weighted unrecoverable_weight;
# safe episodes are negative (every neg_stride-th tick).  Each episode's ticks share one episode weight;
# positives and negatives are balanced.
label_mode: t_last
pre_s: 2.0
post_weight: 0.25
horizon_s: 3.0
unrecoverable_weight: 0.5
neg_stride: 4
pos_stride: 1
# Cross-fitting: 4 stratified folds; member k trains on the other 3 (early-stopped on 15 % of them: weighted
# loss, patience 4) and scores fold k; the detector is the 4 members' mean logit.
folds: 4
es_frac: 0.15
patience: 4
max_epochs: 25
minutes: 40.0              # training wall-time cap (all members)
# Threshold rule (recorded in the model JSON): the highest threshold whose out-of-fold timely rate over all
# recoverable falls of the training draws is >= 0.95 -- issue #25's operating point, and the target every
# built-in is tuned to (python -m hexatip_gym.tuning --target 0.95).  (v3: the paper's fasm timely rate on the
# same episodes, 1.0 here: on detect-v2-train that puts the threshold at the single hardest of 189
# recoverable falls, out-of-fold score -2.02 where the next is -0.12 and the tenth 4.17; decided on the
# training draws' out-of-fold scores, before any test draw was run.)
min_timely: 0.95
# Network and regularisation
window: 50                 # 1 s of 0.02 s ticks
channels: 32
kernel: 5
dilations: [1, 2, 4]
dropout: 0.1
lr: 0.001
weight_decay: 0.001        # AdamW
aug_noise: 0.05            # Gaussian input noise (normalised units) during training
# Time-to-fall head (issue #25): a second output of the last layer, t_fall − t in units of ttf_scale_s, trained
# on every fall's last ttf_horizon_s (each fall's ticks share weight 1; Huber loss, δ = 1 unit) beside the
# logit's loss, weighted ttf_weight.  Assumed: 15 s covers the leads the rule's threshold gives (v3 on
# detect-v2: median 5.2 s); 5 s puts the targets near 1.
ttf_scale_s: 5.0
ttf_horizon_s: 15.0
ttf_weight: 1.0
