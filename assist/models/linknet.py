"""LinkNet (Chaurasia and Culurciello 2017) with a ResNet-18 style encoder, no pretrained weights.

The paper could not time LinkNet at 320x240 ("inconsistent tensor sizes at down-sampling
layers"); here every transposed convolution is given the size of the skip connection it joins,
so any input size works.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.short: nn.Module = nn.Identity()
        if stride != 1 or c_in != c_out:
            self.short = nn.Sequential(
                nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False), nn.BatchNorm2d(c_out)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = F.relu(self.bn1(self.conv1(x)))
        return F.relu(self.bn2(self.conv2(out)) + self.short(x))


def _layer(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    return nn.Sequential(BasicBlock(c_in, c_out, stride), BasicBlock(c_out, c_out))


class DecoderBlock(nn.Module):
    """1x1 (m -> m/4), 3x3 transposed (stride 2, or 1 for the first block), 1x1 (m/4 -> n);
    BN + ReLU after each."""

    def __init__(self, m: int, n: int, stride: int = 2) -> None:
        super().__init__()
        self.reduce = nn.Sequential(
            nn.Conv2d(m, m // 4, 1, bias=False), nn.BatchNorm2d(m // 4), nn.ReLU()
        )
        self.up = nn.ConvTranspose2d(m // 4, m // 4, 3, stride=stride, padding=1, bias=False)
        self.post = nn.Sequential(
            nn.BatchNorm2d(m // 4),
            nn.ReLU(),
            nn.Conv2d(m // 4, n, 1, bias=False),
            nn.BatchNorm2d(n),
            nn.ReLU(),
        )

    def forward(self, x: torch.Tensor, size: list[int]) -> torch.Tensor:
        out: torch.Tensor = self.post(self.up(self.reduce(x), output_size=size))
        return out


class LinkNet(nn.Module):
    def __init__(self, num_classes: int) -> None:
        super().__init__()
        self.stem = nn.Sequential(
            nn.Conv2d(3, 64, 7, stride=2, padding=3, bias=False), nn.BatchNorm2d(64), nn.ReLU()
        )
        self.pool = nn.MaxPool2d(3, stride=2, padding=1)
        self.enc1, self.enc2 = _layer(64, 64, 1), _layer(64, 128, 2)
        self.enc3, self.enc4 = _layer(128, 256, 2), _layer(256, 512, 2)
        self.dec4, self.dec3 = DecoderBlock(512, 256), DecoderBlock(256, 128)
        self.dec2, self.dec1 = DecoderBlock(128, 64), DecoderBlock(64, 64, stride=1)
        self.final_up = nn.ConvTranspose2d(64, 32, 3, stride=2, padding=1)
        self.final_bn = nn.Sequential(
            nn.BatchNorm2d(32),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, padding=1),
            nn.BatchNorm2d(32),
            nn.ReLU(),
        )
        self.classifier = nn.ConvTranspose2d(32, num_classes, 2, stride=2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        def hw(t: torch.Tensor) -> list[int]:
            return [int(t.shape[2]), int(t.shape[3])]

        s = self.stem(x)
        e1 = self.enc1(self.pool(s))
        e2 = self.enc2(e1)
        e3 = self.enc3(e2)
        e4 = self.enc4(e3)
        d4 = self.dec4(e4, hw(e3)) + e3
        d3 = self.dec3(d4, hw(e2)) + e2
        d2 = self.dec2(d3, hw(e1)) + e1
        d1 = self.dec1(d2, hw(e1))
        y = self.final_bn(self.final_up(d1, output_size=hw(s)))
        out: torch.Tensor = self.classifier(y)  # 2x the half-resolution size, cropped for odd sizes
        h, w = hw(x)
        return out[:, :, :h, :w]
