# Default thresholds and settings of the built-in detectors (hexatip_gym.detectors), with provenance.
# A detector fires on the first tick with score >= threshold (its score: see each class).
fasm:
  threshold: {value: 0.0, source: "paper §3/§5.1: judgment S_est < ξ_f (score ξ_f − S_est)"}
  xi_f_deg: {value: 20.0, source: "paper §5.1: ξ_f = 20°"}
fasm-ttf:
  threshold: {value: -2.5, source: "assumed: fire when eq. 15's predicted time to S = 0 is ≤ 2.5 s, the longest swing the method commands (configs/method/paper.yaml t_max_s)"}
  rate_window_s: {value: 0.4, source: "assumed: as configs/method/paper.yaml rate_window_s"}
tilt:
  threshold: {value: 25.0, source: "assumed: body tilt ≥ 25°, just below the tripods' static fore/aft tipping tilt (≈ 26–31°, random.yaml)"}
zmp:
  threshold: {value: 0.9, source: "assumed: centre of pressure within 10 % (of the centroid's distance) of a support edge"}
nesm:
  threshold: {value: -0.05, source: "assumed: the CoG needs to rise < 5 cm to tip over the weakest edge (level tripod ≈ 0.2–0.3 m)"}
learned:
  weights: {value: detector_cnn.pt, source: "trained: models/detector_cnn.pt (v4) on detect-v2-train, seeds 99177 and 99178 (python train.py --task detector; configs/detector.yaml; hexatip_gym.detectors.train_learned)"}
