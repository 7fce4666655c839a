"""Walks as rosbag2 with MCAP storage (the `rosbags` package), so they open in Foxglove or Rerun.

Topics written (ROS 2 Humble types, header stamps = the frame's t_ns):
    /camera/color/image/compressed   sensor_msgs/CompressedImage  "jpeg" or "png" (RGB)
    /camera/depth/image_mm/compressed sensor_msgs/CompressedImage "png", uint16 mm, 0 = invalid
    /camera/labels/image/compressed  sensor_msgs/CompressedImage  "png", uint8 class ids
    /camera/color/camera_info        sensor_msgs/CameraInfo       plumb_bob, no distortion
    /camera/imu                      sensor_msgs/Imu              linear_acceleration = -9.81 g
    /assist/walk_yaml                std_msgs/String              the walk.yaml text (first stamp)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from devices.frame import Frame, FrameError, Imu, Intrinsics, mm_to_depth
from devices.schema import ConfigError, from_dict, to_dict
from devices.walk import FORMAT, CameraInfo, IntrinsicsMeta, Walk, WalkError, WalkMeta, WalkWriter

COLOR = "/camera/color/image/compressed"
DEPTH = "/camera/depth/image_mm/compressed"
LABELS = "/camera/labels/image/compressed"
INFO = "/camera/color/camera_info"
IMU = "/camera/imu"
META = "/assist/walk_yaml"
FRAME_ID = "camera_color_optical_frame"
GRAVITY = 9.80665


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def export_mcap(walk: Walk, out: Path | str, progress: bool = True) -> Path:
    """Write `walk` as a rosbag2 folder `out` with MCAP storage; returns the .mcap file."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    out = Path(out)
    if out.exists():
        raise WalkError(f"{out}: already exists; choose a new --out")
    ts = _typestore()
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Compressed = T["sensor_msgs/msg/CompressedImage"]
    writer = Writer(out, version=8, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        conns = {
            COLOR: writer.add_connection(COLOR, Compressed.__msgtype__, typestore=ts),
            DEPTH: writer.add_connection(DEPTH, Compressed.__msgtype__, typestore=ts),
            INFO: writer.add_connection(INFO, "sensor_msgs/msg/CameraInfo", typestore=ts),
            META: writer.add_connection(META, "std_msgs/msg/String", typestore=ts),
        }
        if walk.meta.labels:
            conns[LABELS] = writer.add_connection(LABELS, Compressed.__msgtype__, typestore=ts)
        if walk.imu:
            conns[IMU] = writer.add_connection(IMU, "sensor_msgs/msg/Imu", typestore=ts)

        def put(topic: str, stamp: int, msg: Any) -> None:
            writer.write(conns[topic], stamp, ts.serialize_cdr(msg, msg.__msgtype__))

        t0 = walk.t_ns[0] if len(walk) else 0
        meta_text = yaml.safe_dump(to_dict(walk.meta), sort_keys=False)
        put(META, t0, T["std_msgs/msg/String"](data=meta_text))
        i = walk.intrinsics
        fmt = "jpeg" if walk.meta.color_format == "jpg" else "png"
        for k in tqdm(range(len(walk)), desc="export", unit="frame", disable=not progress):
            stamp = walk.t_ns[k]
            header = Header(
                stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=FRAME_ID
            )

            def raw(kind: str, idx: int = k) -> np.ndarray:
                return np.frombuffer(walk.file(kind, idx).read_bytes(), np.uint8)

            walk.frame(k)  # validates the files before copying their bytes
            put(COLOR, stamp, Compressed(header=header, format=fmt, data=raw("color")))
            put(DEPTH, stamp, Compressed(header=header, format="png", data=raw("depth")))
            if LABELS in conns:
                put(LABELS, stamp, Compressed(header=header, format="png", data=raw("labels")))
            put(INFO, stamp, _camera_info(T, header, i))
            if IMU in conns and k in walk.imu:
                acc = T["geometry_msgs/msg/Vector3"](*(-GRAVITY * walk.imu[k]))
                zero = T["geometry_msgs/msg/Vector3"](0.0, 0.0, 0.0)
                quat = T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)
                cov = np.zeros(9)
                cov_unknown = cov.copy()
                cov_unknown[0] = -1.0  # orientation not provided (REP 145)
                put(
                    IMU,
                    stamp,
                    T["sensor_msgs/msg/Imu"](
                        header=header,
                        orientation=quat,
                        orientation_covariance=cov_unknown,
                        angular_velocity=zero,
                        angular_velocity_covariance=cov,
                        linear_acceleration=acc,
                        linear_acceleration_covariance=cov,
                    ),
                )
    except BaseException:
        writer.close()
        raise
    writer.close()
    return out / f"{out.name}.mcap"


def _camera_info(T: Any, header: Any, i: Intrinsics) -> Any:
    K = np.array([i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0])
    P = np.array([i.fx, 0.0, i.cx, 0.0, 0.0, i.fy, i.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    roi = T["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return T["sensor_msgs/msg/CameraInfo"](
        header=header,
        height=i.height,
        width=i.width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=K,
        r=np.eye(3).ravel(),
        p=P,
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


@dataclass
class _Slot:
    color: tuple[str, bytes] | None = None
    depth: bytes | None = None
    labels: bytes | None = None
    gravity: np.ndarray | None = None


@dataclass
class McapWalk:
    """A rosbag2/MCAP recording read into memory (compressed), with a walk's interface."""

    path: Path
    meta: WalkMeta
    t_ns: list[int]
    slots: list[_Slot]
    notes: list[str] = field(default_factory=list)

    @classmethod
    def open(cls, path: Path | str) -> McapWalk:
        from rosbags.rosbag2 import Reader

        path = Path(path)
        if not path.exists():
            raise WalkError(f"{path}: no such recording")
        ts = _typestore()
        try:
            reader = Reader(path)
            reader.open()
        except Exception as exc:  # rosbags raises several unrelated types for bad files
            raise WalkError(f"{path}: not a readable rosbag2/MCAP recording ({exc})") from None
        slots: dict[int, _Slot] = {}
        meta_raw: dict[str, Any] | None = None
        intr: Intrinsics | None = None
        try:
            topics = {c.topic for c in reader.connections}
            missing = [t for t in (COLOR, DEPTH) if t not in topics]
            if missing:
                raise WalkError(
                    f"{path}: missing topic(s) {missing}; found {sorted(topics)} "
                    "(assist reads the topics its own export writes)"
                )
            for conn, _stamp, data in reader.messages():
                msg = ts.deserialize_cdr(data, conn.msgtype)
                if conn.topic == META:
                    meta_raw = yaml.safe_load(msg.data)
                    continue
                st = msg.header.stamp
                t = int(st.sec) * 10**9 + int(st.nanosec)
                slot = slots.setdefault(t, _Slot())
                if conn.topic == COLOR:
                    slot.color = (msg.format, bytes(msg.data))
                elif conn.topic == DEPTH:
                    slot.depth = bytes(msg.data)
                elif conn.topic == LABELS:
                    slot.labels = bytes(msg.data)
                elif conn.topic == IMU:
                    a = msg.linear_acceleration
                    g = -np.array([a.x, a.y, a.z])
                    slot.gravity = g / (np.linalg.norm(g) or 1.0)
                elif conn.topic == INFO and intr is None:
                    k = msg.k
                    intr = Intrinsics(int(msg.width), int(msg.height), k[0], k[4], k[2], k[5])
        finally:
            reader.close()
        stamps = sorted(t for t, s in slots.items() if s.color is not None and s.depth is not None)
        notes = []
        dropped = len(slots) - len(stamps)
        if dropped:
            notes.append(f"{dropped} stamps without both colour and depth were skipped")
        if meta_raw is not None:
            try:
                meta = from_dict(WalkMeta, meta_raw, f"{path} ({META})")
            except ConfigError as exc:
                raise WalkError(str(exc)) from None
        else:
            if intr is None:
                raise WalkError(f"{path}: no {INFO} and no {META}: intrinsics unknown")
            fps = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-9) if len(stamps) > 1 else 15.0
            meta = WalkMeta(
                format=FORMAT,
                camera=CameraInfo(profile="unknown"),
                intrinsics=IntrinsicsMeta.of(intr),
                fps=fps,
                frames=len(stamps),
                labels=None,
            )
        meta.frames = len(stamps)
        return cls(path=path, meta=meta, t_ns=stamps, slots=[slots[t] for t in stamps], notes=notes)

    def __len__(self) -> int:
        return len(self.t_ns)

    @property
    def intrinsics(self) -> Intrinsics:
        return self.meta.camera_intrinsics

    def _decode(self, data: bytes, flags: int, what: str, index: int) -> np.ndarray:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
        if image is None:
            raise WalkError(f"{self.path}: frame {index}: {what} message does not decode")
        return image

    def frame(self, index: int, labels: bool = True) -> Frame:
        """Frame `index`; `labels=False` leaves the label image undecoded."""
        slot = self.slots[index]
        assert slot.color is not None and slot.depth is not None
        bgr = self._decode(slot.color[1], cv2.IMREAD_COLOR, "colour", index)
        mm = self._decode(slot.depth, cv2.IMREAD_UNCHANGED, "depth", index)
        if mm.dtype != np.uint16:
            raise WalkError(
                f"{self.path}: frame {index}: depth must be 16-bit mm, found {mm.dtype}"
            )
        ids = None
        if self.meta.labels is not None and slot.labels is not None and labels:
            ids = self._decode(slot.labels, cv2.IMREAD_UNCHANGED, "labels", index).astype(np.uint8)
        try:
            return Frame(
                color=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB),
                depth=mm_to_depth(mm),
                t_ns=self.t_ns[index],
                index=index,
                intrinsics=self.intrinsics,
                imu=Imu(gravity=slot.gravity) if slot.gravity is not None else None,
                labels=ids,
                meta={"source": str(self.path)},
            )
        except FrameError as exc:
            raise WalkError(f"{self.path}: frame {index}: {exc}") from None


def import_mcap(path: Path | str, out: Path | str, progress: bool = True) -> Walk:
    """Convert a rosbag2/MCAP recording into a walk folder (frames re-encoded losslessly)."""
    src = McapWalk.open(path)
    meta = src.meta
    prov = dict(meta.provenance)
    prov["imported_from"] = str(path)
    with WalkWriter(
        out,
        intrinsics=src.intrinsics,
        fps=meta.fps,
        camera=meta.camera,
        labels=meta.labels,
        color_format=meta.color_format,
        provenance=prov,
    ) as writer:
        for k in tqdm(range(len(src)), desc="import", unit="frame", disable=not progress):
            writer.write(src.frame(k))
    return Walk.open(out)
