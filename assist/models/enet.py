"""ENet (Paszke et al. 2016), the paper's efficient baseline, from scratch.

Deviations that keep every input size working: downsampling projections are 3x3 stride 2
(ceil sizes, like the paired max-pool in ceil mode) instead of 2x2, and max-unpooling is done
with a scatter into the pre-pool size (exports to ONNX, unlike max_unpool2d).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _bn_prelu(c: int) -> list[nn.Module]:
    return [nn.BatchNorm2d(c, eps=1e-3), nn.PReLU(c)]


class Initial(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.conv = nn.Conv2d(3, 13, 3, stride=2, padding=1, bias=False)
        self.pool = nn.MaxPool2d(2, stride=2, ceil_mode=True)
        self.post = nn.Sequential(*_bn_prelu(16))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.post(torch.cat([self.conv(x), self.pool(x)], 1))
        return out


class Bottleneck(nn.Module):
    """Regular, dilated or asymmetric bottleneck; with `down`, also returns the pool indices."""

    def __init__(
        self,
        c_in: int,
        c_out: int,
        kind: str = "regular",
        dilation: int = 1,
        dropout: float = 0.1,
        down: bool = False,
    ) -> None:
        super().__init__()
        mid = c_in // 4
        self.down = down
        self.c_pad = c_out - c_in
        proj = nn.Conv2d(
            c_in,
            mid,
            3 if down else 1,
            stride=2 if down else 1,
            padding=1 if down else 0,
            bias=False,
        )
        if kind == "asymmetric":
            main: list[nn.Module] = [
                nn.Conv2d(mid, mid, (5, 1), padding=(2, 0), bias=False),
                nn.Conv2d(mid, mid, (1, 5), padding=(0, 2), bias=False),
            ]
        else:
            main = [nn.Conv2d(mid, mid, 3, padding=dilation, dilation=dilation, bias=False)]
        self.ext = nn.Sequential(
            proj,
            *_bn_prelu(mid),
            *main,
            *_bn_prelu(mid),
            nn.Conv2d(mid, c_out, 1, bias=False),
            nn.BatchNorm2d(c_out, eps=1e-3),
            nn.Dropout2d(dropout),
        )
        self.act = nn.PReLU(c_out)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        idx = None
        main = x
        if self.down:
            main, idx = F.max_pool2d(x, 2, 2, ceil_mode=True, return_indices=True)
        if self.c_pad:
            main = F.pad(main, (0, 0, 0, 0, 0, self.c_pad))
        return self.act(main + self.ext(x)), idx


def unpool(x: torch.Tensor, indices: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Max-unpooling into an HxW plane via scatter (ONNX ScatterElements)."""
    n, c = x.shape[0], x.shape[1]
    flat = torch.zeros(n, c, size[0] * size[1], dtype=x.dtype, device=x.device)
    return flat.scatter(2, indices.flatten(2), x.flatten(2)).view(n, c, size[0], size[1])


class Upsampling(nn.Module):
    def __init__(self, c_in: int, c_out: int, dropout: float = 0.1) -> None:
        super().__init__()
        mid = c_in // 4
        self.main = nn.Sequential(
            nn.Conv2d(c_in, c_out, 1, bias=False), nn.BatchNorm2d(c_out, eps=1e-3)
        )
        self.reduce = nn.Sequential(nn.Conv2d(c_in, mid, 1, bias=False), *_bn_prelu(mid))
        self.up = nn.ConvTranspose2d(mid, mid, 3, stride=2, padding=1, bias=False)
        self.expand = nn.Sequential(
            *_bn_prelu(mid),
            nn.Conv2d(mid, c_out, 1, bias=False),
            nn.BatchNorm2d(c_out, eps=1e-3),
            nn.Dropout2d(dropout),
        )
        self.act = nn.PReLU(c_out)

    def forward(
        self, x: torch.Tensor, indices: torch.Tensor, size: tuple[int, int]
    ) -> torch.Tensor:
        main = unpool(self.main(x), indices, size)
        ext = self.expand(self.up(self.reduce(x), output_size=list(size)))
        out: torch.Tensor = self.act(main + ext)
        return out


def _stage(c: int, dropout: float) -> nn.ModuleList:
    spec = [
        ("regular", 1),
        ("dilated", 2),
        ("asymmetric", 1),
        ("dilated", 4),
        ("regular", 1),
        ("dilated", 8),
        ("asymmetric", 1),
        ("dilated", 16),
    ]
    return nn.ModuleList(Bottleneck(c, c, k, d, dropout) for k, d in spec)


class ENet(nn.Module):
    def __init__(self, num_classes: int) -> None:
        super().__init__()
        self.initial = Initial()
        self.down1 = Bottleneck(16, 64, dropout=0.01, down=True)
        self.stage1 = nn.ModuleList(Bottleneck(64, 64, dropout=0.01) for _ in range(4))
        self.down2 = Bottleneck(64, 128, dropout=0.1, down=True)
        self.stage2 = _stage(128, 0.1)
        self.stage3 = _stage(128, 0.1)
        self.up4 = Upsampling(128, 64)
        self.stage4 = nn.ModuleList(Bottleneck(64, 64) for _ in range(2))
        self.up5 = Upsampling(64, 16)
        self.stage5 = Bottleneck(16, 16)
        self.full = nn.ConvTranspose2d(16, num_classes, 3, stride=2, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size0 = (int(x.shape[2]), int(x.shape[3]))
        x = self.initial(x)
        size1 = (int(x.shape[2]), int(x.shape[3]))
        x, idx1 = self.down1(x)
        for b in self.stage1:
            x = b(x)[0]
        size2 = (int(x.shape[2]), int(x.shape[3]))
        x, idx2 = self.down2(x)
        for b in (*self.stage2, *self.stage3):
            x = b(x)[0]
        assert idx1 is not None and idx2 is not None
        x = self.up4(x, idx2, size2)
        for b in self.stage4:
            x = b(x)[0]
        x = self.up5(x, idx1, size1)
        x = self.stage5(x)[0]
        out: torch.Tensor = self.full(x, output_size=list(size0))
        return out
