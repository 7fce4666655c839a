"""Real curbs for training: a curb teacher's labels on real photos that have none.

CamVid's labels (and most street datasets') fold the curb into the sidewalk, so a model trained
on them never sees a real curb. Intel's road-segmentation-adas-0001 (`../shared/weights/`,
OpenVINO IR, Apache-2.0; classes background, road, curb, mark) finds real curbs well. `assist
teach --curb-teacher XML` runs it once over a recipe's training images of real photos (camvid,
cityscapes, vistas sources; walks have their own curb labels and are left alone) and caches its
curb probability per image as a PNG (probability x 255, at the label's resolution), written
atomically so an interrupted run resumes.

Training (`curbs:` in the recipe) then relabels, before augmentation, every pixel where the
teacher is at least `confident` and the ground truth says one of the `over` classes (sidewalk
or road: where the datasets put their curbs) as curb; every other label stays as it was. With
`soft:` above 0 the teacher's probability itself is also a target on those pixels (a binary
cross-entropy on the student's curb probability, `assist.train.soft_curb_loss`), so a thin
curb the teacher is 30 % sure of is not taught as plain sidewalk.

OpenVINO is needed only to make the cache (`pip install -e '.[curbteacher]'`); nothing of it is
on the run-time path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from assist.data.datasets import Dataset, SourceConfig
from assist.teach import check_cache_fits, fill_cache, read_cache_info, source_key
from devices.labels import LabelSet

CACHE_FORMAT = "assist-curb-teacher/1"
REAL_KINDS = ("camvid", "cityscapes", "vistas")  # photos whose labels hold no curb class
CURB_CHANNEL = 2  # road-segmentation-adas-0001: background, road, curb, mark


class CurbTeacherError(ValueError):
    """The curb teacher or its cache cannot be used; one line naming the file."""


class CurbTeacher:
    """road-segmentation-adas-0001 in OpenVINO: the curb probability of an RGB image."""

    def __init__(self, xml: Path, threads: int | None = None) -> None:
        try:
            import openvino as ov
        except ImportError:
            raise CurbTeacherError(
                "the curb teacher runs in OpenVINO, which is not installed: "
                "pip install -e '.[curbteacher]'"
            ) from None
        if not Path(xml).is_file():
            raise CurbTeacherError(f"{xml}: curb teacher not found (an OpenVINO .xml file)")
        config = {"INFERENCE_NUM_THREADS": threads} if threads else {}
        try:
            self.model = ov.Core().compile_model(str(xml), "CPU", config)
        except RuntimeError as exc:
            raise CurbTeacherError(f"{xml}: OpenVINO cannot load it ({exc})") from None
        shape = list(self.model.inputs[0].shape)
        if len(shape) != 4 or shape[1] != 3:
            raise CurbTeacherError(f"{xml}: input shape {shape}, expected 1x3xHxW (BGR)")
        self.size = (int(shape[3]), int(shape[2]))  # (w, h)
        self.path = Path(xml)

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        """float32 HxW curb probability at the image's size (rgb: uint8 HxWx3)."""
        bgr = cv2.resize(rgb[..., ::-1], self.size, interpolation=cv2.INTER_AREA)
        x = bgr.transpose(2, 0, 1)[None].astype(np.float32)  # 0-255, no normalisation
        out = np.asarray(self.model([x])[self.model.outputs[0]])[0]
        scores = out if out.shape[0] == 4 else out.transpose(2, 0, 1)
        prob = scores[CURB_CHANNEL].astype(np.float32)
        return cv2.resize(prob, (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_LINEAR)


def teach_curbs(
    sources: list[SourceConfig],
    datasets: list[Dataset],
    teacher: Any,
    out: Path,
    progress: bool = True,
) -> dict[str, Any]:
    """Fill (or resume) the curb cache at `out` for the real-photo sources; cache.json's
    content. `teacher(rgb) -> float32 HxW probability` (a CurbTeacher)."""
    out.mkdir(parents=True, exist_ok=True)
    taught = [i for i, s in enumerate(sources) if s.kind in REAL_KINDS]
    info: dict[str, Any] = {
        "format": CACHE_FORMAT,
        "teacher": str(getattr(teacher, "path", type(teacher).__name__)),
        "sources": [
            {**source_key(s), "images": len(d), "taught": i in taught}
            for i, (s, d) in enumerate(zip(sources, datasets, strict=True))
        ],
        "complete": False,
    }

    def save(path: Path, prob: np.ndarray) -> None:
        if not cv2.imwrite(str(path), prob):
            raise CurbTeacherError(f"{path}: cannot write the curb cache")

    return fill_cache(
        out,
        info,
        datasets,
        taught,
        ".png",
        lambda rgb, _labels: probability_u8(teacher, rgb),
        save,
        "curb teacher",
        progress,
    )


def relabel_curbs(
    labels: np.ndarray, prob: np.ndarray, curb_id: int, over_ids: list[int], confident: float
) -> np.ndarray:
    """uint8 HxW labels with curb where the teacher's uint8 probability (x 255) is at least
    `confident` and the label is one of `over_ids`."""
    sure = (prob >= round(confident * 255)) & np.isin(labels, over_ids)
    out = labels.copy()
    out[sure] = curb_id
    return out


def curb_labeller(
    xml: Path,
    labels: LabelSet,
    over: tuple[str, ...] = ("sidewalk", "road"),
    confident: float = 0.5,
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """(rgb, labels) -> labels with the curb teacher's curbs, as training relabels them (for
    `assist eval --curb-teacher`: curb IoU on real photos measured against the teacher)."""
    teacher = CurbTeacher(xml)
    ids = {c.name: c.id for c in labels.classes}
    over_ids = [ids[n] for n in over]

    def label(rgb: np.ndarray, lab: np.ndarray) -> np.ndarray:
        return relabel_curbs(lab, probability_u8(teacher, rgb), ids["curb"], over_ids, confident)

    return label


def probability_u8(teacher: Any, rgb: np.ndarray) -> np.ndarray:
    """The teacher's curb probability as uint8 (x 255), as the cache stores it."""
    out: np.ndarray = np.clip(teacher(rgb) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return out


@dataclass
class CurbCache:
    root: Path
    taught: set[int]
    curb_id: int
    over_ids: list[int]
    confident: float

    @classmethod
    def open(
        cls,
        root: Path,
        sources: list[SourceConfig],
        datasets: list[Dataset],
        labels: LabelSet,
        over: list[str],
        confident: float,
    ) -> CurbCache:
        """Check the cache fits these sources and is complete."""
        make = "assist teach --curb-teacher XML"
        info = read_cache_info(root, CACHE_FORMAT, CurbTeacherError, "curb cache", make)
        want = [{**source_key(s), "images": len(d)} for s, d in zip(sources, datasets, strict=True)]
        have = [{k: v for k, v in s.items() if k != "taught"} for s in info.get("sources", [])]
        check_cache_fits(root, have, want, bool(info.get("complete")), CurbTeacherError, make)
        names = {c.name: c.id for c in labels.classes}
        missing = [n for n in ["curb", *over] if n not in names]
        if missing:
            raise CurbTeacherError(
                f"curbs: label set '{labels.name}' has no class {', '.join(missing)}"
            )
        taught = {i for i, s in enumerate(info["sources"]) if s.get("taught")}
        return cls(root, taught, names["curb"], [names[n] for n in over], confident)

    def probability(self, source: int, index: int, shape: tuple[int, ...]) -> np.ndarray | None:
        """The teacher's uint8 curb probability (x 255) for training image `index` of
        `source`, HxW as `shape`; None for a source it did not teach (walks)."""
        if source not in self.taught:
            return None
        path = self.root / str(source) / f"{index:06d}.png"
        prob = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if prob is None or prob.shape != shape:
            raise CurbTeacherError(f"{path}: missing or not {shape[1]}x{shape[0]}")
        out: np.ndarray = prob
        return out

    def relabel(self, labels: np.ndarray, prob: np.ndarray | None) -> np.ndarray:
        """`labels` with the teacher's curbs where it is confident (unchanged without `prob`)."""
        if prob is None:
            return labels
        return relabel_curbs(labels, prob, self.curb_id, self.over_ids, self.confident)

    def apply(self, source: int, index: int, labels: np.ndarray) -> np.ndarray:
        """The labels of training image `index` of `source`, with the teacher's curbs."""
        return self.relabel(labels, self.probability(source, index, labels.shape))
