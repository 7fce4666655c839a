"""A pedestrian's route through a synthetic street, and the camera poses along it.

The walker follows the sidewalk's walking line, steps around obstacles in it, goes straight
over cross streets (down and up the curb or over curb cuts) or turns to cross the main road on
the zebra crossing and carries on along the other side. Poses add walking bob and sway, head
scanning (head-worn) and pitch/roll jitter, and follow the true ground height, smoothed over a
stride so a curb is a step, not a teleport.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from devices.profiles import CameraProfile
from devices.synthetic.world import Hazard, World

STEP_M = 0.02  # path sampling


@dataclass
class Route:
    xy: np.ndarray  # float64 Nx2 path samples STEP_M apart
    s_m: np.ndarray  # float64 N distance along the path
    heading: np.ndarray  # float64 N, radians from +y towards +x, smoothed
    ground: np.ndarray  # float64 N true ground height under the walker
    hazards: list[Hazard]

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])


def _polyline(world: World, rng: np.random.Generator, length_m: float) -> np.ndarray:
    p = world.params
    half = p.road_w / 2.0
    side = 1
    u = p.route_u
    pts: list[tuple[float, float]] = [(side * (half + u), 0.0)]
    y = 0.0
    travelled = 0.0
    obstacles = sorted(world.in_path, key=lambda o: o[1])
    for (yb, yc), (cw_c, _cw_w, _rm, _rc) in zip(world.intersections, world.crossings, strict=True):
        if yb < y:
            continue
        cross_main = rng.random() < 0.4 and cw_c - 6.0 > y
        stop = cw_c if cross_main else yc + 0.5
        for o_side, oy, ou in obstacles:
            if o_side == side and y + 3.0 < oy < stop - 3.0:
                # step around: pass on the roomier side of the obstacle
                du = 1.1 if ou < p.sidewalk_w / 2 else -1.1
                for yy, uu in (
                    (oy - 3.0, u),
                    (oy - 1.2, ou + du),
                    (oy + 1.2, ou + du),
                    (oy + 3.0, u),
                ):
                    pts.append((side * (half + uu), yy))
        if cross_main:
            pts.append((side * (half + u), cw_c - 2.0))
            pts.append((side * (half + 0.4), cw_c))
            pts.append((-side * (half + 0.4), cw_c))
            side = -side
            pts.append((side * (half + u), cw_c + 2.0))
            y = cw_c + 2.0
        else:
            pts.append((side * (half + u), stop))
            y = stop
        travelled = _length(pts)
        if travelled > length_m + 5.0:
            break
    if _length(pts) < length_m + 5.0:
        pts.append((pts[-1][0], pts[-1][1] + length_m + 5.0 - _length(pts)))
    return np.array(pts)


def _length(pts: list[tuple[float, float]]) -> float:
    a = np.array(pts)
    return float(np.linalg.norm(np.diff(a, axis=0), axis=1).sum()) if len(a) > 1 else 0.0


def _resample(poly: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, s[-1], step)
    return np.stack([np.interp(t, s, poly[:, 0]), np.interp(t, s, poly[:, 1])], axis=1)


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    if window <= 1:
        return values
    pad = np.pad(values, (window, window), mode="edge")
    kernel = np.ones(window) / window
    return np.convolve(pad, kernel, mode="same")[window:-window]


def build_route(world: World, rng: np.random.Generator, length_m: float) -> Route:
    """The path, its smoothed heading, the true ground under it and the hazards on it."""
    corners = _polyline(world, rng, length_m)
    # Round the corners: resample, then smooth positions over ~1.5 m.
    xy = _resample(corners, STEP_M)
    w = int(1.5 / STEP_M)
    xy = np.stack([_smooth(xy[:, 0], w), _smooth(xy[:, 1], w)], axis=1)
    xy = _resample(xy, STEP_M)
    d = np.gradient(xy, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 0], d[:, 1]))
    heading = _smooth(heading, int(0.8 / STEP_M))
    s = np.arange(len(xy)) * STEP_M
    ground = world.ground_z(xy[:, 0], xy[:, 1])
    hazards: list[Hazard] = []
    dz = np.diff(ground)
    half = world.params.road_w / 2.0
    for k in (int(i) for i in np.nonzero(np.abs(dz) >= 0.05)[0]):
        # merge consecutive samples of one step (a step spans one sample; ramps never reach 5 cm)
        step = float(ground[min(k + 3, len(ground) - 1)] - ground[max(k - 2, 0)])
        if abs(step) < 0.08 or (hazards and s[k] - hazards[-1].s_m < 0.2):
            continue
        x, y = xy[k]
        at_curb = (
            abs(abs(x) - half) < 0.1
            or min(ground[max(k - 2, 0)], ground[min(k + 3, len(ground) - 1)]) < 0.01
        )
        hazards.append(Hazard(float(s[k]), float(x), float(y), step, "curb" if at_curb else "step"))
    return Route(xy=xy, s_m=s, heading=heading, ground=ground, hazards=hazards)


@dataclass
class WalkerMotion:
    """Per-walk gait and head-motion parameters."""

    speed_m_s: float
    step_hz: float
    bob_m: float
    sway_m: float
    scan_deg: float
    scan_hz: float
    jitter_deg: float
    phase: np.ndarray


def walker_motion(profile: CameraProfile, rng: np.random.Generator) -> WalkerMotion:
    worn = profile.mount.worn_on
    return WalkerMotion(
        speed_m_s=float(rng.uniform(1.05, 1.4)),
        step_hz=float(rng.uniform(1.7, 2.0)),
        bob_m={"head": 0.025, "chest": 0.02, "hand": 0.03}[worn],
        sway_m={"head": 0.02, "chest": 0.015, "hand": 0.025}[worn],
        scan_deg={"head": 7.0, "chest": 1.5, "hand": 4.0}[worn],
        scan_hz=float(rng.uniform(0.08, 0.18)),
        jitter_deg={"head": 1.2, "chest": 0.6, "hand": 1.5}[worn],
        phase=rng.uniform(0, 2 * math.pi, 6),
    )


def camera_pose(
    route: Route, profile: CameraProfile, motion: WalkerMotion, t_s: float, steady: bool = False
) -> tuple[np.ndarray, float]:
    """4x4 world-from-camera pose at time t (OpenCV camera axes), and the path distance.

    steady: no bob, sway, scanning or jitter (exact mounting height and pitch; for tests).
    """
    s = min(motion.speed_m_s * t_s, route.length_m - 1e-6)
    k = s / STEP_M
    k0 = int(k)
    k1 = min(k0 + 1, len(route.s_m) - 1)
    f = k - k0
    x, y = (1 - f) * route.xy[k0] + f * route.xy[k1]
    psi = float((1 - f) * route.heading[k0] + f * route.heading[k1])
    # the walker's height follows the ground, eased over half a stride
    w = max(1, int(0.25 / STEP_M))
    lo, hi = max(0, k0 - w), min(len(route.ground), k0 + w + 1)
    ground = float(np.mean(route.ground[lo:hi]))
    z = ground + profile.mount.height_m
    theta = math.radians(profile.mount.pitch_deg)
    phi = 0.0
    if not steady:
        ph = motion.phase
        step = 2 * math.pi * motion.step_hz * t_s
        z += motion.bob_m * math.cos(2 * step + ph[0])
        lateral = motion.sway_m * math.sin(step + ph[1])
        x += lateral * math.cos(psi)
        y -= lateral * math.sin(psi)
        scan = math.radians(motion.scan_deg) * (
            math.sin(2 * math.pi * motion.scan_hz * t_s + ph[2])
            + 0.4 * math.sin(2 * math.pi * 2.7 * motion.scan_hz * t_s + ph[3])
        )
        psi += scan + math.radians(0.6) * math.sin(step + ph[4])
        j = math.radians(motion.jitter_deg)
        theta += j * math.sin(2 * step + ph[5]) + 0.5 * j * math.sin(0.9 * step + ph[2])
        phi = j * math.sin(step + ph[3])
    h = np.array([math.sin(psi), math.cos(psi), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    fwd = math.cos(theta) * h - math.sin(theta) * up
    down = -math.sin(theta) * h - math.cos(theta) * up
    right = np.cross(h, up)
    right, down = (
        math.cos(phi) * right + math.sin(phi) * down,
        -math.sin(phi) * right + math.cos(phi) * down,
    )
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = right, down, fwd
    pose[:3, 3] = (x, y, z)
    return pose, s
