import subprocess
import sys
import textwrap
from pathlib import Path

import torch

from assist.export import export_onnx
from assist.models import create_model
from assist.runtime import ModelMeta
from devices.labels import load_label_set

NO_TORCH = textwrap.dedent("""
    import sys
    sys.modules["torch"] = None  # any `import torch` now raises ImportError
    import numpy as np
    import assist.runtime
    seg = assist.runtime.Segmenter(sys.argv[1])
    out = seg.segment_image(np.zeros((60, 80, 3), np.uint8))
    assert out.classes.shape == (60, 80)
    assert "torch" not in [m for m in sys.modules if sys.modules[m] is not None]
    print("ok", seg.meta.model)
""")

N = len(load_label_set().classes)


def test_runtime_imports_and_runs_without_torch(tmp_path: Path) -> None:
    model = create_model("enet", N).eval()
    with torch.inference_mode():
        path = export_onnx(
            model,
            ModelMeta(model="enet", label_set=load_label_set(), width=64, height=48),
            tmp_path / "m.onnx",
        )
    out = subprocess.run(
        [sys.executable, "-c", NO_TORCH, str(path)], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok enet"
