# Randomized tipping distribution (all ranges uniform, all assumed). Peaks of 12–45° about a random
# horizontal axis: tripods tip beyond ≈ 26–31° fore/aft and ≈ 47° sideways, six-leg stances rarely
# do, so the suite mixes safe episodes (false alarms countable) and falls (recovery matters).
seed: 20241403
# a draw the Stewart platform cannot reach (an actuator beyond its stroke, §5.2) is re-drawn
# deterministically from the episode seed (see suite_scenarios); reachable draws are unchanged
unreachable: redraw
episodes: 40
distribution:
  stance: ["135", "246", "135", "246", "all"]
  tilt_azimuth_deg: [0.0, 360.0]
  tilt_rate_deg_s: [0.75, 3.0]
  tilt_peak_deg: [12.0, 45.0]
  tilt_start_s: [1.0, 4.0]
  tilt_ramp_s: 0.5
  hold_s: 4.0
  friction: [0.6, 1.0]
  payload_mass: [0.0, 500.0]
  payload_offset_x: [-0.4, 0.4]
  payload_offset_y: [-0.3, 0.3]
  payload_offset_z: 0.3
  noise_attitude_deg: [0.0, 0.2]
  noise_gyro: [0.0, 0.005]
  noise_accel: [0.0, 0.05]
  noise_joint: [0.0, 0.0005]
  noise_force_frac: [0.0, 0.02]
