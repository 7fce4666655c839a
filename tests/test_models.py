import json

import numpy as np
import pytest
import torch

from assist.export import export_onnx, load_checkpoint, quantize_int8, save_checkpoint
from assist.models import create_model, model_names
from assist.models.stats import count_macs, count_params
from assist.runtime import ModelError, ModelMeta, Segmenter, class_argmax
from devices.labels import load_label_set

LABELS = load_label_set("assist")

N = len(load_label_set().classes)


def realistic_bn(model: torch.nn.Module, seed: int = 0) -> torch.nn.Module:
    """Non-trivial BatchNorm statistics, so export must fold them correctly."""
    g = torch.Generator().manual_seed(seed)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.3, 0.3, generator=g)
            m.running_var.uniform_(0.5, 2.0, generator=g)
            m.weight.data.uniform_(0.5, 1.5, generator=g)
    return model.eval()


@pytest.mark.parametrize("name", model_names())
def test_output_matches_odd_input_sizes(name: str) -> None:
    model = create_model(name, N).eval()
    with torch.inference_mode():
        assert model(torch.randn(1, 3, 190, 250)).shape == (1, N, 190, 250)
        assert model(torch.randn(2, 3, 97, 131)).shape == (2, N, 97, 131)


@pytest.mark.parametrize("name", model_names())
def test_onnxruntime_matches_torch(name: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = realistic_bn(create_model(name, N))
    meta = ModelMeta(model=name, label_set=LABELS, width=125, height=95)
    seg = Segmenter(export_onnx(model, meta, tmp_path / "m.onnx"))
    x = np.random.default_rng(1).standard_normal((1, 3, 95, 125)).astype(np.float32)
    with torch.inference_mode():
        ref = model(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(seg.logits(x), ref, rtol=1e-3, atol=1e-5)


def _older_prelus(proto) -> None:  # type: ignore[no-untyped-def]
    """The PRelu of a trace written as the exports before the depthwise form did: Mul(x, a)
    and Max(x, a x) where every slope is at most 1, Min where every slope is at least 1."""
    from onnx import helper, numpy_helper

    from assist.export import PRELU_TAG

    inits = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    nodes = []
    for node in proto.graph.node:
        a = inits.get(node.input[1]) if node.op_type == "PRelu" else None
        if a is None or a.size == 1 or (a.min() < 1.0 < a.max()):
            nodes.append(node)
            continue
        name = node.name + PRELU_TAG
        op = "Max" if a.max() <= 1.0 else "Min"
        nodes.append(
            helper.make_node(
                "Mul", [node.input[0], node.input[1]], [name + "_ax"], name=name + "_ax"
            )
        )
        nodes.append(
            helper.make_node(op, [node.input[0], name + "_ax"], list(node.output), name=name)
        )
    del proto.graph.node[:]
    proto.graph.node.extend(nodes)


def test_prelus_export_as_the_faster_ops_they_equal(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import onnx

    from app.cli import main
    from assist.export import fast_prelus, trace_onnx
    from assist.models.espnetv2 import share_slopes
    from assist.models.reimport import restore_prelus

    torch.manual_seed(0)
    conv = torch.nn.Conv2d

    def prelu(c: int, lo: float, hi: float) -> torch.nn.PReLU:
        p = torch.nn.PReLU(c)
        with torch.no_grad():
            p.weight.copy_(torch.linspace(lo, hi, c))
        return p

    model = torch.nn.Sequential(
        conv(3, 8, 3, padding=1), prelu(8, -0.6, 1.0),  # per channel, every slope <= 1
        conv(8, 8, 1), prelu(8, 1.0, 1.6),  # every slope >= 1
        conv(8, 8, 1), prelu(8, -0.5, 1.5),  # both sides of 1
        conv(8, 8, 1), torch.nn.PReLU(1, init=-0.3),  # one slope: LeakyRelu
        conv(8, 8, 1), torch.nn.PReLU(1, init=-0.3),  # the same value: one shared initializer
        conv(8, N, 1),
    ).eval()  # fmt: skip
    meta = ModelMeta(model="erfpsp-seq", label_set=LABELS, width=32, height=24)

    def ops(path: object) -> list[int]:
        kinds = [n.op_type for n in onnx.load(str(path)).graph.node]
        return [kinds.count(k) for k in ("PRelu", "LeakyRelu", "Conv", "Relu", "Max", "Min")]

    # the three per-channel PRelu: two depthwise convolutions each, beside the model's six
    path = export_onnx(model, meta, tmp_path / "m.onnx")
    assert ops(path) == [0, 2, 12, 3, 0, 0]
    x = np.random.default_rng(2).standard_normal((1, 3, 24, 32)).astype(np.float32) * 3
    with torch.inference_mode():
        ref = model(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(Segmenter(path).logits(x), ref, rtol=1e-5, atol=1e-6)
    # the file keeps the slopes themselves: restored, the graph is the trace again
    plain = tmp_path / "plain.onnx"
    trace_onnx(model, 32, 24, str(plain))
    trace = onnx.load(str(plain))
    back = onnx.load(str(path))
    restore_prelus(back)
    kept = [[n.op_type for n in p.graph.node if n.op_type != "Identity"] for p in (back, trace)]
    assert kept[0] == kept[1]

    def slopes(graph: object) -> set[bytes]:
        return {
            onnx.numpy_helper.to_array(i).tobytes()
            for i in graph.initializer  # type: ignore[attr-defined]
            if list(i.dims) == [8, 1, 1]
        }

    assert len(slopes(back.graph)) == 3 and slopes(back.graph) == slopes(trace.graph)
    counts = fast_prelus(trace)
    assert counts == {"LeakyRelu": 2, "depthwise": 3, "PRelu": 0}
    # earlier files, rewritten in place by `assist export FILE.onnx`, are the same function:
    # a plain trace, an export in the older Max / Min form, and this form itself again
    older = tmp_path / "older.onnx"
    proto = onnx.load(str(plain))
    _older_prelus(proto)
    for file, graph in ((plain, onnx.load(str(plain))), (older, proto)):
        for key, value in meta.to_props().items():
            entry = graph.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.save(graph, str(file))
    assert ops(plain)[0] == 5 and ops(older)[4:] == [1, 1]
    for file in (plain, older, path):
        before = Segmenter(file).logits(x)
        assert main(["export", str(file), "--out", str(file)]) == 0
        assert ops(file) == [0, 2, 12, 3, 0, 0]
        np.testing.assert_allclose(Segmenter(file).logits(x), ref, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(Segmenter(file).logits(x), before, rtol=1e-5, atol=1e-6)
    # a new size is a new model (tests/test_reimport.py), never written in place
    assert main(["export", str(plain), "--out", str(plain), "--size", "64x48"]) == 2
    # the variant has no per-channel slope left, so its export has no PRelu at all
    variant = create_model("espnetv2-s2-ls", N)
    assert {m.num_parameters for m in variant.modules() if isinstance(m, torch.nn.PReLU)} == {1}
    one = share_slopes(torch.nn.Sequential(torch.nn.PReLU(4)))
    with torch.no_grad():
        assert float(one[0].weight) == pytest.approx(0.25)
    meta = ModelMeta(model="espnetv2-s2-ls", label_set=LABELS, width=64, height=48)
    variant_path = export_onnx(variant, meta, tmp_path / "v.onnx")
    ops = [n.op_type for n in onnx.load(str(variant_path)).graph.node]
    assert "PRelu" not in ops and ops.count("LeakyRelu") > 60


def test_registry_and_sizes_match_the_paper() -> None:
    with pytest.raises(ValueError, match="unknown model 'erfnet'; valid names: erfpsp-seq"):
        create_model("erfnet", N)
    seq = create_model("erfpsp-seq", 28)
    assert count_params(seq) == pytest.approx(2.49e6, rel=0.01)
    assert count_macs(seq, 320, 240) == pytest.approx(3.9e9, rel=0.02)
    assert count_params(create_model("erfpsp-hier3x3", 28)) == pytest.approx(2.10e6, rel=0.01)
    assert count_params(create_model("erfpsp-hier4x2", 28)) == pytest.approx(1.90e6, rel=0.01)


def test_roles_come_from_the_onnx_metadata(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = create_model("enet", N).eval()
    path = export_onnx(
        model, ModelMeta(model="enet", label_set=LABELS, width=64, height=48), tmp_path / "m.onnx"
    )
    seg = Segmenter(path)
    assert seg.meta.model == "enet" and (seg.meta.width, seg.meta.height) == (64, 48)
    assert [(c.name, c.role, c.color) for c in seg.labels.classes] == [
        (c.name, c.role, c.color) for c in LABELS.classes
    ]
    rgb = np.random.default_rng(0).integers(0, 255, (75, 101, 3), dtype=np.uint8)
    out = seg.segment_image(rgb)
    assert out.classes.shape == (75, 101) and out.classes.dtype == np.uint8
    trav = np.isin(out.classes, LABELS.role_ids("traversable"))
    assert np.array_equal(out.traversable, trav)
    assert np.array_equal(out.obstacle, np.isin(out.classes, LABELS.role_ids("obstacle")))
    conf = Segmenter(path, confidence=True).segment_image(rgb).confidence
    assert conf is not None and conf.shape == (75, 101) and conf.min() > 0.0 and conf.max() <= 1.0
    # warm-up runs the model itself, on the model's input size, and changes no result
    shapes: list[tuple[int, ...]] = []
    run = seg.session.run

    def counted(out, feed):  # type: ignore[no-untyped-def]
        shapes.append(next(iter(feed.values())).shape)
        return run(out, feed)

    seg.session.run = counted  # type: ignore[method-assign]
    seg.warm_up(2)
    assert shapes == [(1, 3, 48, 64)] * 2
    assert np.array_equal(seg.segment_image(rgb).classes, out.classes)


def test_onnxruntime_threads_spin_as_asked(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = create_model("enet", N).eval()
    meta = ModelMeta(model="enet", label_set=LABELS, width=64, height=48)
    path = export_onnx(model, meta, tmp_path / "m.onnx")

    def entry(seg: Segmenter, key: str) -> str | None:
        try:
            return str(seg.session.get_session_options().get_session_config_entry(key))
        except RuntimeError:  # onnxruntime's answer for a key never set: its default
            return None

    stop, allow = "session.force_spinning_stop", "session.intra_op.allow_spinning"
    always, within, never = (Segmenter(path, spin=s) for s in (True, "run", False))
    assert (entry(always, stop), entry(always, allow)) == (None, None)
    assert (entry(within, stop), entry(within, allow)) == ("1", None)  # spins, stops at the end
    assert (entry(never, stop), entry(never, allow)) == (None, "0")


def test_the_calm_session_never_spins_and_segments_alike(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = create_model("enet", N).eval()
    meta = ModelMeta(model="enet", label_set=LABELS, width=64, height=48)
    seg = Segmenter(export_onnx(model, meta, tmp_path / "m.onnx"), spin="run")
    rgb = np.random.default_rng(3).integers(0, 255, (48, 64, 3), np.uint8)
    seg.calm = True  # no calm session yet: the calls run on the session there is
    plain = seg.segment_image(rgb).classes
    seg.add_calm_session()
    calm_session = seg._calm_session
    seg.add_calm_session()  # opened once
    assert calm_session is not None and seg._calm_session is calm_session
    options = calm_session.get_session_options()
    assert options.get_session_config_entry("session.intra_op.allow_spinning") == "0"
    ran: list[str] = []
    for name, session in (("spinning", seg.session), ("calm", calm_session)):
        run = session.run

        def counted(out, feed, name=name, run=run):  # type: ignore[no-untyped-def]
            ran.append(name)
            return run(out, feed)

        session.run = counted
    assert np.array_equal(seg.segment_image(rgb).classes, plain)
    seg.calm = False
    assert np.array_equal(seg.segment_image(rgb).classes, plain)
    assert ran == ["calm", "spinning"]


def test_bad_model_files(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ModelError, match="model file not found"):
        Segmenter(tmp_path / "none.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x08\x01garbage" * 50)
    with pytest.raises(ModelError, match=r"junk.onnx: not a loadable ONNX model"):
        Segmenter(junk)
    import onnx
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("Relu", ["image"], ["logits"])],
        "g",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, 4, 4])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3, 4, 4])],
    )
    onnx.save(
        helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]),
        str(tmp_path / "plain.onnx"),
    )
    with pytest.raises(ModelError, match="no assist metadata"):
        Segmenter(tmp_path / "plain.onnx")


def test_checkpoint_round_trip_is_weights_only(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = realistic_bn(create_model("erfpsp-hier3x3", N))
    meta = ModelMeta(model="erfpsp-hier3x3", label_set=LABELS, width=160, height=120)
    save_checkpoint(tmp_path / "c.pt", model, meta, epoch=3)
    ck = load_checkpoint(tmp_path / "c.pt")
    assert ck.state["epoch"] == 3 and ck.meta.width == 160
    x = torch.randn(1, 3, 64, 80)
    with torch.inference_mode():
        assert torch.equal(ck.model(x), model(x))
    torch.save({"format": "other"}, tmp_path / "x.pt")
    with pytest.raises(ModelError, match="not an assist checkpoint"):
        load_checkpoint(tmp_path / "x.pt")
    (tmp_path / "y.pt").write_bytes(b"nope")
    with pytest.raises(ModelError, match="not a readable torch checkpoint"):
        load_checkpoint(tmp_path / "y.pt")


def test_int8_keeps_metadata_and_tracks_fp32(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = realistic_bn(create_model("erfpsp-seq", N))
    meta = ModelMeta(model="erfpsp-seq", label_set=LABELS, width=96, height=72)
    fp32 = Segmenter(export_onnx(model, meta, tmp_path / "m.onnx"))
    rng = np.random.default_rng(0)
    calib = [rng.standard_normal((1, 3, 72, 96)).astype(np.float32) for _ in range(4)]
    int8 = Segmenter(quantize_int8(tmp_path / "m.onnx", tmp_path / "q.onnx", calib))
    assert int8.meta.model == "erfpsp-seq" and int8.labels.names == LABELS.names
    x = calib[0]
    a, b = fp32.logits(x), int8.logits(x)
    assert np.corrcoef(a.ravel(), b.ravel())[0, 1] > 0.9


def test_class_argmax_is_numpys_argmax_ties_included() -> None:
    rng = np.random.default_rng(3)
    logits = rng.normal(size=(28, 37, 53)).astype(np.float32)
    logits[5, :10] = logits[2, :10] = 9.0  # ties: the first class wins, as in numpy
    logits[27, 20:] = 99.0
    got = class_argmax(logits)
    assert got.dtype == np.uint8
    assert np.array_equal(got, logits.argmax(axis=0))


@pytest.mark.parametrize("h,w", [(30, 40), (24, 32), (17, 23), (8, 8)])
def test_psp_bin_average_is_ceil_mode_pooling(h: int, w: int) -> None:
    from assist.models.erfpspnet import _bin_average

    x = torch.randn(1, 5, h, w)
    for bins in (1, 2, 4, 8):
        k = (-(-h // bins), -(-w // bins))
        ref = torch.nn.functional.avg_pool2d(x, k, stride=k, ceil_mode=True)
        assert torch.allclose(_bin_average(x, h, w, bins), ref, atol=1e-6)


def test_a_model_that_outputs_nan_is_not_trusted(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = create_model("erfpsp-seq", N).eval()
    with torch.no_grad():
        model.decoder.classifier.bias[3] = float("nan")
    seg = Segmenter(
        export_onnx(model, ModelMeta("erfpsp-seq", LABELS, 64, 48), tmp_path / "nan.onnx")
    )
    with pytest.raises(ModelError, match=r"nan.onnx: non-finite output on this frame"):
        seg.segment_image(np.zeros((48, 64, 3), np.uint8))


def test_metadata_that_contradicts_the_graph_is_refused_at_load(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import onnx

    path = export_onnx(
        create_model("enet", N).eval(), ModelMeta("enet", LABELS, 64, 48), tmp_path / "m.onnx"
    )
    three = load_label_set("assist")
    proto = onnx.load(str(path))
    fewer = ModelMeta("enet", three, 64, 48).to_props()
    classes = json.loads(fewer["assist.classes"])[:3]
    for p in proto.metadata_props:
        if p.key == "assist.classes":
            p.value = json.dumps(classes)
    onnx.save(proto, str(tmp_path / "classes.onnx"))
    with pytest.raises(
        ModelError, match=r"classes.onnx: the graph outputs .* its metadata lists 3 classes"
    ):
        Segmenter(tmp_path / "classes.onnx")
    for p in proto.metadata_props:
        if p.key == "assist.classes":
            p.value = json.dumps(json.loads(fewer["assist.classes"]))
        if p.key == "assist.input":
            p.value = json.dumps({**json.loads(p.value), "width": 320, "height": 240})
    onnx.save(proto, str(tmp_path / "size.onnx"))
    with pytest.raises(
        ModelError,
        match=r"size.onnx: the graph's input is \[1, 3, 48, 64\], its metadata says 1x3x240x320",
    ):
        Segmenter(tmp_path / "size.onnx")


def test_export_parity_forgives_a_tie_but_not_a_decided_flip() -> None:
    from assist.export import parity

    ref = np.zeros((1, 3, 2, 2), np.float32)
    ref[0, 0] = 5.0  # class 0 wins by 5 everywhere...
    ref[0, 1, 0, 0] = 5.0 - 1e-5  # ...but at one pixel classes 0 and 1 tie within tolerance
    got = ref.copy()
    got[0, 1, 0, 0] += 2e-5  # the tie falls the other way: not an export bug
    assert parity(ref, got).ok and parity(ref, got).agree == 0.75
    flipped = ref.copy()
    flipped[0, 2, 1, 1] = 6.0  # a decided pixel changes class: a bug
    assert not parity(ref, flipped).ok
    assert not parity(ref, ref + 0.01).ok  # off by more than 0.01 % of the range
