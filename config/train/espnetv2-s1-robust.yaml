# ESPNetv2 (s = 1.0) for the live loop, taught to read noisy, blurred and washed-out images: the
# default's recipe (config/train/espnetv2-s1-live.yaml) with the camera-fault augmentations on
# (exposure, blur, sensor noise, and hue and sharpness as in the paper), 8 epochs. The
# cross-camera study found the default breaking down under noise and overexposure
# (docs/study/report.md) where the ERF-PSPNet models, trained with texture augmentation, hold.
#   assist teach --config config/train/erfpsp-distill.yaml --teacher config/models/espnetv2-s2.onnx
#   assist train --config config/train/espnetv2-s1-robust.yaml --out runs/espnetv2-s1-robust
#   assist export runs/espnetv2-s1-robust/best.pt --out runs/espnetv2-s1-robust/model.onnx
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
loss: {kind: focal, gamma: 2.0}
optim:
  lr: 5.0e-4
  lr_decay: 0.85
  weight_decay: 0.0
stages:
  - {name: full, epochs: 8}
