"""Training data: datasets (CamVid, Cityscapes, Mapillary Vistas, labelled walks) and augmentations."""
