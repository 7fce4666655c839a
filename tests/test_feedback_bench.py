"""The feedback benchmark's ground truth: where the world really has a height edge."""

from app.feedback_bench import _edge_there
from devices.synthetic.camera import SyntheticCamera


def test_a_cue_pointing_at_a_real_step_finds_its_edge_and_open_ground_does_not() -> None:
    cam = SyntheticCamera("d435", seed=13, frames=60, width=64, height=48)
    with cam:
        f = cam.read()
        assert cam.route is not None
        step = cam.route.hazards[0]  # a step 2.8 m ahead, straight along the route
        d = step.s_m - float(f.meta["route_s_m"])  # type: ignore[arg-type]
        pose = f.meta["pose"]
        assert _edge_there(cam, pose, 0.0, d)  # type: ignore[arg-type]
        assert not _edge_there(cam, pose, 0.0, 1.0)  # type: ignore[arg-type]
        assert not _edge_there(cam, pose, 0.0, d + 1.2)  # type: ignore[arg-type]
