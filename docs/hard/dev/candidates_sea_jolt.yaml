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
  - name: sea
    episodes: 20
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]
      tilt_peak_deg: [15.0, 30.0]
      tilt_rate_deg_s: [1.5, 3.0]
      friction: [0.85, 1.2]
      payload_mass: [0.0, 500.0]
      payload_offset_x: [-0.4, 0.4]
      payload_offset_y: [-0.3, 0.3]
      motion_end_s: [15.0, 25.0]
      sine_amplitude_deg: [8.0, 15.0]
      sine_period_s: [5.0, 12.0]
      sine_azimuth_deg: [0.0, 360.0]
      sine_phase_deg: [0.0, 360.0]
  - name: jolt
    episodes: 20
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]
      tilt_peak_deg: [20.0, 34.0]
      tilt_rate_deg_s: [1.5, 3.0]
      friction: [0.85, 1.2]
      payload_mass: [0.0, 500.0]
      payload_offset_x: [-0.4, 0.4]
      payload_offset_y: [-0.3, 0.3]
      motion_end_s: [10.0, 16.0]
      jolt_rate_deg_s: [10.0, 25.0]
      jolt_duration_s: [0.2, 0.5]
      jolt_time_s: [4.0, 14.0]
      jolt_azimuth_deg: [0.0, 360.0]
