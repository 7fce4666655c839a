"""A generator of malformed inputs: broken walks, profiles and models, and CLI misuse.

Each case is a function that builds its bad input under a scratch folder and returns a `Case`:
the command line to run, the file the one-line error must name, the words it must contain, and
the folders whose contents must come out unchanged (nothing already recorded may be lost).
`tests/test_badinput.py` runs every case through `app.cli.main`.
"""

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from app.cli import SAMPLE_WALK

MODEL = Path(__file__).resolve().parents[1] / "config" / "models" / "default.onnx"

BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 9) + "]\n"
    for i in range(20)
)


@dataclass
class Case:
    """A command line that must fail with exit 2 and one line naming `names` and `problem`.

    Where the right answer is to go on and note the problem (a bad frame is skipped, as a live
    camera's would be), `noted` says where the note must be: "stdout", or a file under the
    scratch folder; then the exit status is `rc`.
    """

    argv: list[str]
    names: str
    problem: str
    keep: list[Path] = field(default_factory=list)
    noted: str | None = None
    rc: int = 2


Builder = Callable[[Path], Case]
CASES: dict[str, Builder] = {}


def case(name: str) -> Callable[[Builder], Builder]:
    def register(fn: Builder) -> Builder:
        CASES[name] = fn
        return fn

    return register


def _walk(tmp: Path) -> Path:
    walk = tmp / "walk"
    shutil.copytree(SAMPLE_WALK, walk)
    return walk


# What reads a walk: each walk defect is tried on one of these (the check is shared, the
# commands differ in what they do before and after it).
def _info(walk: Path, tmp: Path) -> list[str]:
    return ["walk", "info", str(walk)]


def _run(walk: Path, tmp: Path) -> list[str]:
    return ["run", "--walk", str(walk), "--out", str(tmp / "out"), "--frames", "3", "-q"]


def _try(walk: Path, tmp: Path) -> list[str]:
    return ["profile", "try", str(walk), "--out", str(tmp / "out"), "--frames", "3", "-q"]


def _view(walk: Path, tmp: Path) -> list[str]:
    return ["walk", "view", str(walk), "--out", str(tmp / "sheet.png")]


READERS = {"info": _info, "run": _run, "try": _try, "view": _view}


# Where a reader that goes on past a bad frame notes it.
NOTED = {"info": "stdout", "run": "out/events.jsonl", "try": "out/stats.json"}


def _walk_case(
    name: str,
    file: str,
    problem: str,
    edit: Callable[[Path], None],
    readers: str,
    skipped: bool = False,
) -> None:
    """Register `edit` (applied to a copy of the sample walk) once per reader named. A
    `skipped` defect is one the readers go past, noting it, instead of refusing the walk."""
    for r in readers.split():

        def build(tmp: Path, r: str = r) -> Case:
            walk = _walk(tmp)
            edit(walk)
            argv = READERS[r](walk, tmp)
            if skipped:
                return Case(argv, file, problem, [walk], noted=NOTED[r], rc=0)
            return Case(argv, str(walk / file), problem, [walk])

        CASES[f"walk-{name}-{r}"] = build


def _yaml_edit(old: str, new: str) -> Callable[[Path], None]:
    def edit(walk: Path) -> None:
        p = walk / "walk.yaml"
        text = p.read_text()
        assert old in text, old
        p.write_text(text.replace(old, new, 1))

    return edit


def _write(rel: str, data: bytes | None) -> Callable[[Path], None]:
    """Replace a walk file by `data`, by a folder (None) or remove it (b"-")."""

    def edit(walk: Path) -> None:
        p = walk / rel
        p.unlink()
        if data is None:
            p.mkdir()
        elif data != b"-":
            p.write_bytes(data)

    return edit


def _csv_cell(rel: str, row: int, col: int, value: str) -> Callable[[Path], None]:
    def edit(walk: Path) -> None:
        p = walk / rel
        lines = p.read_text().splitlines()
        cells = lines[row + 1].split(",")
        cells[col] = value
        lines[row + 1] = ",".join(cells)
        p.write_text("\n".join(lines) + "\n")

    return edit


def _truncate(rel: str) -> Callable[[Path], None]:
    def edit(walk: Path) -> None:
        p = walk / rel
        p.write_bytes(p.read_bytes()[:500])

    return edit


def _small_png(rel: str) -> Callable[[Path], None]:
    def edit(walk: Path) -> None:
        import cv2
        import numpy as np

        cv2.imwrite(str(walk / rel), np.zeros((10, 10), np.uint16))

    return edit


def _label_ids(walk: Path) -> None:
    import cv2
    import numpy as np

    cv2.imwrite(str(walk / "labels" / "000004.png"), np.full((240, 320), 200, np.uint8))


def _frame(kind: str) -> Callable[[Path], None]:
    def edit(walk: Path) -> None:
        p = walk / "color" / "000001.jpg"
        p.unlink()
        if kind == "zero":
            p.symlink_to("/dev/zero")
        elif kind == "fifo":
            os.mkfifo(p)
        elif kind == "outside":
            (walk.parent / "elsewhere.jpg").write_bytes(
                (walk / "color" / "000000.jpg").read_bytes()
            )
            p.symlink_to(walk.parent / "elsewhere.jpg")

    return edit


_walk_case(
    "yaml-binary",
    "walk.yaml",
    "not a text file",
    _write("walk.yaml", b"\xff\xfe\x00bin"),
    "info run",
)
_walk_case("yaml-folder", "walk.yaml", "is a folder", _write("walk.yaml", None), "info try")
_walk_case("yaml-missing", "walk.yaml", "missing", _write("walk.yaml", b"-"), "info run view")
_walk_case(
    "yaml-bomb", "walk.yaml", "more than 100 aliases", _write("walk.yaml", BOMB.encode()), "info"
)
_walk_case(
    "yaml-list", "walk.yaml", "expected a mapping", _write("walk.yaml", b"- 1\n- 2\n"), "info run"
)
_walk_case("yaml-empty", "walk.yaml", "expected a mapping", _write("walk.yaml", b""), "try")
_walk_case(
    "yaml-syntax", "walk.yaml", "not valid YAML", _write("walk.yaml", b"camera: [\n"), "info"
)
_walk_case(
    "format", "walk.yaml", "format", _yaml_edit("assist-walk/1", "assist-walk/9"), "info run"
)
_walk_case(
    "fx-text", "walk.yaml", "fx", _yaml_edit("fx: 167.72322586603588", "fx: wide"), "info try"
)
_walk_case("fx-negative", "walk.yaml", "fx", _yaml_edit("fx: 167.72322586603588", "fx: -3"), "run")
_walk_case("cx-nan", "walk.yaml", "cx", _yaml_edit("cx: 159.5", "cx: .nan"), "info run")
_walk_case("cy-inf", "walk.yaml", "cy", _yaml_edit("cy: 119.5", "cy: .inf"), "try")
_walk_case("width-zero", "walk.yaml", "width", _yaml_edit("width: 320", "width: 0"), "info")
_walk_case("fps-negative", "walk.yaml", "fps", _yaml_edit("fps: 15.0", "fps: -15"), "info run")
_walk_case("frames-text", "walk.yaml", "frames", _yaml_edit("frames: 105", "frames: many"), "info")
_walk_case(
    "labels-unknown",
    "walk.yaml",
    "is not one this install ships",
    _yaml_edit("labels: assist", "labels: nosuch"),
    "info",
    True,
)
_walk_case("depth-unit", "walk.yaml", "unit", _yaml_edit("unit: mm", "unit: furlong"), "info")
_walk_case(
    "ts-missing", "timestamps.csv", "timestamps.csv", _write("timestamps.csv", b"-"), "info run"
)
_walk_case(
    "ts-binary",
    "timestamps.csv",
    "not a text file",
    _write("timestamps.csv", b"\xff\xfe\x00"),
    "info",
)
_walk_case(
    "ts-header", "timestamps.csv", "header", _write("timestamps.csv", b"when,what\n0,0\n"), "info"
)
_walk_case(
    "ts-text",
    "timestamps.csv",
    "not a number",
    _csv_cell("timestamps.csv", 3, 1, "soon"),
    "info try",
)
_walk_case(
    "ts-negative", "timestamps.csv", "out of range", _csv_cell("timestamps.csv", 1, 1, "-5"), "run"
)
_walk_case(
    "ts-huge",
    "timestamps.csv",
    "out of range",
    _csv_cell("timestamps.csv", 2, 1, "1" + "0" * 30),
    "run try",
)
_walk_case(
    "ts-backwards",
    "timestamps.csv",
    "timestamps must increase",
    _csv_cell("timestamps.csv", 2, 1, "66666667"),
    "info run",
)
_walk_case("imu-nan", "imu.csv", "nan", _csv_cell("imu.csv", 4, 3, "nan"), "info run")
_walk_case("imu-inf", "imu.csv", "inf", _csv_cell("imu.csv", 4, 4, "inf"), "try")
_walk_case("imu-text", "imu.csv", "not a number", _csv_cell("imu.csv", 4, 2, "down"), "info")
_walk_case("poses-nan", "poses.csv", "not finite", _csv_cell("poses.csv", 2, 3, "nan"), "info")
_walk_case(
    "frame-devzero", "color/000001.jpg", "not a regular file", _frame("zero"), "info run", True
)
_walk_case("frame-fifo", "color/000001.jpg", "not a regular file", _frame("fifo"), "info try", True)
_walk_case(
    "frame-outside", "color/000001.jpg", "outside the walk", _frame("outside"), "info run", True
)
_walk_case(
    "frame-truncated",
    "color/000002.jpg",
    "truncated JPEG",
    _truncate("color/000002.jpg"),
    "run try",
    True,
)
_walk_case(
    "depth-size", "depth/000003.png", "image is", _small_png("depth/000003.png"), "info run", True
)
_walk_case("label-ids", "labels/000004.png", "not in label set", _label_ids, "info", True)


def _zero_gravity(walk: Path) -> None:
    p = walk / "imu.csv"
    lines = p.read_text().splitlines()
    cells = lines[5].split(",")
    cells[2:5] = ["0", "0", "0"]
    lines[5] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")


_walk_case("imu-zero", "imu.csv", "gravity", _zero_gravity, "info run")


# Feedback profiles, through `profile try` and `run`.
def _profile_case(name: str, content: bytes | None, problem: str, command: str) -> None:
    def build(tmp: Path) -> Case:
        p = tmp / "anna.yaml"
        if content is None:
            p.mkdir()
        elif content != b"-":
            p.write_bytes(content)
        if command == "try":
            argv = ["profile", "try", str(SAMPLE_WALK), "--out", str(tmp / "out"), "-q"]
        else:
            argv = ["run", "--fast", "--frames", "3", "--out", str(tmp / "out"), "-q"]
        return Case([*argv, "--profile", str(p)], str(p), problem)

    CASES[f"profile-{name}-{command}"] = build


_profile_case("binary", b"\xff\xfe\x00bin", "not a text file", "try")
_profile_case("folder", None, "is a folder", "run")
_profile_case("missing", b"-", "not found", "try")
_profile_case("bomb", BOMB.encode(), "more than 100 aliases", "run")
_profile_case("list", b"- 1\n", "expected a mapping", "try")
_profile_case("no-name", b"volume_db: -3\n", "name", "try")
_profile_case("unknown-field", b"name: anna\nloudness: 11\n", "loudness", "try")
_profile_case("unknown-section", b"name: anna\nlasers: {power: 3}\n", "lasers", "run")
_profile_case("range", b"name: anna\nintervals: {direction_s: -4}\n", "direction_s", "try")
_profile_case("type", b"name: anna\nintervals: {direction_s: soon}\n", "direction_s", "run")
_profile_case("nan", b"name: anna\nintervals: {direction_s: .nan}\n", "direction_s", "try")
_profile_case("volume", b"name: anna\nvolume_db: 1000\n", "volume_db", "run")
_profile_case("style", b"name: anna\ndirection_style: compass\n", "direction_style", "try")


# Segmentation models, through `segment`, `profile try` and `run`.
def _model_argv(command: str, model: Path, tmp: Path) -> list[str]:
    if command == "segment":
        img = SAMPLE_WALK / "color" / "000000.jpg"
        return ["segment", str(img), "--out", str(tmp / "out"), "--model", str(model), "-q"]
    if command == "try":
        return [
            "profile",
            "try",
            str(SAMPLE_WALK),
            "--out",
            str(tmp / "out"),
            "--model",
            str(model),
            "-q",
        ]
    return [
        "run",
        "--fast",
        "--frames",
        "3",
        "--out",
        str(tmp / "out"),
        "--model",
        str(model),
        "-q",
    ]


def _model_case(name: str, make: Callable[[Path], None], problem: str, commands: str) -> None:
    for c in commands.split():

        def build(tmp: Path, c: str = c) -> Case:
            m = tmp / "model.onnx"
            make(m)
            return Case(_model_argv(c, m, tmp), str(m), problem)

        CASES[f"model-{name}-{c}"] = build


def _bytes(data: bytes) -> Callable[[Path], None]:
    return lambda p: p.write_bytes(data)


def _meta(edit: Callable[[dict[str, str]], None]) -> Callable[[Path], None]:
    """The shipped model with its assist.* metadata edited."""

    def make(p: Path) -> None:
        import onnx

        proto = onnx.load(str(MODEL))
        props = {q.key: q.value for q in proto.metadata_props}
        edit(props)
        del proto.metadata_props[:]
        for k, v in props.items():
            proto.metadata_props.add(key=k, value=v)
        onnx.save(proto, str(p))

    return make


def _fewer_classes(props: dict[str, str]) -> None:
    props["assist.classes"] = json.dumps(json.loads(props["assist.classes"])[:3])


def _other_size(props: dict[str, str]) -> None:
    props["assist.input"] = json.dumps({**json.loads(props["assist.input"]), "width": 640})


def _no_meta(props: dict[str, str]) -> None:
    for k in [k for k in props if k.startswith("assist.")]:
        del props[k]


def _bad_json(props: dict[str, str]) -> None:
    props["assist.input"] = "{width"


_model_case("junk", _bytes(b"not a model"), "not a loadable ONNX model", "segment try run")
_model_case("empty", _bytes(b""), "not a loadable ONNX model", "segment run")
_model_case("missing", lambda p: None, "not found", "segment try")
_model_case("folder", lambda p: p.mkdir(), "is a folder", "segment run")
_model_case("classes", _meta(_fewer_classes), "its metadata lists 3 classes", "segment run")
_model_case("size", _meta(_other_size), "its metadata says", "try")
_model_case("no-meta", _meta(_no_meta), "assist", "segment")
_model_case("meta-json", _meta(_bad_json), "assist.input", "run")


# Where outputs go.
@case("out-under-a-file")
def _out_under_file(tmp: Path) -> Case:
    f = tmp / "notes.txt"
    f.write_text("keep me")
    out = f / "out"
    return Case(["profile", "try", str(SAMPLE_WALK), "--out", str(out), "-q"], str(out), "", [tmp])


@case("out-in-sys")
def _out_in_sys(tmp: Path) -> Case:
    out = Path("/sys/assist-out")
    return Case(["run", "--fast", "--frames", "3", "--out", str(out), "-q"], str(out), "")


@case("segment-out-in-proc")
def _segment_out_in_proc(tmp: Path) -> Case:
    out = Path("/proc/assist-out")
    img = SAMPLE_WALK / "color" / "000000.jpg"
    return Case(["segment", str(img), "--out", str(out), "-q"], str(out), "")


@case("view-out-txt")
def _view_out_txt(tmp: Path) -> Case:
    out = tmp / "sheet.txt"
    return Case(["walk", "view", str(SAMPLE_WALK), "--out", str(out)], str(out), ".png")


@case("view-out-into-walk")
def _view_out_into_walk(tmp: Path) -> Case:
    walk = _walk(tmp)
    out = walk / "color" / "000000.jpg"
    return Case(["walk", "view", str(walk), "--out", str(out)], str(out), "inside the walk", [walk])


@case("record-into-a-walk")
def _record_into_walk(tmp: Path) -> Case:
    walk = _walk(tmp)
    argv = ["record", "--camera", "synthetic", "--out", str(walk), "--seconds", "1", "-q"]
    return Case(argv, str(walk), "", [walk])


@case("segment-input-missing")
def _segment_missing(tmp: Path) -> Case:
    img = tmp / "nothing.png"
    return Case(["segment", str(img), "--out", str(tmp / "out"), "-q"], str(img), "")


@case("segment-input-not-an-image")
def _segment_not_image(tmp: Path) -> Case:
    img = tmp / "photo.png"
    img.write_bytes(b"\x89PNG broken")
    return Case(["segment", str(img), "--out", str(tmp / "out"), "-q"], str(img), "")


@case("eval-data-missing")
def _eval_missing(tmp: Path) -> Case:
    root = tmp / "camvid"
    argv = ["eval", "--model", str(MODEL), "--data", f"camvid:{root}:val"]
    return Case(argv, str(root), "")


@case("eval-walk-bad")
def _eval_walk_bad(tmp: Path) -> Case:
    walk = _walk(tmp)
    _csv_cell("timestamps.csv", 2, 1, "66666667")(walk)
    argv = ["eval", "--model", str(MODEL), "--data", f"walks:{walk}"]
    return Case(argv, str(walk / "timestamps.csv"), "timestamps must increase", [walk])


@case("train-config-bad")
def _train_config_bad(tmp: Path) -> Case:
    cfg = tmp / "recipe.yaml"
    cfg.write_text("model: erfpsp-seq\nbatch_size: -3\n")
    return Case(["train", "--config", str(cfg), "--out", str(tmp / "run")], str(cfg), "batch_size")


@case("export-junk-checkpoint")
def _export_junk(tmp: Path) -> Case:
    ck = tmp / "best.pt"
    ck.write_bytes(b"not a checkpoint")
    return Case(["export", str(ck), "--out", str(tmp / "m.onnx")], str(ck), "")


@case("calibrate-no-images")
def _calibrate_none(tmp: Path) -> Case:
    d = tmp / "views"
    d.mkdir()
    argv = [
        "calibrate",
        str(d),
        "--board",
        "9x6",
        "--square-mm",
        "25",
        "--out",
        str(tmp / "c.yaml"),
    ]
    return Case(argv, str(d), "")


@case("import-junk")
def _import_junk(tmp: Path) -> Case:
    src = tmp / "walk.mcap"
    src.write_bytes(b"\x89MCAP0\r\n garbage")
    return Case(["walk", "import", str(src), "--out", str(tmp / "w")], str(src), "")
