# Produced by: marl-land calibrate --camera level_2 --views 20 --seed 0 --save agents/calibration/paper_lab_level_2.yaml
#   (Python: marl_land.calibrate_job.run(world='paper_lab', camera='level_2', n_views=20, seed=0, save=...))
# Error against the simulator's true K (for information only): fx +0.21 %, fy +0.18 %; cx -0.36 px, cy +0.13 px
# Camera calibration (Zhang's method, cv2.calibrateCamera). Pixel (0, 0) is the centre of the
# top-left pixel (OpenCV); K, rms and std refer to images of image_size_px.
camera: "level_2"
image_size_px: [480, 360]  # width, height
K_px:  # [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
  - [342.21121219841257, 0.0, 239.14252765303308]
  - [0.0, 342.0832538464124, 179.62735888624715]
  - [0.0, 0.0, 1.0]
dist: [-0.001055173665444327, 0.005578525967286199, 4.1269094251276286e-05, 1.8838757069260402e-05, 0.0]  # k1, k2, p1, p2, k3 (OpenCV, dimensionless)
rms_reprojection_px: 0.12524956864598563
n_views: 20
rejected_views: {}  # view index: reason
std_px: [0.2471159162023445, 0.23915212492591117, 0.33963418985083343, 0.2548805820527577]  # of fx, fy, cx, cy
notes: "simulated: world paper_lab, camera level_2, 20 views rendered at 480x360 (nominal sensor 960x720: use Calibration.scaled(960, 720) for full-size images), tiny renderer, 9x6 inner-corner checkerboard with 0.06 m squares, seed 0"
