"""Test-time augmentation: a model run at several scales of its input and mirrored, as one model.

An offline teacher need not be fast, and a segmentation network's errors differ from one scale
of the image to another (a pole is a few pixels wide at one, a sidewalk is seen whole at
another) and between an image and its mirror. `ViewAveraged` wraps a model so that one
forward pass runs it on every view, brings each view's logits back to the input's size (and a
mirrored view back to the right way round), and averages the class probabilities. It returns
the log of that average, so its softmax is the averaged distribution and its argmax the class
the views agree on most: `assist export --tta` writes it as an ordinary assist model that
`assist eval` and `assist teach` run as they run any other.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

#: Views are sized in whole multiples of this many pixels, as the networks' early strides divide.
STEP = 8

#: The least averaged probability, so that its log stays finite.
FLOOR = 1e-30


def view_size(height: int, width: int, scale: float) -> tuple[int, int]:
    """The (height, width) of the view at `scale`: the input's own at 1, else the input's
    scaled and rounded to a multiple of `STEP`, at least `STEP`."""
    if scale == 1:
        return height, width
    h, w = (max(STEP, round(side * scale / STEP) * STEP) for side in (height, width))
    return h, w


class ViewAveraged(nn.Module):
    """`model` at each of `scales` of the input, and mirrored where `flip`, probabilities averaged.

    The wrapped model must map an NCHW image to NCHW logits at any input size (every model in
    the registry does); its output is resized to the input's size with bilinear interpolation.
    """

    def __init__(self, model: nn.Module, scales: list[float], flip: bool = True) -> None:
        super().__init__()
        if not scales or any(s <= 0 for s in scales):
            raise ValueError(f"test-time scales {scales}: expected one or more positive factors")
        self.model = model
        self.scales = [float(s) for s in scales]
        self.flip = flip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = int(x.shape[-2]), int(x.shape[-1])
        total: torch.Tensor | None = None
        for s in self.scales:
            size = view_size(h, w, s)
            view = (
                x
                if size == (h, w)
                else F.interpolate(x, size=size, mode="bilinear", align_corners=False)
            )
            for mirrored in (False, True) if self.flip else (False,):
                y = self.model(view.flip(-1) if mirrored else view)
                if mirrored:
                    y = y.flip(-1)
                if tuple(y.shape[-2:]) != (h, w):
                    y = F.interpolate(y, size=(h, w), mode="bilinear", align_corners=False)
                p = y.float().softmax(1)
                total = p if total is None else total + p
        assert total is not None
        views = len(self.scales) * (2 if self.flip else 1)
        # a probability that underflowed to 0 would give -inf, which the runtime rejects
        return torch.log((total / views).clamp_min(FLOOR))

    def describe(self) -> dict[str, object]:
        """What the export records in the model's metadata (`assist.extra["tta"]`)."""
        return {"scales": self.scales, "flip": self.flip}
