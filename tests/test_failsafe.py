"""Fail-safe: nothing recorded is lost, and a walk never starts that would reach nobody."""

import shutil
from pathlib import Path

import pytest

from app.cli import SAMPLE_WALK, main
from devices.walk import CameraInfo, WalkWriter


def test_record_refuses_an_existing_walk_unless_asked(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    args = [
        "run",
        "--fast",
        "--frames",
        "6",
        "--no-video",
        "--record",
        "--out",
        str(tmp_path),
        "-q",
    ]
    assert main(args) == 0
    first = sorted(p.name for p in (tmp_path / "walk" / "color").iterdir())
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "already holds a recorded walk; give --overwrite" in err and len(err.splitlines()) == 1
    assert sorted(p.name for p in (tmp_path / "walk" / "color").iterdir()) == first
    assert main([*args, "--overwrite"]) == 0


def test_no_command_writes_into_the_walk_it_reads(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    walk = tmp_path / "walk"
    shutil.copytree(SAMPLE_WALK, walk)
    frame = walk / "color" / "000000.jpg"
    before = frame.read_bytes()
    assert main(["walk", "view", str(walk), "--out", str(frame)]) == 2
    assert frame.read_bytes() == before
    assert main(["profile", "try", str(walk), "--out", str(walk / "try"), "-q"]) == 2
    assert main(["run", "--walk", str(walk), "--out", str(walk), "--frames", "2", "-q"]) == 2
    assert "inside the walk" in capsys.readouterr().err
    assert not (walk / "try").exists() and not (walk / "cues.jsonl").exists()


def test_a_failed_try_leaves_the_earlier_run_whole(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "try"
    assert main(["profile", "try", str(SAMPLE_WALK), "--out", str(out), "--frames", "8", "-q"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    args = ["profile", "try", str(SAMPLE_WALK), "--out", str(out), "--model", str(junk), "-q"]
    assert main(args) == 2
    assert "junk.onnx: not a loadable ONNX model" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no leftovers


def test_an_empty_walk_is_one_clear_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from devices.frame import Intrinsics

    empty = tmp_path / "empty"
    with WalkWriter(
        empty,
        intrinsics=Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5),
        fps=15.0,
        camera=CameraInfo(profile="d435", model="test"),
    ):
        pass
    assert main(["profile", "try", str(empty), "--out", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "has no frames" in err and "Traceback" not in err


def test_a_live_walk_that_would_reach_nobody_does_not_start(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    args = ["run", "--camera", "glasses", "--profile", "haptic-only", "--out", str(tmp_path)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "only vibrates and no --haptics device is given" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "cues.jsonl").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["run", "--frames", "-5"],
        ["run", "--frames", "0"],
        ["synth", "--camera", "d435", "--fps", "-15", "--out", "x"],
        ["synth", "--camera", "d435", "--fps", "nan", "--out", "x"],
        ["synth", "--camera", "d435", "--size", "100000x100000", "--out", "x"],
        ["segment", "x.png", "--out", "o", "--threads", "0"],
        ["record", "--camera", "synthetic", "--out", "x", "--seconds", "-1"],
    ],
)
def test_numeric_options_out_of_range_are_one_line_errors(args: list[str], capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("assist") and "error: argument" in err[-1] and "Traceback" not in err


BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n"
    for i in range(20)
)


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b"\xff\xfe\x00binary", "not a text file"),
        (None, "is a folder"),
        (BOMB.encode(), "more than 100 aliases"),
    ],
)
def test_bad_yaml_is_one_line_naming_the_file(
    tmp_path: Path, capsys, content: bytes | None, problem: str
) -> None:  # type: ignore[no-untyped-def]
    profile = tmp_path / "anna.yaml"
    if content is None:
        profile.mkdir()
    else:
        profile.write_bytes(content)
    walk = tmp_path / "walk"
    shutil.copytree(SAMPLE_WALK, walk)
    meta = walk / "walk.yaml"
    meta.unlink()
    if content is None:
        meta.mkdir()
    else:
        meta.write_bytes(content)
    assert (
        main(
            [
                "profile",
                "try",
                str(SAMPLE_WALK),
                "--profile",
                str(profile),
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    assert main(["walk", "info", str(walk), "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(problem in line for line in err), err
    assert str(profile) in err[0] and str(meta) in err[1]


def _row(k: int, value: str) -> object:
    """A timestamps.csv edit: frame k's t_ns becomes `value`."""
    return lambda text: text.replace(
        f"\n{k},{text.splitlines()[k + 1].split(',')[1]}\n", f"\n{k},{value}\n", 1
    )


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (_row(1, "-5"), "t_ns -5 is out of range"),
        (_row(1, "nan"), "t_ns nan is out of range"),
        (_row(2, "1" + "0" * 30), "is out of range"),
        (_row(2, "66666667"), "timestamps must increase"),
    ],
)
def test_bad_timestamps_are_one_line_naming_the_row(
    tmp_path: Path, capsys, edit, problem: str
) -> None:  # type: ignore[no-untyped-def]
    walk = tmp_path / "walk"
    shutil.copytree(SAMPLE_WALK, walk)
    ts = walk / "timestamps.csv"
    ts.write_text(edit(ts.read_text()))
    assert main(["walk", "info", str(walk)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "timestamps.csv: line" in err[0] and problem in err[0], err


def test_a_nan_principal_point_is_refused(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    walk = tmp_path / "walk"
    shutil.copytree(SAMPLE_WALK, walk)
    meta = walk / "walk.yaml"
    text = meta.read_text()
    import re

    meta.write_text(re.sub(r"cx: [0-9.]+", "cx: .nan", text, count=1))
    assert main(["walk", "info", str(walk)]) == 2
    assert "'intrinsics.cx' = nan px is out of range" in capsys.readouterr().err


def test_record_on_a_full_disk_says_so_and_keeps_what_it_wrote(
    tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    import errno

    from devices.walk import Walk

    real = WalkWriter.write
    written = {"n": 0}

    def write(self: WalkWriter, frame: object) -> None:
        if written["n"] >= 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        written["n"] += 1
        real(self, frame)  # type: ignore[arg-type]

    monkeypatch.setattr(WalkWriter, "write", write)
    out = tmp_path / "walk"
    args = ["record", "--camera", "synthetic", "--frames", "12", "--out", str(out), "-q"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "recording stopped: disk full" in err[0], err
    assert len(Walk.open(out)) == 3  # the frames before the full disk are kept and readable


def test_replay_skips_count_as_faults_and_an_unreadable_walk_fails(
    tmp_path: Path, small_walk: Path
) -> None:
    import json

    walk = tmp_path / "w"
    shutil.copytree(small_walk, walk)
    colour = sorted((walk / "color").iterdir())
    for f in colour[1:3]:
        f.write_bytes(b"junk")
    out = tmp_path / "some"
    assert main(["run", "--walk", str(walk), "--fast", "--no-video", "--out", str(out), "-q"]) == 0
    latency = json.loads((out / "latency.json").read_text())
    assert latency["faults"]["corrupt_frames"] == 2 and latency["frames_captured"] == 4
    events = (out / "events.jsonl").read_text()
    assert events.count("corrupt frame skipped") == 2 and colour[1].name in events
    for f in colour:
        f.write_bytes(b"junk")
    out = tmp_path / "none"
    assert main(["run", "--walk", str(walk), "--fast", "--no-video", "--out", str(out), "-q"]) == 1
    assert json.loads((out / "latency.json").read_text())["faults"]["corrupt_frames"] == 6
