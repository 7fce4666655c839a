"""The planner on constructed scenes: open ground, a wall ahead, a gap to the left, a curb ahead."""

import math

import cv2
import numpy as np
import pytest

from devices.frame import Intrinsics
from feedback.planner import (
    DepthNoise,
    PlannerConfig,
    Scene,
    Tracker,
    depth_hazards,
    ground_depth,
    plan,
    warm_up,
)

K = Intrinsics.from_fov(160, 120, 70.0, 55.0)
HEIGHT, PITCH = 1.5, math.radians(20)


def scene(
    wall_y: float | None = None,
    wall_x: tuple[float, float] = (-9, 9),
    drop_y: float | None = None,
    drop_m: float = 0.15,
):  # type: ignore[no-untyped-def]
    """Exact depth and masks for a camera at 1.5 m pitched 20 deg down, looking along +y."""
    rx, ry = K.rays()
    c, s = math.cos(PITCH), math.sin(PITCH)
    # world (x right, y forward, z up) directions of camera rays (x, y, 1)
    dx, dy, dz = rx, c * 1.0 - s * ry, -s * 1.0 - c * ry
    t = np.full(rx.shape, np.inf)
    trav = np.zeros(rx.shape, bool)
    curb = np.zeros(rx.shape, bool)
    obst = np.zeros(rx.shape, bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(dz < 0, HEIGHT / -dz, np.inf)  # ground z = 0
        if drop_y is not None:
            beyond = dy * tg > drop_y
            tg_low = np.where(dz < 0, (HEIGHT + drop_m) / -dz, np.inf)
            tf = drop_y / dy  # the curb face at y = drop_y
            zf = HEIGHT + dz * tf
            face = (
                beyond & (zf >= min(0.0, -drop_m)) & (zf <= max(0.0, -drop_m))
            )  # only a step up shows its face
            tg = np.where(beyond, tg_low, tg)
            tg = np.where(face, tf, tg)
            curb |= face
        t, trav = tg, np.isfinite(tg) & ~curb
        if wall_y is not None:
            tw = wall_y / dy
            xw, zw = dx * tw, HEIGHT + dz * tw
            hit = (
                (dy > 0) & (xw >= wall_x[0]) & (xw <= wall_x[1]) & (zw >= -1) & (zw <= 3) & (tw < t)
            )
            t = np.where(hit, tw, t)
            trav &= ~hit
            curb &= ~hit
            obst |= hit
    depth = np.where(np.isfinite(t) & (t < 30), t, np.nan).astype(np.float32)
    gravity = np.array([0.0, c, s])  # world down (0, 0, -1) in camera coordinates
    return depth, trav, curb, obst, gravity


def run(**kw) -> Scene:  # type: ignore[no-untyped-def]
    depth, trav, curb, obst, g = scene(**kw)
    return plan(depth, K, trav, curb, obst, gravity=g)


def test_open_ground_goes_straight_with_no_hazards() -> None:
    s = run()
    assert s.ok and not s.no_safe_path
    assert abs(s.best_bearing_deg) <= 5  # type: ignore[arg-type]
    assert s.free_m[len(s.free_m) // 2] > 5.0
    assert abs(-s.plane.d - HEIGHT) < 0.02  # type: ignore[union-attr]
    assert s.hazards == []


def test_wall_ahead_is_an_obstacle_at_its_distance() -> None:
    s = run(wall_y=3.0)
    ob = s.nearest("obstacle")
    assert ob is not None and abs(ob.distance_m - 3.0) < 0.2 and abs(ob.bearing_deg) < 10
    assert abs(s.free_m[len(s.free_m) // 2] - 3.0) < 0.3


def test_gap_to_the_left_is_where_it_goes() -> None:
    s = run(wall_y=1.8, wall_x=(-0.6, 9))
    assert s.best_bearing_deg is not None and s.best_bearing_deg < -10


def test_close_wall_everywhere_means_no_safe_path() -> None:
    s = run(wall_y=0.8)
    assert s.no_safe_path and s.best_bearing_deg is None


def test_drop_off_ahead_from_depth_alone() -> None:
    depth, trav, _curb, _obst, g = scene(drop_y=2.5)  # its face points away: only depth shows it
    s = plan(depth, K, trav, None, None, gravity=g)
    d = s.nearest("dropoff")
    assert (
        d is not None
        and abs(d.distance_m - 2.5) < 0.2
        and d.height_m == pytest.approx(-0.15, abs=0.02)
    )
    assert abs(-s.plane.d - HEIGHT) < 0.02  # type: ignore[union-attr]  # the walker's ground, not the street below
    assert s.free_m[len(s.free_m) // 2] < 2.7  # the walkable distance ends at the edge


def test_a_drop_inside_a_painted_crossing_is_no_drop_but_one_onto_it_is() -> None:
    """Stereo on a zebra crossing's bars can show a drop that is not there: a height step whose
    edge and far side are both crossing is dropped; the curb down onto a crossing is kept."""
    depth, trav, _curb, _obst, g = scene(drop_y=2.5)
    assert plan(depth, K, trav, None, None, gravity=g, crossing=None).nearest("dropoff")
    inside = plan(depth, K, trav, None, None, gravity=g, crossing=trav)
    assert inside.nearest("dropoff") is None and inside.painted is not None
    assert inside.painted.any()
    # the crossing starts beyond the edge: the walker steps down onto it
    _rx, ry = K.rays()
    c, sn = math.cos(PITCH), math.sin(PITCH)
    forward = np.nan_to_num(depth) * (c - sn * ry)  # distance along the ground, +y
    onto = plan(depth, K, trav, None, None, gravity=g, crossing=trav & (forward > 2.6))
    d = onto.nearest("dropoff")
    assert d is not None and abs(d.distance_m - 2.5) < 0.2


def test_depth_alone_keeps_the_last_plans_painted_cells() -> None:
    depth, trav, curb, obst, g = scene(drop_y=2.5)
    s = plan(depth, K, trav, curb, obst, gravity=g, crossing=trav)
    assert s.plane is not None and s.painted is not None
    drops = [h.kind for h in depth_hazards(depth, K, s.plane, g)]
    assert "dropoff" in drops
    assert "dropoff" not in [h.kind for h in depth_hazards(depth, K, s.plane, g, painted=s.painted)]


def test_curb_ahead_from_the_curb_class_and_from_depth() -> None:
    depth, trav, curb, obst, g = scene(drop_y=2.5, drop_m=-0.15)  # a curb up onto a sidewalk
    assert curb.any()
    s = plan(depth, K, trav, curb, obst, gravity=g)
    c = s.nearest("curb")
    assert c is not None and abs(c.distance_m - 2.5) < 0.2
    up = s.nearest("step")
    assert up is not None and up.height_m == pytest.approx(0.15, abs=0.03)
    assert s.free_m[len(s.free_m) // 2] < 2.7


def test_tracker_smooths_and_waits_before_jumping() -> None:
    tr = Tracker(alpha=0.5, margin_deg=10, hold=3)
    b = np.arange(-42.5, 45, 5.0)
    mk = lambda deg: Scene(True, None, b, np.ones(len(b)), deg)  # noqa: E731
    assert tr.update(mk(0.0)) == 0.0
    assert tr.update(mk(4.0)) == pytest.approx(2.0)
    assert tr.update(mk(30.0)) == pytest.approx(2.0)  # a jump waits
    assert tr.update(mk(30.0)) == pytest.approx(2.0)
    assert tr.update(mk(30.0)) == pytest.approx(16.0)  # confirmed on the third frame
    assert tr.update(mk(None)) is None


def test_config_validation_names_the_field() -> None:
    from devices.schema import ConfigError, from_dict

    with pytest.raises(
        ConfigError, match=r"'field_deg' = 200.0 deg is out of range; allowed 5.0 to 90.0 deg"
    ):
        from_dict(PlannerConfig, {"field_deg": 200}, "profile.yaml")
    assert PlannerConfig().stop_m == 1.0


def test_a_close_drop_off_is_seen_though_the_street_below_fills_the_view() -> None:
    # 2 m ahead most of the visible ground is the lower street: the walker's level must still
    # be the one under the feet, and the edge reported where it is
    depth, trav, _curb, _obst, g = scene(drop_y=2.0, drop_m=0.15)
    s = plan(depth, K, trav, None, None, gravity=g)
    assert abs(-s.plane.d - HEIGHT) < 0.02  # type: ignore[union-attr]
    d = s.nearest("dropoff")
    assert d is not None and abs(d.distance_m - 2.0) < 0.25


def test_far_depth_noise_does_not_push_a_near_edge_out() -> None:
    # stereo-like noise growing with z^2 beyond 3.5 m makes spurious steps far away in some
    # columns; the edge 2.5 m ahead is still reported at 2.5 m, not at the noise
    depth, trav, _curb, _obst, g = scene(drop_y=2.5)
    rng = np.random.default_rng(0)
    far = np.nan_to_num(depth) > 3.5
    depth = depth + np.where(far, rng.normal(0, 0.03, depth.shape) * depth**2, 0).astype(np.float32)
    s = plan(depth, K, trav, None, None, gravity=g)
    d = s.nearest("dropoff")
    assert d is not None and abs(d.distance_m - 2.5) < 0.25


def test_depth_alone_against_an_earlier_plane_finds_the_wall_and_the_drop() -> None:
    """Frames the model skips: depth and the last full frame's plane give the same hazards."""
    depth, trav, curb, obst, g = scene()
    plane = plan(depth, K, trav, curb, obst, gravity=g).plane  # the last full frame: open ground
    assert plane is not None
    assert depth_hazards(depth, K, plane, g) == []
    wall, *_ = scene(wall_y=2.0)
    ob = [h for h in depth_hazards(wall, K, plane, g) if h.kind == "obstacle"]
    assert len(ob) == 1 and abs(ob[0].distance_m - 2.0) < 0.2 and abs(ob[0].bearing_deg) < 10
    drop, *_ = scene(drop_y=2.5)
    d = [h for h in depth_hazards(drop, K, plane, g) if h.kind == "dropoff"]
    assert len(d) == 1 and abs(d[0].distance_m - 2.5) < 0.2
    assert d[0].height_m == pytest.approx(-0.15, abs=0.02)
    # without gravity the earlier plane's own orientation is used
    assert [h.kind for h in depth_hazards(wall, K, plane)] == ["obstacle"]


def test_warm_up_plans_its_made_up_frame_as_open_ground() -> None:
    # the warm-up frame must be a real plan (plane found, depth-only check run), or it warms
    # nothing up: flat ground 1.4 m below, straight ahead, no hazards
    for k in (None, Intrinsics(320, 240, 167.7, 223.3, 159.5, 119.5)):  # the sample walk's camera
        s = warm_up(k)
        assert s.ok and s.plane is not None and not s.no_safe_path
        assert abs(-s.plane.d - 1.4) < 0.02
        assert s.best_bearing_deg == pytest.approx(0.0, abs=5.0)
        assert s.hazards == []


def test_depth_noise_raises_the_step_threshold_with_range() -> None:
    noise = DepthNoise(fb_px_m=14.8, disparity_px=0.17)  # a ZED Mini matched 448 px wide
    thr = noise.step_threshold_m(np.array([1.0, 2.0, 3.0, 4.0]), 1.5, 0.08)
    assert thr[0] == 0.08  # near ground: the plain threshold
    assert np.all(np.diff(thr[1:]) > 0) and thr[3] > 0.15  # far ground needs a bigger step
    assert DepthNoise.from_meta({}) is None
    assert DepthNoise.from_meta({"depth_noise": {"fb_px_m": 14.8, "disparity_px": 0.17}}) == noise


def test_noisy_far_ground_is_no_drop_off_but_a_near_one_still_is() -> None:
    rng = np.random.default_rng(1)
    noise = DepthNoise(fb_px_m=14.8, disparity_px=0.17)

    def terraces(depth: np.ndarray) -> np.ndarray:
        """Disparity errors that stay put over patches, as a semi-global matcher's do."""
        err = cv2.resize(rng.normal(0, 0.17, (12, 16)), (160, 120), interpolation=cv2.INTER_NEAREST)
        with np.errstate(divide="ignore"):
            return (14.8 / (14.8 / depth + err)).astype(np.float32)

    depth, trav, _curb, _obst, g = scene()
    false_with = false_without = 0
    for _ in range(20):
        noisy = terraces(depth)
        for model in (noise, None):
            s = plan(noisy, K, trav, None, None, gravity=g, noise=model)
            false = s.nearest("dropoff") is not None or s.nearest("step") is not None
            false_with += bool(false and model)
            false_without += bool(false and not model)
    assert false_without >= 15 and false_with <= false_without // 3, (false_with, false_without)
    # a real drop-off near the walker is still found through the same noise
    depth, trav, _curb, _obst, g = scene(drop_y=1.6, drop_m=0.2)
    found = [plan(terraces(depth), K, trav, None, None, gravity=g, noise=noise) for _ in range(5)]
    assert all(s.nearest("dropoff") is not None for s in found)


def test_ground_depth_is_the_flat_ground_seen_by_the_camera() -> None:
    depth, trav, _curb, _obst, g = scene()  # exact flat ground, 1.5 m below, 20 deg down
    ground = ground_depth(K, g, HEIGHT)
    both = np.isfinite(depth) & np.isfinite(ground)
    assert both.sum() > 0.4 * depth.size
    np.testing.assert_allclose(ground[both], depth[both], rtol=1e-4)
    assert np.isnan(ground[0]).all()  # the top rows look above the horizon
    # RGB-only guidance: the walkable mask on that ground plans like true depth
    s = plan(np.where(trav, ground, np.nan).astype(np.float32), K, trav, None, None, gravity=g)
    assert s.ok and s.best_bearing_deg is not None and abs(s.best_bearing_deg) < 5


def _tilted(g: np.ndarray, deg: float) -> np.ndarray:
    """`g` rotated by `deg` about the camera's optical axis (a roll the IMU got wrong)."""
    a = math.radians(deg)
    r = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    return r @ g


@pytest.mark.parametrize("deg", [0.0, 20.0, 90.0])
def test_the_plan_measures_how_far_gravity_is_from_the_ground(deg: float) -> None:
    depth, trav, curb, obst, g = scene()
    wrong = _tilted(g, deg)
    off = math.degrees(math.acos(min(1.0, abs(float(g @ wrong)))))  # 0, 18.8, 83.2 deg
    s = plan(depth, K, trav, curb, obst, gravity=wrong)
    assert s.gravity_off_deg is not None and abs(s.gravity_off_deg - off) < 2.0
    assert s.ok == (off < 30.0)  # beyond RANSAC's 30 deg no ground fits that gravity
    assert plan(depth, K, trav, curb, obst).gravity_off_deg is None  # no IMU, nothing to check


def test_a_wrong_imu_is_distrusted_after_a_run_of_frames_and_the_ground_comes_back() -> None:
    from devices.frame import Frame, Imu
    from feedback.planner import GravityCheck

    depth, trav, curb, obst, g = scene()
    frame = Frame(
        color=np.zeros((*depth.shape, 3), np.uint8),
        depth=depth,
        t_ns=0,
        index=0,
        intrinsics=K,
        imu=Imu(gravity=_tilted(g, 90.0)),  # an axis map that swaps x and y
    )
    check = GravityCheck()
    reasons = []
    for _ in range(20):
        f = check.apply(frame)
        s = plan(f.depth, K, trav, curb, obst, gravity=f.imu.gravity if f.imu else None)
        reasons.append(check.update(s))
    said = [r for r in reasons if r is not None]
    assert len(said) == 1 and "83 deg off the ground seen in depth" in said[0]
    assert reasons.index(said[0]) == 14  # the 15th frame, not the first
    assert not check.trusted and check.apply(frame).imu is None and s.ok  # depth alone: ground
    steady = GravityCheck()
    for _ in range(40):  # a true IMU, a drop-off frame now and then: never distrusted
        assert steady.update(run(drop_y=2.5)) is None and steady.update(run()) is None
    assert steady.trusted
