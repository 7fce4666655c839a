import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from devices.frame import Frame, Imu, Intrinsics
from devices.walk import CameraInfo, FrameProblem, Walk, WalkError, WalkWriter


def make_frame(k: int, intr: Intrinsics, rng: np.random.Generator) -> Frame:
    h, w = intr.height, intr.width
    depth = rng.uniform(0.3, 20.0, (h, w)).astype(np.float32)
    depth[0, : k + 1] = np.nan
    pose = np.eye(4)
    pose[:3, 3] = (k, 2.0 * k, 1.5)
    return Frame(
        color=rng.integers(0, 255, (h, w, 3), dtype=np.uint8),
        depth=depth,
        t_ns=k * 66_666_667,
        index=k,
        intrinsics=intr,
        imu=Imu(gravity=np.array([0.0, 0.6, 0.8])),
        labels=rng.integers(0, 12, (h, w), dtype=np.uint8),
        pose=pose,
    )


def writer(path: Path, intr: Intrinsics, **kw: object) -> WalkWriter:
    return WalkWriter(
        path,
        intrinsics=intr,
        fps=15.0,
        camera=CameraInfo(profile="d435", model="m"),
        labels="assist",
        **kw,
    )  # type: ignore[arg-type]


def test_round_trip_is_exact_for_depth_labels_and_metadata(tmp_path: Path) -> None:
    intr = Intrinsics(32, 24, 30.0, 30.0, 15.5, 11.5)
    rng = np.random.default_rng(1)
    frames = [make_frame(k, intr, rng) for k in range(4)]
    with writer(tmp_path / "w", intr, color_format="png") as w:
        for f in frames:
            w.write(f)
    walk = Walk.open(tmp_path / "w")
    assert len(walk) == 4 and walk.meta.complete and walk.meta.frames == 4 and not walk.notes
    assert walk.intrinsics == intr
    for f in frames:
        g = walk.frame(f.index)
        ok = np.isfinite(f.depth)
        assert np.array_equal(np.isfinite(g.depth), ok)
        assert np.abs(g.depth[ok] - f.depth[ok]).max() <= 0.0005 + 1e-6
        assert np.array_equal(g.color, f.color)
        assert np.array_equal(g.labels, f.labels)
        assert g.t_ns == f.t_ns
        assert g.imu is not None and np.allclose(g.imu.gravity, [0.0, 0.6, 0.8])
        assert np.allclose(g.pose, f.pose, atol=1e-6)
    meta = yaml.safe_load((tmp_path / "w" / "walk.yaml").read_text())
    assert meta["format"] == "assist-walk/1" and meta["depth"] == {
        "unit": "mm",
        "aligned_to": "color",
        "stereo_fb_px_m": None,  # set only for stereo depth computed by assist
        "stereo_disparity_px": None,
    }
    assert meta["intrinsics"]["fx"] == 30.0 and meta["camera"]["profile"] == "d435"


def test_writer_refuses_a_non_empty_folder_and_mismatched_frames(tmp_path: Path) -> None:
    (tmp_path / "w").mkdir()
    (tmp_path / "w" / "x").write_text("keep me")
    intr = Intrinsics(8, 6, 8.0, 8.0, 3.5, 2.5)
    with pytest.raises(WalkError, match="not empty"):
        writer(tmp_path / "w", intr)
    assert (tmp_path / "w" / "x").read_text() == "keep me"
    other = Intrinsics(8, 6, 9.0, 8.0, 3.5, 2.5)
    with writer(tmp_path / "v", intr) as w, pytest.raises(WalkError, match="has intrinsics"):
        w.write(make_frame(0, other, np.random.default_rng(0)))


CRASHING_RECORDER = textwrap.dedent("""
    import sys, time, numpy as np
    sys.path.insert(0, sys.argv[2])
    from tests.test_walk import make_frame, writer
    from devices.frame import Intrinsics
    intr = Intrinsics(32, 24, 30.0, 30.0, 15.5, 11.5)
    rng = np.random.default_rng(0)
    w = writer(__import__("pathlib").Path(sys.argv[1]), intr, meta_every_s=0.05)
    k = 0
    while True:
        w.write(make_frame(k, intr, rng))
        k += 1
        print(k, flush=True)
        time.sleep(0.01)
""")


def test_killing_the_writer_mid_walk_leaves_a_readable_walk(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(
        [sys.executable, "-c", CRASHING_RECORDER, str(tmp_path / "w"), str(root)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    for line in proc.stdout:
        if int(line) >= 12:
            break
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    walk = Walk.open(tmp_path / "w")
    assert len(walk) >= 12
    assert not walk.meta.complete
    assert any("incomplete" in n for n in walk.notes)
    problems: list[FrameProblem] = []
    frames = list(walk.frames(problems))
    assert len(frames) == len(walk) and not problems


def test_a_torn_last_line_is_dropped(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = tmp_path / "w"
    shutil.copytree(small_walk, walk_dir)
    with open(walk_dir / "timestamps.csv", "a") as fh:
        fh.write("6,4000")  # no newline: the recorder died mid-line
    assert len(Walk.open(walk_dir)) == 6


def damaged(tmp_path: Path, small_walk: Path) -> Path:
    walk_dir = tmp_path / "w"
    shutil.copytree(small_walk, walk_dir)
    return walk_dir


def test_missing_depth_png_names_the_file_and_other_frames_still_read(
    tmp_path: Path, small_walk: Path
) -> None:
    walk_dir = damaged(tmp_path, small_walk)
    (walk_dir / "depth" / "000002.png").unlink()
    walk = Walk.open(walk_dir)
    with pytest.raises(WalkError, match=r"depth/000002.png: missing"):
        walk.frame(2)
    problems: list[FrameProblem] = []
    assert [f.index for f in walk.frames(problems)] == [0, 1, 3, 4, 5]
    assert problems[0].index == 2 and "\n" not in problems[0].message


def test_truncated_depth_png_is_reported(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = damaged(tmp_path, small_walk)
    f = walk_dir / "depth" / "000001.png"
    f.write_bytes(f.read_bytes()[:200])
    walk = Walk.open(walk_dir)
    with pytest.raises(WalkError, match=r"depth/000001.png: truncated PNG \(200 bytes"):
        walk.frame(1)
    assert walk.frame(0).index == 0
    summary = walk.summary()
    assert summary["frames"] == 6 and len(summary["problems"]) == 1


def test_mismatched_sizes_are_reported(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = damaged(tmp_path, small_walk)
    cv2.imwrite(str(walk_dir / "depth" / "000003.png"), np.zeros((10, 10), np.uint16))
    with pytest.raises(
        WalkError, match=r"depth/000003.png: image is 10x10, walk.yaml intrinsics say 160x120"
    ):
        Walk.open(walk_dir).frame(3)


def test_unknown_key_in_walk_yaml(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = damaged(tmp_path, small_walk)
    meta = yaml.safe_load((walk_dir / "walk.yaml").read_text())
    meta["framerate"] = 15
    (walk_dir / "walk.yaml").write_text(yaml.safe_dump(meta))
    with pytest.raises(
        WalkError, match=r"walk.yaml: unknown key 'framerate'; expected one of: format"
    ):
        Walk.open(walk_dir)


def test_wrong_paths(tmp_path: Path) -> None:
    with pytest.raises(WalkError, match="no such walk folder"):
        Walk.open(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(WalkError, match=r"walk.yaml: missing; is .* a walk folder"):
        Walk.open(tmp_path / "empty")
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(WalkError, match="not a folder"):
        Walk.open(tmp_path / "file.txt")


def test_bad_timestamps_row(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = damaged(tmp_path, small_walk)
    lines = (walk_dir / "timestamps.csv").read_text().splitlines()
    lines[3] = "2,abc"
    (walk_dir / "timestamps.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(WalkError, match=r"timestamps.csv: line 4: not a number"):
        Walk.open(walk_dir)


def test_summary_reports_depth_range(small_walk: Path) -> None:
    s = Walk.open(small_walk).summary()
    lo, hi = s["depth_range_m"]
    assert 0.2 <= lo < hi <= 10.0
    assert s["intrinsics"]["width"] == 160 and s["frames"] == 6


def test_frame_files_must_be_regular_files_inside_the_walk(
    tmp_path: Path, small_walk: Path
) -> None:
    import os

    walk_dir = damaged(tmp_path, small_walk)
    color = walk_dir / "color"
    ext = sorted(color.iterdir())[0].suffix
    (color / f"000001{ext}").unlink()
    (color / f"000001{ext}").symlink_to("/dev/zero")  # would read forever
    (color / f"000002{ext}").unlink()
    os.mkfifo(color / f"000002{ext}")  # would block forever
    outside = tmp_path / "elsewhere.png"
    shutil.copy(walk_dir / "depth" / "000003.png", outside)
    (walk_dir / "depth" / "000003.png").unlink()
    (walk_dir / "depth" / "000003.png").symlink_to(outside)
    walk = Walk.open(walk_dir)
    with pytest.raises(WalkError, match=r"color/000001.*not a regular file"):
        walk.frame(1)
    with pytest.raises(WalkError, match=r"color/000002.*not a regular file"):
        walk.frame(2)
    with pytest.raises(WalkError, match=r"depth/000003.png: links outside the walk folder"):
        walk.frame(3)
    problems: list[FrameProblem] = []
    assert [f.index for f in walk.frames(problems)] == [0, 4, 5]


def test_gravity_must_be_a_unit_vector(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = damaged(tmp_path, small_walk)
    lines = (walk_dir / "imu.csv").read_text().splitlines()
    index, t = lines[2].split(",")[:2]
    lines[2] = f"{index},{t},0,0,0"
    (walk_dir / "imu.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(
        WalkError, match=r"imu.csv: line 3: gravity \(0, 0, 0\) is not a unit vector"
    ):
        Walk.open(walk_dir)


def test_label_ids_must_be_in_the_label_set(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = damaged(tmp_path, small_walk)
    path = walk_dir / "labels" / "000004.png"
    ids = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    ids[:2, :2] = 77
    cv2.imwrite(str(path), ids)
    walk = Walk.open(walk_dir)
    with pytest.raises(
        WalkError, match=r"labels/000004.png: label ids \[77\] are not in label set"
    ):
        walk.frame(4)
    assert walk.frame(3).labels is not None
