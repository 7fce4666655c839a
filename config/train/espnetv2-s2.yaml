# The scene teacher: ESPNetv2 (s = 2.0) fine-tuned from its Cityscapes weights.
#   assist train --config config/train/espnetv2-s2.yaml --out runs/espnetv2-s2
#   assist export runs/espnetv2-s2/best.pt --out config/models/espnetv2-s2.onnx
# Run offline at 640x480 (the zero-shot model is much weaker at 320x240: scale), it labels the
# training images for the distilled ERF-PSPNet (config/train/erfpsp-distill.yaml). Cityscapes'
# classes are mapped onto the assist set so the pretrained classifier rows are kept; curb,
# crosswalk and obstacle start fresh and are learnt from the synthetic walks. 6 epochs of 400 crops:
# about 35 minutes on 2 AMX cores with bf16 autocast (1.7x faster than fp32 there); `auto` keeps
# fp32 on a CPU without native bf16 (on an AVX2 EPYC a bf16 step took 3x as long as fp32).
model: espnetv2-s2
label_set: assist
width: 640
height: 480
crop_width: 480
crop_height: 352
batch_size: 8
samples_per_epoch: 400
workers: 2
seed: 0
val_max: 0
precision: auto
init:
  # ESPNetv2 s = 2.0 on Cityscapes (MIT code; Cityscapes terms: non-commercial research use).
  weights: ../shared/weights/espnetv2-cityscapes/espnetv2_s_2.0_city_1024x512.pth
train:
  # CamVid train (real streets; CC BY-NC 4.0, research use).
  - {kind: camvid, root: ../shared/data/camvid, split: train, weight: 0.75}
  # Synthetic walks through every camera profile (curbs, crosswalks, the pedestrian viewpoint).
  - {kind: walks, root: assist-data/synthetic, weight: 0.25, every: 3}
val:
  - {kind: camvid, root: ../shared/data/camvid, split: val}
synthetic:
  profiles: [glasses, prgbd, d435, zedmini, oakd]
  seeds: [101, 102]
  frames: 240
  size: [320, 240]
  out: assist-data/synthetic
augment: {flip: true, scale: true, rotate: false, color: true, hue: false, sharpness: false}
loss: {kind: ce}
optim:
  lr: 2.0e-4
  lr_decay: 0.85
  weight_decay: 0.0
stages:
  - {name: full, epochs: 6}
