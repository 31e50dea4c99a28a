# Flat-ground tripod walking of §5.1 (HexapodWalk-v0): no tip is expected, so every recovery command is
# a false alarm. Gait values are the paper's (§5.1: stand 3 s, β = 14/24, step length 500 mm, T = 6 s,
# sample time 0.02 s); 10 gait cycles after the 3 s of standing = 63 s per episode (issue #5).
# Assumed: the swing lift height (0.25 m) and the meaning of "step length" (the body advance per cycle,
# step_length_means: stride; see hexatip_gym/gait.py). The diagonal case walks at 15° to the left and the
# loaded case carries 500 kg 0.3 m ahead of the body origin (both assumed, to exercise the kwargs).
env: walk
defaults: {terrain: flat, walk_cycles: 10, friction: 0.8}
scenarios:
  - {name: walk-straight}
  - {name: walk-diagonal, direction_deg: 15.0}
  - {name: walk-payload, payload_mass: 500.0, payload_offset: [0.3, 0.0, 0.3]}
