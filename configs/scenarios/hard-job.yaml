# Issue #22: hard v4 — the robot has a job.  The families of hard v3 (configs/scenarios/hard.yaml), their
# ranges unchanged (none of them tuned to a result), 8 episodes each (56; compute), a new base seed, and:
# * on the deck, `job: gait`: the robot is stepping in place with the §5.1 tripod gait (paper values, step
#   length 0), the scenario's lifted legs being its first swing group — the §5.2 tripod is a snapshot of a
#   walking robot; its job is the steps it completes (scoring.job_score);
# * walking (`cliff`), the job is the course: the distance walked along the planned direction over the
#   distance the schedule covers (walk_cycles x step length);
# * the gait action (`gait_action`: stop / resume) besides the leg and posture commands.
# Score per episode = the fraction of the job done, counted only when the robot ends standing where it
# stood (0 after a fall or a slide).  Development draws: --seed 101 (every design choice, and the
# saturation rule below); test draws: this file's seed and --seed 2.
seed: 20261223
env_kwargs: {max_recoveries: 3, posture_action: true, gait_action: true}
unreachable: redraw
beyond_friction: redraw
# a family in which no two reference methods (none, paper, paper-posture, paper-guard, oracle-any) differ in
# score on any development episode (scripts/saturation.py) is reported but left out of the aggregate; fixed from the
# development draw (docs/job/dev/) before any test draw is run
saturated: []                              # applied to docs/job/dev (--seed 101, 10 methods): every family separates methods
defaults: {tilt_ramp_s: 0.5, hold_s: 3.0, payload_offset: [0.0, 0.0, 0.3], job: gait}
distribution:                              # shared by every family unless a family overrides it
  tilt_start_s: [1.0, 2.0]                 # assumed: short run-up (the settle is done by then)
  noise_attitude_deg: [0.0, 0.2]           # assumed: as the random suite (IMU-grade noise)
  noise_gyro: [0.0, 0.005]                 # assumed: as the random suite
  noise_accel: [0.0, 0.05]                 # assumed: as the random suite
  noise_joint: [0.0, 0.0005]               # assumed: as the random suite (encoder noise, rad / m)
  noise_force_frac: [0.0, 0.02]            # assumed: as the random suite (2 % force-sensor noise)
families:
  - name: oblique
    episodes: 8
    distribution:
      stance: ["135", "246"]
      # assumed: tilt axes 25–65° off the body axes, so the tipping edge is a diagonal of the tripod and
      # moves after the first adjustment (a second leg or a posture change matters)
      tilt_azimuth_deg: [[25.0, 65.0], [115.0, 155.0], [205.0, 245.0], [295.0, 335.0]]
      tilt_peak_deg: [28.0, 42.0]          # assumed: beyond the tripod's static limits (≈ 26–31°)
      tilt_rate_deg_s: [2.0, 4.0]          # assumed: faster than the paper's 2°/s calibration
      friction: [0.7, 1.0]                 # assumed: dry steel/rubber range
      payload_mass: [0.0, 600.0]           # assumed: up to 12 % of the robot's mass
      payload_offset_x: [-0.4, 0.4]        # assumed: as the random suite
      payload_offset_y: [-0.3, 0.3]        # assumed: as the random suite
  - name: payload
    episodes: 8
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]       # assumed: any axis
      tilt_peak_deg: [24.0, 36.0]          # assumed: near the tripod's limits, which the payload lowers
      tilt_rate_deg_s: [1.5, 3.0]          # assumed: moderate
      friction: [0.7, 1.0]                 # assumed: dry steel/rubber range
      payload_mass: [800.0, 1500.0]        # assumed: a heavy tool or load, 16–30 % of the robot's mass
      payload_offset_x: [-0.9, 0.9]        # assumed: off-centre load, within the 4.7 m deck
      payload_offset_y: [-0.6, 0.6]        # assumed: within the 2.5 m deck
      payload_offset_z: [0.3, 0.8]         # assumed: stacked on the deck (raises the CoG)
  - name: fast
    episodes: 8
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]       # assumed: any axis
      tilt_peak_deg: [30.0, 45.0]          # assumed: well past the tripod's limits
      tilt_rate_deg_s: [4.0, 6.0]          # assumed: a fast platform (2–3× the paper's): little time to act
      friction: [0.7, 1.0]                 # assumed: dry steel/rubber range
      payload_mass: [0.0, 500.0]           # assumed: as the random suite
      payload_offset_x: [-0.4, 0.4]        # assumed: as the random suite
      payload_offset_y: [-0.3, 0.3]        # assumed: as the random suite
  - name: sixleg
    episodes: 8
    distribution:
      stance: ["all"]
      # assumed: sideways tilts (the six-leg polygon's side edge is its weakest, ≈ 47° on level ground)
      tilt_azimuth_deg: [[0.0, 20.0], [160.0, 200.0], [340.0, 360.0]]
      tilt_peak_deg: [44.0, 50.0]          # assumed: up to the platform's 50° actuator limit
      tilt_rate_deg_s: [1.5, 3.0]          # assumed: moderate
      friction: [1.0, 1.25]                # assumed: high-grip feet, so the robot tips before it slides (tan 48° ≈ 1.11)
      payload_mass: [500.0, 1500.0]        # assumed: a heavy load, 10–30 % of the robot's mass
      payload_offset_x: [-0.4, 0.4]        # assumed: as the random suite
      payload_offset_y: [-0.6, 0.6]        # assumed: off-centre sideways, within the 2.5 m deck
      payload_offset_z: [0.3, 0.8]         # assumed: stacked on the deck (raises the CoG)
  - name: lowfriction
    episodes: 8
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]       # assumed: any axis
      tilt_peak_deg: [24.0, 34.0]          # assumed: at the tripod's tipping limits and near the slide limit
      tilt_rate_deg_s: [1.5, 3.0]          # assumed: moderate
      friction: [0.5, 0.65]                # assumed: wet/oily plate; slides past atan μ ≈ 27–33°
      payload_mass: [0.0, 500.0]           # assumed: as the random suite
      payload_offset_x: [-0.4, 0.4]        # assumed: as the random suite
      payload_offset_y: [-0.3, 0.3]        # assumed: as the random suite
  - name: sea
    episodes: 8
    distribution:
      stance: ["135", "246"]
      tilt_azimuth_deg: [0.0, 360.0]       # assumed: any axis
      tilt_peak_deg: [15.0, 30.0]          # assumed: a moderate standing tilt (a listing deck) ...
      tilt_rate_deg_s: [1.5, 3.0]          # assumed: moderate
      motion_end_s: [15.0, 25.0]           # assumed: ... with a roll lasting 15–25 s (1–5 periods)
      sine_amplitude_deg: [8.0, 15.0]      # assumed: heavy-sea roll/pitch, 8–15° (so the tipping edge swaps
                                           #   sides and a second decision can be needed)
      sine_period_s: [5.0, 12.0]           # assumed: sea-state roll periods
      sine_azimuth_deg: [0.0, 360.0]       # assumed: any axis, independent of the ramp's
      sine_phase_deg: [0.0, 360.0]         # assumed: any phase (faded in over 2 s)
      friction: [0.85, 1.2]                # assumed: dry to high-grip feet (the roll adds up to 15° of tilt)
      payload_mass: [0.0, 500.0]           # assumed: as the random suite
      payload_offset_x: [-0.4, 0.4]        # assumed: as the random suite
      payload_offset_y: [-0.3, 0.3]        # assumed: as the random suite
  # Version 3: the walking family (issue #13's "walking starts"; appended, so every family above keeps its
  # draws, names and episode seeds). The robot walks the §5.1 tripod gait (HexapodWalk-v0) towards an
  # unseen unilateral cliff; the time-driven gait lifts a tripod after a foot stepped into the void, which
  # leaves two stance legs. There the paper's judgment (§4.1–4.2, a support polygon) is undefined, so a
  # method must act on other information or earlier. Added after the walking swing legs were fixed to hold
  # a loaded foot (issue #11 item 2; before, the lifted legs gave way and no single command saved it).
  - name: cliff
    episodes: 8
    env: walk                              # its own defaults and distribution: the shared ones are plate fields
    defaults: {terrain: cliff, walk_cycles: 8, cliff_depth: 2.0, cliff_y: 0.0, friction: 0.8}   # as configs/scenarios/cliff.yaml
    distribution:
      cliff_side: ["left", "right"]        # assumed: either side (cliff.yaml has the right side only)
      cliff_x: [3.0, 6.0]                  # assumed: as cliff.yaml (the first void step after 21–45 s of walking)
      direction_deg: [-10.0, 10.0]         # assumed: as cliff.yaml
      payload_mass: [0.0, 500.0]           # assumed: as cliff.yaml
      payload_offset_x: [-0.3, 0.3]        # assumed: as cliff.yaml
      payload_offset_y: [-0.2, 0.2]        # assumed: as cliff.yaml
      payload_offset_z: 0.3                # assumed: as cliff.yaml
      noise_attitude_deg: [0.0, 0.2]       # assumed: as the shared distribution (IMU-grade noise)
      noise_gyro: [0.0, 0.005]
      noise_accel: [0.0, 0.05]
      noise_joint: [0.0, 0.0005]
      noise_force_frac: [0.0, 0.02]
