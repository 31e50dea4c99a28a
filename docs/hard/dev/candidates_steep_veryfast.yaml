seed: 555
env_kwargs: {max_recoveries: 3, posture_action: true}
unreachable: redraw
beyond_friction: redraw
defaults: {tilt_ramp_s: 0.5, hold_s: 3.0, payload_offset: [0.0, 0.0, 0.3]}
distribution:
  tilt_start_s: [1.0, 2.0]
  noise_attitude_deg: [0.0, 0.2]
  noise_gyro: [0.0, 0.005]
  noise_accel: [0.0, 0.05]
  noise_joint: [0.0, 0.0005]
  noise_force_frac: [0.0, 0.02]
families:
  - name: steep
    episodes: 20
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]
      tilt_peak_deg: [36.0, 50.0]
      tilt_rate_deg_s: [1.5, 3.0]
      friction: [1.0, 1.25]
      payload_mass: [0.0, 600.0]
      payload_offset_x: [-0.4, 0.4]
      payload_offset_y: [-0.3, 0.3]
  - name: veryfast
    episodes: 20
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]
      tilt_peak_deg: [30.0, 45.0]
      tilt_rate_deg_s: [6.0, 10.0]
      friction: [0.8, 1.1]
      payload_mass: [0.0, 500.0]
      payload_offset_x: [-0.4, 0.4]
      payload_offset_y: [-0.3, 0.3]
