# The paper's flight on the paper's clock (Section III, Fig. 8): Level II takes off, flies its normal
# phase towards its zone, first sees Level I about 11 s in, hovers at 0 cm/s (State 1) while Level I
# takes as long over its pad as in the paper's flight, decides about 37 s in that Level I has landed
# (State 2), moves and lands. `marl-land run paper_timeline`; its plots mark the paper's 11 s and 37 s.
description: >-
  The paper's experiment with the paper's timeline: Level II's normal flight first (sighting at about
  11 s), Level I's landing as long as the paper's (decision at about 37 s).
world: paper_timeline
agents:
  level_1: level1_tag_follower
  level_2: level2_paper_rule
episodes: 1
seed: 0
max_time: 90.0
params:
  # Slow servoing and a fast final drop as in experiments/paper.yaml (the touch-down is then the one
  # jump of the box centre larger than sigma), after a hover over the pad: the paper gives Level I's
  # flight only through Level II's clock (seen at 11 s, landed by 37 s). The drop starts at 0.6 m, not
  # 0.45 m: Level II waits about 2.1 m from the pad here (1.6 m in `paper`), and a 0.45 m drop moved
  # the box by only 1.1 sigma there.
  level_1: {descent_speed: 0.1, final_height: 0.6, final_speed: 1.0, hold_before_descent: 17.5}
scenario:
  # Level I's start is 59 deg to the left of Level II's take-off point, outside its 35 deg half field of
  # view; leaving at 4.8 s, Level I comes into view about 11 s in, near its pad, while Level II (off at
  # its agent file's 3 s) is still 1.9 m short of its zone.
  level1_takeoff_delay: 4.8
expect:
  collision_rate: {max: 0}
  success_rate: {min: 1}
  decision_latency_min_s: {min: 0}
  # The paper's clock (Section III): Level I seen at 11 s, its landing decided at 37 s.
  level2_sees_level1_s: {min: 10.0, max: 12.0}
  decision_at_s: {min: 35.0, max: 39.0}
paper_timeline: true
notes: >-
  Level II starts 5 m from the tag board (worlds/paper_timeline.yaml) and takes off at 3 s; Level I starts
  out of its view, takes off at 4.8 s and hovers 17.5 s over its pad before its descent. The paper gives
  neither lab dimensions nor Level I's flight: these choices set the sighting and the decision; the rule,
  its sigma and dt are the paper's (agents/level2_paper_rule.yaml).
video: true
