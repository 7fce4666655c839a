# ESPNetv2 (s = 1.0) taught real curbs: the camera-fault-robust run
# (config/train/espnetv2-s1-robust.yaml) fine-tuned for 4 more epochs with the curb teacher's
# curbs on CamVid's photos (whose labels fold the curb into the sidewalk), beside the synthetic
# walks' own curbs and the s = 2.0 teacher's soft labels.
#   assist teach --config config/train/erfpsp-distill.yaml --teacher config/models/espnetv2-s2.onnx
#   assist train --config config/train/espnetv2-s1-robust.yaml --out runs/espnetv2-s1-robust
#   pip install -e '.[curbteacher]'
#   assist teach --config config/train/espnetv2-s1-realcurbs.yaml \
#     --curb-teacher ../shared/weights/road-segmentation-adas-0001/road-segmentation-adas-0001.xml
#   assist train --config config/train/espnetv2-s1-realcurbs.yaml --out runs/espnetv2-s1-realcurbs
#   assist export runs/espnetv2-s1-realcurbs/best.pt --out runs/espnetv2-s1-realcurbs/model.onnx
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
seed: 1
val_max: 0
precision: auto
channels_last: false
init:
  # the robust run's best checkpoint, loaded whole (same model and label set)
  weights: runs/espnetv2-s1-robust/best.pt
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
  # obstacle, sign, fence, rider: the thin curb band weighs more
  class_weights: [1, 1, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
optim:
  lr: 2.5e-4
  lr_decay: 0.85
  weight_decay: 0.0
stages:
  - {name: full, epochs: 4}
