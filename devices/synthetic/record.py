"""Render a synthetic walk into a walk folder (used by `assist synth` and by training)."""

from __future__ import annotations

import datetime
import json
from pathlib import Path

from tqdm import tqdm

from devices.synthetic.camera import SyntheticCamera
from devices.walk import CameraInfo, WalkWriter


def render_walk(
    out: Path,
    profile: str,
    seed: int,
    frames: int,
    size: tuple[int, int] | None = None,
    fps: float | None = None,
    ideal: bool = False,
    steady: bool = False,
    png: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Write `frames` frames of the seeded walk through `profile`, plus synthetic.json."""
    width, height = size if size else (None, None)
    cam = SyntheticCamera(
        profile,
        seed=seed,
        frames=frames,
        width=width,
        height=height,
        fps=fps,
        ideal=ideal,
        steady=steady,
    )
    with cam:
        provenance = {
            "tool": "assist synth",
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
                timespec="seconds"
            ),
            "source": "synthetic",
            "seed": seed,
            "ideal_depth": ideal,
            "steady": steady,
        }
        with WalkWriter(
            out,
            intrinsics=cam.intrinsics,
            fps=cam.fps,
            camera=CameraInfo(profile=cam.profile.name, model=cam.profile.model),
            labels="assist",
            color_format="png" if png else "jpg",
            provenance=provenance,
            overwrite=overwrite,
        ) as writer:
            (out / "synthetic.json").write_text(json.dumps(cam.ground_truth(), indent=1))
            for frame in tqdm(
                cam,
                total=frames,
                desc=f"synth {cam.profile.name} seed {seed}",
                unit="frame",
                disable=not progress,
                leave=False,
            ):
                writer.write(frame)
    return out
