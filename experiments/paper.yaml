# The paper's flight (Section III, Fig. 8): Level II takes off and heads for its zone, sees Level I,
# hovers at 0 cm/s (State 1), decides Level I has landed when its box jumps by sigma (State 2), moves
# and lands beside it. `marl-land run paper`.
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
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 0.6}
paper_timeline: true
video: true
