import json
import math
from pathlib import Path

import numpy as np
import pytest

from assist.eval.depth import RansacParams, fill_depth, free_space, ransac_f
from assist.eval.evaluate import DepthMethod, Method, Prediction, Sample, evaluate
from assist.eval.metrics import confusion, iou, mean_defined, merged_accuracy, mv_cv, pixel_accuracy
from assist.eval.robustness import SUITE, rotation
from devices.labels import load_label_set
from devices.synthetic.camera import SyntheticCamera

L = load_label_set("assist")


def test_metrics_match_a_hand_computed_example() -> None:
    # 3 classes; 255 = ignore. label/pred over 10 pixels
    label = np.array([0, 0, 0, 1, 1, 2, 2, 255, 255, 0])
    pred = np.array([0, 0, 1, 1, 2, 2, 0, 1, 2, 0])
    c = confusion(pred, label, 3)
    # rows = label, cols = prediction (ignore pixels dropped)
    assert c.tolist() == [[3, 1, 0], [0, 1, 1], [1, 0, 1]]
    # IoU: class 0: TP 3, FP 1, FN 1 -> 3/5; class 1: 1/(1+1+1) = 1/3; class 2: 1/(1+1+1) = 1/3
    np.testing.assert_allclose(iou(c), [0.6, 1 / 3, 1 / 3])
    # PA: 3/4, 1/2, 1/2
    np.testing.assert_allclose(pixel_accuracy(c), [0.75, 0.5, 0.5])
    # merged {0, 1}: labelled 6 pixels in the group, 5 predicted in the group
    assert merged_accuracy(c, [0, 1]) == pytest.approx(5 / 6)
    assert mean_defined(iou(c)) == pytest.approx((0.6 + 2 / 3) / 3)


def test_absent_classes_are_undefined_not_zero() -> None:
    c = confusion(np.array([0, 0, 1]), np.array([0, 0, 1]), 4)
    per = iou(c)
    assert per[0] == 1.0 and per[1] == 1.0 and math.isnan(per[2]) and math.isnan(per[3])
    assert mean_defined(per) == 1.0
    assert math.isnan(pixel_accuracy(c)[3])
    # a class predicted but never labelled has IoU 0 (defined) and PA undefined
    c2 = confusion(np.array([2, 0]), np.array([0, 0]), 3)
    assert iou(c2)[2] == 0.0 and math.isnan(pixel_accuracy(c2)[2])


def test_mv_and_cv_are_the_papers_eq_3_4() -> None:
    mv, cv = mv_cv([0.9, 0.8, 1.0, 0.9])
    assert mv == pytest.approx(0.9)
    assert cv == pytest.approx(np.sqrt(((0.0**2) + 0.1**2 + 0.1**2 + 0.0**2) / 4) / 0.9)


@pytest.fixture(scope="module")
def ideal_frame():  # type: ignore[no-untyped-def]
    cam = SyntheticCamera("d435", seed=5, frames=30, width=320, height=240, ideal=True, steady=True)
    with cam:
        for _ in range(20):
            f = cam.read()
        assert cam.world is not None
        pose = f.pose
        ground = float(cam.world.ground_z(np.array(pose[0, 3]), np.array(pose[1, 3])))
    return f, ground


def test_ransac_plane_is_within_1cm_and_half_a_degree(ideal_frame) -> None:  # type: ignore[no-untyped-def]
    f, ground = ideal_frame
    pose = f.pose
    mask, plane = ransac_f(f.depth, f.intrinsics, f.imu.gravity, RansacParams())
    assert plane is not None
    n_true = pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    angle = np.degrees(np.arccos(np.clip(plane.normal @ n_true, -1, 1)))
    assert angle < 0.5
    assert abs(plane.d - (ground - pose[2, 3])) < 0.01  # the walking surface under the camera
    trav = np.isin(f.labels, L.role_ids("traversable"))
    assert (mask & trav).sum() / trav.sum() > 0.5  # most of the walkable ground found
    # without gravity it still finds the same plane
    _, plane2 = ransac_f(f.depth, f.intrinsics, None)
    assert plane2 is not None and abs(plane2.d - plane.d) < 0.01


def test_free_space_follows_the_ground_and_stops_at_obstacles(ideal_frame) -> None:  # type: ignore[no-untyped-def]
    f, _ = ideal_frame
    mask = free_space(f.depth, fy=f.intrinsics.fy)
    trav = np.isin(f.labels, L.role_ids("traversable"))
    assert (mask & trav).sum() / max(trav.sum(), 1) > 0.5
    obstacles = np.isin(f.labels, L.role_ids("obstacle")) | (f.labels == L.id_of("sky"))
    assert (mask & obstacles).sum() / max(mask.sum(), 1) < 0.1
    # a wall straight ahead: nothing beyond the first rows is free
    depth = np.full((60, 80), 2.0, np.float32)
    assert free_space(depth).mean() < 0.05
    assert free_space(depth, fy=60.0).mean() < 0.05


def test_fill_depth_fills_holes_but_keeps_measurements() -> None:
    rng = np.random.default_rng(0)
    depth = np.tile(np.linspace(2, 6, 80, dtype=np.float32), (60, 1))
    holey = depth.copy()
    holey[rng.random(depth.shape) < 0.4] = np.nan
    rgb = np.full((60, 80, 3), 128, np.uint8)
    out = fill_depth(holey, rgb)
    known = np.isfinite(holey)
    assert np.array_equal(out[known], holey[known])
    assert np.isfinite(out).mean() > 0.99
    assert np.nanmax(np.abs(out - depth)) < 0.2


def test_geometric_perturbations_move_the_labels() -> None:
    rgb = np.zeros((40, 60, 3), np.uint8)
    lab = np.zeros((40, 60), np.uint8)
    rgb[:, 30:] = 255
    lab[:, 30:] = 1
    s = rotation(Sample(rgb, lab, np.ones((40, 60), np.float32)), 10)
    valid = s.labels != 255
    assert np.mean((s.rgb[..., 0] > 127)[valid] == (s.labels[valid] == 1)) > 0.95
    assert (s.labels == 255).any()  # rotated-in corners are ignored
    for _name, (fn, strengths, _unit) in SUITE.items():
        out = fn(Sample(rgb, lab), strengths[-1])
        assert out.rgb.shape == rgb.shape and out.labels.shape == lab.shape


class Oracle(Method):
    """Predicts the labels themselves: every metric must come out perfect."""

    name, segments = "oracle", True

    def predict(self, s: Sample) -> Prediction:
        classes = np.where(s.labels == 255, 0, s.labels).astype(np.uint8)
        return Prediction(classes, np.isin(classes, L.role_ids("traversable")))


def test_evaluate_with_a_perfect_method_and_a_depth_method(ideal_frame) -> None:  # type: ignore[no-untyped-def]
    f, _ = ideal_frame
    s = Sample(f.color, f.labels, f.depth, f.intrinsics, f.imu.gravity)
    perfect = evaluate(Oracle(), [s], L).summary()
    assert perfect["tPA"] == 1.0 and perfect["mIoU"] == 1.0 and perfect["mPA"] == 1.0
    assert all(v in (None, 1.0) for v in perfect["tPA_by_range"])
    depth = evaluate(DepthMethod("ransac"), [s], L).summary()
    assert 0.5 < depth["tPA"] <= 1.0 and "mIoU" not in depth
    with pytest.raises(ValueError, match="needs depth"):
        DepthMethod("freespace").predict(Sample(f.color, f.labels))


def test_the_study_writes_its_report(tmp_path: Path) -> None:
    from assist.eval.study import run_study

    report = run_study(
        [Oracle()], tmp_path / "study", frames=6, every=3, size=(96, 72), progress=False
    )
    text = report.read_text()
    assert "| oracle | tPA | 100.0% | 100.0% | 100.0% | 100.0% | 0.0% |" in text
    assert "3D-RANSAC-F" in text and "FreeSpaceParse" in text and "Finding:" in text
    assert (tmp_path / "study" / "fig6_range_accuracy.png").stat().st_size > 5000
    data = json.loads((tmp_path / "study" / "results.json").read_text())
    assert set(data["results"]) == {"oracle", "3D-RANSAC-F", "FreeSpaceParse"}
    assert data["robustness"]["oracle"][0]["perturbation"] == "none"


def test_eval_command_runs_depth_baselines_on_a_walk(
    tmp_path: Path, small_walk: Path, capsys
) -> None:  # type: ignore[no-untyped-def]
    from app.cli import main

    out = tmp_path / "m.json"
    assert (
        main(
            [
                "eval",
                "--method",
                "ransac",
                "freespace",
                "--data",
                f"walks:{small_walk}",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "3D-RANSAC-F on walks:" in text and "FreeSpaceParse on walks:" in text
    data = json.loads(out.read_text())
    assert all(0.0 <= v["tPA"] <= 1.0 for v in data.values())
    assert main(["eval", "--method", "ransac"]) == 2  # no --data: a one-line error


def test_miou_is_over_labelled_classes_and_traversable_iou_merges() -> None:
    from assist.eval.metrics import confusion, iou, mean_defined, merged_iou

    label = np.array([[0, 0, 1, 5]])
    pred = np.array([[0, 1, 1, 4]])  # class 4 is predicted but never labelled
    conf = confusion(pred, label, 6, 255)
    per = iou(conf)
    labelled = [c for c in range(6) if conf[c].sum() > 0]
    assert labelled == [0, 1, 5]
    assert mean_defined(per, labelled) == pytest.approx((0.5 + 0.5 + 0.0) / 3)
    assert merged_iou(conf, [0, 1]) == 1.0  # road/sidewalk confusion stays traversable
    assert merged_iou(conf, [4]) == 0.0
