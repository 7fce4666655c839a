import numpy as np
import pytest

from devices.camera import create_camera
from devices.labels import load_label_set
from devices.profiles import load_profile
from devices.synthetic.camera import SyntheticCamera
from devices.synthetic.world import build_world
from tests.conftest import PRODUCT_CLASSES

L = load_label_set("assist")


def frames_of(cam: SyntheticCamera, n: int) -> list:  # type: ignore[type-arg]
    with cam:
        return [cam.read() for _ in range(n)]


def test_same_seed_same_walk_other_seed_other_walk() -> None:
    a = frames_of(SyntheticCamera("d435", seed=5, width=96, height=72), 3)
    b = frames_of(SyntheticCamera("d435", seed=5, width=96, height=72), 3)
    c = frames_of(SyntheticCamera("d435", seed=6, width=96, height=72), 3)
    for fa, fb in zip(a, b, strict=True):
        assert np.array_equal(fa.color, fb.color)
        assert np.array_equal(fa.depth, fb.depth, equal_nan=True)
        assert np.array_equal(fa.labels, fb.labels)
    assert not np.array_equal(a[2].color, c[2].color)


@pytest.mark.parametrize("profile", ["glasses", "prgbd", "d435", "zedmini", "oakd"])
def test_every_profile_renders_a_street(profile: str) -> None:
    cam = create_camera("synthetic", profile=profile, seed=1, width=128, height=96, frames=2)
    f = frames_of(cam, 1)[0]  # type: ignore[arg-type]
    p = load_profile(profile)
    assert f.intrinsics == p.intrinsics(128, 96)
    present = set(np.unique(f.labels).tolist())
    assert {L.id_of("sidewalk"), L.id_of("road")} <= present
    valid = f.depth[np.isfinite(f.depth)]
    assert valid.size > 0.2 * f.depth.size
    assert valid.min() >= p.depth.min_m and valid.max() <= p.depth.max_m
    assert f.imu is not None and abs(np.linalg.norm(f.imu.gravity) - 1) < 1e-9
    assert f.color.std() > 10  # textured, not a flat fill


def test_depth_error_grows_with_the_square_of_distance() -> None:
    noisy = SyntheticCamera("d435", seed=2, width=320, height=240, steady=True)
    ideal = SyntheticCamera("d435", seed=2, width=320, height=240, steady=True, ideal=True)
    fn, fi = frames_of(noisy, 1)[0], frames_of(ideal, 1)[0]
    both = np.isfinite(fn.depth) & np.isfinite(fi.depth)
    z, err = fi.depth[both], (fn.depth - fi.depth)[both]
    near, far = (z > 2.0) & (z < 3.0), (z > 6.0) & (z < 8.0)
    assert near.sum() > 1000 and far.sum() > 1000
    ratio = np.std(err[far]) / np.std(err[near])
    expected = (np.mean(z[far] ** 2)) / np.mean(z[near] ** 2)  # sigma_z = z^2 sigma_d / (f B)
    assert 0.5 * expected < ratio < 1.6 * expected
    p = load_profile("d435")
    f_px = p.intrinsics().fx
    predicted = np.mean(z[near] ** 2) * p.depth.disparity_noise_px / (f_px * p.depth.baseline_m)
    assert 0.75 * predicted < np.std(err[near]) < 1.35 * predicted


def test_glasses_have_a_bluish_cast() -> None:
    g = frames_of(SyntheticCamera("glasses", seed=4, width=128, height=96), 1)[0]
    d = frames_of(SyntheticCamera("d435", seed=4, width=128, height=96), 1)[0]
    blue_red = lambda f: f.color[..., 2].mean() / f.color[..., 0].mean()  # noqa: E731
    assert blue_red(g) > blue_red(d) * 1.05


def test_world_has_the_street_elements_and_route_hazards() -> None:
    world = build_world(8, 400.0)
    labels = {p.label for p in world.polys}
    assert {
        L.id_of(n)
        for n in PRODUCT_CLASSES
        if n != "sky"  # sky is where no polygon is
    } <= labels
    assert 0.10 <= world.params.curb_h <= 0.20
    assert len(world.intersections) >= 4
    cam = SyntheticCamera("zedmini", seed=8, frames=3000)
    with cam:
        truth = cam.ground_truth()
    hazards = truth["hazards"]
    assert hazards, "a long walk crosses curbs or steps"
    assert all(abs(h["step_m"]) >= 0.08 for h in hazards)  # type: ignore[index]


def test_frames_end_and_poses_move() -> None:
    with SyntheticCamera("oakd", seed=3, width=64, height=48, frames=4) as cam:
        frames = list(cam)
    assert [f.index for f in frames] == [0, 1, 2, 3]
    poses = [f.pose for f in frames]
    assert np.linalg.norm(poses[3][:3, 3] - poses[0][:3, 3]) > 0.1
    assert frames[1].t_ns - frames[0].t_ns == pytest.approx(1e9 / 15, abs=1)
