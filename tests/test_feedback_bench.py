"""The feedback benchmark's ground truth: where the world really has a height edge."""

from app.bench.feedback import _edge_there
from devices.synthetic.camera import SyntheticCamera


def test_a_cue_pointing_at_a_real_step_finds_its_edge_and_open_ground_does_not() -> None:
    cam = SyntheticCamera("d435", seed=13, frames=60, width=64, height=48)
    with cam:
        f = cam.read()
        assert cam.route is not None
        step = cam.route.hazards[0]  # a step 2.8 m ahead, straight along the route
        assert f.route_s_m is not None and f.pose is not None
        d = step.s_m - f.route_s_m
        pose = f.pose
        assert _edge_there(cam, pose, 0.0, d)
        assert not _edge_there(cam, pose, 0.0, 1.0)
        assert not _edge_there(cam, pose, 0.0, d + 1.2)


def test_model_masks_drive_the_same_scoring(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`--masks model`: the model's masks reach the planner (a model that calls everything sky
    finds no ground and warns of nothing), and the JSON says which masks were used."""
    import json

    import torch

    from app.cli import main
    from assist.export import export_onnx
    from assist.models import create_model
    from assist.runtime import ModelMeta
    from devices.labels import load_label_set

    labels = load_label_set("assist")
    model = create_model("erfpsp-seq", len(labels.classes)).eval()
    with torch.no_grad():
        model.decoder.classifier.weight.zero_()
        model.decoder.classifier.bias.fill_(-10.0)
        model.decoder.classifier.bias[labels.id_of("sky")] = 10.0
    sky = export_onnx(model, ModelMeta("erfpsp-seq", labels, 64, 48), tmp_path / "sky.onnx")
    args = ["bench", "--suite", "feedback", "--seeds", "13", "--frames", "60"]
    assert main([*args, "--json", str(tmp_path / "truth.json")]) == 0
    assert (
        main([*args, "--masks", "model", "--model", str(sky), "--json", str(tmp_path / "m.json")])
        == 0
    )
    truth = json.loads((tmp_path / "truth.json").read_text())
    got = json.loads((tmp_path / "m.json").read_text())
    assert truth["masks"] == "ground truth" and got["masks"] == "model"
    assert truth["warned_2m_before"] > 0
    assert got["warned_2m_before"] == 0 and got["direction_error_median_deg"] is None
    assert got["model_ms_per_frame_median"] > 0
