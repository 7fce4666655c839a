"""`assist bench --suite live`: the live loop against the model alone, as numbers.

What it measures, on one walk (the bundled sample unless --walk) at its own resolution:
- model only: `Segmenter.segment` on the walk's frames back to back (decoded beforehand), the
  model's best case (the faster of onnxruntime's idle threads spinning or sleeping): its
  throughput (frames/s) and latency (median ms);
- the pipeline: `LiveLoop` replaying the walk in a loop as fast as it goes (`--fast`:
  lossless; a frame counts as captured when the model takes it), without the overlay video
  (the cue path: capture, segment, plan, schedule, render audio and haptics) and with it (what
  `assist run` writes by default): end-to-end throughput, per-stage and glass-to-cue
  percentiles;
- memory: the pipeline's resident set size over `--frames` frames (default 10,000), sampled
  every 250 frames; growth is measured from the first tenth of the run (after warm-up) to the
  end;
- real time: one pass of the walk at its own frame rate, where frames wait in the queue
  and full queues drop the oldest, as on a live camera;
- CPU per frame: the model alone, and the pipeline's stage threads (capture, feedback,
  outputs; segment with onnxruntime's pool): where the model fills the cores, the other
  stages' share of CPU is what the throughput ratio loses.
Model-only and pipeline runs alternate `--reps` times on this shared machine; medians are
reported, so a noisy neighbour moves both alike. Glass-to-cue percentiles pool the cues of all
repetitions (a walk gives only a handful each), and say how many there were.

With `--depth stereo` (`run_stereo`) the camera is the `zedmini-uvc` backend itself, playing a
rendered ZED Mini stereo walk (side-by-side frames and factory calibration, seed `--seeds`) at
its frame rate, so each frame's rectification and stereo matching run on these cores beside the
model, as on the product's own hardware, and count in glass-to-cue (the capture stage stamps a
frame with the time its image arrived, before matching). The frames come as a ZED sends them
over USB: uncompressed YUV 4:2:2 (YUYV), converted to BGR on each read as OpenCV's V4L2
backend does (`YuyvStream`). The rendered walk's lossless FFV1 video is decoded beforehand:
decoding it live took about 28 ms of CPU per frame in its own threads, a cost of the test
medium that a live ZED does not have. The model alone on the backend's own frames is timed
before the first real-time pass and after each; the target is the issue's, glass-to-cue p95
within twice the model's time. Since this machine's speed drifts from minute to minute, each
cue's glass-to-cue is divided by the mean of the model's times just before and just after its
own pass, and the target is judged on the 95th percentile of those ratios (the pooled
milliseconds are reported beside it). The same ratios are also given for the cues made from the
model's scene alone: the others come from the depth-only check, which does not wait for the
model, so these are the ones that set the 95th percentile. Each repetition also says how much
of the CPU time the host of this virtual machine took meanwhile (`stats.StolenTime`).
"""

from __future__ import annotations

import statistics
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.bench.stats import StolenTime, pct
from app.live import LiveLoop, RunOptions
from assist.runtime import Segmenter
from devices.camera import Camera
from devices.frame import Frame
from devices.profiles import load_profile
from devices.replay import ReplayCamera, open_recording
from devices.sbs import ZedUvcCamera
from devices.synthetic.stereo import render_stereo_walk
from feedback.profile import load_feedback_profile


def rss_mb() -> float:
    """Resident set size of this process (Linux /proc), MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def model_only(model: Path, walk: Path, frames: int, spin: bool = True) -> dict[str, float]:
    rec = open_recording(walk)
    return model_alone(model, [rec.frame(k) for k in range(min(len(rec), frames))], frames, spin)


def model_alone(model: Path, decoded: list[Frame], frames: int, spin: bool) -> dict[str, float]:
    """`Segmenter.segment` on frames decoded beforehand, back to back, `frames` times."""
    seg = Segmenter(model, spin=spin)
    for f in decoded[:5]:
        seg.segment(f)
    times = []
    t_all, cpu0 = time.perf_counter(), time.process_time()
    for i in range(frames):
        t0 = time.perf_counter()
        seg.segment(decoded[i % len(decoded)])
        times.append(time.perf_counter() - t0)
    wall, cpu = time.perf_counter() - t_all, time.process_time() - cpu0
    return {
        "spin": spin,
        "fps": round(frames / wall, 2),
        "cpu_ms_per_frame": round(1000 * cpu / frames, 2),
        "latency_ms_p50": round(1000 * statistics.median(times), 2),
        "latency_ms_p95": round(1000 * sorted(times)[int(0.95 * (len(times) - 1))], 2),
    }


def pipeline(
    model: Path,
    walk: Path,
    frames: int | None,
    video: bool,
    fast: bool = True,
    profile: str = "default",
    memory: bool = False,
    camera: Callable[[], Camera] | None = None,
) -> dict[str, Any]:
    """The live loop on `walk` replayed (or on `camera`, whose frames are `walk`'s)."""
    meta = open_recording(walk).meta
    with tempfile.TemporaryDirectory(prefix="assist-bench-") as tmp:
        opts = RunOptions(
            out=Path(tmp),
            profile=load_feedback_profile(profile),
            fast=fast,
            frames=frames,
            video=video,
            live_audio=False,
            fps=meta.fps,
            progress=False,
        )
        loop = LiveLoop(
            camera
            or (lambda: ReplayCamera(walk, realtime=not fast, loop=fast, labels=False)),  # as run
            lambda: Segmenter(model, spin="run"),  # as `assist run` does
            opts,
        )
        samples: list[tuple[int, float]] = []
        stop = threading.Event()

        def sample() -> None:
            while not stop.wait(0.2):
                n = loop.counts["processed"]
                if not samples or n - samples[-1][0] >= 250:
                    samples.append((n, rss_mb()))

        sampler = threading.Thread(target=sample, daemon=True)
        if memory:
            sampler.start()
        res = loop.run()
        stop.set()
        if memory:
            sampler.join()
            samples.append((loop.counts["processed"], rss_mb()))
    s = res.summary
    out = {
        "frames": s["frames_processed"],
        "fps": s["throughput_fps"],
        "model_ms_p50": s["stages_ms"]["model"]["p50"],
        "glass_to_cue_ms": s["glass_to_cue_ms"],
        "glass_to_cue_all_ms": [round(v, 2) for v in loop.report.glass_to_cue],
        # the cues made from the model's scene (the others came from the depth-only check)
        "glass_to_cue_model_ms": [round(v, 2) for v in loop.report.glass_to_cue_by_path["model"]],
        "glass_to_feedback_ms": s["stages_ms"]["glass_to_feedback"],
        "stages_ms": {k: v["p50"] for k, v in s["stages_ms"].items()},
        "cues": s["cues"],
        "dropped": s["dropped"],
        "faults": {k: v for k, v in s["faults"].items() if v},
        "cpu_ms_per_frame": s["cpu_ms_per_frame"],
        "model_calm_calls": s["model_calm_calls"],
    }
    if memory and samples:
        base_n = max((frames or 0) // 10, 1)
        base = next((mb for n, mb in samples if n >= base_n), samples[0][1])
        out["rss_mb"] = [(n, round(mb, 1)) for n, mb in samples]
        out["rss_growth_pct"] = round(100.0 * (samples[-1][1] - base) / base, 2)
    return out


def run(
    model: Path, walk: Path, frames: int, reps: int, profile: str = "default"
) -> dict[str, Any]:
    timed = min(frames, 600)
    rows: list[dict[str, Any]] = []
    for rep in range(reps):
        # the model's best case: onnxruntime's threads spinning or sleeping, whichever is faster
        m = max(
            (model_only(model, walk, timed, spin) for spin in (True, False)),
            key=lambda r: r["fps"],
        )
        p = pipeline(model, walk, timed, video=False, profile=profile)
        v = pipeline(model, walk, timed, video=True, profile=profile)
        rows.append({"model_only": m, "pipeline": p, "pipeline_video": v})
        print(
            f"  rep {rep + 1}/{reps}: model only {m['fps']:.1f} fps ({m['latency_ms_p50']:.1f} ms); "
            f"pipeline {p['fps']:.1f} fps, with video {v['fps']:.1f} fps; glass-to-cue p50 "
            f"{p['glass_to_cue_ms']['p50']} ms",
            flush=True,
        )
    mem = pipeline(model, walk, frames, video=True, profile=profile, memory=True)
    real = pipeline(model, walk, None, video=True, fast=False, profile=profile)  # one pass

    def med(path: tuple[str, ...]) -> float:
        vals = []
        for r in rows:
            v: Any = r
            for k in path:
                v = v[k]
            vals.append(float(v))
        return round(statistics.median(vals), 2)

    model_fps, model_ms = med(("model_only", "fps")), med(("model_only", "latency_ms_p50"))
    cues = [v for r in rows for v in r["pipeline"]["glass_to_cue_all_ms"]]
    res: dict[str, Any] = {
        "walk": str(walk),
        "model": str(model),
        "timed_frames": timed,
        "reps": rows,
        "model_only_fps": model_fps,
        "model_only_latency_ms": model_ms,
        "model_only_latency_p95_ms": med(("model_only", "latency_ms_p95")),
        "pipeline_fps": med(("pipeline", "fps")),
        "pipeline_video_fps": med(("pipeline_video", "fps")),
        # a walk has a few cues per repetition: their latencies are pooled over the repetitions
        "glass_to_cue_n": len(cues),
        "glass_to_cue_p50_ms": round(pct(cues, 50), 2) if cues else None,
        "glass_to_cue_p95_ms": round(pct(cues, 95), 2) if cues else None,
        "glass_to_feedback_p50_ms": med(("pipeline", "glass_to_feedback_ms", "p50")),
        "glass_to_feedback_p95_ms": med(("pipeline", "glass_to_feedback_ms", "p95")),
        "memory": mem,
        "realtime": real,
        # CPU per frame (core-ms): the model alone, and the pipeline's stages (median over reps)
        "model_only_cpu_ms": med(("model_only", "cpu_ms_per_frame")),
        "pipeline_cpu_ms": {
            k: med(("pipeline", "cpu_ms_per_frame", k))
            for k in ("capture", "segment", "feedback", "outputs", "total", "cores_busy")
        },
    }
    res["throughput_ratio"] = round(res["pipeline_fps"] / model_fps, 3)
    res["throughput_ratio_video"] = round(res["pipeline_video_fps"] / model_fps, 3)
    res["targets"] = {
        "throughput >= 95 % of model only": res["throughput_ratio"] >= 0.95,
        "glass-to-cue p50 <= model + 25 ms": bool(cues)
        and res["glass_to_cue_p50_ms"] <= model_ms + 25,
        "glass-to-cue p95 <= 2 x model": bool(cues) and res["glass_to_cue_p95_ms"] <= 2 * model_ms,
        "memory growth <= 5 %": mem.get("rss_growth_pct", 1e9) <= 5.0,
    }
    return res


def to_yuyv(bgr: np.ndarray) -> np.ndarray:
    """HxWx2 uint8 YUYV (YUV 4:2:2, BT.601 limited range, as a UVC camera sends) of a BGR
    image of even width; `cv2.COLOR_YUV2BGR_YUYV` turns it back (grey within about 1 level)."""
    f = bgr.astype(np.float32)
    b, g, r = f[..., 0], f[..., 1], f[..., 2]
    h, w = b.shape
    y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255
    cb = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255
    cr = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255
    out = np.empty((h, w, 2), np.uint8)
    out[..., 0] = np.clip(np.rint(y), 0, 255)
    out[:, 0::2, 1] = np.clip(np.rint(cb.reshape(h, w // 2, 2).mean(axis=2)), 0, 255)
    out[:, 1::2, 1] = np.clip(np.rint(cr.reshape(h, w // 2, 2).mean(axis=2)), 0, 255)
    return out


class YuyvStream:
    """Stands in for `cv2.VideoCapture` on a ZED: frames held as YUYV, each converted to BGR
    on read() as OpenCV's V4L2 backend converts a UVC camera's uncompressed stream."""

    def __init__(self, frames: list[np.ndarray], fps: float) -> None:
        self.frames = frames
        self.fps = fps
        self.k = 0

    def isOpened(self) -> bool:  # noqa: N802 (cv2.VideoCapture's name)
        return True

    def get(self, prop: int) -> float:
        return self.fps if prop == cv2.CAP_PROP_FPS else 0.0

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.k >= len(self.frames):
            return False, None
        self.k += 1
        return True, cv2.cvtColor(self.frames[self.k - 1], cv2.COLOR_YUV2BGR_YUYV)

    def release(self) -> None:
        self.k = len(self.frames)


def yuyv_frames(video: Path) -> tuple[list[np.ndarray], float]:
    """Every frame of a side-by-side video as YUYV, and its frame rate."""
    cap = cv2.VideoCapture(str(video))
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    frames = []
    while True:
        ok, bgr = cap.read()
        if not ok or bgr is None:
            break
        frames.append(to_yuyv(bgr))
    cap.release()
    return frames, fps


class UvcZedPlayback(ZedUvcCamera):
    """`zedmini-uvc` on a rendered walk's frames delivered as a live ZED delivers them."""

    def __init__(self, frames: list[np.ndarray], fps: float, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.yuyv = frames, fps

    def _video(self, src: int | str) -> Any:
        return YuyvStream(*self.yuyv)


def run_stereo(
    model: Path, seed: int, frames: int, reps: int, profile: str = "default"
) -> dict[str, Any]:
    """Real-time passes of the live loop fed by the `zedmini-uvc` backend, against the model
    alone on the backend's frames; see the module's docstring."""
    with tempfile.TemporaryDirectory(prefix="assist-bench-stereo-") as tmp:
        pair = Path(tmp) / "pair"
        render_stereo_walk(pair, "zedmini", seed, frames, progress=False)
        yuyv = yuyv_frames(pair / "sbs.avi")
        cams: list[ZedUvcCamera] = []

        def camera(realtime: bool = True) -> ZedUvcCamera:
            cam = UvcZedPlayback(
                *yuyv,
                profile=load_profile("zedmini"),
                device=str(pair / "sbs.avi"),
                calibration=pair / "SN1000.conf",
                realtime=realtime,
            )
            cams.append(cam)
            return cam

        with camera(realtime=False) as cam:
            decoded = list(cam)

        def model_best() -> dict[str, Any]:
            return max(
                (model_alone(model, decoded, len(decoded), spin) for spin in (True, False)),
                key=lambda r: r["fps"],
            )

        rows: list[dict[str, Any]] = []
        stereo_ms: list[float] = []
        before = model_best()
        for rep in range(reps):
            stolen = StolenTime().start()
            cams.clear()
            p = pipeline(
                model, pair / "walk", None, True, fast=False, profile=profile, camera=camera
            )
            after = model_best()
            stereo_ms += [v for c in cams for v in list(c.stereo_ms)[2:]]
            share = stolen.share()
            taken = None if share is None else round(100 * share, 1)
            # the model's time just before and just after the pass: the machine's speed then
            m_ms = round((before["latency_ms_p50"] + after["latency_ms_p50"]) / 2, 2)
            ratios = [v / m_ms for v in p["glass_to_cue_all_ms"]]
            rows.append(
                {
                    "model_only": before,
                    "model_only_after": after,
                    "model_ms": m_ms,
                    "realtime": p,
                    "glass_to_cue_over_model_p95": round(pct(ratios, 95), 3) if ratios else None,
                    "cpu_stolen_pct": taken,
                }
            )
            rp95 = rows[-1]["glass_to_cue_over_model_p95"]
            print(
                f"  rep {rep + 1}/{reps}: model alone {before['latency_ms_p50']:.1f} ms before, "
                f"{after['latency_ms_p50']:.1f} after; real time {p['frames']} frames, "
                f"glass-to-cue p95 {p['glass_to_cue_ms']['p95']} ms"
                + ("" if rp95 is None else f" ({rp95:.2f}x the model)")
                + f", {p['dropped']['capture_queue']} dropped"
                + ("" if taken is None else f"; {taken:.0f} % of the CPU time taken by the host"),
                flush=True,
            )
            before = after
    alone = [rows[0]["model_only"]] + [r["model_only_after"] for r in rows]
    model_ms = round(statistics.median(a["latency_ms_p50"] for a in alone), 2)
    cues = [v for r in rows for v in r["realtime"]["glass_to_cue_all_ms"]]
    # each cue against the model's time around its own pass: the machine's drift divides out
    ratios = [v / r["model_ms"] for r in rows for v in r["realtime"]["glass_to_cue_all_ms"]]
    after_model = [v / r["model_ms"] for r in rows for v in r["realtime"]["glass_to_cue_model_ms"]]
    feedback = [r["realtime"]["glass_to_feedback_ms"] for r in rows]
    res: dict[str, Any] = {
        "depth": "stereo (zedmini-uvc on a rendered side-by-side walk, in real time)",
        "source": "uncompressed YUV 4:2:2 frames, as a ZED's UVC stream (decoded beforehand)",
        "seed": seed,
        "frames": frames,
        "model": str(model),
        "reps": rows,
        "model_only_latency_ms": model_ms,
        "stereo_ms_p50": round(statistics.median(stereo_ms), 2) if stereo_ms else None,
        "stereo_ms_p95": round(pct(stereo_ms, 95), 2) if stereo_ms else None,
        "glass_to_cue_n": len(cues),
        "glass_to_cue_p50_ms": round(pct(cues, 50), 2) if cues else None,
        "glass_to_cue_p95_ms": round(pct(cues, 95), 2) if cues else None,
        "glass_to_cue_over_model_p50": round(pct(ratios, 50), 3) if ratios else None,
        "glass_to_cue_over_model_p95": round(pct(ratios, 95), 3) if ratios else None,
        # the cues that waited for the model (the rest came from the depth-only check)
        "model_path_cues_n": len(after_model),
        "model_path_cues_over_model_p50": round(pct(after_model, 50), 3) if after_model else None,
        "model_path_cues_over_model_p95": round(pct(after_model, 95), 3) if after_model else None,
        "glass_to_feedback_p50_ms": round(statistics.median(f["p50"] for f in feedback), 2),
        "glass_to_feedback_p95_ms": round(statistics.median(f["p95"] for f in feedback), 2),
        "dropped": sum(r["realtime"]["dropped"]["capture_queue"] for r in rows),
        "frames_delivered": sum(r["realtime"]["frames"] for r in rows),
        # the model's calls on its calm session (after a call that a new frame overlapped)
        "model_calm_calls": sum(r["realtime"]["model_calm_calls"] for r in rows),
        # the host's largest share of the CPU time in one repetition (None: not known)
        "cpu_stolen_pct_max": max(
            (r["cpu_stolen_pct"] for r in rows if r["cpu_stolen_pct"] is not None), default=None
        ),
    }
    res["targets"] = {
        "glass-to-cue p95 <= 2 x model": bool(ratios) and res["glass_to_cue_over_model_p95"] <= 2,
    }
    return res


def report_stereo(res: dict[str, Any]) -> str:
    m = res["model_only_latency_ms"]
    lines = [
        f"model only:            {m:.1f} ms per frame (median of its timings around the passes)",
        f"stereo in the backend: p50 {res['stereo_ms_p50']} ms, p95 {res['stereo_ms_p95']} ms "
        "per frame (rectification + matching, beside the model)",
        f"glass-to-cue:          p50 {res['glass_to_cue_p50_ms']} ms, p95 "
        f"{res['glass_to_cue_p95_ms']} ms, {res['glass_to_cue_n']} cues over the repetitions",
        f"  over the model:      p50 {res['glass_to_cue_over_model_p50']}x, p95 "
        f"{res['glass_to_cue_over_model_p95']}x (target <= 2; each cue over the model's time "
        "around its pass)",
        *_model_path_line(res),
        f"glass-to-feedback:     p50 {res['glass_to_feedback_p50_ms']:.1f} ms, p95 "
        f"{res['glass_to_feedback_p95_ms']:.1f} ms (every frame; median over the repetitions)",
        f"frames:                {res['frames_delivered']} delivered, {res['dropped']} dropped "
        "because the model had no time for them",
        f"model calls on its calm session: {res['model_calm_calls']} (each after a call that a "
        "new frame overlapped: the loop not keeping up)",
    ]
    if res.get("cpu_stolen_pct_max") is not None:
        lines.append(
            f"host's share of the CPU time: at most {res['cpu_stolen_pct_max']:.0f} % in one "
            "repetition (with more than a few %, the times are not this machine's speed)"
        )
    lines += [f"  [{'met' if ok else 'MISSED'}] {name}" for name, ok in res["targets"].items()]
    return "\n".join(lines)


def _model_path_line(res: dict[str, Any]) -> list[str]:
    """The cues that waited for the model, over its time (none: no line)."""
    n = res["model_path_cues_n"]
    if not n:
        return []
    return [
        f"  of which {n} after the model: p50 {res['model_path_cues_over_model_p50']}x, p95 "
        f"{res['model_path_cues_over_model_p95']}x (the others from the depth-only check)"
    ]


def report(res: dict[str, Any]) -> str:
    m = res["model_only_latency_ms"]
    mem = res["memory"]
    c = res["pipeline_cpu_ms"]
    around = c["capture"] + c["feedback"] + c["outputs"]
    real = res["realtime"]
    lines = [
        f"model only:            {res['model_only_fps']:.1f} fps, {m:.1f} ms per frame (median), "
        f"p95 {res['model_only_latency_p95_ms']:.1f} ms",
        f"pipeline (cue path):   {res['pipeline_fps']:.1f} fps = {100 * res['throughput_ratio']:.0f} % "
        f"of model only",
        f"pipeline + video:      {res['pipeline_video_fps']:.1f} fps = "
        f"{100 * res['throughput_ratio_video']:.0f} %",
        f"glass-to-cue:          p50 {res['glass_to_cue_p50_ms']} ms (target <= {m + 25:.1f}), "
        f"p95 {res['glass_to_cue_p95_ms']} ms (target <= {2 * m:.1f}), "
        f"{res['glass_to_cue_n']} cues over the repetitions",
        f"glass-to-feedback:     p50 {res['glass_to_feedback_p50_ms']:.1f} ms, "
        f"p95 {res['glass_to_feedback_p95_ms']:.1f} ms (every frame)",
        f"CPU per frame:         model alone {res['model_only_cpu_ms']:.1f} core-ms; pipeline "
        f"segment {c['segment']:.1f}, capture {c['capture']:.1f}, feedback {c['feedback']:.1f}, "
        f"outputs {c['outputs']:.1f} ({c['cores_busy']:.2f} cores busy): the stages around the "
        f"model take {around:.1f} core-ms = {100 * around / res['model_only_cpu_ms']:.0f} % of "
        f"the model's own",
        f"memory over {mem['frames']} frames: {mem['rss_mb'][0][1]:.0f} -> {mem['rss_mb'][-1][1]:.0f} MB, "
        f"growth {mem['rss_growth_pct']:+.1f} % after warm-up",
        f"real time ({real['frames']} frames at the walk's rate): glass-to-cue p50 "
        f"{real['glass_to_cue_ms']['p50']} ms, p95 {real['glass_to_cue_ms']['p95']} ms; "
        f"dropped {real['dropped']['capture_queue']} frames the model had no time for",
    ]
    lines += [f"  [{'met' if ok else 'MISSED'}] {name}" for name, ok in res["targets"].items()]
    return "\n".join(lines)
