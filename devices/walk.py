"""The native recording format, `assist-walk/1`: one folder per walk.

    walk.yaml          metadata (schema: WalkMeta); rewritten atomically, never half-written
    timestamps.csv     index,t_ns  - a row is appended only after the frame's files are in place
    color/000000.jpg   (or .png) RGB
    depth/000000.png   uint16 millimetres, 0 = invalid, aligned to colour
    labels/000000.png  optional uint8 class ids of the label set named in walk.yaml
    imu.csv            optional index,t_ns,gx,gy,gz (gravity unit vector, camera frame)
    poses.csv          optional index,t_ns,x,y,z,qw,qx,qy,qz (world from camera; synthetic ground truth)

Crash safety: image files are written under a temporary name and renamed into place, then the
frame's row is appended and flushed, so every row of timestamps.csv names complete files. If
the process dies, `walk.yaml` still parses (it may lag behind `timestamps.csv`, which wins).
"""

from __future__ import annotations

import io
import math
import os
import stat
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from devices.frame import Frame, FrameError, Imu, Intrinsics, depth_to_mm, mm_to_depth
from devices.schema import ConfigError, from_dict, read_text_file, read_yaml, spec, to_dict

FORMAT = "assist-walk/1"
TIMESTAMPS_HEADER = ["index", "t_ns"]
IMU_HEADER = ["index", "t_ns", "gx", "gy", "gz"]
POSES_HEADER = ["index", "t_ns", "x", "y", "z", "qw", "qx", "qy", "qz"]


class WalkError(ValueError):
    """A walk folder (or one of its files) is missing, malformed or inconsistent."""


@dataclass(kw_only=True)
class CameraInfo:
    # Camera profile name (config/cameras), e.g. "d435".
    profile: str = spec()
    # Device model as reported by the SDK or the profile.
    model: str = spec(default="")
    # Device serial number, when known.
    serial: str | None = spec(default=None)


@dataclass(kw_only=True)
class IntrinsicsMeta:
    width: int = spec(range=(1, 16384), unit="px")
    height: int = spec(range=(1, 16384), unit="px")
    fx: float = spec(range=(1e-3, 1e6), unit="px")
    fy: float = spec(range=(1e-3, 1e6), unit="px")
    # The principal point: finite, within a generous margin of the image (NaN is refused).
    cx: float = spec(range=(-16384.0, 32768.0), unit="px")
    cy: float = spec(range=(-16384.0, 32768.0), unit="px")

    @classmethod
    def of(cls, i: Intrinsics) -> IntrinsicsMeta:
        return cls(width=i.width, height=i.height, fx=i.fx, fy=i.fy, cx=i.cx, cy=i.cy)


@dataclass(kw_only=True)
class DepthMeta:
    # Unit of the depth PNGs.
    unit: str = spec(default="mm", choices=("mm",))
    # Depth pixels correspond to colour pixels.
    aligned_to: str = spec(default="color", choices=("color",))
    # Stereo depth computed by assist (the *-uvc backends): focal length x baseline and the
    # typical disparity error, so a replay plans with the same depth noise as the live run.
    stereo_fb_px_m: float | None = spec(default=None, range=(0.01, 1e6), unit="px m")
    stereo_disparity_px: float | None = spec(default=None, range=(0.0, 10.0), unit="px")


@dataclass(kw_only=True)
class WalkMeta:
    format: str = spec(choices=(FORMAT,))
    camera: CameraInfo = spec()
    intrinsics: IntrinsicsMeta = spec()
    depth: DepthMeta = spec(default=DepthMeta())
    # Nominal frame rate.
    fps: float = spec(range=(0.1, 1000.0), unit="Hz")
    # Frame count when walk.yaml was last written (timestamps.csv is authoritative).
    frames: int = spec(range=(0, 10**9))
    # File type of the colour images.
    color_format: str = spec(default="jpg", choices=("jpg", "png"))
    # Name of the label set of labels/*.png, if present.
    labels: str | None = spec(default=None)
    # False while recording; stays false if the recorder died.
    complete: bool = spec(default=True)
    # Where the walk came from: tool, source, seed, command, time.
    provenance: dict[str, Any] = spec(default={})

    @property
    def camera_intrinsics(self) -> Intrinsics:
        i = self.intrinsics
        return Intrinsics(i.width, i.height, i.fx, i.fy, i.cx, i.cy)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)


#: A frame file larger than this is no frame of a walk (an 8192x8192 PNG is about 200 MB).
MAX_FRAME_BYTES = 256 * 2**20
# timestamps.csv, imu.csv, poses.csv: hours of frames at tens of bytes a row.
MAX_CSV_BYTES = 256 * 2**20


def _read_frame_file(path: Path, root: Path) -> bytes:
    """A frame file's bytes, if it is a regular file inside the walk folder and of a sane size.

    A symlink to /dev/zero, a FIFO or a file outside the walk would hang or exhaust a reader;
    they raise ValueError (and FileNotFoundError where nothing is there)."""
    st = path.stat()  # follows links; FileNotFoundError when missing
    if not stat.S_ISREG(st.st_mode):
        raise ValueError("not a regular file (a device, FIFO or folder); expected an image file")
    if path.is_symlink() and not path.resolve().is_relative_to(root.resolve()):
        raise ValueError(f"links outside the walk folder (to {path.resolve()})")
    if st.st_size > MAX_FRAME_BYTES:
        raise ValueError(f"{st.st_size} bytes; a frame file is at most {MAX_FRAME_BYTES} bytes")
    return path.read_bytes()


def _encode(ext: str, image: np.ndarray, params: list[int] | None = None) -> bytes:
    ok, buf = cv2.imencode(ext, image, params or [])
    if not ok:
        raise WalkError(f"could not encode {ext} image of shape {image.shape}")
    return buf.tobytes()


def _pose_row(pose: np.ndarray) -> list[float]:
    """4x4 world-from-camera -> x, y, z, qw, qx, qy, qz."""
    R, t = pose[:3, :3], pose[:3, 3]
    qw = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    qx = math.copysign(
        math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0, R[2, 1] - R[1, 2]
    )
    qy = math.copysign(
        math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0, R[0, 2] - R[2, 0]
    )
    qz = math.copysign(
        math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0, R[1, 0] - R[0, 1]
    )
    return [float(t[0]), float(t[1]), float(t[2]), qw, qx, qy, qz]


def _pose_from_row(v: list[float]) -> np.ndarray:
    x, y, z, qw, qx, qy, qz = v
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz) or 1.0
    qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    pose = np.eye(4)
    pose[:3, :3] = [
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
    ]
    pose[:3, 3] = [x, y, z]
    return pose


class WalkWriter:
    """Streams frames into a walk folder; crash-safe (see the module docstring).

    Use as a context manager; `close()` marks the walk complete.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        intrinsics: Intrinsics,
        fps: float,
        camera: CameraInfo,
        labels: str | None = None,
        color_format: str = "jpg",
        jpeg_quality: int = 95,
        provenance: dict[str, Any] | None = None,
        overwrite: bool = False,
        meta_every_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()) and not overwrite:
            raise WalkError(
                f"{self.path}: folder exists and is not empty; choose a new --out or pass --overwrite"
            )
        self.meta = WalkMeta(
            format=FORMAT,
            camera=camera,
            intrinsics=IntrinsicsMeta.of(intrinsics),
            fps=float(fps),
            frames=0,
            color_format=color_format,
            labels=labels,
            complete=False,
            provenance=dict(provenance or {}),
        )
        self.intrinsics = intrinsics
        self.jpeg_quality = jpeg_quality
        self.meta_every_s = meta_every_s
        self._last_meta = 0.0
        self._files: dict[str, Any] = {}
        if overwrite and self.path.exists():
            for sub in ("color", "depth", "labels"):
                for f in (self.path / sub).glob("*"):
                    f.unlink()
            for name in ("timestamps.csv", "imu.csv", "poses.csv", "walk.yaml"):
                (self.path / name).unlink(missing_ok=True)
        for sub in ("color", "depth") + (("labels",) if labels else ()):
            (self.path / sub).mkdir(parents=True, exist_ok=True)
        self._write_meta()
        self._csv("timestamps.csv", TIMESTAMPS_HEADER)

    @property
    def frames(self) -> int:
        return self.meta.frames

    def _csv(self, name: str, header: list[str]) -> Any:
        fh = self._files.get(name)
        if fh is None:
            fh = open(self.path / name, "w", newline="", encoding="utf-8")  # noqa: SIM115
            fh.write(",".join(header) + "\n")
            fh.flush()
            self._files[name] = fh
        return fh

    def _write_meta(self) -> None:
        text = yaml.safe_dump(to_dict(self.meta), sort_keys=False)
        _write_atomic(self.path / "walk.yaml", text.encode("utf-8"))
        self._last_meta = time.monotonic()

    def write(self, frame: Frame) -> None:
        """Append one frame (its index becomes the next frame number)."""
        if frame.intrinsics != self.intrinsics:
            raise WalkError(
                f"{self.path}: frame {frame.index} has intrinsics {frame.intrinsics}, "
                f"the walk has {self.intrinsics}"
            )
        noise = frame.meta.get("depth_noise")
        if isinstance(noise, dict) and self.meta.depth.stereo_fb_px_m is None:
            self.meta.depth.stereo_fb_px_m = float(noise["fb_px_m"])
            self.meta.depth.stereo_disparity_px = float(noise["disparity_px"])
        n = self.meta.frames
        stem = f"{n:06d}"
        _write_atomic(
            self.path / "depth" / f"{stem}.png",
            _encode(".png", depth_to_mm(frame.depth), [cv2.IMWRITE_PNG_COMPRESSION, 1]),
        )
        if self.meta.labels is not None:
            if frame.labels is None:
                raise WalkError(f"{self.path}: walk has labels but frame {frame.index} has none")
            _write_atomic(
                self.path / "labels" / f"{stem}.png", _encode(".png", frame.labels.astype(np.uint8))
            )
        bgr = cv2.cvtColor(frame.color, cv2.COLOR_RGB2BGR)
        if self.meta.color_format == "jpg":
            data = _encode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        else:
            data = _encode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        _write_atomic(self.path / "color" / f"{stem}.{self.meta.color_format}", data)
        if frame.imu is not None:
            g = frame.imu.gravity
            fh = self._csv("imu.csv", IMU_HEADER)
            fh.write(f"{n},{frame.t_ns},{g[0]:.6f},{g[1]:.6f},{g[2]:.6f}\n")
            fh.flush()
        pose = frame.pose
        if pose is not None:
            fh = self._csv("poses.csv", POSES_HEADER)
            fh.write(f"{n},{frame.t_ns}," + ",".join(f"{v:.6f}" for v in _pose_row(pose)) + "\n")
            fh.flush()
        ts = self._files["timestamps.csv"]
        ts.write(f"{n},{frame.t_ns}\n")
        ts.flush()
        self.meta.frames = n + 1
        if time.monotonic() - self._last_meta >= self.meta_every_s:
            self._write_meta()

    def close(self) -> None:
        if not self._files:
            return
        for fh in self._files.values():
            fh.flush()
            os.fsync(fh.fileno())
            fh.close()
        self._files = {}
        self.meta.complete = True
        self._write_meta()

    def __enter__(self) -> WalkWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class FrameProblem:
    index: int
    message: str


@dataclass
class Walk:
    """A walk folder opened for reading. `frame(i)` decodes one frame; errors name the file."""

    path: Path
    meta: WalkMeta
    t_ns: list[int]
    imu: dict[int, np.ndarray] = field(default_factory=dict)
    poses: dict[int, np.ndarray] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    _label_lut: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def open(cls, path: Path | str) -> Walk:
        path = Path(path)
        if not path.exists():
            raise WalkError(f"{path}: no such walk folder")
        if not path.is_dir():
            raise WalkError(
                f"{path}: not a folder; a walk is a folder with walk.yaml (or use an .mcap file)"
            )
        meta_path = path / "walk.yaml"
        if not meta_path.exists():
            raise WalkError(f"{meta_path}: missing; is {path} a walk folder (assist-walk/1)?")
        raw = read_yaml(meta_path, WalkError)
        try:
            meta = from_dict(WalkMeta, raw, str(meta_path))
        except ConfigError as exc:
            raise WalkError(str(exc)) from None
        t_ns = cls._read_timestamps(path / "timestamps.csv")
        walk = cls(path=path, meta=meta, t_ns=t_ns)
        if len(t_ns) != meta.frames:
            state = "complete" if meta.complete else "incomplete (recording interrupted?)"
            walk.notes.append(
                f"walk.yaml says {meta.frames} frames, timestamps.csv has {len(t_ns)}; "
                f"using timestamps.csv ({state})"
            )
        elif not meta.complete:
            walk.notes.append("walk.yaml marks the recording incomplete (recorder stopped early)")
        walk.imu = {}
        for lineno, r in enumerate(cls._read_rows(path / "imu.csv", IMU_HEADER), start=2):
            g = np.array(r[2:5], float)
            norm = float(np.linalg.norm(g))
            if not (np.all(np.isfinite(g)) and 0.5 <= norm <= 1.5):
                raise WalkError(
                    f"{path / 'imu.csv'}: line {lineno}: gravity ({', '.join(f'{v:g}' for v in g)}) "
                    "is not a unit vector; expected gx,gy,gz of length 1"
                )
            walk.imu[int(r[0])] = g / norm
        walk.poses = {}
        for lineno, r in enumerate(cls._read_rows(path / "poses.csv", POSES_HEADER), start=2):
            if not all(math.isfinite(v) for v in r[2:9]):
                raise WalkError(f"{path / 'poses.csv'}: line {lineno}: the pose is not finite")
            walk.poses[int(r[0])] = _pose_from_row(r[2:9])
        if meta.labels is not None and walk._label_set() is None:
            walk.notes.append(
                f"walk.yaml: labels: label set '{meta.labels}' is not one this install ships "
                "(config/labels/); the label images are not checked or used as masks"
            )
        return walk

    @staticmethod
    def _read_rows(path: Path, header: list[str]) -> list[list[float]]:
        """Rows of a walk CSV. A torn last line (no newline: the recorder died) is dropped."""
        if not path.exists():
            return []
        text = read_text_file(path, WalkError, "CSV", MAX_CSV_BYTES)
        lines = text.split("\n")
        lines = lines[:-1]  # the part after the last newline is empty or torn
        if not lines or lines[0].strip().split(",") != header:
            found = lines[0] if lines else "nothing"
            raise WalkError(f"{path}: header is '{found}', expected '{','.join(header)}'")
        rows: list[list[float]] = []
        for lineno, line in enumerate(lines[1:], start=2):
            values = line.strip().split(",")
            if len(values) != len(header):
                raise WalkError(
                    f"{path}: line {lineno}: expected {len(header)} values, found {len(values)}"
                )
            try:
                rows.append([float(v) for v in values])
            except ValueError:
                raise WalkError(f"{path}: line {lineno}: not a number in '{line}'") from None
        return rows

    @classmethod
    def _read_timestamps(cls, path: Path) -> list[int]:
        if not path.exists():
            raise WalkError(f"{path}: missing (expected a CSV with header index,t_ns)")
        rows = cls._read_rows(path, TIMESTAMPS_HEADER)
        out: list[int] = []
        for k, row in enumerate(rows):
            if int(row[0]) != k:
                raise WalkError(f"{path}: line {k + 2}: index {int(row[0])}, expected {k}")
            if not (math.isfinite(row[1]) and 0 <= row[1] < 2**63):
                raise WalkError(
                    f"{path}: line {k + 2}: t_ns {row[1]:g} is out of range; expected 0 to 2^63 ns"
                )
            t = int(row[1])
            if out and t <= out[-1]:
                raise WalkError(
                    f"{path}: line {k + 2}: t_ns {t} is not after the previous frame's {out[-1]}; "
                    "timestamps must increase"
                )
            out.append(t)
        return out

    def __len__(self) -> int:
        return len(self.t_ns)

    @property
    def intrinsics(self) -> Intrinsics:
        return self.meta.camera_intrinsics

    def file(self, kind: str, index: int) -> Path:
        ext = self.meta.color_format if kind == "color" else "png"
        return self.path / kind / f"{index:06d}.{ext}"

    def _label_set(self) -> Any:
        """The walk's label set, or None for one this install does not ship."""
        from devices.labels import load_label_set

        try:
            return load_label_set(str(self.meta.labels))
        except (ConfigError, OSError, ValueError):
            return None

    def _label_ok(self) -> np.ndarray:
        """bool (256,): which label ids the walk's label set allows (all, for an unknown set)."""
        if self._label_lut is None:
            lut = np.ones(256, bool)
            ls = self._label_set()
            if ls is not None:  # an unknown set: ids cannot be checked
                lut[:] = False
                lut[[c.id for c in ls.classes if 0 <= c.id < 256]] = True
                if 0 <= ls.ignore_index < 256:
                    lut[ls.ignore_index] = True
            self._label_lut = lut
        return self._label_lut

    def _read_image(self, kind: str, index: int, flags: int) -> np.ndarray:
        path = self.file(kind, index)
        rel = path.relative_to(self.path)
        try:
            data = _read_frame_file(path, self.path)
        except FileNotFoundError:
            raise WalkError(
                f"{self.path}: {rel}: missing (frame {index} is listed in timestamps.csv)"
            ) from None
        except ValueError as exc:
            raise WalkError(f"{self.path}: {rel}: {exc}") from None
        if path.suffix == ".png" and not data.rstrip(b"\0").endswith(b"IEND\xaeB`\x82"):
            raise WalkError(f"{self.path}: {rel}: truncated PNG ({len(data)} bytes, no IEND chunk)")
        if path.suffix == ".jpg" and not data.rstrip(b"\0").endswith(b"\xff\xd9"):
            raise WalkError(
                f"{self.path}: {rel}: truncated JPEG ({len(data)} bytes, no end marker)"
            )
        image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
        if image is None:
            raise WalkError(f"{self.path}: {rel}: not a readable image")
        i = self.intrinsics
        if image.shape[:2] != (i.height, i.width):
            raise WalkError(
                f"{self.path}: {rel}: image is {image.shape[1]}x{image.shape[0]}, "
                f"walk.yaml intrinsics say {i.width}x{i.height}"
            )
        return image

    def frame(self, index: int, labels: bool = True) -> Frame:
        """Frame `index`; `labels=False` leaves the label image unread (the live loop)."""
        if not 0 <= index < len(self):
            raise WalkError(
                f"{self.path}: frame {index} out of range (walk has {len(self)} frames)"
            )
        bgr = self._read_image("color", index, cv2.IMREAD_COLOR)
        mm = self._read_image("depth", index, cv2.IMREAD_UNCHANGED)
        if mm.dtype != np.uint16 or mm.ndim != 2:
            raise WalkError(
                f"{self.path}: {self.file('depth', index).relative_to(self.path)}: depth must be "
                f"16-bit single-channel millimetres, found {mm.dtype} with {mm.ndim} dims"
            )
        ids = None
        if self.meta.labels is not None and labels:
            ids = self._read_image("labels", index, cv2.IMREAD_UNCHANGED)
            if ids.ndim != 2:
                raise WalkError(
                    f"{self.path}: {self.file('labels', index).relative_to(self.path)}: labels must be single-channel"
                )
            bad = ids.max() > 255 or not self._label_ok()[ids.astype(np.uint8)].all()
            if bad:
                found = sorted(set(np.unique(ids).tolist()) - set(np.flatnonzero(self._label_ok())))
                raise WalkError(
                    f"{self.path}: {self.file('labels', index).relative_to(self.path)}: label ids "
                    f"{found[:5]} are not in label set '{self.meta.labels}' (nor its ignore index)"
                )
            ids = ids.astype(np.uint8)
        imu = Imu(gravity=self.imu[index]) if index in self.imu else None
        meta: dict[str, object] = {"source": str(self.path)}
        d = self.meta.depth
        if d.stereo_fb_px_m is not None and d.stereo_disparity_px is not None:
            meta["depth_noise"] = {
                "fb_px_m": d.stereo_fb_px_m,
                "disparity_px": d.stereo_disparity_px,
            }
        try:
            return Frame(
                color=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB),
                depth=mm_to_depth(mm),
                t_ns=self.t_ns[index],
                index=index,
                intrinsics=self.intrinsics,
                imu=imu,
                labels=ids,
                pose=self.poses.get(index),
                meta=meta,
            )
        except FrameError as exc:
            raise WalkError(f"{self.path}: frame {index}: {exc}") from None

    def frames(self, problems: list[FrameProblem] | None = None) -> Iterator[Frame]:
        """All readable frames. With `problems`, bad frames are recorded there and skipped."""
        for k in range(len(self)):
            try:
                yield self.frame(k)
            except WalkError as exc:
                if problems is None:
                    raise
                problems.append(FrameProblem(k, str(exc)))

    def summary(self) -> dict[str, Any]:
        """Frames, duration, intrinsics, depth range and problems (decodes every frame)."""
        problems: list[FrameProblem] = []
        lo, hi, valid, total = math.inf, 0.0, 0, 0
        labels_seen: set[int] = set()
        for f in self.frames(problems):
            d = f.depth[np.isfinite(f.depth)]
            total += f.depth.size
            valid += d.size
            if d.size:
                lo, hi = min(lo, float(np.percentile(d, 1))), max(hi, float(np.percentile(d, 99)))
            if f.labels is not None:
                labels_seen.update(np.unique(f.labels).tolist())
        dur = (self.t_ns[-1] - self.t_ns[0]) * 1e-9 if len(self) > 1 else 0.0
        return {
            "path": str(self.path),
            "camera": to_dict(self.meta.camera),
            "frames": len(self),
            "duration_s": dur,
            "fps": self.meta.fps,
            "intrinsics": to_dict(self.meta.intrinsics),
            "depth_range_m": (lo if valid else None, hi if valid else None),
            "depth_valid_fraction": valid / total if total else 0.0,
            "labels": self.meta.labels,
            "label_ids": sorted(labels_seen),
            "provenance": self.meta.provenance,
            "notes": self.notes,
            "problems": [p.message for p in problems],
        }


def format_summary(s: dict[str, Any]) -> str:
    """`assist walk info` text."""
    i = s["intrinsics"]
    lo, hi = s["depth_range_m"]
    out = io.StringIO()
    cam = s["camera"]
    out.write(f"walk       {s['path']}\n")
    out.write(
        f"camera     {cam['profile']} ({cam['model'] or 'model unknown'}"
        f"{', serial ' + cam['serial'] if cam.get('serial') else ''})\n"
    )
    out.write(f"frames     {s['frames']} over {s['duration_s']:.1f} s (nominal {s['fps']:g} fps)\n")
    out.write(
        f"intrinsics {i['width']}x{i['height']}  fx {i['fx']:.2f}  fy {i['fy']:.2f}  "
        f"cx {i['cx']:.2f}  cy {i['cy']:.2f}\n"
    )
    rng = f"{lo:.2f} - {hi:.2f} m (1st-99th percentile)" if lo is not None else "no valid depth"
    out.write(f"depth      {rng}, {100 * s['depth_valid_fraction']:.1f} % of pixels valid\n")
    if s["labels"]:
        out.write(f"labels     {s['labels']} (ids present: {s['label_ids']})\n")
    prov = s["provenance"]
    if prov:
        out.write(
            "provenance "
            + ", ".join(f"{k}={v}" for k, v in prov.items() if not isinstance(v, dict | list))
            + "\n"
        )
    for n in s["notes"]:
        out.write(f"note       {n}\n")
    for p in s["problems"]:
        out.write(f"problem    {p}\n")
    return out.getvalue()
