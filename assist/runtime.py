"""The segmentation runtime: an ONNX model run by onnxruntime. Never imports torch.

A model exported by `assist export` carries its own description in the ONNX metadata
(`assist.*` keys): label set, class names, colours and traversability roles, input size and
normalisation. `Segmenter` reads it, so the runtime needs nothing but the .onnx file.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from devices.frame import Frame
from devices.labels import LabelClass, LabelSet

META_FORMAT = "assist-model/1"


class ModelError(ValueError):
    """A model file is missing, unreadable or lacks the assist metadata."""


@dataclass
class ModelMeta:
    """What `assist export` writes into the ONNX metadata and the runtime reads back."""

    model: str
    label_set: LabelSet
    width: int
    height: int
    mean: tuple[float, float, float] = (0.485, 0.456, 0.406)
    std: tuple[float, float, float] = (0.229, 0.224, 0.225)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_props(self) -> dict[str, str]:
        ls = self.label_set
        return {
            "assist.format": META_FORMAT,
            "assist.model": self.model,
            "assist.label_set": ls.name,
            "assist.ignore_index": str(ls.ignore_index),
            "assist.classes": json.dumps(
                [
                    {"id": c.id, "name": c.name, "color": list(c.color), "role": c.role}
                    for c in ls.classes
                ]
            ),
            "assist.input": json.dumps(
                {
                    "width": self.width,
                    "height": self.height,
                    "layout": "NCHW",
                    "color": "RGB",
                    "scale": 1 / 255,
                    "mean": list(self.mean),
                    "std": list(self.std),
                }
            ),
            "assist.extra": json.dumps(self.extra),
        }

    @classmethod
    def from_props(cls, props: dict[str, str], source: str) -> ModelMeta:
        if props.get("assist.format") != META_FORMAT:
            raise ModelError(
                f"{source}: no assist metadata (assist.format = {props.get('assist.format')!r}, "
                f"expected {META_FORMAT!r}); export the model with `assist export`"
            )
        for key in ("assist.classes", "assist.input", "assist.extra"):
            try:
                json.loads(props.get(key, "{}"))
            except ValueError as exc:
                raise ModelError(f"{source}: metadata {key} is not valid JSON ({exc})") from None
        try:
            classes = tuple(
                LabelClass(
                    id=int(c["id"]),
                    name=str(c["name"]),
                    color=tuple(c["color"]),
                    role=str(c["role"]),
                )
                for c in json.loads(props["assist.classes"])
            )
            inp = json.loads(props["assist.input"])
            label_set = LabelSet(
                name=props["assist.label_set"],
                ignore_index=int(props["assist.ignore_index"]),
                classes=classes,
            )
            return cls(
                model=props["assist.model"],
                label_set=label_set,
                width=int(inp["width"]),
                height=int(inp["height"]),
                mean=tuple(inp["mean"]),
                std=tuple(inp["std"]),
                extra=json.loads(props.get("assist.extra", "{}")),
            )
        except (KeyError, ValueError, TypeError) as exc:
            raise ModelError(
                f"{source}: malformed assist metadata ({type(exc).__name__}: {exc})"
            ) from None


def class_argmax(logits: np.ndarray) -> np.ndarray:
    """uint8 hxw index of the largest of CxHxW logits (first on ties, as `argmax(axis=0)`).

    A running maximum over the C planes, each step one contiguous pass; numpy's argmax over the
    outer axis walks the logits with a stride of h*w. On a model's logits (winners come in
    regions) it is about 4x faster at 320x240; on random logits about the same.
    """
    best = logits[0].copy()
    idx = np.zeros(best.shape, np.uint8)
    better = np.empty(best.shape, bool)
    for c in range(1, logits.shape[0]):
        np.greater(logits[c], best, out=better)
        np.copyto(idx, c, where=better)
        np.maximum(best, logits[c], out=best)
    return idx


@dataclass
class Segmentation:
    """Per-pixel result at the frame's resolution.

    classes: uint8 HxW class ids of `labels`; traversable/curb/obstacle: bool HxW role masks;
    confidence: optional float32 HxW top-class probability (model resolution, resized).
    """

    classes: np.ndarray
    labels: LabelSet
    traversable: np.ndarray
    curb: np.ndarray
    obstacle: np.ndarray
    confidence: np.ndarray | None
    latency_ms: float


class Segmenter:
    """Loads an exported ONNX model and segments frames or RGB images."""

    def __init__(
        self,
        model_path: Path | str,
        threads: int | None = None,
        confidence: bool = False,
        spin: bool | Literal["run"] = True,
    ) -> None:
        """threads: onnxruntime intra-op threads [all cores]; spin: whether idle worker threads
        busy-wait for work: True, always (fastest alone, but they go on spinning after each
        run); "run", only within a run (they stop at its end and sleep until the next, leaving
        the cores to the other stages of the live loop); False, never."""
        self.path = Path(model_path)
        if not self.path.exists():
            raise ModelError(f"{self.path}: model file not found")
        if self.path.is_dir():
            raise ModelError(f"{self.path}: is a folder, expected an ONNX model file")
        self.threads = threads
        self.session = self._open_session(spin)
        # a second session of the same model whose threads never spin (`add_calm_session`)
        self._calm_session: Any = None
        self.calm = False  # whether calls run on it, where there is one
        props = dict(self.session.get_modelmeta().custom_metadata_map)
        self.meta = ModelMeta.from_props(props, str(self.path))
        self.labels = self.meta.label_set
        self.input_name = self.session.get_inputs()[0].name
        self._check_graph()
        self.want_confidence = confidence
        m = self.meta
        self._scale = (1.0 / (255.0 * np.asarray(m.std, np.float32))).reshape(1, 1, 3)
        self._offset = (np.asarray(m.mean, np.float32) / np.asarray(m.std, np.float32)).reshape(
            1, 1, 3
        )
        self._role_lut = {
            role: np.isin(np.arange(256), self.labels.role_ids(role))
            for role in ("traversable", "curb", "obstacle")
        }

    def _open_session(self, spin: bool | Literal["run"]) -> Any:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        if self.threads:
            opts.intra_op_num_threads = self.threads
            opts.inter_op_num_threads = 1
        opts.log_severity_level = 3
        if spin is False:
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        elif spin == "run":
            opts.add_session_config_entry("session.force_spinning_stop", "1")
        try:
            return ort.InferenceSession(
                str(self.path), sess_options=opts, providers=["CPUExecutionProvider"]
            )
        except Exception as exc:  # onnxruntime raises its own exception types for bad files
            first = (
                str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__
            )
            raise ModelError(f"{self.path}: not a loadable ONNX model ({first})") from None

    def add_calm_session(self) -> None:
        """Open (once) and warm up a second session of the model whose threads never spin;
        while `calm` is True, calls run on it.

        For a caller whose other work sometimes runs beside the model on the same cores (the
        live loop's stereo matching when it cannot keep up): threads that spin within a run
        are the faster while the cores are the model's own, but when another thread holds one
        of the cores they spin waiting for the thread it displaced, and the call takes up to
        twice as long; threads that sleep instead leave that core to the other work."""
        if self._calm_session is None:
            self._calm_session = self._open_session(False)
            calm, self.calm = self.calm, True
            try:
                self.warm_up()
            finally:
                self.calm = calm

    def _check_graph(self) -> None:
        """The metadata must describe the graph: its input size and its number of classes
        (where the graph fixes them), or the model would guide with a wrong class map."""
        m, src = self.meta, str(self.path)
        shape = self.session.get_inputs()[0].shape
        want = [1, 3, m.height, m.width]
        if len(shape) != 4 or any(
            isinstance(g, int) and g != w for g, w in zip(shape, want, strict=False)
        ):
            raise ModelError(
                f"{src}: the graph's input is {shape}, its metadata says 1x3x{m.height}x{m.width}"
            )
        out = self.session.get_outputs()[0].shape
        n = len(self.labels.classes)
        if len(out) != 4 or (isinstance(out[1], int) and out[1] != n):
            raise ModelError(
                f"{src}: the graph outputs {out}, its metadata lists {n} classes "
                f"(label set '{self.labels.name}')"
            )

    def preprocess(self, rgb: np.ndarray) -> np.ndarray:
        """uint8 HxWx3 RGB -> float32 1x3xhxw normalised at the model's input size."""
        m = self.meta
        h, w = rgb.shape[:2]
        interp = cv2.INTER_AREA if (w > m.width or h > m.height) else cv2.INTER_LINEAR
        small = (
            cv2.resize(rgb, (m.width, m.height), interpolation=interp)
            if (w, h) != (m.width, m.height)
            else rgb
        )
        x = small.astype(np.float32) * self._scale - self._offset
        return np.ascontiguousarray(x.transpose(2, 0, 1)[None])

    def logits(self, x: np.ndarray) -> np.ndarray:
        """Raw logits; a model whose output is not finite everywhere (NaN, inf) raises
        ModelError: its class map would be arbitrary (argmax of NaN is class 0, road)."""
        calm = self.calm and self._calm_session is not None
        session = self._calm_session if calm else self.session
        out: np.ndarray = session.run(None, {self.input_name: x})[0]
        if not np.isfinite(out).all():
            bad = float(np.mean(~np.isfinite(out)))
            raise ModelError(
                f"{self.path}: non-finite output on this frame ({100 * bad:.1f} % NaN or inf)"
            )
        return out

    def segment_image(self, rgb: np.ndarray) -> Segmentation:
        """Segment a uint8 HxWx3 RGB image; the result has the image's resolution."""
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"expected uint8 HxWx3 RGB, got {rgb.dtype} {rgb.shape}")
        t0 = time.perf_counter()
        logits = self.logits(self.preprocess(rgb))[0]
        small = class_argmax(logits)
        h, w = rgb.shape[:2]
        classes: np.ndarray = np.asarray(
            cv2.resize(small, (w, h), interpolation=cv2.INTER_NEAREST)
            if small.shape != (h, w)
            else small,
            dtype=np.uint8,
        )
        conf = None
        if self.want_confidence:
            e = np.exp(logits - logits.max(axis=0, keepdims=True))
            top = (1.0 / e.sum(axis=0)).astype(np.float32)
            conf = (
                cv2.resize(top, (w, h), interpolation=cv2.INTER_LINEAR)
                if top.shape != (h, w)
                else top
            )
        lut = self._role_lut
        return Segmentation(
            classes=classes,
            labels=self.labels,
            traversable=lut["traversable"][classes],
            curb=lut["curb"][classes],
            obstacle=lut["obstacle"][classes],
            confidence=conf,
            latency_ms=(time.perf_counter() - t0) * 1000.0,
        )

    def segment(self, frame: Frame) -> Segmentation:
        return self.segment_image(frame.color)

    def warm_up(self, runs: int = 3) -> None:
        """Run the model a few times on a blank input: onnxruntime's first runs of a session
        are slow (about 60, 47, 46 ms, then 31, for the default model on 2 cores) while it
        plans its memory; the live loop does this before the first frame."""
        blank = np.zeros((self.meta.height, self.meta.width, 3), np.uint8)
        for _ in range(runs):
            self.logits(self.preprocess(blank))
