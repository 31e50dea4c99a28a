# python train.py --task detector [--config configs/detector.yaml] [--data A.npz,B.npz] — the learned tip-over
# detector v3 (issue #12).  Keys: hexatip_gym.detectors.train_learned.train_learned_detector's keyword
# arguments (+ threads).
out_path: models/detector_cnn.pt
suite: detect-train        # the training distribution (= detect's), never the detect suite nor a test --seed draw
# Draws: null = detect-train's own seed (99173); 99174 = a --seed re-draw of detect-train.  Training-only seeds
# are taken from 99173 up (99175: the dev draw used to compare candidate recipes, not trained on); the test
# draws are detect (seed 20240601) and detect --seed 0..9.
seeds: [null, 99174]
episodes: [300, 250]       # per draw (null = the suite's count)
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
# Threshold rule (a priori, recorded in the model JSON): the highest threshold whose out-of-fold timely rate
# over all recoverable falls of the training draws equals the paper's fasm timely rate on the same episodes.
min_timely: fasm
# Network and regularisation
window: 50                 # 1 s of 0.02 s ticks
channels: 32
kernel: 5
dilations: [1, 2, 4]
dropout: 0.1
lr: 0.001
weight_decay: 0.001        # AdamW
aug_noise: 0.05            # Gaussian input noise (normalised units) during training
