"""The README's results table comes from docs/results by `assist bench --report`."""

import json
from pathlib import Path

from app.bench.report import BEGIN, END, report, update
from app.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_table_is_the_reports_output() -> None:
    text = (ROOT / "README.md").read_text()
    block = text.split(BEGIN, 1)[1].split(END, 1)[0].strip("\n")
    assert block == report(), "run: assist bench --report --update README.md"


def test_the_readme_is_short_and_opens_with_the_two_commands() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    first = lines.index("```bash")
    assert lines[first + 3] == "```" and "assist run" in lines[first + 1]
    assert "pytest" in lines[first + 2]
    assert any("not a certified mobility aid" in line for line in lines[:40])


def test_figures_are_read_from_the_json_and_judged(tmp_path: Path) -> None:
    (tmp_path / "eval_camvid.json").write_text(
        json.dumps(
            {
                "default on camvid:x:val": {
                    "tPA": 0.991,
                    "traversable_IoU": 0.97,
                    "mIoU": 0.75,
                    "iou": {"road": 0.97, "sidewalk": 0.5},
                },
                # the offline teacher has rows of its own; the default's are not read from it
                "teacher on camvid:x:val": {
                    "mIoU": 0.757,
                    "iou": {"road": 0.99, "sidewalk": 0.876},
                },
            }
        )
    )
    (tmp_path / "bench_feedback_model.json").write_text(
        json.dumps(
            {
                "warned_fraction": 0.8,
                "false_warnings_per_min": 0.5,
                "direction_error_median_deg": 4.0,
            }
        )
    )
    # the live stereo ratio: each cue over the model's time around its pass, where the file has it
    live = tmp_path / "live_stereo.json"
    live.write_text(json.dumps({"glass_to_cue_p95_ms": 150.0, "model_only_latency_ms": 50.0}))
    assert "stereo depth | <= 2.00 | 3.00 | missed |" in report(tmp_path)
    live.write_text(
        json.dumps(
            {
                "glass_to_cue_p95_ms": 150.0,
                "model_only_latency_ms": 50.0,
                "glass_to_cue_over_model_p95": 1.9,
            }
        )
    )
    table = report(tmp_path)
    assert "stereo depth | <= 2.00 | 1.90 | met |" in table
    assert "| CamVid val road IoU | >= 96.5 % | 97.0% | met |" in table
    assert "| CamVid val sidewalk IoU | >= 87 % | 50.0% | missed |" in table
    assert "| CamVid val traversable IoU | >= 97.5 % | 97.0% | missed |" in table
    assert "model masks | >= 90 % | 80.0% | missed |" in table
    assert "| false warnings per minute, model masks | <= 1 | 0.50 | met |" in table
    assert "held-out synthetic walks tPA | >= 95 % | not measured |" in table
    assert "CamVid val 11-class mIoU | >= 75 % | 75.7% | met |" in table
    assert "CamVid val sidewalk IoU | >= 89 % | 87.6% | missed |" in table
    readme = tmp_path / "R.md"
    readme.write_text(f"# x\n{BEGIN}\nold\n{END}\nafter\n")
    assert update(readme, tmp_path) and "old" not in readme.read_text()
    assert readme.read_text().endswith(f"{END}\nafter\n")
    assert not update(readme, tmp_path)


def test_the_speed_ratio_times_the_default_at_its_own_input(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The default is timed at the input size its metadata names (a 320x240 frame is resized to
    it), erfpsp-seq at 320x240, both from the same run."""
    import app.bench.report as rep

    def entry(model: str, w: int, h: int, ms: float) -> dict[str, object]:
        return {"model": model, "backend": "ort-fp32", "width": w, "height": h, "ms_median": ms}

    entries = [
        entry("erfpsp-seq", 320, 240, 50.0),
        entry("erfpsp-seq", 352, 264, 60.0),
        entry("espnetv2-s2", 320, 240, 40.0),
        entry("espnetv2-s2", 352, 264, 48.0),
    ]
    (tmp_path / "bench_models.json").write_text(json.dumps({"entries": entries}))
    monkeypatch.setattr(rep, "_default_architecture", lambda: ("espnetv2-s2", 352, 264))
    assert "erfpsp-seq time (320x240), onnxruntime fp32 | <= 1.00 | 0.96 | met |" in report(
        tmp_path
    )
    monkeypatch.setattr(rep, "_default_architecture", lambda: ("espnetv2-s2", 384, 288))
    assert "onnxruntime fp32 | <= 1.00 | not measured |" in report(tmp_path)
    # the shipped file itself, where the run timed it, over its architecture's random weights
    entries.append(entry("config/models/default.onnx", 352, 264, 45.0))
    (tmp_path / "bench_models.json").write_text(json.dumps({"entries": entries}))
    assert "onnxruntime fp32 | <= 1.00 | 0.90 | met |" in report(tmp_path)


def test_report_command_prints_the_table(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["bench", "--report"]) == 0
    assert "| target | goal | measured |" in capsys.readouterr().out
