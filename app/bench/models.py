"""Model speed benchmark: every model x resolution x backend, against this machine's GEMM peak.

Backends: `torch` (eager, inference mode), `ort-fp32` (onnxruntime, all graph optimisations),
`ort-int8` (onnxruntime, static QDQ int8 with per-channel weights, calibrated on synthetic
street frames). Models are randomly initialised: speed does not depend on weight values, and
int8 is reported as its pixel agreement with fp32 (argmax) on held-out synthetic frames.
The fp32 peak is the best of a 2048^3 matrix multiply in torch and in onnxruntime, measured in
the same run with the same thread count.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from assist.export import export_onnx, quantize_int8
from assist.models import create_model, model_names
from assist.models.stats import count_macs
from assist.runtime import ModelError, ModelMeta, Segmenter
from devices.labels import load_label_set

SIZES = ((320, 240), (448, 256), (640, 480))
BACKENDS = ("torch", "ort-fp32", "ort-int8")


@dataclass
class Entry:
    model: str
    backend: str
    width: int
    height: int
    ms_median: float
    fps: float
    gflops: float  # model GFLOPs per image (2 x MACs)
    gflop_s: float
    peak_fraction: float
    runs: int
    int8_agreement: float | None = None


def timed(
    fn: Callable[[], object], budget_s: float = 3.0, min_runs: int = 5, max_runs: int = 30
) -> list[float]:
    """Run times in seconds after two warm-up calls, within a time budget."""
    fn()
    fn()
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < max_runs and (
        len(times) < min_runs or time.perf_counter() - start < budget_s
    ):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def gemm_peak(threads: int, n: int = 2048) -> dict[str, float]:
    """Best fp32 GFLOP/s of an n^3 matrix multiply in torch and in onnxruntime."""
    import onnxruntime as ort
    from onnx import TensorProto, helper

    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    t_torch = min(timed(lambda: a @ b, budget_s=2.0, min_runs=5))
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["a", "b"], ["c"])],
        "mm",
        [
            helper.make_tensor_value_info("a", TensorProto.FLOAT, [n, n]),
            helper.make_tensor_value_info("b", TensorProto.FLOAT, [n, n]),
        ],
        [helper.make_tensor_value_info("c", TensorProto.FLOAT, [n, n])],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    sess = ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])
    an, bn = a.numpy(), b.numpy()
    t_ort = min(timed(lambda: sess.run(None, {"a": an, "b": bn}), budget_s=2.0, min_runs=5))
    flops = 2.0 * n**3
    return {
        "torch_gflop_s": flops / t_torch / 1e9,
        "ort_gflop_s": flops / t_ort / 1e9,
        "peak_gflop_s": max(flops / t_torch, flops / t_ort) / 1e9,
    }


def street_frames(width: int, height: int, count: int) -> list[np.ndarray]:
    """RGB frames of a synthetic walk (calibration and int8 agreement data)."""
    from devices.synthetic.camera import SyntheticCamera

    cam = SyntheticCamera("zedmini", seed=21, frames=count * 6, width=width, height=height)
    frames = []
    with cam:
        for k, f in enumerate(cam):
            if k % 6 == 0:
                frames.append(f.color)
    return frames


def run_models(
    models: list[str] | None = None,
    sizes: tuple[tuple[int, int], ...] = SIZES,
    backends: tuple[str, ...] = BACKENDS,
    threads: int = 2,
    progress: bool = True,
    rounds: int = 3,
) -> tuple[dict[str, float], list[Entry]]:
    """Prepare every model x size x backend, then time them all interleaved over `rounds`
    rounds (medians over all rounds), so ratios between models, backends and sizes share the
    same moments of a shared machine's varying speed. The peak is measured before and after;
    the best is used."""
    names = models or model_names()
    for n in names:
        if n not in model_names() and not n.endswith(".onnx"):
            raise ValueError(
                f"unknown model '{n}'; valid names: {', '.join(model_names())}, or an .onnx file"
            )
    torch.set_num_threads(threads)
    peak = gemm_peak(threads)
    data: dict[tuple[int, int], list[np.ndarray]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            prepare_file(Path(name), threads)
            if name.endswith(".onnx")
            else prepare_model(name, sizes, backends, threads, Path(tmp), data)
            for name in tqdm(names, desc="prepare", unit="model", disable=not progress)
        ]
        samples: list[dict[tuple[str, int, int], list[float]]] = [
            {k: [] for k in c.runners} for c in cases
        ]
        with torch.inference_mode():
            for _ in tqdm(range(rounds), desc="bench", unit="round", disable=not progress):
                for case, times in zip(cases, samples, strict=True):
                    for case_key, fn in case.runners.items():
                        times[case_key] += timed(fn, budget_s=1.0, min_runs=3, max_runs=12)
    entries = [e for c, t in zip(cases, samples, strict=True) for e in c.entries(t)]
    after = gemm_peak(threads)
    for key in ("torch_gflop_s", "ort_gflop_s", "peak_gflop_s"):
        peak[key] = max(peak[key], after[key])
    for e in entries:
        e.peak_fraction = round(e.gflop_s / peak["peak_gflop_s"], 3)
    return peak, entries


@dataclass
class Prepared:
    """One model ready to time: a runner per (backend, width, height), its GFLOP per size and
    int8 agreement per size."""

    name: str
    runners: dict[tuple[str, int, int], Callable[[], object]]
    gflops: dict[tuple[int, int], float]
    agreement: dict[tuple[int, int], float]

    def entries(self, samples: dict[tuple[str, int, int], list[float]]) -> list[Entry]:
        out = []
        for (backend, w, h), times in samples.items():
            med = statistics.median(times)
            g = self.gflops[(w, h)]
            agree = self.agreement.get((w, h)) if backend == "ort-int8" else None
            out.append(
                Entry(
                    self.name,
                    backend,
                    w,
                    h,
                    round(1000 * med, 2),
                    round(1 / med, 2),
                    round(g, 3),
                    round(g / med, 1),
                    0.0,
                    len(times),
                    None if agree is None else round(agree, 4),
                )
            )
        return out


def prepare_file(path: Path, threads: int) -> Prepared:
    """A shipped ONNX file as it is, at its own input size, in onnxruntime fp32: the graph that
    runs, with the rewrite of its PRelu that its export made (`assist.export.fast_prelus`; an
    older file may hold an older one), which a freshly exported random model need not show."""
    try:
        seg = Segmenter(path, threads=threads)
    except ModelError as exc:
        raise ValueError(str(exc)) from None
    meta = seg.meta
    w, h = meta.width, meta.height
    arch = create_model(meta.model, len(meta.label_set.classes)).eval()
    x = np.random.default_rng(0).standard_normal((1, 3, h, w)).astype(np.float32)
    return Prepared(
        str(path),
        {("ort-fp32", w, h): partial(seg.logits, x)},
        {(w, h): 2.0 * count_macs(arch, w, h) / 1e9},
        {},
    )


def prepare_model(
    name: str,
    sizes: tuple[tuple[int, int], ...],
    backends: tuple[str, ...],
    threads: int,
    tmp: Path,
    data: dict[tuple[int, int], list[np.ndarray]],
) -> Prepared:
    """One model at every size on each requested backend: exported, quantised and loaded."""
    labels = load_label_set("assist")
    model = create_model(name, len(labels.classes)).eval()
    runners: dict[tuple[str, int, int], Callable[[], object]] = {}
    agreement: dict[tuple[int, int], float] = {}
    gflops: dict[tuple[int, int], float] = {}
    for w, h in sizes:
        gflops[(w, h)] = 2.0 * count_macs(model, w, h) / 1e9
        x = torch.randn(1, 3, h, w)
        xn = x.numpy()
        if "torch" in backends:
            runners[("torch", w, h)] = partial(model, x)
        if "ort-fp32" not in backends and "ort-int8" not in backends:
            continue
        meta = ModelMeta(model=name, label_set=labels, width=w, height=h)
        fp32 = export_onnx(model, meta, tmp / f"{name}-{w}x{h}.onnx")
        seg32 = Segmenter(fp32, threads=threads)
        if "ort-fp32" in backends:
            runners[("ort-fp32", w, h)] = partial(seg32.logits, xn)
        if "ort-int8" in backends:
            if (w, h) not in data:
                data[(w, h)] = street_frames(w, h, 10)
            calib = [seg32.preprocess(f) for f in data[(w, h)][:6]]
            held_out = [seg32.preprocess(f) for f in data[(w, h)][6:]]
            seg8 = Segmenter(
                quantize_int8(fp32, tmp / f"{name}-{w}x{h}-int8.onnx", calib), threads=threads
            )
            agreement[(w, h)] = float(
                np.mean(
                    [
                        np.mean(seg8.logits(v).argmax(1) == seg32.logits(v).argmax(1))
                        for v in held_out
                    ]
                )
            )
            runners[("ort-int8", w, h)] = partial(seg8.logits, xn)
    return Prepared(name, runners, gflops, agreement)


def format_table(peak: dict[str, float], entries: list[Entry]) -> str:
    """The paper's Table 3 layout (FPS per resolution) plus ms and share of the GEMM peak."""
    lines = [
        f"fp32 GEMM peak: {peak['peak_gflop_s']:.1f} GFLOP/s (torch {peak['torch_gflop_s']:.1f}, "
        f"onnxruntime {peak['ort_gflop_s']:.1f})",
        "",
        f"{'model':<15} {'backend':<9} {'size':>8} {'ms':>8} {'FPS':>7} {'GFLOP':>7} {'GFLOP/s':>8} {'peak':>6} {'int8 agree':>10}",
    ]
    for e in entries:
        agree = f"{100 * e.int8_agreement:.1f} %" if e.int8_agreement is not None else ""
        lines.append(
            f"{e.model:<15} {e.backend:<9} {e.width}x{e.height:<4} {e.ms_median:>8.1f} {e.fps:>7.1f} "
            f"{e.gflops:>7.2f} {e.gflop_s:>8.1f} {100 * e.peak_fraction:>5.0f}% {agree:>10}"
        )
    by = {(e.model, e.backend, e.width, e.height): e for e in entries}
    lines.append("")
    for model in dict.fromkeys(e.model for e in entries):
        parts = []
        t, o = by.get((model, "torch", 320, 240)), by.get((model, "ort-fp32", 320, 240))
        if t and o:
            parts.append(f"ort-fp32 {t.ms_median / o.ms_median:.2f}x torch at 320x240")
        a, b = by.get((model, "ort-fp32", 320, 240)), by.get((model, "ort-fp32", 640, 480))
        if a and b:
            parts.append(f"640x480/320x240 time {b.ms_median / a.ms_median:.2f} (pixels 4.00)")
        q = by.get((model, "ort-int8", 320, 240))
        if q and o:
            parts.append(f"int8 {o.ms_median / q.ms_median:.2f}x fp32")
        if parts:
            lines.append(f"{model}: " + "; ".join(parts))
    return "\n".join(lines)


def entries_json(entries: list[Entry]) -> list[dict[str, object]]:
    return [asdict(e) for e in entries]
