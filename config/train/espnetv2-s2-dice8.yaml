# espnetv2-s2-dice.yaml continued for four more epochs from its export, with the same Dice
# term on the curb: over its own four epochs the curb IoU of the validation walks was still
# rising (8.3, 9.1, 9.5, 11.7 %), and so were both mIoUs.
# After espnetv2-s2-dice.yaml's own commands (its card), with the same teacher caches:
#   assist train --config config/train/espnetv2-s2-dice8.yaml --out runs/espnetv2-s2-dice8
#   assist export runs/espnetv2-s2-dice8/best.pt --out config/models/espnetv2-s2-dice8.onnx
model: espnetv2-s2
label_set: assist
width: 320
height: 240
crop_width: 320
crop_height: 240
base_scale: 1.5
batch_size: 16
samples_per_epoch: 640
workers: 2
seed: 5
val_max: 0
precision: auto
channels_last: false
select: mean
init:
  # the Dice option, read back from its ONNX file (assist/models/reimport.py)
  weights: config/models/espnetv2-s2-dice.onnx
distill:
  cache: assist-data/teacher/espnetv2-s2
  weight: 1.0
  temperature: 1.0
  skip: [curb, crosswalk, obstacle]
curbs:
  cache: assist-data/teacher/curbs
  confident: 0.5
  over: [sidewalk, road]
train:
  - {kind: camvid, root: ../shared/data/camvid, split: train, weight: 0.45}
  - {kind: walks, root: assist-data/synthetic, weight: 0.55, every: 3}
val:
  - {kind: camvid, root: ../shared/data/camvid, split: val}
  - {kind: walks, root: assist-data/val}
synthetic:
  profiles: [glasses, prgbd, d435, zedmini, oakd]
  seeds: [101, 102]
  frames: 240
  size: [320, 240]
  out: assist-data/synthetic
augment:
  {flip: true, scale: true, rotate: false, color: true, hue: true, sharpness: true,
   exposure: true, blur: true, noise: true, shadow: true}
loss:
  kind: focal
  gamma: 2.0
  class_weights: [1, 1, 5, 2, 1, 1, 1, 1, 1, 1, 1, 2, 1, 1, 1]
  dice_weight: 0.5
  dice_classes: [curb]
optim:
  lr: 2.0e-4
  lr_decay: 0.8
  weight_decay: 0.0
  head_lr_scale: 20.0
stages:
  - {name: full, epochs: 4}
