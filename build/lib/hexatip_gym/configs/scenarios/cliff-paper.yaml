# The unilateral cliff of §5.1 / Fig. 5, one deterministic case. The paper gives neither the edge
# position nor the depth; it reports that leg 4 (right front) steps into the void at 21.06 s. With our
# phasing (hexatip_gym/gait.py) leg 4's touchdowns are planned at 9, 15 and 21 s with the foot at world
# x ≈ 2.89, 3.39 and 3.89 m (body advance 0.5 m per cycle from t = 6 s), so an edge at x = 3.64 m — midway
# between the 15 s foothold (+ foot radius) and the 21 s one (− foot radius) — makes the 21 s step the
# first one into the void ("calibrated" against the paper's 21.06 s, not against any margin value).
# The void lies on the right (−y) of the centre line (cliff_y = 0); depth 2 m (assumed) is beyond the
# leg's reach (the foot reaches ≈ 0.55 m below its stance height), so the foot finds no ground.
env: walk
defaults: {terrain: cliff, walk_cycles: 5, cliff_side: right, cliff_depth: 2.0, cliff_y: 0.0}
scenarios:
  - {name: cliff-paper, cliff_x: 3.64}
