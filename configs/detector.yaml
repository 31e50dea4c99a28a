# python train.py --task detector [--config configs/detector.yaml] — the learned tip-over detector (issue #12).
# Keys: hexatip_gym.detectors.train_learned.train_learned_detector's keyword arguments (+ threads).
out_path: models/detector_cnn.pt
suite: detect-train        # training draw (seed 99173): never the detect suite nor any --seed test draw
episodes: null             # all 300
workers: 1                 # collection processes (the machine shares 2 cores)
threads: 1                 # torch threads
seed: 0                    # the split, the initialisation and the batches
val_frac: 0.3333333333333333   # a third of the episodes validate: the threshold is chosen there
min_timely: 0.95           # threshold rule: the highest one with validation timely rate >= 0.95
horizon_s: 3.0             # positive ticks: the last 3 s before a fall
window: 50                 # 1 s of 0.02 s ticks
channels: 32
kernel: 5
dilations: [1, 2, 4]
neg_stride: 4              # every 4th tick of a safe episode (memory; they are highly correlated)
minutes: 5.0               # training wall-time cap
max_epochs: 30
