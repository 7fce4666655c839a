"""Side-by-side stereo without an SDK: calibration files, rectification, matching, the backend.

The depth checks run the backend on a synthetic stereo walk and compare with the world's true
depth; the rotated pair proves the calibration's rotation is applied (without it the same
video gives far worse depth).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.bench.stereo import Matching, accuracy
from app.live.cpus import cannot_pin
from devices.camera import SDKS, CameraError, create_camera, pick_backend
from devices.stereo import (
    ZED_RESOLUTIONS,
    CalibrationError,
    StereoCalibration,
    calibrate_pairs,
    find_zed_calibration,
    load_calibration,
    read_opencv_yaml,
    read_zed_conf,
    write_opencv_yaml,
    write_zed_conf,
)
from devices.synthetic.stereo import render_stereo_walk
from devices.walk import Walk

CONF = """\
[LEFT_CAM_HD]
fx=700.5
fy=700.25
cx=640.1
cy=360.2
k1=-0.17
k2=0.027
p1=0.0001
p2=-0.0002
k3=0

[RIGHT_CAM_HD]
fx=699.5
fy=699.75
cx=641.0
cy=359.0
k1=-0.16
k2=0.025

[LEFT_CAM_VGA]
fx=350.2
fy=350.1
cx=336.0
cy=188.0

[RIGHT_CAM_VGA]
fx=350.0
fy=350.0
cx=335.0
cy=187.5

[STEREO]
BaseLine=63.1
TY=0.2
TZ=-0.1
CV_HD=0.003
RX_HD=-0.001
RZ_HD=0.0005
CV_VGA=0.002
"""


def depth_errors(out: Path, calibration: Path) -> tuple[dict[int, float], float]:
    """Median |error| / range per 1 m bin (1-5 m) and the valid share of ground within 5 m."""
    res = accuracy(out, calibration)
    errors = {int(k.split("-")[0]): v / 100 for k, v in res["median_abs_error_pct"].items()}
    return errors, res["ground_valid_within_5m_pct"] / 100


@pytest.fixture(scope="module")
def stereo_walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("stereo") / "walk"
    render_stereo_walk(out, "zedmini", seed=5, frames=5, progress=False)
    return out


@pytest.fixture(scope="module")
def rotated_walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("stereo") / "rotated"
    render_stereo_walk(
        out, "zedmini", seed=5, frames=3, rotation_rad=(0.004, 0.006, -0.004), progress=False
    )
    return out


def test_zed_conf_is_read_per_resolution(tmp_path: Path) -> None:
    path = tmp_path / "SN123.conf"
    path.write_text(CONF)
    hd = read_zed_conf(path, "HD")
    assert hd.size == (1280, 720)
    assert hd.K1[0, 0] == 700.5 and hd.K2[1, 2] == 359.0
    np.testing.assert_allclose(hd.D1, [-0.17, 0.027, 0.0001, -0.0002, 0.0])
    np.testing.assert_allclose(hd.D2, [-0.16, 0.025, 0.0, 0.0, 0.0])  # missing keys are 0
    np.testing.assert_allclose(hd.T, [-0.0631, 0.0002, -0.0001])
    np.testing.assert_allclose(cv2.Rodrigues(hd.R)[0].ravel(), [-0.001, 0.003, 0.0005], atol=1e-9)
    vga = read_zed_conf(path, "VGA")
    assert vga.size == ZED_RESOLUTIONS["VGA"]
    np.testing.assert_allclose(cv2.Rodrigues(vga.R)[0].ravel(), [0, 0.002, 0], atol=1e-9)
    assert abs(vga.baseline_m - 0.0631) < 1e-3


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace("[LEFT_CAM_VGA]", "[LEFT_CAM_X]"), "no [LEFT_CAM_VGA] section"),
        (lambda t: t.replace("fx=350.2", "fx=abc"), "fx = 'abc' is not a number"),
        (lambda t: t.replace("BaseLine=63.1", "BaseLine=0"), "Baseline = 0.0 mm"),
        (lambda t: t.replace("fx=350.2", "fx=nan"), "is not finite"),
        (lambda t: "\x00\x01binary", "not a readable ZED calibration file"),
    ],
)
def test_bad_zed_conf_names_file_and_field(tmp_path: Path, edit: object, message: str) -> None:
    path = tmp_path / "SN9.conf"
    path.write_text(edit(CONF))  # type: ignore[operator]
    with pytest.raises(CalibrationError, match=r"SN9\.conf") as err:
        read_zed_conf(path, "VGA")
    assert message in str(err.value)


def test_calibration_files_round_trip(tmp_path: Path) -> None:
    src = tmp_path / "SN1.conf"
    src.write_text(CONF)
    hd = read_zed_conf(src, "HD")
    write_zed_conf(tmp_path / "SN2.conf", {"HD": hd})
    again = read_zed_conf(tmp_path / "SN2.conf", "HD")
    for key in ("K1", "D1", "K2", "D2", "R", "T"):
        np.testing.assert_allclose(getattr(again, key), getattr(hd, key), atol=1e-6)
    write_opencv_yaml(tmp_path / "stereo.yaml", hd, rms_px=0.3)
    cv = read_opencv_yaml(tmp_path / "stereo.yaml")
    assert cv.size == hd.size
    for key in ("K1", "D1", "K2", "D2", "R", "T"):
        np.testing.assert_allclose(getattr(cv, key), getattr(hd, key), atol=1e-12)


def test_opencv_yaml_errors(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n")
    with pytest.raises(CalibrationError, match=r"s\.yaml: no 'K1' matrix"):
        read_opencv_yaml(path)
    with pytest.raises(CalibrationError, match="no such calibration file"):
        load_calibration(tmp_path / "missing.yaml", (640, 480))


def test_calibration_scales_within_one_aspect_only(tmp_path: Path) -> None:
    path = tmp_path / "SN1.conf"
    path.write_text(CONF)
    hd = read_zed_conf(path, "HD")
    half = hd.scaled(640, 360)
    assert half.K1[0, 0] == pytest.approx(350.25)
    assert half.K1[0, 2] == pytest.approx((640.1 + 0.5) / 2 - 0.5)
    with pytest.raises(CalibrationError, match="another aspect ratio"):
        hd.scaled(640, 480)
    with pytest.raises(CalibrationError, match="no ZED resolution"):
        load_calibration(path, (800, 600))


def test_zed_calibration_is_found_by_serial(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (b / "SN42.conf").write_text(CONF)
    assert find_zed_calibration("42", [a, b]) == b / "SN42.conf"
    assert find_zed_calibration(None, [a, b]) == b / "SN42.conf"  # the only one
    (a / "SN7.conf").write_text(CONF)
    with pytest.raises(CalibrationError, match="several ZED calibration files"):
        find_zed_calibration(None, [a, b])
    with pytest.raises(
        CalibrationError, match=r"looked for SN99\.conf in .*calib\.stereolabs\.com"
    ):
        find_zed_calibration("99", [a, b])
    with pytest.raises(CalibrationError, match="digits only"):
        find_zed_calibration("../x", [a])


def test_synthetic_stereo_walk_has_calibration_and_truth(stereo_walk: Path) -> None:
    names = {p.name for p in stereo_walk.iterdir()}
    assert {"sbs.avi", "SN1000.conf", "stereo.yaml", "walk"} <= names
    cap = cv2.VideoCapture(str(stereo_walk / "sbs.avi"))
    ok, frame = cap.read()
    assert ok and frame.shape == (376, 1344, 3)
    walk = Walk.open(stereo_walk / "walk")
    assert len(walk.t_ns) == 5
    calib = read_zed_conf(stereo_walk / "SN1000.conf", "VGA")
    assert calib.baseline_m == pytest.approx(0.063)
    # the right eye is the left eye moved right: the scene moves left in its image
    left, right = frame[:, :672], frame[:, 672:]
    assert not np.array_equal(left, right)


def test_backend_depth_matches_the_world(stereo_walk: Path) -> None:
    errors, valid = depth_errors(stereo_walk, stereo_walk / "SN1000.conf")
    assert errors[1] < 0.03 and errors[2] < 0.03, errors
    assert errors[4] < 0.10, errors
    assert valid >= 0.8, valid
    # the OpenCV calibration of the same pair gives the same depth
    errors_cv, _ = depth_errors(stereo_walk, stereo_walk / "stereo.yaml")
    assert errors_cv == pytest.approx(errors, abs=1e-6)


def test_the_pull_of_3way_is_undone_and_four_paths_have_none(stereo_walk: Path) -> None:
    # 3way's vertical paths only run down the image: the ground's disparities are pulled
    # towards the farther rows above, so its depth comes out long; the backend undoes that
    # (stereo.pull_rows), and four paths do not pull
    calib = stereo_walk / "SN1000.conf"
    pulled = accuracy(stereo_walk, calib, Matching(pull_rows=0.0))
    three = accuracy(stereo_walk, calib)
    four = accuracy(stereo_walk, calib, Matching(sgbm_paths="hh4"))
    assert four["sgbm_paths"] == "hh4" and three["sgbm_paths"] == "3way"  # the default: 3way
    assert three["pull_rows"] > 0 and four["pull_rows"] == 0.0  # hh4 takes no correction
    bias0, bias3, bias4 = (r["median_error_pct"]["2-3 m"] for r in (pulled, three, four))
    assert bias0 > 0.4 and abs(bias4) < 0.3 and bias0 - bias4 > 0.4, (bias0, bias4)
    assert abs(bias3) < bias0 - 0.3, (bias0, bias3)
    err0, err3 = (r["median_abs_error_pct"]["2-3 m"] for r in (pulled, three))
    assert err3 < err0, (err0, err3)


def test_rotation_between_the_eyes_is_rectified(rotated_walk: Path, tmp_path: Path) -> None:
    errors, valid = depth_errors(rotated_walk, rotated_walk / "SN1000.conf")
    assert errors[1] < 0.03 and errors[2] < 0.035, errors
    assert valid >= 0.8
    # the same video with the rotation left out of the calibration: far worse
    wrong = tmp_path / "SN1000.conf"
    calib = read_zed_conf(rotated_walk / "SN1000.conf", "VGA")
    write_zed_conf(wrong, {"VGA": StereoCalibration(**{**calib.__dict__, "R": np.eye(3)})})
    errors_wrong, valid_wrong = depth_errors(rotated_walk, wrong)
    assert errors_wrong[2] > 2 * errors[2] or valid_wrong < valid - 0.2, (errors_wrong, errors)


def test_backend_frames(stereo_walk: Path) -> None:
    cam = create_camera(
        "zedmini-uvc",
        device=str(stereo_walk / "sbs.avi"),
        calibration=stereo_walk / "SN1000.conf",
        realtime=False,
    )
    with cam:
        frame = cam.read()
        assert frame.color.shape == (250, 448, 3)  # the profile's stereo width, same aspect
        assert frame.depth.shape == (250, 448) and frame.depth.dtype == np.float32
        assert frame.intrinsics.fx == pytest.approx(352.2 * 448 / 672, rel=0.01)
        assert frame.imu is None and "depth alone" in str(frame.meta["gravity"])
        assert np.isnan(frame.depth).any() and np.nanmin(frame.depth) >= 0.2
        rest = list(cam)
    assert len(rest) == 4
    with pytest.raises(CameraError, match="not open"):
        cam.read()


def test_backend_errors(stereo_walk: Path, tmp_path: Path) -> None:
    with pytest.raises(CameraError, match="no such side-by-side video"):
        create_camera("stereo-uvc", device=str(tmp_path / "x.avi"), calibration="c.yaml").open()
    with pytest.raises(CameraError, match="needs --calibration"):
        create_camera("stereo-uvc", device=str(stereo_walk / "sbs.avi")).open()
    odd = tmp_path / "odd.png"  # OpenCV opens a single image as a one-frame video
    cv2.imwrite(str(odd), np.zeros((120, 333, 3), np.uint8))
    with pytest.raises(CameraError, match="odd width"):
        create_camera("stereo-uvc", device=str(odd), calibration=stereo_walk / "stereo.yaml").open()
    # a calibration of another aspect ratio than the video
    path = tmp_path / "SN1.conf"
    path.write_text(CONF)
    hd = read_zed_conf(path, "HD")
    write_opencv_yaml(
        tmp_path / "hd4x3.yaml", StereoCalibration(**{**hd.__dict__, "size": (640, 480)})
    )
    with pytest.raises(CameraError, match="another aspect ratio"):
        create_camera(
            "stereo-uvc", device=str(stereo_walk / "sbs.avi"), calibration=tmp_path / "hd4x3.yaml"
        ).open()


def test_realtime_playback_is_paced(stereo_walk: Path) -> None:
    import time

    cam = create_camera(
        "zedmini-uvc", device=str(stereo_walk / "sbs.avi"), calibration=stereo_walk / "SN1000.conf"
    )
    with cam:
        t0 = time.monotonic()
        frames = list(cam)
        elapsed = time.monotonic() - t0
    assert len(frames) == 5
    assert elapsed >= 4 / 15 - 0.01  # never faster than the video's 15 Hz
    assert [f.t_ns for f in frames] == [round(k / 15 * 1e9) for k in range(5)]
    assert all(f.meta["since_image_ms"] >= f.meta["stereo_ms"] for f in frames)


def test_a_frame_read_late_says_how_long_its_image_waited(stereo_walk: Path) -> None:
    # played in real time, frame k's image is there at k / fps: a reader 0.3 s late finds the
    # first frames waiting, and glass-to-cue must count that wait, not only the matching
    import time

    cam = create_camera(
        "zedmini-uvc", device=str(stereo_walk / "sbs.avi"), calibration=stereo_walk / "SN1000.conf"
    )
    with cam:
        time.sleep(0.3)
        first, second = cam.read(), cam.read()
    assert first.meta["since_image_ms"] >= 300.0 > first.meta["stereo_ms"]
    assert second.meta["since_image_ms"] >= 300.0 - 1000 / 15


def test_zed_without_sdk_falls_back_to_uvc() -> None:
    if SDKS["pyzed.sl"].available():
        pytest.skip("the ZED SDK is installed here")
    name, notice = pick_backend("zedmini")
    assert name == "zedmini-uvc" and notice is not None and "pyzed.sl" in notice
    assert pick_backend("zed")[0] == "zed-uvc"
    assert pick_backend("zedmini", without_sdk=True) == ("zedmini-uvc", None)
    assert pick_backend("d435")[0] == "d435"


def board_views(
    calib: StereoCalibration, board: tuple[int, int], square_m: float, n: int
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Checkerboard views through a known pair: the board plane warped by its homographies."""
    cols, rows = board
    px = 24  # texture pixels per square
    tex = np.kron(
        (np.indices((rows + 1, cols + 1)).sum(axis=0) % 2).astype(np.uint8) * 200 + 30,
        np.ones((px, px), np.uint8),
    )
    tex = cv2.copyMakeBorder(tex, px, px, px, px, cv2.BORDER_CONSTANT, value=230)
    # texture pixel (u, v) -> board metres: the first inner corner is at texture (2px, 2px)
    S = np.array([[square_m / px, 0, -2 * square_m], [0, square_m / px, -2 * square_m], [0, 0, 1]])
    rng = np.random.default_rng(0)
    views = []
    w, h = calib.size
    for i in range(n):
        rvec = rng.uniform(-0.35, 0.35, 3)
        R_b, _ = cv2.Rodrigues(rvec)
        centre = np.array([(cols - 1) * square_m / 2, (rows - 1) * square_m / 2, 0])
        t_b = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.03, 0.03), rng.uniform(0.45, 0.7)])
        t_b = t_b - R_b @ centre
        images = []
        for K, R_c, T_c in ((calib.K1, np.eye(3), np.zeros(3)), (calib.K2, calib.R, calib.T)):
            Rb, tb = R_c @ R_b, R_c @ t_b + T_c
            H = K @ np.column_stack([Rb[:, 0], Rb[:, 1], tb]) @ S
            img = cv2.warpPerspective(tex, H, (w, h), flags=cv2.INTER_LINEAR, borderValue=120)
            images.append(cv2.GaussianBlur(img, (0, 0), 0.6))
        views.append((f"view{i}", images[0], images[1]))
    return views


def test_calibrate_recovers_a_known_pair() -> None:
    K = np.array([[350.0, 0, 335.5], [0, 350.0, 187.5], [0, 0, 1]])
    R, _ = cv2.Rodrigues(np.array([0.002, -0.004, 0.001]))
    truth = StereoCalibration(
        (672, 376), K, np.zeros(5), K.copy(), np.zeros(5), R, np.array([-0.063, 0.0, 0.0])
    )
    res = calibrate_pairs(board_views(truth, (9, 6), 0.03, 14), (9, 6), 0.03)
    c = res.calibration
    assert res.rms_px < 0.5
    assert c.K1[0, 0] == pytest.approx(350, rel=0.02)
    assert c.baseline_m == pytest.approx(0.063, rel=0.03)
    angle = math.degrees(np.linalg.norm(cv2.Rodrigues(c.R @ R.T)[0]))
    assert angle < 0.3


def test_calibrate_needs_enough_views() -> None:
    blank = np.full((120, 160), 128, np.uint8)
    with pytest.raises(CalibrationError, match="found in both eyes of 0 of 3 views"):
        calibrate_pairs([(f"v{i}", blank, blank) for i in range(3)], (9, 6), 0.03)


def test_cli_synth_stereo_run_and_record(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from app.cli import main

    pair = tmp_path / "pair"
    assert main(["synth", "--stereo", "--camera", "zedmini", "--frames", "4", "--seed", "2",
                 "--out", str(pair), "-q"]) == 0  # fmt: skip
    assert "assist run --camera zedmini" in capsys.readouterr().out
    video, conf = str(pair / "sbs.avi"), str(pair / "SN1000.conf")
    out = tmp_path / "run"
    assert main(["run", "--camera", "zedmini", "--device", video, "--calibration", conf,
                 "--fast", "--no-video", "--out", str(out), "-q"]) == 0  # fmt: skip
    assert (out / "cues.jsonl").is_file() and (out / "latency.json").is_file()
    notices = json.loads((out / "latency.json").read_text())["notices"]
    assert any("depth alone" in n for n in notices)  # no IMU: said once
    # a walk recorded through the backend keeps its depth noise for the planner on replay
    walk = tmp_path / "rec"
    assert main(["record", "--camera", "zedmini-uvc", "--device", video, "--calibration", conf,
                 "--fast", "--out", str(walk), "-q"]) == 0  # fmt: skip
    recorded = Walk.open(walk)
    assert recorded.meta.depth.stereo_fb_px_m == pytest.approx(352.2 * 448 / 672 * 0.063, rel=0.01)
    noise = recorded.frame(0).meta["depth_noise"]
    assert isinstance(noise, dict) and noise["disparity_px"] > 0
    # in real time the capture thread and OpenCV's workers are pinned, unless told not to
    for flag in ([], ["--no-pin-threads"]):
        out = tmp_path / f"live{len(flag)}"
        assert main(["run", "--camera", "zedmini", "--device", video, "--calibration", conf,
                     "--no-video", "--out", str(out), "-q", *flag]) == 0  # fmt: skip
        events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
        said = [e["message"] for e in events if e["source"] == "threads"]
        assert len(said) == (0 if flag else 1), said
        assert flag or cannot_pin() is not None or said[0].startswith("capture thread on CPU")


def test_cli_calibrate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from app.cli import main

    K = np.array([[350.0, 0, 335.5], [0, 350.0, 187.5], [0, 0, 1]])
    truth = StereoCalibration(
        (672, 376), K, np.zeros(5), K.copy(), np.zeros(5), np.eye(3), np.array([-0.063, 0, 0])
    )
    views = tmp_path / "views"
    views.mkdir()
    for name, left, right in board_views(truth, (9, 6), 0.03, 10):
        cv2.imwrite(str(views / f"{name}.png"), np.hstack([left, right]))
    out = tmp_path / "stereo.yaml"
    args = ["calibrate", str(views), "--board", "9x6", "--square-mm", "30", "--out", str(out)]
    assert main(args) == 0
    assert "baseline 63." in capsys.readouterr().out
    assert read_opencv_yaml(out).baseline_m == pytest.approx(0.063, rel=0.03)
    assert main(args) == 2  # an existing calibration is not overwritten
    assert "exists; give --overwrite" in capsys.readouterr().err


def test_zed_serial_comes_from_sysfs(tmp_path: Path) -> None:
    from devices.sbs import zed_serials

    for name, vendor, serial in (
        ("1-1", "2b03", "12345678"),
        ("1-2", "8086", "999"),
        ("1-3", "2b03", ""),
    ):
        dev = tmp_path / name
        dev.mkdir()
        (dev / "idVendor").write_text(vendor + "\n")
        (dev / "serial").write_text(serial + "\n")
    assert zed_serials(tmp_path) == ["12345678"]
    assert zed_serials(tmp_path / "missing") == []


def test_smoothing_keeps_a_car_apart_from_the_wall_behind_it() -> None:
    # a car 4.5 m out (3.3 px) before a wall at 8 m (1.8 px), both noisy: the smoothing must
    # not average the two sides into each other near the edge, as one pass with a one-pixel
    # gate did (its median error there was 0.39 px, the noise alone 0.07)
    from devices.profiles import Stereo
    from devices.stereo import StereoMatcher

    rng = np.random.default_rng(3)
    h, w = 120, 160
    truth = np.where(np.arange(h)[:, None] < 60, 3.3, 1.8).astype(np.float32) * np.ones((1, w))
    disp = (truth + rng.normal(0, 0.1, (h, w))).astype(np.float32)
    matcher = StereoMatcher(Stereo(smooth_px=15, pull_rows=0.0), 350.0, 0.063, (0.2, 12.0))
    out = matcher._smooth(disp.copy(), np.ones((h, w), bool))
    near_edge = slice(45, 75)
    err = float(np.median(np.abs(out[near_edge] - truth[near_edge])))
    assert err < 0.12, err
    # away from the edge the average takes the noise off
    assert float(np.median(np.abs(out[10:40] - truth[10:40]))) < 0.03


def test_the_eyes_are_blurred_before_they_are_shrunk() -> None:
    # a fine random texture on a plane 3.4 px apart in the matched image: shrunk 1.5 times
    # without blurring first, each eye's finest texture folds into a false coarser one (its
    # pixels sample the plane at other sub-pixel offsets), and matching locks onto it
    from devices.profiles import Stereo
    from devices.stereo import Rectifier, StereoMatcher

    rng = np.random.default_rng(5)
    eye_w, eye_h, out_w = 672, 376, 448
    texture = cv2.resize(rng.uniform(0, 255, (eye_h, eye_w + 64)), None, fx=1, fy=1)
    shift_eye = 3.4 * eye_w / out_w  # the plane's disparity at the eyes' resolution
    xs, ys = np.meshgrid(np.arange(eye_w, dtype=np.float32), np.arange(eye_h, dtype=np.float32))
    texture = texture.astype(np.float32)
    left = cv2.remap(texture, xs + 32, ys, cv2.INTER_CUBIC)
    right = cv2.remap(texture, xs + 32 + np.float32(shift_eye), ys, cv2.INTER_CUBIC)
    left, right = (np.clip(e, 0, 255).astype(np.uint8) for e in (left, right))
    K = np.array([[350.0, 0, 335.5], [0, 350.0, 187.5], [0, 0, 1]])
    calib = StereoCalibration(
        (eye_w, eye_h), K, np.zeros(5), K, np.zeros(5), np.eye(3), np.array([-0.063, 0, 0])
    )
    rect = Rectifier(calib, (out_w, round(out_w * eye_h / eye_w / 2) * 2))
    matcher = StereoMatcher(Stereo(pull_rows=0.0, smooth_px=1), 233.3, 0.063, (0.2, 12.0))

    def error(grey: tuple[np.ndarray, np.ndarray]) -> float:
        disp = matcher.disparity(*grey)[40:-40, 60:-60]
        return float(np.nanmedian(np.abs(disp - 3.4)))

    first = error(rect.grey_pair(left, right, blur_px=0.8))
    after = error(
        tuple(cv2.GaussianBlur(e, (0, 0), 0.8) for e in (rect.left(left), rect.right(right)))
    )
    assert first < 0.8 * after, (first, after)


def test_two_rows_matched_as_one_keep_the_depth(stereo_walk: Path) -> None:
    # stereo.row_step 2: the pair averaged over two rows before matching, the disparities
    # brought back to every row; disparity runs along the rows, so depth keeps its precision
    calib = stereo_walk / "SN1000.conf"
    every = accuracy(stereo_walk, calib)
    halved = accuracy(stereo_walk, calib, Matching(row_step=2))
    assert (every["row_step"], halved["row_step"]) == (1, 2)
    assert halved["height"] == every["height"]  # depth at every row of the left image
    for b in ("1-2 m", "2-3 m"):
        err1, err2 = every["median_abs_error_pct"][b], halved["median_abs_error_pct"][b]
        assert err2 < 3.0 and err2 < err1 + 0.3, (b, err1, err2)
    assert halved["ground_valid_within_5m_pct"] >= 80.0, halved


def test_matched_rows_come_back_at_every_row_with_their_gradient() -> None:
    from devices.stereo import StereoMatcher

    # a slanted ground: the disparity grows by 0.1 px per image row, 0.2 per matched row (each
    # the mean of two rows, so standing at their middle, row 2k + 0.5)
    k = np.arange(40, dtype=np.float32)[:, None]
    disp = np.repeat(0.2 * (k + 0.25), 8, axis=1)  # 0.1 x (2k + 0.5)
    valid = np.ones_like(disp, bool)
    valid[30:] = False  # unmatched below matched row 30
    out = StereoMatcher._every_row(disp, valid, 80)
    rows = np.arange(80, dtype=np.float32)
    inside = slice(1, 59)
    np.testing.assert_allclose(out[inside, 3], 0.1 * rows[inside], atol=1e-5)
    assert np.isnan(out[61:, 3]).all()  # rows made mostly from unmatched ones


@pytest.mark.slow
def test_the_stereo_bench_measures_each_case_and_marks_the_default() -> None:
    from app.bench.stereo import report, run

    res = run(seed=21, frames=4, widths=[448], progress=False, other_paths=("hh4",))
    cases = [(r["width"], r["sgbm_paths"], r["pull_rows"], r["row_step"]) for r in res["rows"]]
    # the default, then two rows as one, no pull correction, the other paths, at its width
    assert cases == [
        (448, "3way", 1.5, 1),
        (448, "3way", 1.5, 2),
        (448, "3way", 0.0, 1),
        (448, "hh4", 0.0, 1),  # hh4 has no pull to correct
    ]
    assert all(r["ms_median"] > 0 and r["ms_p90"] >= r["ms_median"] for r in res["rows"])
    marked = [line for line in report(res).splitlines() if line.endswith("(default)")]
    assert len(marked) == 1 and marked[0].lstrip().startswith("448x")
