# The recipe of the from-scratch ERF-PSPNet (config/models/erfpsp-scratch.onnx, the default until 2026-12-18):
#   assist train --config config/train/erfpsp-scratch.yaml --out runs/erfpsp-scratch
# The paper's recipe (Adam, focal loss gamma 2, exponential decay, weight decay 2e-4, two stages,
# its augmentations) at a CPU budget: 2 cores, about an hour. With so few epochs the paper's
# 5e-5 learning rate (for 300 epochs on Vistas) barely moves a network trained from scratch,
# so this recipe starts at 1e-3 and decays by 0.95 per epoch; see paper.yaml for the paper's values.
model: erfpsp-seq
label_set: assist
# Export size, pixels: images are homogenised to it, rescaled by U[0.5, 1] and cropped, as in the
# paper (640x480 base, 320x240 crops), so the deployed whole-image view is the largest training scale.
width: 320
height: 240
# Training crop, pixels.
crop_width: 160
crop_height: 120
batch_size: 16
# Samples per epoch, drawn from the sources by weight.
samples_per_epoch: 800
workers: 2
seed: 0
val_max: 0
train:
  # CamVid train (real streets; CC BY-NC 4.0, research use).
  - {kind: camvid, root: ../shared/data/camvid, split: train, weight: 0.55}
  # Synthetic walks through every camera profile (curbs, crosswalks, the pedestrian viewpoint).
  - {kind: walks, root: assist-data/synthetic, weight: 0.45, every: 3}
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
  # Adam learning rate at the start of each stage.
  lr: 1.0e-3
  # Exponential decay per epoch.
  lr_decay: 0.95
  weight_decay: 2.0e-4
stages:
  # Stage 1: the encoder on 1/8-resolution labels; stage 2: the whole network.
  - {name: encoder, epochs: 4}
  - {name: full, epochs: 22}
