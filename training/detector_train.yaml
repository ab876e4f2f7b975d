# Training of Level II's YOLOv4-tiny detector of Level I (marl_land.detection.train.DetectorTrainConfig).
# Paths are relative to the working directory (the checkout's root). Make the data, then train:
#   marl-land detector dataset --out data/level1_v1 --images 4000 --split train --seed 0 --mission-fraction 0
#   marl-land detector dataset --out data/level1_v1 --images 600 --split val --seed 1 --mission-fraction 0
#   marl-land detector train [--resume]
data_dir: data/level1_v1
train_split: train
val_split: val
# 320 px (not darknet's 416) and width 0.5 (half the channels, ~1/4 the FLOPs): the shipped detector is
# trained and run on 2 CPU cores, where this is what keeps a step and an inference fast enough; one class
# (the Level I drone) needs far less capacity than COCO's 80.
input_size: 320
width: 0.5
num_classes: 1
epochs: 60
batch_size: 16
lr: 0.001              # AdamW peak learning rate
lr_final_factor: 0.05  # cosine decay ends at lr * 0.05
weight_decay: 0.0005   # conv weights only
warmup_epochs: 2       # linear warm-up, per iteration
ema_decay: 0.9999
ema_tau: 2000          # EMA ramp: decay * (1 - exp(-updates / tau)), as YOLOv5
# Augmentation (YOLOv5-style gains); no mosaic.
hsv_h: 0.015
hsv_s: 0.7
hsv_v: 0.4
flip_lr: 0.5
scale: 0.3             # zoom in [0.7, 1.3]
translate: 0.1         # shift up to 10 % of the input each way
anchors: kmeans        # k-means (1 - IoU) over the training boxes at 320 px
seed: 0
num_workers: 2
num_threads: 2
device: auto           # CUDA when available
val_every: 1
checkpoint_dir: runs/detector
