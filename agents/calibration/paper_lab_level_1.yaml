# Produced by: marl-land calibrate --camera level_1 --views 20 --seed 0 --save agents/calibration/paper_lab_level_1.yaml
#   (Python: marl_land.calibrate_job.run(world='paper_lab', camera='level_1', n_views=20, seed=0, save=...))
# Error against the simulator's true K (for information only): fx -0.10 %, fy -0.09 %; cx +0.21 px, cy -0.12 px
# Camera calibration (Zhang's method, cv2.calibrateCamera). Pixel (0, 0) is the centre of the
# top-left pixel (OpenCV); K, rms and std refer to images of image_size_px.
camera: "level_1"
image_size_px: [320, 240]  # width, height
K_px:  # [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
  - [199.80650789849454, 0.0, 159.71002790464863]
  - [0.0, 199.81710525983604, 119.37596485830674]
  - [0.0, 0.0, 1.0]
dist: [0.005061538784020124, -0.010247786011178754, 1.5753022447540852e-05, 0.000679530819604511, 0.0]  # k1, k2, p1, p2, k3 (OpenCV, dimensionless)
rms_reprojection_px: 0.12925713595773616
n_views: 20
rejected_views: {}  # view index: reason
std_px: [0.21120693737940324, 0.2044542916696194, 0.27122431590074525, 0.20305261097964256]  # of fx, fy, cx, cy
notes: "simulated: world paper_lab, camera level_1, 20 views rendered at 320x240 (nominal sensor 640x480: use Calibration.scaled(640, 480) for full-size images), tiny renderer, 9x6 inner-corner checkerboard with 0.06 m squares, seed 0"
