# Fine-tuning of Level II's detector on data/level1_v2 (marl_land.detection.train.DetectorTrainConfig): the v1
# weights (60-epoch schedule stopped at epoch 22, val mAP50 0.946) missed Level I resting on its pad seen
# from Level II's waiting point -- a pose the randomised v1 data rarely shows -- so v2 adds 35 % mission-like
# positives and training continues from the v1 weights with a short schedule. The v1 weights are a training
# checkpoint, not shipped: training/detector_train.yaml stopped after epoch 22 writes them,
#   marl-land detector train --epochs 22      # runs/detector/last.pt (the schedule keeps its 60 epochs)
# (the file the shipped v2 started from is in the git history: git show
# 0a8b4ed:agents/weights/checkpoints/level1_yolov4tiny_v1_epoch22.pt > runs/detector/last.pt). Make the
# data, then train:
#   marl-land detector dataset --out data/level1_v2 --images 3000 --split train --seed 10
#   marl-land detector dataset --out data/level1_v2 --images 400 --split val --seed 11
#   marl-land detector dataset --out data/level1_v2 --images 600 --split test --seed 12
#   marl-land detector train --config detector_finetune
data_dir: data/level1_v2
train_split: train
val_split: val
input_size: 320
width: 0.5
num_classes: 1
init_weights: runs/detector/last.pt   # v1 after epoch 22 (above)
epochs: 12
batch_size: 16
lr: 0.0004             # AdamW peak: lower than from scratch, the weights are already good
lr_final_factor: 0.05
weight_decay: 0.0005
warmup_epochs: 0.5
ema_decay: 0.9999
ema_tau: 500           # a shorter EMA ramp for a short schedule
hsv_h: 0.015
hsv_s: 0.7
hsv_v: 0.4
flip_lr: 0.5
scale: 0.3
translate: 0.1
anchors: kmeans        # unused: init_weights brings its anchors
seed: 0
num_workers: 1           # 1 data worker and 1 thread: the run shared the 2 cores with other jobs,
num_threads: 1           # where 2 threads oversubscribed them (10x slower steps); 2 + 2 when alone
device: auto
val_every: 1
checkpoint_dir: runs/detector_v2
