# The paper lab (worlds/paper_lab.yaml) with Level II starting 2 m further back (5 m from the tag board)
# and Level I starting further left, out of Level II's view from its whole normal flight.
#
# From paper_lab's start Level II reaches its zone within 10 s of taking off, and from there Level I's
# pad lies 90 deg to its left, out of view; the paper's Level II flew its normal phase for 11 s and was
# still far enough back to watch Level I land. The paper gives no lab dimensions. From 5 m the tags are
# about 20 px at the 480x360 render: PnP fixes, coarser at the start (paper_lab's README measured 9 cm
# of lateral error at 4.5 m, 3 cm at 3 m) and finer as Level II closes in. Used by
# experiments/paper_timeline.yaml.
extends: paper_lab
name: paper_timeline
description: >-
  The paper lab with Level II starting 5 m from the tag board, for the paper's timeline: Level II flies
  its normal phase for about 11 s before it sees Level I.
drones:
  level_1:
    start: {position: [-1.5, 1.0, 0.0], yaw: 0.0}
  level_2:
    start: {position: [1.0, -0.5, 0.0], yaw: 1.5707963267948966}
