# ESPNetv2 (s = 2.0) for the live loop (the default's start, espnetv2-s2-curbs.yaml; shipped as
# config/models/espnetv2-s2-live.onnx, the default before it): the earlier default's recipe
# (espnetv2-s1-robust.yaml) on the wider network, which on an AVX2 CPU runs 320x240 within the
# speed budget (docs/results/bench_models.json: 43.0 ms against erfpsp-seq's 53.3 ms) and has
# the capacity the s = 1.0 model lacks for sidewalk and the small classes. Trained at the
# deployed 320x240 with multi-scale crops (1.0x to 1.5x the deployed view), taught by the
# fine-tuned s = 2.0 teacher run at 640x480, with the camera-fault augmentations so noisy and
# washed-out images keep their walkable area. 10 epochs of 640 crops: about an hour on 2 AVX2
# cores in fp32.
#   assist teach --config config/train/espnetv2-s2-live.yaml --teacher config/models/espnetv2-s2.onnx
#   assist train --config config/train/espnetv2-s2-live.yaml --out runs/espnetv2-s2-live
#   assist export runs/espnetv2-s2-live/best.pt --out config/models/espnetv2-s2-live.onnx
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
seed: 0
val_max: 0
precision: auto
channels_last: false
init:
  # ESPNetv2 s = 2.0 on Cityscapes (MIT code; Cityscapes terms: non-commercial research use).
  weights: ../shared/weights/espnetv2-cityscapes/espnetv2_s_2.0_city_1024x512.pth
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
  lr_decay: 0.8
  weight_decay: 0.0
stages:
  - {name: full, epochs: 10}
