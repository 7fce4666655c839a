# The second step of the real-curb recipe: config/train/espnetv2-s1-realcurbs.yaml's run (4
# epochs, curb weight 3) raised the curb class's probability on CamVid's teacher curbs but
# predicted curb on no pixel of CamVid val; 3 more epochs with the curb weighted 10 and a higher
# learning rate. A trial, not shipped (config/models/espnetv2-s1-robust.md says why).
#   (the steps of espnetv2-s1-realcurbs.yaml, then)
#   assist train --config config/train/espnetv2-s1-realcurbs2.yaml --out runs/espnetv2-s1-realcurbs2
#   assist export runs/espnetv2-s1-realcurbs2/best.pt --out runs/espnetv2-s1-realcurbs2/model.onnx
model: espnetv2-s1
label_set: assist
width: 320
height: 240
crop_width: 320
crop_height: 240
base_scale: 1.5
batch_size: 16
samples_per_epoch: 800
workers: 2
seed: 2
val_max: 0
precision: auto
channels_last: false
init:
  # the first curb run's best checkpoint, loaded whole
  weights: runs/espnetv2-s1-realcurbs/best.pt
distill:
  cache: assist-data/teacher/espnetv2-s2
  weight: 1.0
  temperature: 1.0
curbs:
  cache: assist-data/teacher/curbs
  # the curb teacher's probability from which CamVid's sidewalk or road pixel becomes curb
  confident: 0.5
  over: [sidewalk, road]
train:
  - {kind: camvid, root: ../shared/data/camvid, split: train, weight: 0.6}
  - {kind: walks, root: assist-data/synthetic, weight: 0.4, every: 3}
val:
  - {kind: camvid, root: ../shared/data/camvid, split: val}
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
  # obstacle, sign, fence, rider: the thin curb band weighs much more
  class_weights: [1, 1, 10, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
optim:
  lr: 4.0e-4
  lr_decay: 0.85
  weight_decay: 0.0
stages:
  - {name: full, epochs: 3}
