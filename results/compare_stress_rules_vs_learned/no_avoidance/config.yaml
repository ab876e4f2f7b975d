experiment:
  name: compare_stress
  description: Level II agents against a Level I that hovers, aborts a landing, crosses
    the view and takes off late, with gusts and a partly hidden tag board.
  world: paper_lab
  agents:
    level_1: level1_stress
    level_2:
    - level2_no_avoidance
  episodes: 100
  seed: 9000
  max_time: 120.0
  scenario:
    level1_takeoff_delay:
    - 0.0
    - 26.0
    start_jitter:
      level_1:
        radius:
        - 0.0
        - 0.3
        yaw:
        - 0.0
        - 0.3
      level_2:
        radius:
        - 0.0
        - 0.2
        yaw:
        - 0.0
        - 0.1
    wind_speed:
    - 0.0
    - 0.5
    gust_std:
    - 0.0
    - 0.4
    image_noise_std: null
    image_latency:
    - 0.0
    - 0.1
    camera_rate_hz: {}
    occluder:
      probability: 0.5
      width:
      - 0.1
      - 0.3
      distance:
      - 0.2
      - 0.4
      offset:
      - -0.7
      - 0.7
    sensors: documented
    faults: {}
  params:
    level_1.descent_speed: 0.1
    level_1.final_height: 0.45
    level_1.final_speed: 1.0
    level_2.takeoff_delay: 6.0
  sweep: {}
  env:
    render_cameras: true
    reward:
      progress: 1.0
      landed_on_target: 10.0
      landed_off_target: -2.0
      crash: -10.0
      contact: -5.0
      intrusion: -1.0
      time: -0.05
      safety_radius: 0.6
      safety_above: 0.5
  video: false
  video_fps: 10.0
  expect: {}
  paper_timeline: false
  notes: ''
source: /work/main/experiments/compare_stress.yaml
world:
  name: paper_lab
  description: Two quadrotors without communication land on adjacent pads. Level I
    (QDrone-like, down camera) lands on AprilTag 6; Level II (Tello, front camera)
    localises from tags 0-5 on the board and waits for Level I.
  physics:
    physics_hz: 240
    control_hz: 48
    force_update: control
    gravity: 9.81
    air_density: 1.225
    effects:
      drag: true
      ground_effect: true
      downwash: true
    wind:
      steady:
      - 0.0
      - 0.0
      - 0.0
      gust_std: 0.0
      gust_time_constant: 2.0
  renderer: auto
  tag_family: tag36h11
  floor_color:
  - 0.55
  - 0.55
  - 0.52
  tags:
  - id: 0
    size: 0.3
    position:
    - -0.5
    - 4.499
    - 1.35
    rpy:
    - 1.5707963267948966
    - 0.0
    - 0.0
  - id: 1
    size: 0.3
    position:
    - 0.0
    - 4.499
    - 1.35
    rpy:
    - 1.5707963267948966
    - 0.0
    - 0.0
  - id: 2
    size: 0.3
    position:
    - 0.5
    - 4.499
    - 1.35
    rpy:
    - 1.5707963267948966
    - 0.0
    - 0.0
  - id: 3
    size: 0.3
    position:
    - -0.5
    - 4.499
    - 0.85
    rpy:
    - 1.5707963267948966
    - 0.0
    - 0.0
  - id: 4
    size: 0.3
    position:
    - 0.0
    - 4.499
    - 0.85
    rpy:
    - 1.5707963267948966
    - 0.0
    - 0.0
  - id: 5
    size: 0.3
    position:
    - 0.5
    - 4.499
    - 0.85
    rpy:
    - 1.5707963267948966
    - 0.0
    - 0.0
  boards:
  - size:
    - 1.7
    - 1.1
    - 0.02
    position:
    - 0.0
    - 4.5
    - 1.1
    rpy:
    - 1.5707963267948966
    - 0.0
    - 0.0
    color:
    - 0.95
    - 0.95
    - 0.95
  drones:
    level_1:
      airframe: level1_quad
      start:
        position:
        - -1.0
        - 1.5
        - 0.0
        yaw: 0.0
      camera:
        resolution:
        - 640
        - 480
        fov_deg: 90.0
        fov_axis: diagonal
        render_resolution:
        - 320
        - 240
        grayscale: true
        rate_hz: 30.0
        near: 0.02
        far: 50.0
        mount:
          position:
          - 0.0
          - 0.0
          - -0.045
          rpy:
          - 0.0
          - 1.5707963267948966
          - 0.0
        effects:
          noise_std: 0.0
          blur_sigma_px: 0.0
          exposure: 1.0
      site:
        kind: pad
        position:
        - 0.0
        - 3.1
        - 0.0
        size:
        - 0.6
        - 0.6
        thickness: 0.005
        tag_id: 6
        tag_size: 0.3
        yaw: 0.0
      sensors:
        imu: null
        range: null
        baro: null
        position_estimate: null
        video: null
        motion_blur: null
      priority: 1
    level_2:
      airframe: tello
      start:
        position:
        - 0.6
        - 1.5
        - 0.0
        yaw: 1.5707963267948966
      camera:
        resolution:
        - 960
        - 720
        fov_deg: 82.6
        fov_axis: diagonal
        render_resolution:
        - 480
        - 360
        grayscale: false
        rate_hz: 30.0
        near: 0.02
        far: 50.0
        mount:
          position:
          - 0.049
          - 0.0
          - 0.0
          rpy:
          - 0.0
          - 0.0
          - 0.0
        effects:
          noise_std: 0.0
          blur_sigma_px: 0.0
          exposure: 1.0
      site:
        kind: zone
        position:
        - 0.75
        - 3.1
        - 0.0
        radius: 0.25
      sensors:
        imu: null
        range: null
        baro: null
        position_estimate: null
        video: null
        motion_blur: null
      priority: 2
  flight_area:
  - -3.0
  - 3.0
  - -1.0
  - 4.0
agents:
  level2_no_avoidance:
    level_1:
      policy: tag_follower
      role: level_1
      calibration: calibration/paper_lab_level_1.yaml
      params:
        cruise_height: 1.2
        approach_tolerance: 0.15
        transit_gain: 1.0
        transit_speed: 0.6
        search_leg: 0.35
        search_max_radius: 1.75
        servo_gain: 0.9
        servo_speed: 0.4
        descent_speed: 0.1
        cone_slope: 0.3
        final_height: 0.45
        final_tolerance: 0.04
        final_speed: 1.0
        lost_timeout: 0.6
        reacquire_height: 1.2
        climb_speed: 0.5
        detector_backend: pupil
        quad_decimate: 1.0
        hold_before_descent:
        - 0.0
        - 30.0
        abort_probability: 0.3
        abort_height: 0.3
        detour:
        - - 1.8
          - 2.6
        - - -1.2
          - 2.6
        detour_probability: 0.3
      source: /work/main/agents/level1_stress.yaml
    level_2:
      policy: no_avoidance
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        command_hold: 1.0
        cruise_height: 0.7
        takeoff_delay: 6.0
        climb_speed: 0.5
        cruise_gain: 0.5
        cruise_speed: 0.3
        arrive_tolerance: 0.08
        land_speed: 0.2
        heading_gain: 1.0
        fix_gain: 0.5
        heading_fix_gain: 0.1
        min_tags: 2
        tag_backend: pupil
      source: /work/main/agents/level2_no_avoidance.yaml
variants:
- name: level2_no_avoidance
  policy: level2_no_avoidance
  cell: {}
