# The paper's lab with a third drone: Level I and two Tellos, each waiting for every drone above it.
#
# Axes follow the paper's Fig. 8 and stay ENU: +y points towards the tag board, +x is to the right
# when Level II's front camera faces the board, z is up. Lengths in metres, angles in radians.
# Tag sizes are the edge of the black square (AprilTag convention). The paper gives no lab dimensions:
# the distances below are chosen so that Level II sees all six tags from its start (3.0 m from the board:
# 23 px tags at the 480x360 render, for PnP to about a centimetre) and at least four from its landing zone
# (1.4 m), and sees Level I descending onto its pad.
name: three_drones
description: >-
  The paper's lab with two Tellos: Level I (QDrone-like, down camera) lands on AprilTag 6; Level II
  (Tello) lands in the zone beside the pad once Level I is down; Level III (a second Tello) lands in the
  zone beside Level II's once both are down. No communication: each waits for what it sees.

physics:
  physics_hz: 240
  control_hz: 48
  effects: {drag: true, ground_effect: true, downwash: true}
  wind: {steady: [0.0, 0.0, 0.0], gust_std: 0.0, gust_time_constant: 2.0}

tag_family: tag36h11

# Upright white board facing -y, towards Level II's start; rpy [pi/2, 0, 0] stands a board frame up.
boards:
  - {size: [1.7, 1.1, 0.02], position: [0.0, 4.5, 1.1], rpy: [1.5707963267948966, 0.0, 0.0]}

# Tags 0-5: two rows of three, 1 mm proud of the board face. 24 corners for Level II's PnP.
tags:
  - {id: 0, size: 0.30, position: [-0.5, 4.499, 1.35], rpy: [1.5707963267948966, 0.0, 0.0]}
  - {id: 1, size: 0.30, position: [0.0, 4.499, 1.35], rpy: [1.5707963267948966, 0.0, 0.0]}
  - {id: 2, size: 0.30, position: [0.5, 4.499, 1.35], rpy: [1.5707963267948966, 0.0, 0.0]}
  - {id: 3, size: 0.30, position: [-0.5, 4.499, 0.85], rpy: [1.5707963267948966, 0.0, 0.0]}
  - {id: 4, size: 0.30, position: [0.0, 4.499, 0.85], rpy: [1.5707963267948966, 0.0, 0.0]}
  - {id: 5, size: 0.30, position: [0.5, 4.499, 0.85], rpy: [1.5707963267948966, 0.0, 0.0]}

# Where mission plans (approach points, search patterns) may send a drone: clear of the board by 0.5 m.
flight_area: [-3.0, 3.0, -1.0, 4.0]

# The drones in priority order: a drone waits for every drone above it (the paper's scheme).
drones:
  level_1:
    priority: 1
    airframe: level1_quad
    start: {position: [-1.0, 1.5, 0.0], yaw: 0.0}
    # Level I's pad on the floor, tag 6 at its centre facing up.
    site: {kind: pad, position: [0.0, 3.1, 0.0], size: [0.6, 0.6], thickness: 0.005, tag_id: 6, tag_size: 0.30}
    camera:
      # OV7251: 640x480 global-shutter mono. Its lens FOV on the QDrone is not published; 90 deg diagonal
      # is an assumption (a typical wide VGA navigation camera).
      resolution: [640, 480]
      fov_deg: 90.0
      fov_axis: diagonal
      render_resolution: [320, 240]
      grayscale: true
      rate_hz: 30.0
      mount: {position: [0.0, 0.0, -0.045], rpy: [0.0, 1.5707963267948966, 0.0]}
  level_2:
    priority: 2
    airframe: tello
    # Facing the board: body x along world +y.
    start: {position: [0.6, 1.5, 0.0], yaw: 1.5707963267948966}
    # Level II's landing zone beside the pad (0.75 m between centres: the drones' spans are 0.38 m and
    # 0.15 m).
    site: {kind: zone, position: [0.75, 3.1, 0.0], radius: 0.25}
    camera:
      # Tello 720p video is 960x720 (4:3). DJI's 82.6 deg does not say which axis: we take it as the
      # diagonal, the usual convention of DJI spec sheets (horizontal 70.2 deg, vertical 55.5 deg).
      resolution: [960, 720]
      fov_deg: 82.6
      fov_axis: diagonal
      render_resolution: [480, 360]
      grayscale: false
      rate_hz: 30.0
      mount: {position: [0.049, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
  level_3:
    priority: 3
    airframe: tello
    # Behind Level II, to its right, facing the board too: from 2.6 m before its zone its camera sees both
    # sites it waits for (the pad 27 deg left, Level II's zone 12 deg left; both 14-15 deg below the
    # horizon at cruise height). Beside Level II (y = 1.5) the pad lay outside its 35 deg half-angle and a
    # landed Tello at the image's bottom edge, where the detector loses it.
    start: {position: [1.3, 0.5, 0.0], yaw: 1.5707963267948966}
    # Level III's zone beside Level II's (0.6 m between centres: 0.1 m between the discs' edges).
    site: {kind: zone, position: [1.35, 3.1, 0.0], radius: 0.25}
    camera:
      resolution: [960, 720]
      fov_deg: 82.6
      fov_axis: diagonal
      render_resolution: [480, 360]
      grayscale: false
      rate_hz: 30.0
      mount: {position: [0.049, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
