# ERF-PSPNet (the paper's model, sequential dilations) distilled from the fine-tuned ESPNetv2
# teacher (config/train/espnetv2-s2.yaml), at the deployed 320x240 with multi-scale crops.
#   assist train --config config/train/espnetv2-s2.yaml --out runs/espnetv2-s2
#   assist teach --config config/train/erfpsp-distill.yaml --teacher runs/espnetv2-s2/best.pt
#   assist train --config config/train/erfpsp-distill.yaml --out runs/erfpsp-distill
#   assist export runs/erfpsp-distill/best.pt --out config/models/erfpsp-distill.onnx
# The loss is the paper's focal loss on the ground truth (CamVid, synthetic walks; pixels they
# leave unlabelled take the teacher's class where it is confident) plus a soft-label term to the
# teacher's probabilities. bf16 autocast with channels-last where the CPU has native bf16 (`auto`):
# a training step of this model at 320x240, batch 16, took 2.0 s against 3.0 s in fp32 on 2 AMX
# cores; without AMX or AVX512-BF16, bf16 is emulated and slower than fp32, so auto keeps fp32.
# 2 encoder epochs and 11 full ones of 800 crops: about 60 minutes on the 2 AMX cores.
model: erfpsp-seq
label_set: assist
width: 320
height: 240
crop_width: 320
crop_height: 240
# Crops are cut from images homogenised to 1.5 x 320x240 and rescaled by U[0.5, 1] (never below
# the crop size): scales from 1.0x to 1.5x the deployed view.
base_scale: 1.5
batch_size: 16
samples_per_epoch: 800
workers: 2
seed: 0
val_max: 0
precision: auto
channels_last: true
distill:
  cache: assist-data/teacher/espnetv2-s2
  weight: 1.0
  temperature: 1.0
train:
  # The teacher recipe's sources (the cache is made for exactly these images), other weights.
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
augment: {flip: true, scale: true, rotate: true, color: true, hue: true, sharpness: true}
loss: {kind: focal, gamma: 2.0}
optim:
  lr: 1.0e-3
  lr_decay: 0.85
  weight_decay: 2.0e-4
stages:
  - {name: encoder, epochs: 2}
  - {name: full, epochs: 11}
