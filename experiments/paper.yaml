# The paper's flight (Section III, Fig. 8): Level II takes off and heads for its zone, sees Level I,
# hovers at 0 cm/s (State 1), decides Level I has landed when its box jumps by sigma (State 2), moves
# and lands beside it. `marl-land run paper` (the README's main job).
description: >-
  The paper's experiment in the simulated lab: Level I lands on tag 6 by tag following while Level II,
  without communication, waits for it with YOLOv4-tiny + NMS + f(t) and then lands in its zone.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: level2_paper_rule
episodes: 1
seed: 0
max_time: 90.0
params:
  # The paper does not give Level I's descent profile. Slow servoing (0.1 m/s) and a fast final drop
  # from 0.45 m (1 m/s) make the touch-down the one jump of the box centre larger than sigma within dt;
  # a steady 0.35 m/s descent moves the box by more than sigma per dt at this range, and the paper's rule
  # then decides while Level I is still in the air (see experiments/sigma_sweep.yaml).
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  # Level II takes off 8.5 s into the flight, so that it first sees Level I about 11 s in, as in the
  # paper, with Level I then over its pad.
  level_2: {takeoff_delay: 8.5}
expect:
  collision_rate: {max: 0}
  success_rate: {min: 1}
  decision_latency_min_s: {min: 0}
paper_timeline: true
notes: >-
  Where and why the timeline differs from the paper's: the paper reports when Level II saw Level I (11 s)
  and decided it had landed (37 s) but not Level I's flight; here Level I's descent is set by its agent
  parameters (0.1 m/s, then a drop from 0.45 m), so its touch-down, and with it the decision, come earlier
  than in the real flight. The sequence is the paper's: normal flight, State 1 (0 cm/s) while Level I
  descends, State 2 after its touch-down, landing in the zone.
video: true
