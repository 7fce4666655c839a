"""`assist segment`: class maps, overlays and the class table for image files or folders."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from assist.runtime import ModelError, Segmenter
from config import CONFIG_DIR

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
DEFAULT_MODEL = CONFIG_DIR / "models" / "default.onnx"


def default_model() -> Path:
    if not DEFAULT_MODEL.exists():
        raise ModelError(
            f"no default model at {DEFAULT_MODEL} yet; pass --model FILE.onnx (make one with `assist export`)"
        )
    return DEFAULT_MODEL


def find_images(inputs: Iterable[str]) -> list[Path]:
    """Image files named directly or found (sorted, not recursively) in named folders."""
    found: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found += sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        elif p.is_file():
            found.append(p)
        else:
            raise FileNotFoundError(f"{p}: no such file or folder")
    if not found:
        raise FileNotFoundError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in {', '.join(inputs)}")
    return found


def overlay(
    rgb: np.ndarray, classes: np.ndarray, palette: np.ndarray, alpha: float = 0.5
) -> np.ndarray:
    return (
        rgb.astype(np.float32) * (1 - alpha) + palette[classes].astype(np.float32) * alpha
    ).astype(np.uint8)


def segment_images(
    images: list[Path], out: Path, segmenter: Segmenter, progress: bool = True
) -> list[str]:
    """Write OUT/<stem>.png (class ids), OUT/<stem>_overlay.jpg and OUT/classes.json; returns problems."""
    out.mkdir(parents=True, exist_ok=True)
    labels = segmenter.labels
    palette = labels.palette()
    (out / "classes.json").write_text(
        json.dumps(
            [
                {"id": c.id, "name": c.name, "color": list(c.color), "role": c.role}
                for c in labels.classes
            ],
            indent=1,
        )
    )
    problems = []
    stems: dict[str, int] = {}
    for path in tqdm(images, desc="segment", unit="image", disable=not progress):
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            problems.append(f"{path}: not a readable image")
            continue
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        seg = segmenter.segment_image(rgb)
        stem = path.stem
        stems[stem] = stems.get(stem, 0) + 1
        if stems[stem] > 1:  # the same file name in two input folders
            stem = f"{stem}-{stems[stem]}"
        cv2.imwrite(str(out / f"{stem}.png"), seg.classes)
        cv2.imwrite(
            str(out / f"{stem}_overlay.jpg"),
            cv2.cvtColor(overlay(rgb, seg.classes, palette), cv2.COLOR_RGB2BGR),
        )
    return problems
