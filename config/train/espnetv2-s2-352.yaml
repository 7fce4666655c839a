# An option beside the default (config/models/espnetv2-s2-352.onnx, its card
# espnetv2-s2-352.md): the default (config/models/default.onnx, made by espnetv2-s2-shadows.yaml)
# continued from its exported weights (init: an .onnx, read back into torch, so no earlier run
# is needed) at 352x264 instead of 320x240, for six epochs from a learning rate of 2e-4. It
# finds more curbs and scores higher on CamVid than the default, but at 352x264 it takes
# 0.79-1.02x erfpsp-seq's time at 320x240, at the edge of the live budget, and its masks give
# more false warnings (its card). Everything else is the shadows recipe's.
# With ../shared present, from a fresh clone:
#   assist synth --camera zedmini --seed 903 --frames 60 --size 320x240 --out assist-data/val/zedmini-seed903
#   assist synth --camera glasses --seed 904 --frames 60 --size 320x240 --out assist-data/val/glasses-seed904
#   assist synth --camera d435 --seed 905 --frames 60 --size 320x240 --out assist-data/val/d435-seed905
#   assist teach --config config/train/espnetv2-s2-352.yaml --teacher config/models/espnetv2-s2.onnx
#   assist teach --config config/train/espnetv2-s2-352.yaml \
#     --curb-teacher ../shared/weights/road-segmentation-adas-0001/road-segmentation-adas-0001.xml
#   assist train --config config/train/espnetv2-s2-352.yaml --out runs/espnetv2-s2-352
#   assist export runs/espnetv2-s2-352/best.pt --out config/models/espnetv2-s2-352.onnx
model: espnetv2-s2
label_set: assist
width: 352
height: 264
crop_width: 352
crop_height: 264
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
  # the default, its weights read back from the export (assist/models/reimport.py)
  weights: config/models/default.onnx
distill:
  cache: assist-data/teacher/espnetv2-s2
  weight: 1.0
  temperature: 1.0
  # the teacher's rows for these are untrained copies of sidewalk, road and background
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
  # road, sidewalk, curb, crosswalk, terrain, building, vegetation, pole, vehicle, person, sky,
  # obstacle, sign, fence, rider: the thin curb band weighs more, crosswalks and obstacles a bit
  class_weights: [1, 1, 5, 2, 1, 1, 1, 1, 1, 1, 1, 2, 1, 1, 1]
optim:
  lr: 2.0e-4
  lr_decay: 0.8
  weight_decay: 0.0
  head_lr_scale: 20.0
stages:
  - {name: full, epochs: 6}
