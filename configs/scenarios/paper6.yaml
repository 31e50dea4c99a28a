# The six tipping-recovery cases of §5.2 (Fig. 6). Tilt axis and sign are explicit (ERRATA E9):
# azimuth 90° = axis +y (negative peak lifts the front: climbing), azimuth 0° = axis +x
# (negative peak drops the left side, so legs 1 and 3 load as the paper's text says).
# Paper: robot-adjustment stage 0–7 s (1-3-5) and 0–5 s (2-4-6) before the platform moves (§5.2).
# Rate and peak are not in the paper: 2°/s (calibrated) puts the ξ_f crossing near the paper's trigger
# times (14.48 s, 11.85 s); the fore/aft peak is 35° (assumed; the paper gives none). Measured since:
# the static margin (info["fasm_static_deg"]) of the 1-3-5 tripod reaches 0 at ≈ 35° of pitch, so at
# this peak the robot without intervention balances on its rear edge (the front foot lifts and lands
# again) rather than tipping; at 40° it tips, but the paper's recovered stance tips too (both measured,
# evaluate.py; not tuned either way — see the README). The lateral side edge (a13 / a46, 47.5° on level ground)
# only reaches 0 at ≈ 47° of roll, where a 5 t robot slides unless μ ≳ 1.1; the paper's lateral result
# (≈ 21.5° after recovery) implies its plate stopped near 26–28°, so the lateral cases roll to 28° on the
# default plate: ξ_f is crossed, but the robot would not tip without intervention (reported as such).
defaults: {tilt_rate_deg_s: 2.0, tilt_ramp_s: 0.5, hold_s: 5.0, friction: 0.8}
scenarios:
  - {name: climb-135,   stance: "135", tilt_azimuth_deg: 90.0, tilt_peak_deg: -35.0, tilt_start_s: 7.0}
  - {name: descend-135, stance: "135", tilt_azimuth_deg: 90.0, tilt_peak_deg: 35.0,  tilt_start_s: 7.0}
  - {name: lateral-135, stance: "135", tilt_azimuth_deg: 0.0,  tilt_peak_deg: -28.0, tilt_start_s: 7.0}
  - {name: climb-246,   stance: "246", tilt_azimuth_deg: 90.0, tilt_peak_deg: -35.0, tilt_start_s: 5.0}
  - {name: descend-246, stance: "246", tilt_azimuth_deg: 90.0, tilt_peak_deg: 35.0,  tilt_start_s: 5.0}
  - {name: lateral-246, stance: "246", tilt_azimuth_deg: 0.0,  tilt_peak_deg: 28.0,  tilt_start_s: 5.0}
