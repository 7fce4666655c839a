# The ERF-PSPNet paper's recipe as published (Sec. 4B): Adam at 5e-5 with exponential decay,
# weight decay 2e-4, batch 15, focal loss, 300 epochs over two stages, all augmentations.
# It was run on Mapillary Vistas; point `train`/`val` at a Vistas v1.2 copy to reproduce it.
model: erfpsp-seq
label_set: assist
width: 320
height: 240
batch_size: 15
samples_per_epoch: 18000
workers: 4
seed: 0
train:
  - {kind: vistas, root: data/vistas, split: train}
val:
  - {kind: vistas, root: data/vistas, split: val}
augment: {flip: true, scale: true, rotate: true, color: true, hue: true, sharpness: true}
loss: {kind: focal, gamma: 2.0}
optim: {lr: 5.0e-5, lr_decay: 0.99, weight_decay: 2.0e-4}
stages:
  - {name: encoder, epochs: 150}
  - {name: full, epochs: 150}
