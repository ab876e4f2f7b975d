# The shipped weights (marl_land/weights.py). Every loader of a file listed here checks its SHA-256
# before reading it and refuses a file that differs. After retraining or re-exporting, regenerate it:
#   python -m marl_land.weights --write
# It keeps each file's `card` and `what`; a new file gets the card its name suggests and a `what` to
# write (tests/test_weights.py fails until it is written).
# `exclude`: what never ships, relative to this folder (`name/` a folder anywhere, else a file-name
# pattern); pyproject.toml excludes the same from the wheel and the sdist. Training checkpoints are
# reproducible from training/ (the model cards say how).
exclude:
- checkpoints/
- best.pt
- last.pt
- '*_epoch*.pt'
- '*.tmp'
files:
  drones_yolov4tiny.onnx:
    sha256: 016da77a544e1e1411e3d0c17ebe8384b7a77070ab5516aa19364e28261ae2e2
    bytes: 5983656
    card: MODEL_CARD.md
    what: ONNX export of drones_yolov4tiny.pt (section "Other drones")
  drones_yolov4tiny.pt:
    sha256: f1d95f389246278ac0bb2288c84f51e0835a55ac2957e0223d6178b9837f5212
    bytes: 5955819
    card: MODEL_CARD.md
    what: the two-class YOLOv4-tiny (Level I, the Tello), for a drone that waits for a Tello ("Other drones")
  level1_yolov4tiny.onnx:
    sha256: 7d30339f0b1699852bc75ccc01b0d3fb88539d06bedc69e0bd2c98e5c0258f70
    bytes: 5978513
    card: MODEL_CARD.md
    what: ONNX export of level1_yolov4tiny.pt, what Detector.load() runs by default
  level1_yolov4tiny.pt:
    sha256: 3759468ab4c315f3ecadb660d266174f2bca01f503d41c9760a33c0b31466cc1
    bytes: 5950187
    card: MODEL_CARD.md
    what: 'the paper''s detector: one-class YOLOv4-tiny of Level I, v2 fine-tune, EMA weights of epoch 9'
  level2_ppo.zip:
    sha256: 867d907f444abbc0b9cdf0d94bb0aff1dd5988b24c891a2e9a2bd023db7d2601
    bytes: 182520
    card: MODEL_CARD_level2_ppo.md
    what: the shipped learned lander, fine-tuned under stress (section "The fine-tune under stress")
  level2_ppo_decide.zip:
    sha256: 5c9a4332c1b4f9a6d2d5e6787d643d90a53340f4c5dd9d00a63600206fcc31c6
    bytes: 191991
    card: MODEL_CARD_level2_ppo.md
    what: the learned decision from the vantage point (section "A learned decision")
  level2_ppo_decide_no_box.zip:
    sha256: e57ad23c837a9173623c6aecc5275fb74ac56ac6d3fa2fa9775fae5337faae6e
    bytes: 191991
    card: MODEL_CARD_level2_ppo.md
    what: level2_ppo_decide's ablation without the box (section "A learned decision")
  level2_ppo_no_box.zip:
    sha256: 86a58b8e9ff60bb0591c5186b1bca207fbdbbd86ecec17ef23262f7ffdcffc9b
    bytes: 182521
    card: MODEL_CARD_level2_ppo.md
    what: level2_ppo's ablation without the box (section "The fine-tune under stress")
  level2_ppo_unstressed.zip:
    sha256: 2969a683c502d69f58b11347e278561b09d84931e3b26534000bcfb55613bf89
    bytes: 179822
    card: MODEL_CARD_level2_ppo.md
    what: the first learned lander, trained without stress; the fine-tunes' start (section "The first model")
  level2_ppo_watch.zip:
    sha256: 536970cf03664f84e8acc991a9b6fa34633c84d36815a6004a584a0b519e006a
    bytes: 193595
    card: MODEL_CARD_level2_ppo.md
    what: 'the second feature set, stage 2: watches Level I (section "A Level II that watches Level I")'
  level2_ppo_watch_no_box.zip:
    sha256: 52bd3c0b523b74945cc8dce9c4b235bd7052565e2dc70663b092cc758d42e06f
    bytes: 193594
    card: MODEL_CARD_level2_ppo.md
    what: level2_ppo_watch's ablation without the box (section "A Level II that watches Level I")
  level2_ppo_watch_stage1.zip:
    sha256: 1fb88adc93cc011a0eef194a71550a673ced5487f3121c43e834759d9bbc487d
    bytes: 193591
    card: MODEL_CARD_level2_ppo.md
    what: stage 1 of the watch models, without the box (section "A Level II that watches Level I")
