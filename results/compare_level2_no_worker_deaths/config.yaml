experiment:
  name: compare_level2
  description: Paper rule vs tracking rule vs no avoidance vs oracle-detector paper
    rule vs learned PPO vs learned decision, on the same randomised paper-lab scenarios.
  world: paper_lab
  agents:
    level_1: level1_tag_follower
    level_2:
    - level2_paper_rule
    - level2_tracking
    - level2_no_avoidance
    - level2_paper_oracle
    - level2_ppo
    - level2_ppo_decide
  episodes: 167
  seed: 1000
  max_time: 90.0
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
    occluder: null
    sensors: world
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
source: /work/main/experiments/compare_level2.yaml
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
  level2_paper_rule:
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
        detect_between_samples: false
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
        heading_fix_gain: 0.1
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_rule.yaml
  level2_tracking:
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
        continue_confidence: 0.3
        min_box_px: 16.0
        min_box_height_px: 8.0
        border_margin_px: 4.0
        measure_cut_boxes: true
        gate_chi2: 16.3
        restart_after: 3
        level1_width: 0.39
        class_widths:
          tello: 0.18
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
        down_sigmas: 2.0
        every_site: true
        rebirth_on_site: true
        reacquire: true
        reacquire_depression: 0.25
        reacquire_distance: null
        reacquire_max_closer: 1.2
        reacquire_clearance: 1.0
        reacquire_min_height: 0.3
        reacquire_height: 0.3
        reacquire_max_back: 0.6
        reacquire_descend: true
        turn_to_cut: true
        turn_step: 0.15
        max_turn: 0.4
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
        heading_fix_gain: 0.1
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_tracking.yaml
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
      source: /work/main/agents/level1_tag_follower.yaml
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
  level2_paper_oracle:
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
        detector: oracle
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
        heading_fix_gain: 0.1
        min_tags: 2
        fix_timeout: 3.0
        tag_backend: pupil
      source: /work/main/agents/level2_paper_oracle.yaml
  level2_ppo:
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
      policy: learned_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        model: weights/level2_ppo.zip
        max_speed: 0.4
        sample_dt: 0.5
        command_hold: 0.25
        deterministic: true
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        fix_gain: 0.5
        heading_fix_gain: 0.1
        min_tags: 2
        tag_backend: pupil
        cruise_height: 0.7
        takeoff_delay: 6.0
        climb_speed: 0.5
        land_speed: 0.2
        heading_gain: 1.0
      source: /work/main/agents/level2_ppo.yaml
  level2_ppo_decide:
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
      policy: learned_lander
      role: level_2
      calibration: calibration/paper_lab_level_2.yaml
      params:
        model: weights/level2_ppo_decide.zip
        action: decision
        feature_set: 2
        sample_dt: 0.5
        command_hold: 1.0
        deterministic: false
        detector: yolo
        weights: null
        conf_threshold: 0.5
        iou_threshold: 0.4
        detector_backend: auto
        fix_gain: 0.5
        heading_fix_gain: 0.1
        min_tags: 2
        tag_backend: pupil
        cruise_height: 0.7
        takeoff_delay: 6.0
        climb_speed: 0.5
        cruise_gain: 0.5
        cruise_speed: 0.3
        arrive_tolerance: 0.08
        land_speed: 0.2
        heading_gain: 1.0
        fix_timeout: 3.0
      source: /work/main/agents/level2_ppo_decide.yaml
variants:
- name: level2_paper_rule
  policy: level2_paper_rule
  cell: &id001 {}
- name: level2_tracking
  policy: level2_tracking
  cell: *id001
- name: level2_no_avoidance
  policy: level2_no_avoidance
  cell: *id001
- name: level2_paper_oracle
  policy: level2_paper_oracle
  cell: *id001
- name: level2_ppo
  policy: level2_ppo
  cell: *id001
- name: level2_ppo_decide
  policy: level2_ppo_decide
  cell: *id001
provenance:
  marl_land: 0.1.0
  git:
    commit: 566f16a45874993f0fef8a2faf41028705a27a60
    dirty: false
    diff_sha256: null
  renderer: gl
  gl:
    vendor: Mesa/X.org
    renderer: llvmpipe (LLVM 15.0.6, 256 bits)
    version: 4.5 (Core Profile) Mesa 22.3.6
  libraries:
    pybullet: 3.2.7
    opencv-python-headless: 5.1.0.95
    opencv-python: 5.1.0.95
    pupil-apriltags: 1.0.4.post11
    apriltag: null
    onnxruntime: 1.32.0
    torch: 2.13.0+cpu
    stable-baselines3: 2.9.2
    pettingzoo: 1.28.0
    gymnasium: 1.4.0
    numpy: 2.4.6
    moderngl: 5.13.0
    av: 18.1.1
  python: 3.11.7
  platform: Linux-7.3.0-fc-v793-x86_64-with-glibc2.36
  machine: x86_64
  cpu_count: 2
  recorded_at: '2026-12-25T11:36:30+00:00'
  digest: e8714e61d7a4
mixed_provenance:
- marl_land: 0.1.0
  git:
    commit: b541ca691dec7e3ea390ae5e9d5fcd2b9b969d8d
    dirty: false
    diff_sha256: null
  renderer: gl
  gl:
    vendor: Mesa/X.org
    renderer: llvmpipe (LLVM 15.0.6, 256 bits)
    version: 4.5 (Core Profile) Mesa 22.3.6
  libraries:
    pybullet: 3.2.7
    opencv-python-headless: 5.1.0.95
    opencv-python: 5.1.0.95
    pupil-apriltags: 1.0.4.post11
    apriltag: null
    onnxruntime: 1.32.0
    torch: 2.13.0+cpu
    stable-baselines3: 2.9.2
    pettingzoo: 1.28.0
    gymnasium: 1.4.0
    numpy: 2.4.6
    moderngl: 5.13.0
    av: 18.1.1
  python: 3.11.7
  platform: Linux-7.3.0-fc-v793-x86_64-with-glibc2.36
  machine: x86_64
  cpu_count: 2
  recorded_at: '2026-12-25T14:33:08+00:00'
  digest: 14151ff7ee50
