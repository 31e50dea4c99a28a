# Detection track (hexatip_gym.detection): is the robot about to tip, and is there still time to save it?
# Randomized mix of platform motions (hexatip_gym.sim.motion), each component present by chance and
# superposed on a ramp: slow ramps to safe and unsafe peaks; sea-state-like roll/pitch (transient
# margin dips that recover: what a fixed threshold mistakes for a fall); jolts (short steps in tilt
# rate); band-limited random tilt.  Every range below is ASSUMED (the paper only ramps the plate, §5.2);
# the reason is on each line.  A `{p, draw}` entry is present with probability p (else 0).
# Draws the Stewart platform cannot follow (actuator strokes [9, 14] m over the whole episode) are
# re-drawn deterministically from the episode seed (`unreachable: redraw`, see suite_scenarios).
# detect-small.yaml (tests) and detect-train.yaml (training, other seed) share this distribution
# (tests/test_detection.py checks it).  No range was tuned for or against any detector.
seed: 20240601
episodes: 200
unreachable: redraw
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
