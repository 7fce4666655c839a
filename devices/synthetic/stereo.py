"""A synthetic stereo walk: both eyes of a seeded walk as a side-by-side video, with ground truth.

For the side-by-side stereo backends (`devices/sbs.py`) what `assist synth` is for the RGB-D
ones: the same world and route rendered from the left eye and from the right eye (the profile's
baseline to the right, optionally with a small rotation between the eyes), each through the
camera's imaging model (exposure, glare, blur, rolling shutter, noise on the images; no depth
noise model: depth is for the matcher to find). Written into `out/`:

- `sbs.avi` (or the name given; .avi is lossless FFV1, .mp4 is mp4v): left | right, at the walk's rate;
- `SN<serial>.conf`: the pair's calibration in Stereolabs' format when the eye size is a ZED
  resolution, and `stereo.yaml` in OpenCV's format always;
- `walk/`: the left eye as a walk folder with its true depth and labels (the ground truth).
"""

from __future__ import annotations

import copy
import datetime
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from devices.frame import Frame, Imu
from devices.stereo import (
    ZED_RESOLUTIONS,
    StereoCalibration,
    write_opencv_yaml,
    write_zed_conf,
)
from devices.synthetic.camera import SyntheticCamera
from devices.walk import CameraInfo, WalkWriter


def right_eye_pose(left: np.ndarray, R: np.ndarray, T: np.ndarray) -> np.ndarray:
    """World-from-camera pose of the right eye, given X_r = R @ X_l + T (metres)."""
    pose = np.eye(4)
    pose[:3, :3] = left[:3, :3] @ R.T
    pose[:3, 3] = left[:3, 3] - pose[:3, :3] @ T
    return pose


def render_stereo_walk(
    out: Path,
    profile: str = "zedmini",
    seed: int = 0,
    frames: int = 150,
    eye_size: tuple[int, int] = ZED_RESOLUTIONS["VGA"],
    fps: float | None = None,
    rotation_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
    serial: str = "1000",
    video: str = "sbs.avi",
    overwrite: bool = False,
    progress: bool = True,
) -> StereoCalibration:
    """Render the seeded walk's stereo pair into `out` (see the module); its calibration."""
    if out.exists():
        if not overwrite:
            raise FileExistsError(f"{out} exists; pass overwrite to replace it")
        shutil.rmtree(out)
    out.mkdir(parents=True)
    cam = SyntheticCamera(profile, seed=seed, frames=frames, width=eye_size[0], height=eye_size[1])
    cam.fps = fps or cam.fps
    with cam:
        K = cam.intrinsics
        Km = np.array([[K.fx, 0, K.cx], [0, K.fy, K.cy], [0, 0, 1.0]])
        R, _ = cv2.Rodrigues(np.array(rotation_rad, np.float64))
        T = np.array([-cam.profile.depth.baseline_m, 0.0, 0.0])
        calib = StereoCalibration(
            eye_size, Km, np.zeros(5), Km.copy(), np.zeros(5), R, T, source=f"synthetic seed {seed}"
        )
        res = next((n for n, s in ZED_RESOLUTIONS.items() if s == eye_size), None)
        if res is not None:
            write_zed_conf(out / f"SN{serial}.conf", {res: calib})
        write_opencv_yaml(out / "stereo.yaml", calib)
        right_imaging = copy.copy(cam.imaging)
        right_imaging.rng = np.random.default_rng([seed, 2])
        writer = cv2.VideoWriter(
            str(out / video),
            cv2.VideoWriter.fourcc(*("FFV1" if video.endswith(".avi") else "mp4v")),
            cam.fps,
            (2 * eye_size[0], eye_size[1]),
        )
        if not writer.isOpened():
            raise OSError(f"{out / video}: OpenCV cannot write this video")
        provenance = {
            "tool": "assist synth --stereo",
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
                timespec="seconds"
            ),
            "source": "synthetic",
            "seed": seed,
            "ideal_depth": True,
            "stereo_video": video,
        }
        with WalkWriter(
            out / "walk",
            intrinsics=K,
            fps=cam.fps,
            camera=CameraInfo(profile=cam.profile.name, model=cam.profile.model),
            labels="assist",
            color_format="png",
            provenance=provenance,
        ) as walk:
            (out / "walk" / "synthetic.json").write_text(json.dumps(cam.ground_truth(), indent=1))
            for k in tqdm(range(frames), desc="synth stereo", unit="frame", disable=not progress):
                t_s = k / cam.fps
                pose, s_m = cam.pose_at(t_s)
                if s_m >= cam.route.length_m - 1e-3:  # type: ignore[union-attr]
                    break
                prev = cam.pose_at(max(t_s - 1.0 / cam.fps, 0.0))[0] if k > 0 else None
                left, z, labels = cam.render_eye(pose, prev, t_s, cam.imaging)
                prev_r = None if prev is None else right_eye_pose(prev, R, T)
                right, _, _ = cam.render_eye(right_eye_pose(pose, R, T), prev_r, t_s, right_imaging)
                writer.write(cv2.cvtColor(np.hstack([left, right]), cv2.COLOR_RGB2BGR))
                walk.write(
                    Frame(
                        color=left,
                        depth=np.where(np.isfinite(z), z, np.nan).astype(np.float32),
                        t_ns=round(t_s * 1e9),
                        index=k,
                        intrinsics=K,
                        imu=Imu(gravity=pose[:3, :3].T @ np.array([0.0, 0.0, -1.0])),
                        labels=labels,
                        pose=pose,
                        route_s_m=s_m,
                    )
                )
        writer.release()
    return calib
