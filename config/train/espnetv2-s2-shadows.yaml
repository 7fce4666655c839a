# The default (config/models/default.onnx, its card default.md): the previous default's run
# (espnetv2-s2-curbs.yaml, now espnetv2-s2-curbs.onnx) trained for four
# more epochs with more of the pedestrian's viewpoint and with cast shadows. The synthetic walks
# are 55 % of the samples instead of 40 %, the curb weighs 5 instead of 4, the learning rate
# starts at 3e-4, and a third of the images get a straight-edged shadow (augment: shadow), since
# without it the same run took shadow edges on the sidewalk for curbs (1.24 false warnings per
# minute on the feedback bench with its masks; 0.44 with the shadows). Everything else is the
# curb recipe's: the classifier at 20x the learning rate, the scene teacher not heard on the
# three classes it never learnt, the curb teacher's curbs on CamVid.
# After the curb recipe's commands (its header), with the same teacher caches:
#   assist train --config config/train/espnetv2-s2-shadows.yaml --out runs/espnetv2-s2-shadows
#   assist export runs/espnetv2-s2-shadows/best.pt --out config/models/default.onnx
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
seed: 4
val_max: 0
precision: auto
channels_last: false
select: mean
init:
  # the curb recipe's run (espnetv2-s2-curbs.yaml, the previous default), loaded whole
  weights: runs/espnetv2-s2-curbs/best.pt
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
  lr: 3.0e-4
  lr_decay: 0.8
  weight_decay: 0.0
  head_lr_scale: 20.0
stages:
  - {name: full, epochs: 4}
