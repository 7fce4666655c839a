"""`assist teach`: label a recipe's training images with a teacher model, cached on disk.

For every image of every training source of a recipe (walks: every n-th frame, as training
draws them) the teacher (an exported ONNX model predicting the recipe's label set, run by
onnxruntime at its own input size) gives per-pixel class probabilities at temperature T. They
are stored as uint8 (probability x 255), K channels last, at 1/stride of the image's label
resolution, one `.npy` per image (`<source>/<index>.npy`), with `cache.json` describing the
sources, the teacher and the merge rule. Written atomically per image, so an interrupted run
resumes where it stopped.

Merge rule (applied by training after augmentation, `merge_labels`): ground truth wherever it
exists; pixels it leaves unlabelled take the teacher's class where the teacher's probability is
at least `confident`; the soft labels feed the distillation term everywhere the teacher saw.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from tqdm import tqdm

from assist.data.augment import per_channels
from assist.data.datasets import Dataset, SourceConfig
from devices.labels import LabelSet

if TYPE_CHECKING:
    from assist.runtime import Segmenter

CACHE_FORMAT = "assist-teacher/1"


class TeacherError(ValueError):
    """A teacher cache is missing, incomplete or made for other sources."""


def source_key(src: SourceConfig) -> dict[str, Any]:
    """A training source as a cache records it (its weight changes the mixture, not the images)."""
    d = dataclasses.asdict(src)
    d.pop("weight", None)
    return d


def read_cache_info(
    root: Path, fmt: str, error: type[ValueError], what: str, make: str
) -> dict[str, Any]:
    """A label cache's cache.json (`what`: "teacher cache"; `make`: the command that makes it),
    checked for its format."""
    info_path = root / "cache.json"
    if not info_path.is_file():
        raise error(f"{info_path}: no {what}; make it with `{make}`")
    try:
        info: dict[str, Any] = json.loads(info_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"{info_path}: unreadable ({exc})") from None
    if info.get("format") != fmt:
        raise error(f"{info_path}: format {info.get('format')!r}, expected {fmt!r}")
    return info


def check_cache_fits(
    root: Path, have: Any, want: Any, complete: bool, error: type[ValueError], make: str
) -> None:
    """The cache was made for these sources (`have` == `want`) and finished."""
    if have != want:
        raise error(
            f"{root / 'cache.json'}: made for other training sources; run `{make}` again for "
            "this recipe"
        )
    if not complete:
        raise error(f"{root / 'cache.json'}: incomplete; resume it with `{make}`")


def merge_labels(labels: np.ndarray, soft: np.ndarray, ignore: int, confident: float) -> np.ndarray:
    """uint8 HxW ground truth + uint8 HxWxK teacher probabilities (x 255) -> labels where the
    unlabelled pixels take the teacher's class if its probability is at least `confident`."""
    top = soft.argmax(axis=2)
    sure = soft.max(axis=2) >= round(confident * 255)
    fill = (labels == ignore) & sure
    out = labels.copy()
    out[fill] = top[fill].astype(labels.dtype)
    return out


@dataclass
class TeacherCache:
    root: Path
    confident: float
    classes: int

    @classmethod
    def open(
        cls, root: Path, sources: list[SourceConfig], datasets: list[Dataset], labels: LabelSet
    ) -> TeacherCache:
        """Check the cache fits these sources and label set, and is complete."""
        info_path = root / "cache.json"
        info = read_cache_info(root, CACHE_FORMAT, TeacherError, "teacher cache", "assist teach")
        if info.get("label_set") != labels.name or info.get("classes") != len(labels.classes):
            raise TeacherError(
                f"{info_path}: made for label set {info.get('label_set')!r} ({info.get('classes')} classes), "
                f"the recipe uses {labels.name!r} ({len(labels.classes)})"
            )
        want = [{**source_key(s), "images": len(d)} for s, d in zip(sources, datasets, strict=True)]
        check_cache_fits(
            root,
            info.get("sources"),
            want,
            bool(info.get("complete")),
            TeacherError,
            "assist teach",
        )
        return cls(root=root, confident=float(info["confident"]), classes=int(info["classes"]))

    def load(self, source: int, index: int) -> np.ndarray:
        """uint8 hxwxK teacher probabilities x 255 of one training image."""
        arr: np.ndarray = np.load(self.root / str(source) / f"{index:06d}.npy")
        return arr


def soft_labels(
    segmenter: Segmenter, rgb: np.ndarray, size: tuple[int, int], temperature: float
) -> np.ndarray:
    """The teacher's probabilities at temperature T for one image, resized to `size` (w, h):
    uint8 hxwxK, probability x 255."""
    logits = segmenter.logits(segmenter.preprocess(rgb))[0].astype(np.float32) / temperature
    e = np.exp(logits - logits.max(axis=0, keepdims=True))
    p = (e / e.sum(axis=0, keepdims=True)).transpose(1, 2, 0)
    p = per_channels(lambda a: cv2.resize(a, size, interpolation=cv2.INTER_AREA), p)
    out: np.ndarray = (p * 255.0 + 0.5).astype(np.uint8)
    return out


def fill_cache(
    out: Path,
    info: dict[str, Any],
    datasets: list[Dataset],
    sources: Iterable[int],
    suffix: str,
    label: Callable[[np.ndarray, np.ndarray], np.ndarray],
    save: Callable[[Path, np.ndarray], None],
    desc: str,
    progress: bool,
) -> dict[str, Any]:
    """Fill (or resume) a label cache: cache.json marked incomplete, then `out/<source>/<k>
    <suffix>` = `label(rgb, labels)` for every image of `sources` without one yet, each written
    by `save` to a temporary name and renamed into place (an interrupted run resumes where it
    stopped), then cache.json complete. Returns cache.json's content."""
    (out / "cache.json").write_text(json.dumps(info, indent=1))
    chosen = list(sources)
    bar = tqdm(
        total=sum(len(datasets[i]) for i in chosen), desc=desc, unit="image", disable=not progress
    )
    for si in chosen:
        folder = out / str(si)
        folder.mkdir(exist_ok=True)
        for k in range(len(datasets[si])):
            path = folder / f"{k:06d}{suffix}"
            if not path.exists():
                tmp = folder / f".{k:06d}.tmp{suffix}"
                save(tmp, label(*datasets[si].load(k)))
                os.replace(tmp, path)
            bar.update(1)
    bar.close()
    info["complete"] = True
    (out / "cache.json").write_text(json.dumps(info, indent=1))
    return info


def teach(
    sources: list[SourceConfig],
    datasets: list[Dataset],
    labels: LabelSet,
    teacher: Path,
    out: Path,
    stride: int = 4,
    temperature: float = 1.0,
    confident: float = 0.8,
    threads: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Fill (or resume) the cache at `out`; returns cache.json's content."""
    from assist.runtime import Segmenter

    seg = Segmenter(teacher, threads=threads)
    if seg.labels.name != labels.name or len(seg.labels.classes) != len(labels.classes):
        raise TeacherError(
            f"{teacher}: predicts label set {seg.labels.name!r} ({len(seg.labels.classes)} classes), "
            f"the recipe trains {labels.name!r} ({len(labels.classes)})"
        )
    out.mkdir(parents=True, exist_ok=True)
    info: dict[str, Any] = {
        "format": CACHE_FORMAT,
        "teacher": str(teacher),
        "teacher_model": seg.meta.model,
        "teacher_input": [seg.meta.width, seg.meta.height],
        "label_set": labels.name,
        "classes": len(labels.classes),
        "stride": stride,
        "temperature": temperature,
        "confident": confident,
        "sources": [
            {**source_key(s), "images": len(d)} for s, d in zip(sources, datasets, strict=True)
        ],
        "complete": False,
    }

    def label(rgb: np.ndarray, lab: np.ndarray) -> np.ndarray:
        h, w = lab.shape
        return soft_labels(seg, rgb, (max(1, w // stride), max(1, h // stride)), temperature)

    def save(path: Path, soft: np.ndarray) -> None:
        np.save(path, soft)

    return fill_cache(
        out, info, datasets, range(len(datasets)), ".npy", label, save, "teacher", progress
    )
