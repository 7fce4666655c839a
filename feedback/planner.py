"""The planner: from depth and role masks to a walkable direction and the hazards ahead.

Pure functions plus a small temporal filter; no I/O. Steps:
1. Ground plane: RANSAC on the back-projected traversable pixels nearest the walker (within
   3 m; gravity constrains the normal when the IMU gives it); without a fit the scene is marked
   "no ground" rather than guessed.
2. A top-down grid in ground coordinates (x right, f forward along the ground, metres) of what
   the camera sees: free cells (traversable ground), occupied cells (points 0.15 to 2.0 m above
   the ground: obstacles) and per-cell ground height (for steps).
3. Polar free space: per bearing over the field (e.g. +-45 deg), the distance to the first
   occupied, unseen or curb cell. The best bearing trades free distance against turning, road
   against sidewalk, and crossing curbs.
4. Hazards: curbs from the curb class, and height steps of 8 cm or more (up or down) between
   neighbouring cells along the walking direction, as drop-offs or steps; obstacles in the body
   corridor with their nearest distance and bearing. A step whose edge and far side both lie on
   a painted crossing (the crosswalk class) is not one: the paint lies flat on the road, and
   its bars, edges along the image rows, are where stereo matching fails (docs/cameras.md).
5. `Tracker` smooths the bearing with hysteresis so guidance does not jitter.

`depth_hazards` is step 4 from depth alone, against an earlier frame's ground plane: the live
loop runs it on every new frame, so close obstacles and drop-offs do not wait for the model.
`warm_up` plans a made-up frame before a walk, so its first real frame is not the slow one.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import statistics
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from assist.ground import Plane, RansacParams, ransac_plane
from devices.frame import Intrinsics
from devices.schema import spec


@dataclass(kw_only=True)
class PlannerConfig:
    # Half field of the polar free-space histogram, degrees either side of straight ahead.
    field_deg: float = spec(default=45.0, range=(5.0, 90.0), unit="deg")
    # Bearing bin width.
    bin_deg: float = spec(default=5.0, range=(1.0, 15.0), unit="deg")
    # Top-down grid cell size.
    cell_m: float = spec(default=0.1, range=(0.02, 0.5), unit="m")
    # Use every n-th pixel in each direction (the grid's 10 cm cells need no more).
    stride: int = spec(default=2, range=(1, 8))
    # A cell is occupied only with at least this many obstacle points (stereo speckle is single pixels).
    min_points: int = spec(default=2, range=(1, 1000))
    # Farthest distance considered.
    max_range_m: float = spec(default=8.0, range=(1.0, 30.0), unit="m")
    # Half of the walking corridor (body half-width plus margin).
    corridor_half_m: float = spec(default=0.4, range=(0.1, 1.5), unit="m")
    # Points this high above the ground (and below head height) are obstacles; lower rises
    # (curbs, steps) are found as height steps instead.
    obstacle_min_m: float = spec(default=0.25, range=(0.03, 1.0), unit="m")
    obstacle_max_m: float = spec(default=2.0, range=(1.0, 3.0), unit="m")
    # A height step at least this big is a curb / drop-off.
    step_m: float = spec(default=0.08, range=(0.02, 0.5), unit="m")
    # Cost per degree of turning, in metres of free distance.
    turn_cost_m_per_deg: float = spec(default=0.03, range=(0.0, 1.0), unit="m/deg")
    # Distances beyond this count no more towards the best bearing.
    enough_m: float = spec(default=5.0, range=(0.5, 30.0), unit="m")
    # Bearings with less free distance than this are blocked ("no safe path" when all are).
    stop_m: float = spec(default=1.0, range=(0.2, 5.0), unit="m")


@dataclass(frozen=True)
class DepthNoise:
    """How noisy a stereo depth map is: z = fb_px_m / disparity, disparity error ~ disparity_px.

    Passive stereo's depth error grows with range (sigma_z = disparity_px * z^2 / fb_px_m), and
    with it the error of a ground cell's height (sigma_h = sigma_z * camera height / z). The
    planner then only calls a height difference a step where it stands `STEP_SIGMAS` standard
    deviations of the difference of two cells above that noise (and never below `step_m`), so a
    short-baseline camera's far ground does not turn into false drop-offs; curbs of the curb
    class are unaffected.
    """

    fb_px_m: float  # focal length (px) x baseline (m) of the depth map
    disparity_px: float  # typical disparity error, px

    @classmethod
    def from_meta(cls, meta: dict[str, object]) -> DepthNoise | None:
        """The noise a camera backend put in `Frame.meta["depth_noise"]`, if any."""
        raw = meta.get("depth_noise")
        if not isinstance(raw, dict):
            return None
        return cls(float(raw["fb_px_m"]), float(raw["disparity_px"]))

    def step_threshold_m(
        self, distance_m: np.ndarray, height_m: float, step_m: float
    ) -> np.ndarray:
        """The smallest height difference (m) that is a step at each ground distance."""
        sigma_h = self.disparity_px * np.asarray(distance_m) * height_m / self.fb_px_m
        return np.maximum(step_m, STEP_SIGMAS * math.sqrt(2.0) * sigma_h)


#: A height step must stand this many standard deviations above the depth noise (DepthNoise).
STEP_SIGMAS = 3.0


#: What the planner finds on the way: a curb (the curb class), a drop-off or a step (height
#: edges from depth), an obstacle.
HazardKind = Literal["curb", "dropoff", "step", "obstacle"]


@dataclass
class Hazard:
    kind: HazardKind
    distance_m: float
    bearing_deg: float
    height_m: float = 0.0  # signed step height (negative = down), obstacles: their height


@dataclass
class Scene:
    """What the planner found in one frame."""

    ok: bool  # a ground plane was found
    plane: Plane | None
    bearings_deg: np.ndarray  # float64 B bin centres
    free_m: np.ndarray  # float64 B free walkable distance per bearing
    best_bearing_deg: float | None  # None when no safe path
    hazards: list[Hazard] = field(default_factory=list)
    confidence: float = 0.0
    no_safe_path: bool = False
    # With IMU gravity: the angle (deg) between it and the normal of the ground fitted from
    # depth alone (None without gravity or without a fit). See GravityCheck.
    gravity_off_deg: float | None = None
    # Share of the walkable way along the best bearing that is road (0-1; 0 without a road mask).
    road_share: float = 0.0
    # The grid cells (n_f x n_x) whose ground is mostly painted crossing (None without the mask),
    # for `depth_hazards` on the frames before the next full plan.
    painted: np.ndarray | None = None

    def nearest(self, kind: str) -> Hazard | None:
        return nearest_hazard(self.hazards, kind)


class GravityCheck:
    """Is the IMU's gravity true to the ground seen in depth? A wrong axis map or a loose
    mount would tilt every plane the planner fits (it takes the ground's orientation from
    gravity), and a gravity off by more than 30 degrees finds no ground at all.

    One frame says little: near a drop-off RANSAC's own normal can tilt between the two levels,
    which is why gravity is used at all. So the check is over the last `window` frames that
    measured an angle (`Scene.gravity_off_deg`): once at least `min_frames` of them have a
    median above `max_off_deg`, gravity is distrusted for the rest of the run (`trusted`
    False; `apply` then strips it from frames) and `update` returns a one-line reason, once.
    15 degrees is three times what a steep sidewalk (1:12, 4.8 degrees) or the walking sway
    left in a 0.3 s mean of the accelerometer give."""

    def __init__(self, max_off_deg: float = 15.0, window: int = 30, min_frames: int = 15) -> None:
        self.max_off_deg, self.min_frames = max_off_deg, min_frames
        self.offs: collections.deque[float] = collections.deque(maxlen=window)
        self.trusted = True

    def apply(self, frame: Any) -> Any:
        """`frame` as the planner should see it: without its IMU once gravity is distrusted."""
        if not self.trusted and frame.imu is not None:
            return dataclasses.replace(frame, imu=None)
        return frame

    def update(self, scene: Scene) -> str | None:
        if not self.trusted or scene.gravity_off_deg is None:
            return None
        self.offs.append(scene.gravity_off_deg)
        if len(self.offs) < self.min_frames:
            return None
        median = float(np.median(self.offs))
        if median <= self.max_off_deg:
            return None
        self.trusted = False
        return (
            f"IMU gravity is {median:.0f} deg off the ground seen in depth (median of "
            f"{len(self.offs)} frames); the ground plane is taken from depth alone"
        )


def nearest_hazard(hazards: list[Hazard], kind: str) -> Hazard | None:
    """The closest hazard of `kind`, if any."""
    found = [h for h in hazards if h.kind == kind]
    return min(found, key=lambda h: h.distance_m) if found else None


def ground_frame(plane: Plane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit axes (right, forward, up) of the ground in camera coordinates."""
    up = plane.normal / np.linalg.norm(plane.normal)
    fwd = np.array([0.0, 0.0, 1.0]) - up * up[2]  # the optical axis projected onto the ground
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)  # camera x points right, y down: right = fwd x up in this frame
    if right[0] < 0:
        right = -right
    return right, fwd, up


def plan(
    depth: np.ndarray,
    K: Intrinsics,
    traversable: np.ndarray,
    curb: np.ndarray | None = None,
    obstacle: np.ndarray | None = None,
    road: np.ndarray | None = None,
    gravity: np.ndarray | None = None,
    cfg: PlannerConfig | None = None,
    noise: DepthNoise | None = None,
    crossing: np.ndarray | None = None,
) -> Scene:
    """One frame. depth: float32 HxW metres (NaN invalid); masks: bool HxW (`crossing`: the
    painted crossing); noise: the depth map's noise when it is known (stereo backends), which
    raises the step threshold with range."""
    cfg = cfg or PlannerConfig()
    s = cfg.stride
    if s > 1:
        traversable = traversable[::s, ::s]
        curb = None if curb is None else curb[::s, ::s]
        obstacle = None if obstacle is None else obstacle[::s, ::s]
        road = None if road is None else road[::s, ::s]
        crossing = None if crossing is None else crossing[::s, ::s]
    bearings = np.arange(-cfg.field_deg + cfg.bin_deg / 2, cfg.field_deg, cfg.bin_deg)
    none = Scene(False, None, bearings, np.zeros(len(bearings)), None, [], 0.0, True)
    valid, pts = _points(depth, K, cfg)
    trav = traversable[valid]
    ground_pts = np.compress(trav, pts, axis=0)  # rows where true (faster than pts[trav])
    if len(ground_pts) < 60:
        return none
    # the plane the walker stands on: fit it on the nearest ground (a larger, lower street
    # beyond a drop-off must not win by pixel count)
    near = np.compress(ground_pts[:, 2] < 3.0, ground_pts, axis=0)
    if len(near) >= 60:
        ground_pts = near
    up = None if gravity is None else -np.asarray(gravity, float) / np.linalg.norm(gravity)
    sample = ground_pts[:: max(1, len(ground_pts) // 4000)]
    params = RansacParams(iterations=80, inlier_m=0.05, max_tilt_deg=30.0)
    plane = ransac_plane(sample, params, up)
    off = None
    if up is not None:  # how far gravity is from the ground seen in depth (refit only on a miss)
        seen = plane if plane is not None else ransac_plane(sample, params, None)
        if seen is not None:
            off = float(np.degrees(np.arccos(min(1.0, abs(float(seen.normal @ up))))))
    none.gravity_off_deg = off
    if plane is None:
        return none
    plane = _standing_level(plane, ground_pts, up)
    hgt, cell, inside, n_f, n_x = _cells(pts, plane, cfg)
    obst_mask = obstacle[valid] if obstacle is not None else None
    ground_px = inside & trav & (np.abs(hgt) < cfg.step_m * 0.75 + 0.05)
    seen_ground = inside & (np.abs(hgt) < 0.5)
    if obst_mask is not None:
        seen_ground &= ~obst_mask
    obst_px = inside & (hgt > cfg.obstacle_min_m) & (hgt < cfg.obstacle_max_m)
    if obst_mask is not None:
        obst_px |= inside & obst_mask & (hgt > cfg.obstacle_min_m * 0.5)
    size = n_f * n_x
    free = np.zeros((n_f, n_x), bool)
    curb_cells = np.zeros((n_f, n_x), bool)
    road_cells = np.zeros((n_f, n_x), bool)
    free.reshape(-1)[cell[ground_px]] = True  # reshape of a fresh array: a view
    occ = (np.bincount(cell[obst_px], minlength=size) >= cfg.min_points).reshape(n_f, n_x)
    if curb is not None:
        curb_cells.reshape(-1)[cell[inside & curb[valid]]] = True
    if road is not None:
        road_cells.reshape(-1)[cell[ground_px & road[valid]]] = True
    hcell = _cell_heights(hgt, cell, seen_ground, n_f, n_x)
    paint = None if crossing is None else crossing[valid]
    painted = None
    if paint is not None and paint.any():  # most frames see no crossing: no grid to count
        painted = _painted(cell, seen_ground, paint, size).reshape(n_f, n_x)
    free &= ~occ
    # polar free space along rays from the walker's feet (grid origin: x = 0, f = 0), all bearings
    # at once. The camera never sees its own feet: unseen cells before the first seen one are
    # free. Farther out pixel rows thin out, so a short unseen gap between seen free cells is
    # sampling, not an obstacle: a ray stops at an occupied or curb cell, at the grid's edge, or
    # at an unseen gap longer than max(0.3 m, 10 % of the distance).
    steps = np.arange(cfg.cell_m, cfg.max_range_m, cfg.cell_m / 2)
    ang = np.radians(bearings)[:, None]
    cx = np.floor((steps[None] * np.sin(ang) + cfg.max_range_m) / cfg.cell_m).astype(np.int64)
    cz = np.floor(steps[None] * np.cos(ang) / cfg.cell_m).astype(np.int64)
    inb = (cx >= 0) & (cx < n_x) & (cz >= 0) & (cz < n_f)
    cxc, czc = np.clip(cx, 0, n_x - 1), np.clip(cz, 0, n_f - 1)
    fr = free[czc, cxc] & inb
    oc = occ[czc, cxc] & inb
    rd = road_cells[czc, cxc] & inb
    n_s = len(steps)
    k = np.broadcast_to(np.arange(n_s), fr.shape)
    seen = fr | oc
    first = np.where(seen.any(axis=1), seen.argmax(axis=1), n_s)[:, None]
    after = k >= first
    hard = (oc | (curb_cells[czc, cxc] & inb) | ~inb) & after
    last_free = np.maximum.accumulate(np.where(fr | ~after, k, -1), axis=1)
    long_gap = (
        after & ~fr & ((k - last_free) * (cfg.cell_m / 2) > np.maximum(0.3, 0.1 * steps[None]))
    )
    rows = np.arange(len(bearings))
    stop_hard = np.where(hard.any(axis=1), hard.argmax(axis=1), n_s)
    gap_at = np.where(long_gap.any(axis=1), long_gap.argmax(axis=1), n_s)
    stop_gap = np.where(gap_at < n_s, last_free[rows, np.minimum(gap_at, n_s - 1)] + 1, n_s)
    stop = np.minimum(stop_hard, stop_gap)
    free_m = np.where(stop > 0, steps[np.maximum(stop - 1, 0)], 0.0)
    road_share = np.where(
        stop > 0, (rd & (k < stop[:, None])).sum(axis=1) / np.maximum(stop, 1), 0.0
    )
    score = (
        np.minimum(free_m, cfg.enough_m)
        - cfg.turn_cost_m_per_deg * np.abs(bearings)
        - 1.0 * road_share
    )
    score[free_m < cfg.stop_m] = -np.inf
    no_path = not np.isfinite(score).any()
    j = int(np.argmax(score))
    best = None if no_path else float(bearings[j])
    steps_thr = _step_rows(cfg, n_f, plane, noise)
    hazards = _hazards(cfg, occ, curb_cells, hcell, n_x, steps_thr, painted)
    lower = valid[valid.shape[0] // 2 :]
    confidence = float(min(1.0, plane.inliers / max(len(sample), 1)) * lower.mean())
    share = 0.0 if best is None else float(road_share[j])
    return Scene(
        True, plane, bearings, free_m, best, hazards, confidence, no_path, off, share, painted
    )


def _painted(cell: np.ndarray, seen: np.ndarray, crossing: np.ndarray, size: int) -> np.ndarray:
    """Flat bool grid: cells where more than half of the `seen` ground points are crossing."""
    everything = np.bincount(cell[seen], minlength=size)
    paint = np.bincount(cell[seen & crossing], minlength=size)
    return 2 * paint > everything


def _points(depth: np.ndarray, K: Intrinsics, cfg: PlannerConfig) -> tuple[np.ndarray, np.ndarray]:
    """The pixels with usable depth (bool mask of the strided image) and their camera-frame
    points, float32 Nx3 in row-major order. Every `stride`-th pixel (s*u, s*v) exactly, with
    the intrinsics divided by the stride; a third to a half of the pixels have no depth (sky,
    glare, beyond range), so all later steps work on these 1-D arrays only."""
    s = cfg.stride
    if s > 1:
        depth = np.ascontiguousarray(depth[::s, ::s])
        K = Intrinsics(depth.shape[1], depth.shape[0], K.fx / s, K.fy / s, K.cx / s, K.cy / s)
    valid = (depth > 0.1) & (depth < cfg.max_range_m)  # False for NaN (no depth) too
    z = depth[valid].astype(np.float32, copy=False)
    rx, ry = K.rays()
    return valid, np.stack([rx[valid] * z, ry[valid] * z, z], axis=1)


def _cells(
    pts: np.ndarray, plane: Plane, cfg: PlannerConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Each point's height above the plane, its flat index in the top-down grid (columns x in
    [-R, R], rows forward in [0, R]) and whether it falls inside; the grid's rows and columns."""
    axes = np.stack(ground_frame(plane), axis=1).astype(np.float32)
    ground = pts @ axes  # right, forward, up
    hgt = ground[:, 2] - np.float32(plane.d)
    n_f = int(cfg.max_range_m / cfg.cell_m)
    n_x = 2 * n_f
    ix = np.floor((ground[:, 0] + cfg.max_range_m) / cfg.cell_m).astype(np.int64)
    iz = np.floor(ground[:, 1] / cfg.cell_m).astype(np.int64)
    inside = (ix >= 0) & (ix < n_x) & (iz >= 0) & (iz < n_f)
    return hgt, iz * n_x + ix, inside, n_f, n_x


def _cell_heights(
    hgt: np.ndarray, cell: np.ndarray, seen: np.ndarray, n_f: int, n_x: int
) -> np.ndarray:
    """Mean height of the `seen` points per grid cell (NaN where none), for step detection."""
    flat = cell[seen]
    hsum = np.bincount(flat, weights=hgt[seen], minlength=n_f * n_x).reshape(n_f, n_x)
    hcnt = np.bincount(flat, minlength=n_f * n_x).reshape(n_f, n_x)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(hcnt > 0, hsum / hcnt, np.nan)


def depth_hazards(
    depth: np.ndarray,
    K: Intrinsics,
    plane: Plane,
    gravity: np.ndarray | None = None,
    cfg: PlannerConfig | None = None,
    noise: DepthNoise | None = None,
    painted: np.ndarray | None = None,
) -> list[Hazard]:
    """Obstacles, drop-offs and steps in the walking corridor from depth alone.

    For each new frame before (or without) the model's result, as the live loop does for
    every frame from a live camera: the ground is the plane of a recent full plan
    (re-oriented by this frame's gravity when the IMU gives it, so a nod of the head does not
    tilt it), and the cells, thresholds and step rules are the planner's own (`plan` step 4),
    without the segmentation (no curb class, no obstacle class: only geometry), except that
    the recent plan's painted-crossing cells (`Scene.painted`) still hold no step: at walking
    pace the grid moves by about a cell between frames.
    """
    cfg = cfg or PlannerConfig()
    if gravity is not None:
        plane = Plane(-np.asarray(gravity, float) / np.linalg.norm(gravity), plane.d, plane.inliers)
    _valid, pts = _points(depth, K, cfg)
    hgt, cell, inside, n_f, n_x = _cells(pts, plane, cfg)
    obst = inside & (hgt > cfg.obstacle_min_m) & (hgt < cfg.obstacle_max_m)
    occ = (np.bincount(cell[obst], minlength=n_f * n_x) >= cfg.min_points).reshape(n_f, n_x)
    hcell = _cell_heights(hgt, cell, inside & (np.abs(hgt) < 0.5), n_f, n_x)
    hcell[occ] = np.nan  # an obstacle's foot is no step
    steps = _step_rows(cfg, n_f, plane, noise)
    return _hazards(cfg, occ, np.zeros((n_f, n_x), bool), hcell, n_x, steps, painted)


def _step_rows(cfg: PlannerConfig, n_f: int, plane: Plane, noise: DepthNoise | None) -> np.ndarray:
    """The step threshold per forward grid row (m): `step_m`, raised by the depth noise."""
    if noise is None:
        return np.full(n_f, cfg.step_m)
    forward = (np.arange(n_f) + 0.5) * cfg.cell_m
    height = abs(float(plane.d)) / float(np.linalg.norm(plane.normal))  # camera above ground
    return noise.step_threshold_m(np.hypot(forward, height), height, cfg.step_m)


def ground_depth(
    K: Intrinsics, gravity: np.ndarray, height_m: float, max_m: float = 12.0
) -> np.ndarray:
    """The depth each pixel would have if it saw flat ground `height_m` below the camera.

    For an RGB-only camera: with the mounting height and the gravity direction (unit, camera
    frame, pointing down) every ray below the horizon meets the ground at z = height / (ray . g)
    for the ray (x, y, 1). float32 HxW metres; NaN at and above the horizon and beyond `max_m`.
    """
    g = np.asarray(gravity, float) / float(np.linalg.norm(gravity))
    rx, ry = K.rays()
    along = rx * np.float32(g[0]) + ry * np.float32(g[1]) + np.float32(g[2])
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(along > 1e-3, np.float32(height_m) / along, np.nan).astype(np.float32)
    depth[~(depth <= max_m)] = np.nan
    return depth


def warm_up(K: Intrinsics | None = None, cfg: PlannerConfig | None = None) -> Scene:
    """Plan one made-up frame (flat ground 1.4 m below a camera pitched 20 deg down; a 160x120
    camera with a 70x55 deg field unless `K`) and check its depth alone, before a walk starts.
    The first call of `plan` in a process costs 20-60 ms more than the others (numpy loads
    `numpy.ma`, `linalg` and `random` on first use, holding the GIL), and in the live loop that
    landed on the walk's first frame and its first cue."""
    K = K or Intrinsics.from_fov(160, 120, 70.0, 55.0)
    pitch = math.radians(20.0)
    g = np.array([0.0, math.cos(pitch), math.sin(pitch)])  # down, in the camera frame
    ry = K.rays()[1]
    along = ry * g[1] + g[2]
    with np.errstate(divide="ignore"):
        depth = np.where(along > 0.05, 1.4 / along, np.nan).astype(np.float32)
    trav = np.isfinite(depth)
    none = np.zeros_like(trav)
    scene = plan(depth, K, trav, none, none, none, g, cfg)
    if scene.plane is not None:
        depth_hazards(depth, K, scene.plane, g, cfg)
    return scene


def _standing_level(plane: Plane, ground: np.ndarray, up: np.ndarray | None) -> Plane:
    """The level the walker stands on: the nearest visible ground, not the biggest.

    RANSAC keeps the plane with the most inliers; when a drop-off or a step is 2-3 m ahead,
    the level beyond it can fill most of the visible ground and win, or a compromise tilted
    between both levels can, and the edge vanishes. The orientation comes from gravity when
    the camera has an IMU (else RANSAC's normal), and the height from the median of the
    nearest 0.6 m of visible ground (Nx3 camera-frame points).
    """
    n = plane.normal if up is None else up / np.linalg.norm(up)
    along = ground[:, 2]
    k = int(0.02 * (len(along) - 1))
    z0 = float(np.partition(along, k)[k])  # the 2nd percentile of distance
    band = np.compress(along <= z0 + 0.6, ground, axis=0)
    if len(band) < 30:
        return plane
    d = float(np.median(band @ n))
    return Plane(n, d, plane.inliers)


def _cell_polar(cfg: PlannerConfig, rows: Any, cols: Any) -> tuple[Any, Any]:
    """Distance (m) and bearing (deg) of grid cells (arrays or single indices) from the feet."""
    xm = (cols + 0.5) * cfg.cell_m - cfg.max_range_m
    fm = (rows + 0.5) * cfg.cell_m
    return np.hypot(xm, fm), np.degrees(np.arctan2(xm, fm))


def _hazards(
    cfg: PlannerConfig,
    occ: np.ndarray,
    curb_cells: np.ndarray,
    hcell: np.ndarray,
    n_x: int,
    step_rows: np.ndarray,
    painted: np.ndarray | None = None,
) -> list[Hazard]:
    out: list[Hazard] = []
    corridor = math.ceil(cfg.corridor_half_m / cfg.cell_m)
    mid = n_x // 2
    band = slice(max(0, mid - corridor), min(n_x, mid + corridor))
    r, c = np.nonzero(occ[:, band])
    if len(r):
        d, b = _cell_polar(cfg, r, c + band.start)
        k = int(np.argmin(d))
        out.append(Hazard("obstacle", float(d[k]), float(b[k])))
    r, c = np.nonzero(curb_cells[:, band])
    if len(r):
        d, b = _cell_polar(cfg, r, c + band.start)
        k = int(np.argmin(d))
        out.append(Hazard("curb", float(d[k]), float(b[k])))
    # height steps along the walking direction inside the corridor (rows = forward): compare each
    # seen cell with the seen cells 0.2-0.5 m further on, so a curb's vertical face (cells of
    # intermediate height) does not split the step into two small ones; the full rise is the
    # largest difference, and the edge is the last seen cell before the height starts to change
    h = hcell[:, band]
    near_cells, far_cells = round(0.2 / cfg.cell_m), max(round(0.5 / cfg.cell_m), 1)
    # first row per column whose seen cells 0.2-0.5 m further on differ by a step (vectorised)
    padded = np.vstack([h, np.full((far_cells + 1, h.shape[1]), np.nan)])
    rise = np.zeros_like(h)  # the largest |difference| to rows i + near .. i + far (NaN: none)
    for j in range(near_cells, far_cells + 1):
        r = np.abs(padded[j : j + h.shape[0]] - h)
        r[np.isnan(r)] = 0.0
        np.maximum(rise, r, out=rise)
    thr = step_rows[:, None]  # per forward row: step_m, or more where the depth is noisy
    big = rise >= thr
    trigger = np.isfinite(h) & big
    for col in np.nonzero(trigger.any(axis=0))[0]:
        colh = h[:, col]
        i = int(np.argmax(trigger[:, col]))
        idx = np.nonzero(np.isfinite(colh))[0]
        rest = idx[idx > i]
        changed = rest[np.abs(colh[rest] - colh[i]) >= thr[i, 0] / 2]
        edge = int(idx[np.searchsorted(idx, changed[0]) - 1]) if len(changed) else i
        # the full rise is measured beyond the edge (past any curb-face cells)
        beyond = idx[(idx > edge) & (idx <= edge + far_cells + 3)]
        if len(beyond) == 0:
            continue
        diffs = colh[beyond] - colh[i]
        far = int(np.argmax(np.abs(diffs)))
        step = float(diffs[far])
        if abs(step) < thr[i, 0]:
            continue
        if (
            painted is not None
            and painted[edge, col + band.start]
            and painted[beyond[far], col + band.start]
        ):
            continue  # paint on the road: a depth error (module docstring, step 4)
        d, b = _cell_polar(cfg, edge, int(col) + band.start)
        out.append(Hazard("dropoff" if step < 0 else "step", float(d), float(b), step))
    # obstacles and curbs: the nearest cell; steps: robust over the corridor columns that saw
    # one (median distance and height), so a column that only caught a curb face does not speak
    # for the whole step
    nearest: dict[HazardKind, Hazard] = {}
    steps: dict[HazardKind, list[Hazard]] = {}
    for hz in out:
        if hz.kind in ("dropoff", "step"):
            steps.setdefault(hz.kind, []).append(hz)
        elif hz.kind not in nearest or hz.distance_m < nearest[hz.kind].distance_m:
            nearest[hz.kind] = hz
    for kind, found in steps.items():
        nearest[kind] = Hazard(
            kind,
            statistics.median(h.distance_m for h in found),
            statistics.median(h.bearing_deg for h in found),
            statistics.median(h.height_m for h in found),
        )
    return list(nearest.values())


@dataclass
class Tracker:
    """Bearing smoothing with hysteresis: a new direction must win for `hold` frames."""

    alpha: float = 0.4  # EMA weight of a new bearing
    margin_deg: float = 10.0  # a jump larger than this waits for confirmation
    hold: int = 3
    bearing_deg: float | None = None
    _pending: int = 0

    def update(self, scene: Scene) -> float | None:
        new = scene.best_bearing_deg
        if new is None:
            self._pending = 0
            self.bearing_deg = None
            return None
        if self.bearing_deg is None:
            self.bearing_deg = new
            return new
        if abs(new - self.bearing_deg) > self.margin_deg:
            self._pending += 1
            if self._pending < self.hold:
                return self.bearing_deg
        self._pending = 0
        self.bearing_deg = (1 - self.alpha) * self.bearing_deg + self.alpha * new
        return self.bearing_deg
