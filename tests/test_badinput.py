"""Every malformed input of the corpus (tests/badinput.py) is one line naming the file and the
problem, exit 2, no traceback, and nothing already recorded is changed."""

import hashlib
from pathlib import Path

import pytest

from app.cli import main
from tests.badinput import CASES


def _tree(root: Path) -> dict[str, str]:
    """Every entry under `root`, its kind and (for a regular file) a digest of its bytes."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            out[rel] = "link:" + str(p.readlink())
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[rel] = "dir" if p.is_dir() else "other"
    return out


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_one_line_and_loses_nothing(name: str, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    case = CASES[name](tmp_path)
    before = {str(k): _tree(k) for k in case.keep}
    capsys.readouterr()
    try:
        rc = main(case.argv)
    except SystemExit as e:  # argparse's own errors
        rc = e.code
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert rc == case.rc, (rc, err)
    assert "Traceback" not in captured.err, err
    if case.noted is None:
        assert len(err) == 1, err
        assert case.names in err[0] and case.problem in err[0], err[0]
    else:  # gone past, and noted where the user (or the log) will see it
        text = captured.out if case.noted == "stdout" else (tmp_path / case.noted).read_text()
        assert any(case.names in line and case.problem in line for line in text.splitlines()), text[
            -2000:
        ]
    assert {str(k): _tree(k) for k in case.keep} == before
