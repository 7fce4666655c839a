# The default before the shadows (config/models/espnetv2-s2-curbs.onnx, its card
# espnetv2-s2-curbs.md; the start of today's default, espnetv2-s2-shadows.yaml): the previous
# default's run (espnetv2-s2-live.yaml), its best checkpoint fine-tuned with the three classes
# Cityscapes lacks made learnable. Their classifier rows start as copies of a related class (a
# curb from the sidewalk) and in the earlier runs barely moved (Adam moves a weight about lr per
# step: the curb row ended 0.17 from the sidewalk's), and the teacher, which never learnt them
# either, taught its untrained guess on every pixel. Here the classifier learns 20x faster
# (optim.head_lr_scale), the teacher is not heard on those classes (distill.skip), the curb
# teacher's curbs are put on CamVid's photos (real curbs, which CamVid labels sidewalk or road),
# and the best epoch is the one best on CamVid val and on synthetic validation walks together
# (select: mean), since CamVid has no curb.
#   assist synth --camera zedmini --seed 903 --frames 60 --size 320x240 --out assist-data/val/zedmini-seed903
#   assist synth --camera glasses --seed 904 --frames 60 --size 320x240 --out assist-data/val/glasses-seed904
#   assist synth --camera d435 --seed 905 --frames 60 --size 320x240 --out assist-data/val/d435-seed905
#   assist teach --config config/train/espnetv2-s2-curbs.yaml \
#     --curb-teacher ../shared/weights/road-segmentation-adas-0001/road-segmentation-adas-0001.xml
#   assist train --config config/train/espnetv2-s2-curbs.yaml --out runs/espnetv2-s2-curbs
#   assist export runs/espnetv2-s2-curbs/best.pt --out config/models/espnetv2-s2-curbs.onnx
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
seed: 3
val_max: 0
precision: auto
channels_last: false
select: mean
init:
  # the previous default's training run (espnetv2-s2-live.yaml), loaded whole
  weights: runs/espnetv2-s2-live/best.pt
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
  - {kind: camvid, root: ../shared/data/camvid, split: train, weight: 0.6}
  - {kind: walks, root: assist-data/synthetic, weight: 0.4, every: 3}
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
   exposure: true, blur: true, noise: true}
loss:
  kind: focal
  gamma: 2.0
  # road, sidewalk, curb, crosswalk, terrain, building, vegetation, pole, vehicle, person, sky,
  # obstacle, sign, fence, rider: the thin curb band weighs more, crosswalks and obstacles a bit
  class_weights: [1, 1, 4, 2, 1, 1, 1, 1, 1, 1, 1, 2, 1, 1, 1]
optim:
  lr: 4.0e-4
  lr_decay: 0.8
  weight_decay: 0.0
  head_lr_scale: 20.0
stages:
  - {name: full, epochs: 5}
