# Tried: the live model started from the best scene teacher (espnetv2-s2-teacher2.onnx, which
# knows CamVid's streets at 640x480) instead of the Cityscapes weights, then taught at the
# deployed 320x240 what the default's three recipes taught it (curbs, crosswalks, obstacles, the
# pedestrian's viewpoint, cast shadows), in one run of six epochs. Not shipped: more CamVid
# sidewalk and mIoU, fewer curbs and more false warnings than the default (default.md, Tried).
#   assist teach --config config/train/espnetv2-s2-from-teacher2.yaml --teacher config/models/espnetv2-s2-teacher2.onnx
#   assist teach --config config/train/espnetv2-s2-from-teacher2.yaml \
#     --curb-teacher ../shared/weights/road-segmentation-adas-0001/road-segmentation-adas-0001.xml
#   assist train --config config/train/espnetv2-s2-from-teacher2.yaml --out runs/espnetv2-s2-from-teacher2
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
seed: 9
val_max: 0
precision: auto
channels_last: false
select: mean
init:
  # the best scene teacher, read back from its ONNX file (assist/models/reimport.py)
  weights: config/models/espnetv2-s2-teacher2.onnx
distill:
  cache: assist-data/teacher/espnetv2-s2-teacher2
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
  lr: 4.0e-4
  lr_decay: 0.8
  weight_decay: 0.0
  head_lr_scale: 20.0
stages:
  - {name: full, epochs: 6}
