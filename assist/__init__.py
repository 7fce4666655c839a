"""Perception: segmentation models (torch), export (ONNX), runtime (onnxruntime only)."""
