# Issue #13, a CANDIDATE family (not part of the hard suite; the lead engineer decides): loose cargo — a crate
# on the deck that slides when the deck tilts past the crate's own friction angle atan μ_c, or when its
# lashing gives way, moving the true CoG by m_c·Δx/M where the robot's estimate does not see it (it knows
# neither the crate nor where it is; the mass it weighs while settling includes it).  Model: Scenario.cargo_*
# (hexatip_gym/scenarios.py, hexatip_gym/sim/model.py _cargo_xml).  Design evidence: docs/hard/dev/cargo.md.
# Measured on a development draw only (--seed 7), as the other candidates in docs/hard/dev/.
# Every range is assumed (the paper has no cargo); "assumed: why" says what each is meant to exercise.
seed: 777                                  # this file's own draw (the dev runs use --seed 7)
env_kwargs: {max_recoveries: 3, posture_action: true}
unreachable: redraw                        # as hard.yaml
beyond_friction: redraw                    # as hard.yaml: no plate steeper than the FEET's atan μ
defaults: {tilt_ramp_s: 0.5, hold_s: 6.0, payload_offset: [0.0, 0.0, 0.3], cargo_half_size: 0.5}
# hold_s 6 (hard: 3) — assumed: time after the peak for a crate released late to slide and for the robot to act
# cargo_half_size 0.5 — assumed: a 1 m × 1 m crate footprint (a 1–1.5 t tool chest or water tank)
distribution:                              # as hard.yaml's shared distribution
  tilt_start_s: [1.0, 2.0]                 # assumed: short run-up (the settle is done by then)
  noise_attitude_deg: [0.0, 0.2]           # assumed: as the random suite (IMU-grade noise)
  noise_gyro: [0.0, 0.005]                 # assumed: as the random suite
  noise_accel: [0.0, 0.05]                 # assumed: as the random suite
  noise_joint: [0.0, 0.0005]               # assumed: as the random suite (encoder noise, rad / m)
  noise_force_frac: [0.0, 0.02]            # assumed: as the random suite (2 % force-sensor noise)
families:
  - name: cargo
    episodes: 20
    distribution:
      stance: ["135", "246"]               # assumed: tripods, as hard's payload family
      tilt_azimuth_deg: [0.0, 360.0]       # assumed: any axis (the crate slides downhill, whichever way that is)
      tilt_peak_deg: [24.0, 36.0]          # assumed: as hard's payload family (near the tripod's limits)
      tilt_rate_deg_s: [1.5, 3.0]          # assumed: moderate, as hard's payload family
      friction: [0.7, 1.0]                 # assumed: dry steel/rubber feet, as hard's tripod families
      cargo_mass: [500.0, 1500.0]          # assumed: a heavy crate, 10–30 % of the robot's mass
      cargo_x: [-1.35, 1.35]               # assumed: anywhere on the deck inside its rim (rim at ±1.85 m for the CoM)
      cargo_y: [-0.75, 0.75]               # assumed: anywhere across the deck inside its rim (±0.75 m)
      cargo_z: [0.5, 0.9]                  # assumed: CoM 0.25–0.65 m above the deck (a 0.5–1.3 m tall crate)
      cargo_friction: [0.2, 0.5]           # assumed: wet/greasy to dry steel or timber on a steel deck; it slides
                                           #   past atan μ_c ≈ 11–27°, below the feet's ≈ 35–45°
      # assumed: half the crates are loose from the start (they slide as the deck passes atan μ_c), half are
      # lashed and the lashing gives way at a random time in 4–18 s (during the ramp or the hold)
      cargo_release_s: {p: 0.5, draw: [4.0, 18.0], else: 0.0}
  # shifting cargo in a seaway (the classic way a loose load capsizes a vessel): hard's `sea` family (a listing
  # deck rolling 8–15°) with the same crates — the roll carries the deck past the crate's friction angle one
  # way and then the other, so the crate slides across and slams into the rim on the low side, moving the
  # CoG toward whichever edge the roll loads
  - name: cargosea
    episodes: 20
    distribution:
      stance: ["135", "246"]               # assumed: tripods, as hard's sea family
      tilt_azimuth_deg: [0.0, 360.0]       # assumed: any axis
      tilt_peak_deg: [15.0, 30.0]          # assumed: as hard's sea family (a listing deck) ...
      tilt_rate_deg_s: [1.5, 3.0]          # assumed: moderate
      motion_end_s: [15.0, 25.0]           # assumed: ... with a roll lasting 15–25 s (1–5 periods), as sea
      sine_amplitude_deg: [8.0, 15.0]      # assumed: heavy-sea roll/pitch, as hard's sea family
      sine_period_s: [5.0, 12.0]           # assumed: sea-state roll periods
      sine_azimuth_deg: [0.0, 360.0]       # assumed: any axis, independent of the ramp's
      sine_phase_deg: [0.0, 360.0]         # assumed: any phase (faded in over 2 s)
      friction: [0.85, 1.2]                # assumed: as hard's sea family (the roll adds up to 15° of tilt)
      cargo_mass: [500.0, 1500.0]          # assumed: as the cargo family
      cargo_x: [-1.35, 1.35]               # assumed: as the cargo family
      cargo_y: [-0.75, 0.75]               # assumed: as the cargo family
      cargo_z: [0.5, 0.9]                  # assumed: as the cargo family
      cargo_friction: [0.2, 0.5]           # assumed: as the cargo family
      cargo_release_s: {p: 0.5, draw: [4.0, 18.0], else: 0.0}   # assumed: as the cargo family
  # a carried crate (a deck crane, gantry or the robot's own arm moving a load across the deck while the
  # platform tilts): the shift's direction is the task's, not gravity's, so the CoG can move toward an edge
  # other than the one the tilt loads — after the first adjustment as well as before it
  - name: cargoshift
    episodes: 20
    distribution:
      stance: ["135", "246"]               # assumed: tripods, as the cargo family
      tilt_azimuth_deg: [0.0, 360.0]       # assumed: any axis
      tilt_peak_deg: [24.0, 36.0]          # assumed: as the cargo family
      tilt_rate_deg_s: [1.5, 3.0]          # assumed: as the cargo family
      friction: [0.7, 1.0]                 # assumed: as the cargo family
      cargo_mass: [500.0, 1500.0]          # assumed: as the cargo family
      cargo_x: [-1.35, 1.35]               # assumed: as the cargo family
      cargo_y: [-0.75, 0.75]               # assumed: as the cargo family
      cargo_z: [0.5, 0.9]                  # assumed: as the cargo family
      cargo_shift_to_x: [-1.35, 1.35]      # assumed: to anywhere on the deck inside its rim, independent of
      cargo_shift_to_y: [-0.75, 0.75]      #   the start and of the tilt (the task's destination)
      cargo_shift_start_s: [3.0, 15.0]     # assumed: any time during the ramp or early in the hold
      cargo_shift_duration_s: [2.0, 5.0]   # assumed: a crane or arm moving 0.2–1.5 m/s on average
      # cargo_release_s absent (0): the crate stays held by its carrier (cargo_friction then does not act)
