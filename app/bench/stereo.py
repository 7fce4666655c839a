"""`assist bench --suite stereo`: depth from the side-by-side stereo backend against the truth.

A synthetic ZED Mini walk is rendered as a stereo pair (VGA eyes, lossless side-by-side video,
calibration in Stereolabs' format) and played through the `zedmini-uvc` backend at several matching
widths, then at the default width with two rows matched as one (`stereo.row_step`, or every row if
the profile matches two as one) and with the other semi-global matching paths
(`stereo.sgbm_paths`). For each case it reports, against the world's true depth seen through the
same rectification (the default case again without 3way's pull correction, `stereo.pull_rows`,
shows what that correction does): the median absolute depth error as a share of range per 1 m bin
from 1 to 5 m and its signed median (a bias: positive where depth comes out long), the share of
ground pixels (walkable and curb classes) within 5 m that have a depth, the disparity error on that
ground as a robust standard deviation and as the standard deviation its 95th percentile implies
(p95 / 1.96: the errors have a long tail, from featureless patches and objects' edges; the
profile's `stereo.disparity_noise_px`, which the planner's step threshold uses, comes from this
one, so the threshold holds for the tail too), and the time of rectification + matching per frame
(what the backend adds to a frame): timed on 30 frames decoded beforehand with nothing beside it,
every case in turn on each frame (so the cases' times compare), and, for comparison, as the
backend's own read() saw it while decoding the video; with the share of the CPU time that the host
of this virtual machine took meanwhile.
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from app.bench.stats import StolenTime, pct
from devices.labels import load_label_set
from devices.profiles import load_profile
from devices.sbs import ZedUvcCamera
from devices.synthetic.stereo import render_stereo_walk
from devices.walk import Walk

BINS_M = (1, 2, 3, 4)  # lower edges of the 1 m range bins


@dataclasses.dataclass(frozen=True)
class Matching:
    """Overrides of the ZED Mini profile's stereo matching for one bench case (None: the
    profile's): the matching width, semi-global matching paths, pull correction and rows
    matched as one (`devices.profiles.Stereo`'s fields of those names)."""

    width: int | None = None
    sgbm_paths: str | None = None
    pull_rows: float | None = None
    row_step: int | None = None

    def camera(self, pair: Path, calibration: Path) -> ZedUvcCamera:
        """The backend on the pair's video with these overrides."""
        profile = load_profile("zedmini")
        changes = {k: v for k, v in dataclasses.asdict(self).items() if v is not None}
        if changes:
            profile = dataclasses.replace(
                profile, stereo=dataclasses.replace(profile.stereo, **changes)
            )
        return ZedUvcCamera(
            profile, device=str(pair / "sbs.avi"), calibration=calibration, realtime=False
        )


def accuracy(
    pair: Path, calibration: Path, matching: Matching | None = None, timed: bool = True
) -> dict[str, Any]:
    """Depth errors, ground coverage and time of the backend on a rendered stereo pair, with
    the profile's matching or `matching`'s overrides. Without `timed`, the time on decoded
    frames is left out (`run` times every case together)."""
    cam = (matching or Matching()).camera(pair, calibration)
    profile = cam.profile
    walk = Walk.open(pair / "walk")
    labels = load_label_set("assist")
    ground = labels.role_ids("traversable") + labels.role_ids("curb")
    errs: dict[int, list[np.ndarray]] = {b: [] for b in BINS_M}
    disp_errs: list[np.ndarray] = []
    valid = []
    with cam:
        for i, frame in enumerate(cam):
            truth = walk.frame(i)
            assert truth.labels is not None  # a synthetic walk has them
            m1, m2 = cam.rectifier.maps[0]
            gt = cv2.remap(truth.depth, m1, m2, cv2.INTER_NEAREST, borderValue=float("nan"))
            lab = cv2.remap(truth.labels, m1, m2, cv2.INTER_NEAREST, borderValue=255)
            near = np.isin(lab, ground) & (gt > 0.3) & (gt < 5.0)
            if near.any():
                valid.append(float(np.isfinite(frame.depth[near]).mean()))
                seen = near & np.isfinite(frame.depth)
                fb = cam.matcher.fb
                disp_errs.append(np.abs(fb / frame.depth[seen] - fb / gt[seen]))
            for b in BINS_M:
                sel = (gt >= b) & (gt < b + 1) & np.isfinite(frame.depth)
                errs[b].append((frame.depth[sel] - gt[sel]) / gt[sel])
        in_read = list(cam.stereo_ms)
        in_backend = in_read[2:] or in_read  # the first calls warm OpenCV up
        times = _time_stereo([cam], pair / "sbs.avi") if timed else None
    size = cam.intrinsics.width, cam.intrinsics.height
    return {
        "width": size[0],
        "height": size[1],
        "matcher": profile.stereo.matcher,
        "sgbm_paths": profile.stereo.sgbm_paths,
        "pull_rows": cam.matcher.pull_rows,
        "row_step": cam.matcher.row_step,
        "frames": len(valid),
        "median_abs_error_pct": _median_pct(errs, np.abs),
        # the same errors with their sign: a bias (depth too long: positive)
        "median_error_pct": _median_pct(errs, np.asarray),
        "ground_valid_within_5m_pct": round(100 * float(np.mean(valid)), 1) if valid else None,
        # a robust standard deviation (1.4826 x the median absolute error) on that ground
        "disparity_sigma_px": round(1.4826 * float(np.median(np.concatenate(disp_errs))), 3)
        if disp_errs
        else None,
        "disparity_sigma_p95_px": round(
            float(np.percentile(np.concatenate(disp_errs), 95)) / 1.96, 3
        )
        if disp_errs
        else None,
        **(_time_fields(*times[0]) if times else {}),
        # the same steps timed inside the backend's read(), with the video decoding beside them
        "ms_in_backend_median": round(statistics.median(in_backend), 2),
    }


def _median_pct(errs: dict[int, list[np.ndarray]], f: Any) -> dict[str, float | None]:
    """Per range bin, the median of f(relative error) in percent (None for an empty bin)."""
    return {
        f"{b}-{b + 1} m": round(100 * float(np.median(f(np.concatenate(e)))), 2)
        if sum(len(x) for x in e)
        else None
        for b, e in errs.items()
    }


def _time_fields(ms: list[float], stolen_share: float | None) -> dict[str, Any]:
    return {
        "ms_median": round(statistics.median(ms), 2),
        "ms_p90": round(pct(ms, 90), 2),
        # the host's share of the CPU time while those frames were timed (None: not known)
        "cpu_stolen_pct": None if stolen_share is None else round(100 * stolen_share, 1),
    }


def _time_stereo(
    cams: list[ZedUvcCamera], video: Path, frames: int = 30
) -> list[tuple[list[float], float | None]]:
    """Rectification + matching per frame (ms) of each open camera, on frames decoded
    beforehand, nothing beside, with the host's share of the CPU time meanwhile. Several cameras
    are timed frame by frame in turn, each frame's order rotated, so a change of the machine's
    speed reaches them alike."""
    cap = cv2.VideoCapture(str(video))
    sbs: list[np.ndarray] = []
    while len(sbs) < frames:
        ok, bgr = cap.read()
        if not ok:
            break
        sbs.append(bgr)
    cap.release()
    ms: list[list[float]] = [[] for _ in cams]
    stolen = StolenTime().start()
    for k, bgr in enumerate(sbs):
        for j in range(len(cams)):
            i = (j + k) % len(cams)
            t0 = time.perf_counter()
            cams[i].stereo(bgr)
            if k >= 2:  # the first calls warm OpenCV up
                ms[i].append(1000 * (time.perf_counter() - t0))
    share = stolen.share()
    return [(m, share) for m in ms]


def run(
    seed: int,
    frames: int,
    widths: list[int],
    progress: bool = True,
    other_paths: tuple[str, ...] = ("hh4",),
) -> dict[str, Any]:
    """Render one stereo walk and measure the backend at each matching width, then at the
    default width with two rows matched as one (every row, if the profile matches two as one),
    without the pull correction, and with each of `other_paths` instead of the profile's
    matching paths."""
    stereo = load_profile("zedmini").stereo
    default_width = stereo.width
    cases = [Matching(width=w) for w in widths]
    cases += [Matching(width=default_width, row_step=2 if stereo.row_step == 1 else 1)]
    cases += [Matching(width=default_width, pull_rows=0.0)]
    cases += [Matching(width=default_width, sgbm_paths=p) for p in other_paths]
    with tempfile.TemporaryDirectory(prefix="assist-stereo-bench-") as tmp:
        pair = Path(tmp) / "pair"
        render_stereo_walk(pair, "zedmini", seed, frames, progress=progress)
        calib = pair / "SN1000.conf"
        rows = [
            accuracy(pair, calib, case, timed=False)
            for case in tqdm(cases, desc="stereo bench", unit="case", disable=not progress)
        ]
        cams = [case.camera(pair, calib) for case in cases]
        for cam in cams:
            cam.open()
        try:
            for row, times in zip(rows, _time_stereo(cams, pair / "sbs.avi"), strict=True):
                row.update(_time_fields(*times))
        finally:
            for cam in cams:
                cam.close()
    return {
        "suite": "stereo",
        "profile": "zedmini",
        "eyes": "672x376 (ZED VGA), lossless side-by-side video",
        "seed": seed,
        "frames": frames,
        "default_width": default_width,
        "default_paths": stereo.sgbm_paths,
        "default_pull_rows": stereo.pull_rows,
        "default_row_step": stereo.row_step,
        "rows": rows,
    }


def report(res: dict[str, Any]) -> str:
    lines = [
        f"{'size':>9} {'paths':>5} {'pull':>4} {'rows':>4} "
        + " ".join(f"{k:>8}" for k in res["rows"][0]["median_abs_error_pct"])
        + f" {'bias 4-5':>8} {'ground<5m':>9} {'disp sd':>7} {'sd(p95)':>7} {'ms med':>7} {'ms p90':>7}"
        + f" {'in read()':>9}"
    ]
    for r in res["rows"]:
        errs = " ".join(
            f"{v:>7.2f}%" if v is not None else f"{'-':>8}"
            for v in r["median_abs_error_pct"].values()
        )
        bias = r["median_error_pct"].get("4-5 m")
        bias_s = f"{bias:>+7.2f}%" if bias is not None else f"{'-':>8}"
        pull = r.get("pull_rows", 0.0)
        step = r.get("row_step", 1)
        default = (r["width"], r["sgbm_paths"], pull, step) == (
            res["default_width"],
            res["default_paths"],
            res.get("default_pull_rows", 0.0),
            res.get("default_row_step", 1),
        )
        mark = " (default)" if default else ""
        lines.append(
            f"{r['width']:>4}x{r['height']:<4} {r['sgbm_paths']:>5} {pull:>4.1f} {step:>4} "
            f"{errs} {bias_s} "
            f"{r['ground_valid_within_5m_pct']:>8.1f}% {r['disparity_sigma_px']:>5.2f}px "
            f"{r.get('disparity_sigma_p95_px') or float('nan'):>5.2f}px "
            f"{r['ms_median']:>7.1f} {r['ms_p90']:>7.1f} {r['ms_in_backend_median']:>9.1f}{mark}"
        )
    stolen = [r["cpu_stolen_pct"] for r in res["rows"] if r.get("cpu_stolen_pct") is not None]
    if stolen:
        lines.append(
            f"CPU time the host took for other guests while timing: {min(stolen):.0f}-"
            f"{max(stolen):.0f} % (times taken with more than a few % stolen are not this "
            "machine's speed)"
        )
    return "\n".join(lines)
