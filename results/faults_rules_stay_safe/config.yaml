experiment:
  name: faults
  description: Level II agents through camera blackout, frozen frame, detector outage
    and false positives, PnP loss, an IMU bias step, ToF dropout, command loss and
    a gust stronger than the Tello holds.
  world: paper_lab
  agents:
    level_1: level1_tag_follower
    level_2:
    - level2_paper_rule
    - level2_tracking
  episodes: 20
  seed: 5000
  max_time: 60.0
  scenario:
    level1_takeoff_delay:
    - 0.0
    - 3.0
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
    gust_std: null
    image_noise_std: null
    image_latency:
    - 0.0
    - 0.1
    camera_rate_hz: {}
    faults:
      camera_blackout:
        drone: null
        onset:
        - 6.0
        - 22.0
        duration:
        - 2.0
        - 8.0
        probability: 1.0
        kind: camera_blackout
      frozen_frame:
        drone: null
        onset:
        - 6.0
        - 22.0
        duration:
        - 2.0
        - 8.0
        probability: 1.0
        kind: frozen_frame
      detector_outage:
        drone: null
        onset:
        - 6.0
        - 22.0
        duration:
        - 2.0
        - 10.0
        probability: 1.0
        kind: detector_outage
      false_positives:
        drone: null
        onset:
        - 6.0
        - 22.0
        duration:
        - 2.0
        - 6.0
        probability: 1.0
        kind: false_positives
        boxes: 2
        size_px:
        - 40.0
        - 160.0
        confidence:
        - 0.55
        - 0.95
      pnp_loss:
        drone: null
        onset:
        - 6.0
        - 22.0
        duration:
        - 5.0
        - 15.0
        probability: 1.0
        kind: pnp_loss
      imu_bias:
        drone: null
        onset:
        - 3.0
        - 20.0
        duration:
        - 60.0
        - 60.0
        probability: 1.0
        kind: imu_bias
        velocity_bias:
        - 0.05
        - 0.2
        attitude_bias:
        - 0.0
        - 0.05
      tof_dropout:
        drone: null
        onset:
        - 5.0
        - 28.0
        duration:
        - 0.5
        - 4.0
        probability: 1.0
        kind: tof_dropout
      command_loss:
        drone: null
        onset:
        - 6.0
        - 28.0
        duration:
        - 1.0
        - 4.0
        probability: 1.0
        kind: command_loss
      gust:
        drone: null
        onset:
        - 6.0
        - 28.0
        duration:
        - 2.0
        - 4.0
        probability: 1.0
        kind: gust
        speed:
        - 5.0
        - 7.0
  params:
    level_1.descent_speed: 0.1
    level_1.final_height: 0.45
    level_1.final_speed: 1.0
    level_2.takeoff_delay: 6.0
  sweep:
    scenario.faults:
    - none
    - camera_blackout
    - frozen_frame
    - detector_outage
    - false_positives
    - pnp_loss
    - imu_bias
    - tof_dropout
    - command_loss
    - gust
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
source: /work/main/experiments/faults.yaml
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
      priority: 2
  flight_area:
  - -3.0
  - 3.0
  - -1.0
  - 4.0
agents:
  level2_paper_rule[faults=none]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=camera_blackout]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=frozen_frame]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=detector_outage]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=false_positives]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=pnp_loss]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=imu_bias]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=tof_dropout]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=command_loss]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_paper_rule[faults=gust]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: paper_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        sigma: 150.0
        dt: 1.5
        camera_check: true
        require_sighting: true
        site_check: true
        site_radius: 0.3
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_tracking[faults=none]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=camera_blackout]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=frozen_frame]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=detector_outage]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=false_positives]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=pnp_loss]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=imu_bias]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=tof_dropout]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=command_loss]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
  level2_tracking[faults=gust]:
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
      source: /work/main/agents/level1_tag_follower.yaml
    level_2:
      policy: tracking_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        min_confidence: 0.6
        min_box_px: 16.0
        border_margin_px: 4.0
        gate_chi2: 16.3
        level1_width: 0.39
        footprint_offset: 0.0
        size_rel_std: 0.15
        ground_std: 0.05
        pixel_std: 6.0
        accel_std: 0.5
        coast_time: 0.2
        lost_timeout: 1.0
        pad_radius: 0.3
        rest_speed: 0.1
        rest_height: 0.1
        rest_time: 1.5
        camera_check: true
        require_sighting: true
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
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
variants:
- name: level2_paper_rule[faults=none]
  policy: level2_paper_rule
  cell: &id001
    scenario.faults: none
- name: level2_paper_rule[faults=camera_blackout]
  policy: level2_paper_rule
  cell: &id002
    scenario.faults: camera_blackout
- name: level2_paper_rule[faults=frozen_frame]
  policy: level2_paper_rule
  cell: &id003
    scenario.faults: frozen_frame
- name: level2_paper_rule[faults=detector_outage]
  policy: level2_paper_rule
  cell: &id004
    scenario.faults: detector_outage
- name: level2_paper_rule[faults=false_positives]
  policy: level2_paper_rule
  cell: &id005
    scenario.faults: false_positives
- name: level2_paper_rule[faults=pnp_loss]
  policy: level2_paper_rule
  cell: &id006
    scenario.faults: pnp_loss
- name: level2_paper_rule[faults=imu_bias]
  policy: level2_paper_rule
  cell: &id007
    scenario.faults: imu_bias
- name: level2_paper_rule[faults=tof_dropout]
  policy: level2_paper_rule
  cell: &id008
    scenario.faults: tof_dropout
- name: level2_paper_rule[faults=command_loss]
  policy: level2_paper_rule
  cell: &id009
    scenario.faults: command_loss
- name: level2_paper_rule[faults=gust]
  policy: level2_paper_rule
  cell: &id010
    scenario.faults: gust
- name: level2_tracking[faults=none]
  policy: level2_tracking
  cell: *id001
- name: level2_tracking[faults=camera_blackout]
  policy: level2_tracking
  cell: *id002
- name: level2_tracking[faults=frozen_frame]
  policy: level2_tracking
  cell: *id003
- name: level2_tracking[faults=detector_outage]
  policy: level2_tracking
  cell: *id004
- name: level2_tracking[faults=false_positives]
  policy: level2_tracking
  cell: *id005
- name: level2_tracking[faults=pnp_loss]
  policy: level2_tracking
  cell: *id006
- name: level2_tracking[faults=imu_bias]
  policy: level2_tracking
  cell: *id007
- name: level2_tracking[faults=tof_dropout]
  policy: level2_tracking
  cell: *id008
- name: level2_tracking[faults=command_loss]
  policy: level2_tracking
  cell: *id009
- name: level2_tracking[faults=gust]
  policy: level2_tracking
  cell: *id010
