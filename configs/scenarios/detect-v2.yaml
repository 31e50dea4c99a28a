# Detection track v2 (issue #25): enough recoverable falls to rank detectors, labels that let six-leg falls count.
# Same platform motions, payloads and sensor realism as detect.yaml (the shared `distribution` below is
# detect.yaml's, unchanged); what changes:
# * t_last's reference recovery: the best of the scripted recoveries per episode (`paper+paper-posture`:
#   saved if the paper's leg move or the recovery track's best scripted method, paper-posture, saves it;
#   paper-posture commands the posture alone on six legs, so a six-leg fall can be recoverable).  The
#   env runs with the recovery track's settings (env_kwargs, as hard.yaml); its no-intervention rollout
#   is the same as without them (tests/test_detection.py).
# * beyond_friction: redraw (as hard.yaml): past the friction angle atan mu every stance slides; such a
#   draw labels sliding, not tipping (detect.yaml had no such rule: about a fifth of its episodes slid).
# * two families: `mixed` = detect.yaml's draw (the safe episodes and transient dips that false alarms
#   come from), and `tipping` = the same motions on a tripod ramped into the band of its static tipping
#   tilts (~26-31 deg, random.yaml) and a little beyond, where a fall is likely and a recovery can still
#   matter.  Family sizes fixed on the DEVELOPMENT draw detect-v2-dev (seed 99176) only, so that a test
#   draw holds >= 80 recoverable falls (docs/detection/v2/README.md); no range was tuned for or against any
#   detector.  Test draws: detect-v2 (this seed) and detect-v2 --seed 1.  Training twin: detect-v2-train.
#   Dev draw 99176 (this family set, 100 tipping + 40 mixed): 46 of 100 and 4 of 40 recoverable falls, so
#   200 tipping + 100 mixed expect ~102 per draw (binomial SD ~8: < 80 about 0.3 % of draws).
# TEST draw (seed 20261224; and --seed N re-draws): never trained or tuned on.
seed: 20261224
env_kwargs: {max_recoveries: 3, posture_action: true}   # assumed: the recovery track's settings (hard.yaml)
reference_recovery: paper+paper-posture
unreachable: redraw
beyond_friction: redraw
distribution:
  stance: ["135", "246", "135", "246", "all"]   # assumed: as random.yaml (tripods 4/5, the full stance 1/5)
  tilt_azimuth_deg: [0.0, 360.0]           # assumed: any horizontal axis (fore/aft tips, sideways mostly holds)
  tilt_peak_deg: [8.0, 45.0]               # assumed: as random.yaml (12–45°) widened to 8°: small ramps that only the other motions can tip
  tilt_rate_deg_s: [1.0, 3.0]              # assumed: slow ramps as in §5.2 (2°/s there), episode length ≤ ≈ 50 s
  tilt_start_s: [1.0, 4.0]                 # assumed: as random.yaml
  tilt_ramp_s: 0.5                         # assumed: as random.yaml
  hold_s: 5.0                              # assumed: 5 s after the motion's end (paper6: 5 s hold)
  friction: [0.6, 1.0]                     # assumed: as random.yaml
  payload_mass: [0.0, 500.0]               # assumed: as random.yaml (unknown to the robot's CoG model)
  payload_offset_x: [-0.4, 0.4]            # assumed: as random.yaml
  payload_offset_y: [-0.3, 0.3]            # assumed: as random.yaml
  payload_offset_z: 0.3                    # assumed: as random.yaml
  noise_attitude_deg: [0.0, 0.2]           # assumed: as random.yaml
  noise_gyro: [0.0, 0.005]                 # assumed: as random.yaml
  noise_accel: [0.0, 0.05]                 # assumed: as random.yaml
  noise_joint: [0.0, 0.0005]               # assumed: as random.yaml
  noise_force_frac: [0.0, 0.02]            # assumed: as random.yaml
  # sensor realism levels (issue #12; drawn after every other key, so the motions above are unchanged):
  noise_gyro_bias: [0.0, 0.01]             # assumed: per-axis SD of a constant gyro bias, rad/s (uncalibrated MEMS run-to-run bias ~0.1–0.5°/s)
  noise_attitude_bias_deg: [0.0, 1.0]      # assumed: per-axis SD of a constant attitude error (AHRS static tilt accuracy ~0.5–1°)
  noise_force_delay_ticks: [0.0, 4.0]      # assumed: foot-force delay 0–3 control ticks (0–60 ms fieldbus/filter latency; a drawn float's floor)
  noise_force_dropout: [0.0, 0.05]         # assumed: per foot and tick, probability that a force reading is lost (held)
  motion_end_s: [8.0, 16.0]                # assumed: sines/random motion last at least 8–16 s (1–4 periods)
  sine_amplitude_deg: {p: 0.5, draw: [2.0, 10.0]}   # assumed: ship/vehicle-deck roll of a few degrees to 10°
  sine_period_s: [4.0, 15.0]               # assumed: sea-state-like roll/pitch periods 4–15 s
  sine_azimuth_deg: [0.0, 360.0]           # assumed: any horizontal axis
  sine_phase_deg: [0.0, 360.0]             # assumed: any phase (faded in over 2 s from a level plate)
  jolt_rate_deg_s: {p: 0.3, draw: [5.0, 25.0]}      # assumed: a knock: 5–25°/s ...
  jolt_duration_s: [0.1, 0.4]              # assumed: ... for 0.1–0.4 s (0.5–10° of extra tilt)
  jolt_time_s: [2.0, 14.0]                 # assumed: anywhere in the ramp / hold
  jolt_azimuth_deg: [0.0, 360.0]           # assumed: any horizontal axis
  random_motion_deg: {p: 0.3, draw: [0.5, 4.0]}     # assumed: RMS tilt of irregular motion 0.5–4°
  random_band_lo_hz: [0.05, 0.1]           # assumed: band 0.05–0.1 Hz ...
  random_band_hi_hz: [0.2, 0.5]            # assumed: ... to 0.2–0.5 Hz (periods 2–20 s)
  random_motion_seed: [0, 1000000]         # the random motion's phases (a drawn integer)
families:
  - name: tipping
    episodes: 200
    distribution:
      stance: ["135", "246"]                 # assumed: the tripod gaits (the full stance stands to ~42-45 deg, past atan mu)
      # fixed on the dev draw 99176 (v0 of this family: any azimuth, peaks 26-40 deg): within 30 deg of azimuth
      # 0/180 1 of 40 tripods fell; across it 15 of 60
      tilt_azimuth_deg: [[30.0, 150.0], [210.0, 330.0]]
      tilt_peak_deg: [30.0, 40.0]            # assumed: at and past the tripods' static tipping tilts (~26-31 deg, random.yaml)
  - name: mixed
    episodes: 100
    distribution: {}                    # detect.yaml's draw
