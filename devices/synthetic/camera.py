"""The `synthetic` camera backend: a procedural walk rendered through a camera profile."""

from __future__ import annotations

import time

import cv2
import numpy as np

from devices.camera import Camera, CameraError, EndOfStream, resolve_profile
from devices.frame import Frame, Imu, Intrinsics
from devices.profiles import CameraProfile
from devices.synthetic.render import Renderer
from devices.synthetic.route import Route, WalkerMotion, build_route, camera_pose, walker_motion
from devices.synthetic.sensor import DepthModel, ImagingModel
from devices.synthetic.world import World, build_world


class SyntheticCamera(Camera):
    """Renders frame after frame of a seeded street walk, with ground-truth labels and poses.

    profile: camera profile name or YAML path; width/height: render size (default: the
    profile's stream size); frames: walk length (None = until the route ends); ideal: exact
    depth with no sensor effects; steady: no walking sway or head motion (exact mounting).
    """

    name = "synthetic"

    def __init__(
        self,
        profile: str | CameraProfile = "d435",
        seed: int = 0,
        frames: int | None = 300,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        ideal: bool = False,
        steady: bool = False,
        realtime: bool = False,
    ) -> None:
        self.profile = resolve_profile(profile)
        self.seed = seed
        self.frames = frames
        self.fps = fps or self.profile.fps
        self.size = (width or self.profile.width, height or self.profile.height)
        self.ideal = ideal
        self.steady = steady
        self.realtime = realtime
        self.world: World | None = None
        self.route: Route | None = None
        self._index = 0
        self._clock0 = 0.0

    @property
    def intrinsics(self) -> Intrinsics:
        return self.profile.intrinsics(*self.size)

    def open(self) -> None:
        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(5)]
        duration = (self.frames or 1200) / self.fps
        length = duration * 1.45 + 10.0
        self.world = build_world(int(streams[0].integers(2**31)), length)
        self.route = build_route(self.world, streams[1], length)
        self.motion: WalkerMotion = walker_motion(self.profile, streams[1])
        K = self.intrinsics
        self.renderer = Renderer(self.world, K, streams[2])
        self.imaging = ImagingModel(self.profile, K, streams[3], duration)
        self.depth_model = DepthModel(self.profile, K, streams[4])
        self._index = 0
        self._clock0 = time.monotonic()

    def pose_at(self, t_s: float) -> tuple[np.ndarray, float]:
        assert self.route is not None
        return camera_pose(self.route, self.profile, self.motion, t_s, steady=self.steady)

    def render_eye(
        self, pose: np.ndarray, prev: np.ndarray | None, t_s: float, imaging: ImagingModel
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One view at `pose`: uint8 HxWx3 RGB through `imaging`, float32 HxW true z (inf for
        sky) and uint8 HxW labels, with the rolling shutter of the motion since `prev`."""
        out = self.renderer.render(pose)
        radiance, z, labels = out.radiance, out.depth, out.labels
        dt = 1.0 / self.fps
        motion = imaging.image_motion_px(pose, prev, dt)
        maps = None if self.ideal else imaging.rolling_shutter_maps(motion)
        if maps is not None:
            radiance = cv2.remap(radiance, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            z = cv2.remap(z, *maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
            labels = cv2.remap(labels, *maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        sun_c = pose[:3, :3].T @ self.renderer.lighting.sun
        K = self.intrinsics
        sun_px = (
            (K.fx * sun_c[0] / sun_c[2] + K.cx, K.fy * sun_c[1] / sun_c[2] + K.cy)
            if sun_c[2] > 0.05
            else None
        )
        return imaging.apply(radiance, t_s, motion, sun_px), z, labels

    def read(self) -> Frame:
        if self.route is None or self.world is None:
            raise CameraError("synthetic camera is not open; call open() first")
        k = self._index
        t_s = k / self.fps
        if self.frames is not None and k >= self.frames:
            raise EndOfStream("synthetic walk finished")
        pose, s_m = self.pose_at(t_s)
        if s_m >= self.route.length_m - 1e-3:
            raise EndOfStream("synthetic route finished")
        if self.realtime:
            delay = self._clock0 + t_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        prev = self.pose_at(max(t_s - 1.0 / self.fps, 0.0))[0] if k > 0 else None
        color, z, labels = self.render_eye(pose, prev, t_s, self.imaging)
        if self.ideal:
            depth = np.where(np.isfinite(z), z, np.nan).astype(np.float32)
        else:
            depth = self.depth_model.apply(z, color, k)
        gravity = pose[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        self._index += 1
        return Frame(
            color=color,
            depth=depth,
            t_ns=round(t_s * 1e9),
            index=k,
            intrinsics=self.intrinsics,
            imu=Imu(gravity=gravity),
            labels=labels,
            pose=pose,
            route_s_m=s_m,
            meta={"seed": self.seed, "profile": self.profile.name},
        )

    def close(self) -> None:
        self.world = None
        self.route = None

    def ground_truth(self) -> dict[str, object]:
        """Street parameters and the route's hazards (for planners and their benchmarks)."""
        if self.world is None or self.route is None:
            raise CameraError("synthetic camera is not open")
        p = self.world.params
        return {
            "seed": self.seed,
            "profile": self.profile.name,
            "street": {
                "road_width_m": round(p.road_w, 3),
                "sidewalk_width_m": round(p.sidewalk_w, 3),
                "curb_height_m": round(p.curb_h, 3),
                "route_length_m": round(self.route.length_m, 2),
            },
            "hazards": [
                {
                    "s_m": round(h.s_m, 3),
                    "x": round(h.x, 3),
                    "y": round(h.y, 3),
                    "step_m": round(h.step_m, 3),
                    "kind": h.kind,
                }
                for h in self.route.hazards
            ],
            "walking_speed_m_s": round(self.motion.speed_m_s, 3),
        }
