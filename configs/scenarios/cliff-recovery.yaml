# The cliff suite's draws (same seed, same distribution as cliff.yaml) for the recovery track (issue #13):
# up to 3 commands per episode and the posture action, so that paper-repeat, the posture rule, oracle-seq
# and learned policies can be compared where the paper's method gives no decision (two stance legs left
# when the time-driven gait lifts a tripod after a void step).
#
# Randomized unilateral-cliff walking (§5.1 generalised; all ranges uniform, all assumed). The edge lies
# 3–6 m ahead (world x) on the right side, so the first right leg over the edge — usually leg 4, the
# right front — steps into the void somewhere in 21–45 s of walking; the walking direction (±10° from
# straight ahead) changes where the feet land relative to the edge; the payload (0–500 kg, ±0.3 m) moves
# the CoG. 8 gait cycles + 3 s standing = 51 s per episode, long enough to reach the farthest edge.
env: walk
env_kwargs: {max_recoveries: 3, posture_action: true}
seed: 20240501
episodes: 12
defaults: {terrain: cliff, walk_cycles: 8, cliff_side: right, cliff_depth: 2.0, cliff_y: 0.0, friction: 0.8}
distribution:
  cliff_x: [3.0, 6.0]
  direction_deg: [-10.0, 10.0]
  payload_mass: [0.0, 500.0]
  payload_offset_x: [-0.3, 0.3]
  payload_offset_y: [-0.2, 0.2]
  payload_offset_z: 0.3
