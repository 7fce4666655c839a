"""`assist bench --suite models` times every model, size and backend in shared rounds."""

import functools

import pytest

import app.bench.models as bench
from app.bench.models import run_models


def test_models_are_timed_in_the_same_rounds(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each round times every model once, so the ratio of two models' times shares the
    machine's moments (one model after the other would not)."""
    calls: list[int] = []
    real = bench.timed

    def recorded(fn, **kw):  # type: ignore[no-untyped-def]
        if isinstance(fn, functools.partial):  # a model's runner, not the GEMM peak's
            calls.append(id(fn))
        return real(fn, **kw)

    monkeypatch.setattr(bench, "timed", recorded)
    peak, entries = run_models(
        ["erfpsp-seq", "espnetv2-s1"],
        sizes=((64, 48),),
        backends=("ort-fp32",),
        progress=False,
        rounds=2,
    )
    assert [(e.model, e.backend, e.width, e.height) for e in entries] == [
        ("erfpsp-seq", "ort-fp32", 64, 48),
        ("espnetv2-s1", "ort-fp32", 64, 48),
    ]
    a, b = calls[0], calls[1]
    assert a != b and calls == [a, b, a, b]
    for e in entries:
        # at least 3 runs in each of the 2 rounds, at most 12
        assert 6 <= e.runs <= 24 and e.ms_median > 0 and e.gflops > 0
        assert 0 < e.peak_fraction == round(e.gflop_s / peak["peak_gflop_s"], 3)


def test_a_shipped_file_is_timed_as_it_is(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """An .onnx path is timed at its own input size, its graph as written; a missing one is
    refused naming it."""
    from assist.export import export_onnx
    from assist.models import create_model
    from assist.runtime import ModelMeta
    from devices.labels import load_label_set

    labels = load_label_set("assist")
    meta = ModelMeta(model="espnetv2-s1", label_set=labels, width=72, height=56)
    path = export_onnx(create_model("espnetv2-s1", len(labels.classes)), meta, tmp_path / "m.onnx")
    _, entries = run_models(
        [str(path), "erfpsp-seq"],
        sizes=((64, 48),),
        backends=("ort-fp32",),
        progress=False,
        rounds=1,
    )
    got = {(e.model, e.width, e.height) for e in entries}
    assert got == {(str(path), 72, 56), ("erfpsp-seq", 64, 48)}
    with pytest.raises(ValueError, match=r"no\.onnx"):
        run_models([str(tmp_path / "no.onnx")], sizes=((64, 48),), progress=False, rounds=1)
