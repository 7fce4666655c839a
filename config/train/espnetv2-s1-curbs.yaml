# A trial, not shipped (its figures are in config/models/espnetv2-s1-robust.md): the default's
# recipe with the synthetic walks at half the samples, class-weighted focal loss and 9 epochs;
# curbs stayed at 0 %.
# ESPNetv2 (s = 1.0) for the live loop, curbs weighted: fine-tuned from its Cityscapes weights at
# 320x240 with multi-scale crops, on CamVid train and the synthetic walks, with the paper's focal
# loss on the ground truth and a soft-label term to the fine-tuned s = 2.0 teacher (its cache,
# made for exactly these images, is the distilled ERF-PSPNet's).
#   assist teach --config config/train/erfpsp-distill.yaml --teacher config/models/espnetv2-s2.onnx
#   assist train --config config/train/espnetv2-s1-curbs.yaml --out runs/espnetv2-s1-curbs
#   assist export runs/espnetv2-s1-curbs/best.pt --out runs/espnetv2-s1-curbs/model.onnx
# Pretrained weights carry knowledge of many streets that 367 CamVid images cannot give a model
# trained from scratch on two CPU cores; s = 1.0 is the ESPNetv2 that fits the live budget.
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
seed: 0
val_max: 0
precision: auto
channels_last: false
init:
  # ESPNetv2 s = 1.0 on Cityscapes (MIT code; Cityscapes terms: non-commercial research use).
  weights: ../shared/weights/espnetv2-cityscapes/espnetv2_s_1.0_city_1024x512.pth
distill:
  cache: assist-data/teacher/espnetv2-s2
  weight: 1.0
  temperature: 1.0
train:
  - {kind: camvid, root: ../shared/data/camvid, split: train, weight: 0.5}
  - {kind: walks, root: assist-data/synthetic, weight: 0.5, every: 3}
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
  kind: focal
  gamma: 2.0
  # road, sidewalk, curb, crosswalk, terrain, building, vegetation, pole, vehicle, person, sky,
  # obstacle, sign, fence, rider: curbs are a fraction of a percent of the training pixels and
  # a thin band at 320x240, so they (and crosswalks) weigh more.
  class_weights: [1, 1, 6, 3, 1, 1, 1, 2, 1, 1, 1, 2, 1, 1, 1]
optim:
  lr: 5.0e-4
  lr_decay: 0.85
  weight_decay: 0.0
stages:
  - {name: full, epochs: 9}
