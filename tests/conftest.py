"""Shared fixtures: small synthetic walks written once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from devices.synthetic.camera import SyntheticCamera
from devices.walk import CameraInfo, WalkWriter

SHARED = Path(__file__).resolve().parents[2] / "shared"

#: The classes the product's label set must cover (the issue's list).
PRODUCT_CLASSES = (
    "road",
    "sidewalk",
    "curb",
    "crosswalk",
    "terrain",
    "building",
    "vegetation",
    "pole",
    "vehicle",
    "person",
    "sky",
    "obstacle",
)


def write_synthetic_walk(
    path: Path,
    frames: int = 6,
    profile: str = "d435",
    seed: int = 3,
    size: tuple[int, int] = (160, 120),
    **options: object,
) -> Path:
    cam = SyntheticCamera(
        profile, seed=seed, frames=frames, width=size[0], height=size[1], **options
    )  # type: ignore[arg-type]
    with (
        cam,
        WalkWriter(
            path,
            intrinsics=cam.intrinsics,
            fps=cam.fps,
            camera=CameraInfo(profile=profile, model=cam.profile.model),
            labels="assist",
            provenance={"source": "test"},
        ) as writer,
    ):
        for frame in cam:
            writer.write(frame)
    return path


@pytest.fixture(scope="session")
def small_walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 6-frame 160x120 synthetic walk (read-only: copy it before damaging it)."""
    return write_synthetic_walk(tmp_path_factory.mktemp("walks") / "small")
