# The scene teacher, second recipe: espnetv2-s2.yaml continued from its export for ten more
# epochs, with the thin CamVid classes (pole, sign, person, rider, fence) and the sidewalk
# weighted up in the cross-entropy, and real photos a larger share of the crops.
# After espnetv2-s2.yaml's own commands (its card):
#   assist train --config config/train/espnetv2-s2-teacher2.yaml --out runs/espnetv2-s2-teacher2
#   assist export runs/espnetv2-s2-teacher2/best.pt --out config/models/espnetv2-s2-teacher2.onnx
model: espnetv2-s2
label_set: assist
width: 640
height: 480
crop_width: 480
crop_height: 352
batch_size: 8
samples_per_epoch: 400
workers: 2
seed: 7
val_max: 0
precision: auto
init:
  # the scene teacher, read back from its ONNX file (assist/models/reimport.py)
  weights: config/models/espnetv2-s2.onnx
train:
  # CamVid train (real streets; CC BY-NC 4.0, research use).
  - {kind: camvid, root: ../shared/data/camvid, split: train, weight: 0.85}
  # Synthetic walks through every camera profile (curbs, crosswalks, the pedestrian viewpoint).
  - {kind: walks, root: assist-data/synthetic, weight: 0.15, every: 3}
val:
  - {kind: camvid, root: ../shared/data/camvid, split: val}
synthetic:
  profiles: [glasses, prgbd, d435, zedmini, oakd]
  seeds: [101, 102]
  frames: 240
  size: [320, 240]
  out: assist-data/synthetic
augment: {flip: true, scale: true, rotate: false, color: true, hue: false, sharpness: false}
loss:
  kind: ce
  # road, sidewalk, curb, crosswalk, terrain, building, vegetation, pole, vehicle, person, sky,
  # obstacle, sign, fence, rider
  class_weights: [1, 1.5, 1, 1, 1, 1, 1, 3, 1, 2, 1, 1, 2, 1.5, 2]
optim:
  lr: 1.0e-4
  lr_decay: 0.85
  weight_decay: 0.0
stages:
  - {name: full, epochs: 10}
