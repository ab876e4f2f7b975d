# Fine-tuning of the shipped Level I detector (v2, training/detector_finetune.yaml) on data/level1_v3: flown
# through the rendered pipeline with the documented sensors, the v2 weights saw "Level I" in Level I's empty
# pad -- its tag on a white square, seen low from Level II's side -- most often in frames smeared by the
# video link's error concealment; the learned Level II took that for its first sighting and landed early
# (agents/weights/MODEL_CARD.md). v3 keeps v2's mix (35 % mission-like positives) and adds 10 % hard negatives
# of the empty pad and 40 % frames delivered through the Tello's H.264 link (half of them after lost frames),
# both renderers and new distractor shapes in every image. Trained once (8 epochs, 21 min on 2 cores, best
# epoch 5) and measured, not shipped: it cuts the pad's false positives 6x on held-out hard negatives but not
# the recall target on fresh splits (agents/weights/MODEL_CARD.md). Make the data, then train:
#   marl-land detector dataset --out data/level1_v3 --images 3000 --split train --seed 30 --mission-fraction 0.35 --renderers gl,tiny --distractor-shapes per_image --pad-view-fraction 0.1 --link-fraction 0.4
#   marl-land detector dataset --out data/level1_v3 --images 400 --split val --seed 31 (the same options)
#   marl-land detector train --config detector_finetune_v3
data_dir: data/level1_v3
train_split: train
val_split: val
input_size: 320
width: 0.5
num_classes: 1
init_weights: agents/weights/level1_yolov4tiny.pt   # v2, the shipped weights (v3 was not shipped: MODEL_CARD.md)
epochs: 8
batch_size: 16
lr: 0.0002             # AdamW peak: half of v2's fine-tune, from weights that are good on clean frames
lr_final_factor: 0.05
weight_decay: 0.0005
warmup_epochs: 0.3
ema_decay: 0.9999
ema_tau: 300           # a short EMA ramp for a short schedule
hsv_h: 0.015
hsv_s: 0.7
hsv_v: 0.4
flip_lr: 0.5
scale: 0.3
translate: 0.1
anchors: kmeans        # unused: init_weights brings its anchors
seed: 0
num_workers: 1
num_threads: 2
device: auto
val_every: 1
checkpoint_dir: runs/detector_v3
