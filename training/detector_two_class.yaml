# Two-class detector (class 0 Level I, the QDrone-like level1_quad; class 1 the Tello) for worlds with Tellos
# (worlds/three_drones.yaml: the last Tello must see the Tello above it). The shipped 1-class weights found
# 0.966 of Level I but 0.029 of a Tello (benchmarks/detector_drones.py --views 200), so training continues
# from them (marl_land.detection.train.DetectorTrainConfig): every layer is loaded, the head's Tello
# channels start at zero weights and a 1 % prior (init_new_classes: prior), the anchors are the checkpoint's.
# data/drones_v1: 35 % of the frames show a Tello (half of them with Level I too), 35 % of Level I's
# positives are mission-like, both renderers, new distractor shapes per image; seeds 20-22 are used by no
# shipped split (those use 0, 1, 2, 10, 11, 12, 101-103). Make the data (about 3 min per 1000 images on
# the 2 cores), then train:
#   marl-land detector dataset --out data/drones_v1 --images 3000 --split train --seed 20 --tello-fraction 0.35 --mission-fraction 0.35 --renderers gl,tiny --distractor-shapes per_image
#   marl-land detector dataset --out data/drones_v1 --images 400 --split val --seed 21 --tello-fraction 0.35 --mission-fraction 0.35 --renderers gl,tiny --distractor-shapes per_image
#   marl-land detector dataset --out data/drones_v1 --images 600 --split test --seed 22 --tello-fraction 0.35 --mission-fraction 0.35 --renderers gl,tiny --distractor-shapes per_image
#   marl-land detector train --config detector_two_class
#   marl-land detector eval --data data/drones_v1 --split test --weights runs/detector_two_class/best.pt
#   python benchmarks/detector_drones.py --views 200 --weights runs/detector_two_class/best.pt
# Without the CLI's --tello-fraction, the same data from Python (one split; change n_images, split, seed):
#   python -c "from marl_land.detection.dataset import DatasetConfig as C, generate; generate(C(n_images=3000, split='train', seed=20, tello_fraction=0.35, mission_fraction=0.35, renderers=('gl', 'tiny'), distractor_shapes='per_image'), 'data/drones_v1', workers=2)"
# Schedule: detector_finetune's (12 epochs of 3000 images: 41 min at 1 thread beside other jobs), with a
# slightly higher peak LR for the new class; val mAP50 is class-agnostic, best.pt follows the mean of the
# per-class AP50 (map50_classes).
data_dir: data/drones_v1
train_split: train
val_split: val
input_size: 320
width: 0.5
num_classes: 2
init_weights: agents/weights/level1_yolov4tiny.pt
init_new_classes: prior
epochs: 12
batch_size: 16
lr: 0.0005             # AdamW peak: below from-scratch (the weights are good), above detector_finetune (a new class)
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
num_workers: 1           # 1 data worker and 1 thread when the 2 cores are shared with other jobs
num_threads: 1           # (2 threads then oversubscribe them); 2 + 2 when alone
device: auto
val_every: 1
checkpoint_dir: runs/detector_two_class
