"""ERF-PSPNet (Yang et al.): ERFNet encoder with sequential or hierarchical dilations + PSP decoder.

Layer definitions follow the reference implementation (elnino9ykl/ERF-PSPNet, MIT) and the
paper's Table 2 and Fig. 3-4, with one fix: nothing is tied to a resolution. The PSP pooling
kernels are derived from the feature map at run time, and the downsampler's max-pool uses
ceil mode so odd sizes line up with the strided convolution.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

BN_EPS = 1e-3


class Downsampler(nn.Module):
    """3x3 stride-2 conv to (out - in) channels, concatenated with a 2x2 max-pool; BN, ReLU."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out - c_in, 3, stride=2, padding=1, bias=True)
        self.pool = nn.MaxPool2d(2, stride=2, ceil_mode=True)
        self.bn = nn.BatchNorm2d(c_out, eps=BN_EPS)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.bn(torch.cat([self.conv(x), self.pool(x)], 1)))


def _factorised(c: int, dilation: int) -> tuple[nn.Conv2d, nn.Conv2d]:
    return (
        nn.Conv2d(c, c, (3, 1), padding=(dilation, 0), dilation=(dilation, 1), bias=True),
        nn.Conv2d(c, c, (1, 3), padding=(0, dilation), dilation=(1, dilation), bias=True),
    )


class NonBottleneck1D(nn.Module):
    """3x1, ReLU, 1x3, BN, ReLU, dilated 3x1, ReLU, dilated 1x3, BN, Dropout2d, ReLU(x + out)."""

    def __init__(self, c: int, dropout: float, dilation: int) -> None:
        super().__init__()
        self.conv3x1_1, self.conv1x3_1 = _factorised(c, 1)
        self.bn1 = nn.BatchNorm2d(c, eps=BN_EPS)
        self.conv3x1_2, self.conv1x3_2 = _factorised(c, dilation)
        self.bn2 = nn.BatchNorm2d(c, eps=BN_EPS)
        self.dropout = nn.Dropout2d(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = F.relu(self.conv3x1_1(x))
        out = F.relu(self.bn1(self.conv1x3_1(out)))
        out = F.relu(self.conv3x1_2(out))
        out = self.dropout(self.bn2(self.conv1x3_2(out)))
        return F.relu(out + x)


class Branch(nn.Module):
    """One dilated factorised branch of a hierarchical block: 3x1, ReLU, 1x3, BN."""

    def __init__(self, c: int, dilation: int) -> None:
        super().__init__()
        self.conv3x1, self.conv1x3 = _factorised(c, dilation)
        self.bn = nn.BatchNorm2d(c, eps=BN_EPS)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.bn(self.conv1x3(F.relu(self.conv3x1(x))))
        return out


class HierarchicalBlock(nn.Module):
    """HD-1D block (Fig. 4b/c): a shared 3x1/1x3 stem, then parallel dilated factorised branches,
    summed with the bypass (the block input) so every branch reaches the next block."""

    def __init__(self, c: int, dropout: float, dilations: tuple[int, ...]) -> None:
        super().__init__()
        self.conv3x1, self.conv1x3 = _factorised(c, 1)
        self.bn = nn.BatchNorm2d(c, eps=BN_EPS)
        self.branches = nn.ModuleList(Branch(c, d) for d in dilations)
        self.dropout = nn.Dropout2d(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        stem = F.relu(self.bn(self.conv1x3(F.relu(self.conv3x1(x)))))
        out = x
        for branch in self.branches:
            out = out + branch(stem)
        return F.relu(self.dropout(out))


class Encoder(nn.Module):
    """ERFNet encoder: 3->16, 16->64, 5 x Non-bt-1D(64), 64->128, then the 128-channel stage."""

    def __init__(
        self, variant: str = "sequential", dropout_64: float = 0.03, dropout_128: float = 0.3
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = [Downsampler(3, 16), Downsampler(16, 64)]
        layers += [NonBottleneck1D(64, dropout_64, 1) for _ in range(5)]
        layers.append(Downsampler(64, 128))
        if variant == "sequential":
            for _ in range(2):
                layers += [NonBottleneck1D(128, dropout_128, d) for d in (2, 4, 8, 16)]
        elif variant == "hier4x2":
            layers += [HierarchicalBlock(128, dropout_128, (2, 4, 8, 16)) for _ in range(2)]
        elif variant == "hier3x3":
            layers += [HierarchicalBlock(128, dropout_128, (2, 4, 8)) for _ in range(3)]
        else:
            raise ValueError(f"unknown ERF-PSPNet encoder variant '{variant}'")
        self.layers = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.layers(x)
        return out


def _bin_average(x: torch.Tensor, h: int, w: int, bins: int) -> torch.Tensor:
    """Average over bins x bins cells of the h x w map (the last cells smaller when bins does
    not divide it). One function, written three ways for onnxruntime: a global average for
    one bin, plain pooling where the bins divide the map (ceil mode changes nothing there, and
    onnxruntime's ceil-mode pooling with large kernels is several times slower)."""
    if bins == 1:
        return F.adaptive_avg_pool2d(x, 1)
    k = (math.ceil(h / bins), math.ceil(w / bins))
    if h % bins == 0 and w % bins == 0:
        return F.avg_pool2d(x, k, stride=k)
    return F.avg_pool2d(x, k, stride=k, ceil_mode=True)


class PSPDecoder(nn.Module):
    """Pyramid pooling over 1, 2, 4 and 8 bins (kernels = the map, its half, quarter, eighth),
    each reduced to c/4 channels and up-sampled; concatenated with the map; conv; classifier."""

    BINS = (1, 2, 4, 8)

    def __init__(self, c: int, num_classes: int) -> None:
        super().__init__()
        r = c // len(self.BINS)
        self.reduce = nn.ModuleList(
            nn.Sequential(nn.Conv2d(c, r, 1, bias=False), nn.BatchNorm2d(r, eps=BN_EPS), nn.ReLU())
            for _ in self.BINS
        )
        self.fuse = nn.Sequential(
            nn.Conv2d(2 * c, 2 * c, 3, padding=1, bias=False),
            nn.BatchNorm2d(2 * c, eps=BN_EPS),
            nn.ReLU(),
            nn.Dropout2d(0.1),
        )
        self.classifier = nn.Conv2d(2 * c, num_classes, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = int(x.shape[2]), int(x.shape[3])
        feats = [x]
        for bins, reduce in zip(self.BINS, self.reduce, strict=True):
            pooled = _bin_average(x, h, w, bins)
            feats.append(
                F.interpolate(reduce(pooled), size=(h, w), mode="bilinear", align_corners=False)
            )
        out: torch.Tensor = self.classifier(self.fuse(torch.cat(feats, 1)))
        return out


class ERFPSPNet(nn.Module):
    """The whole network; `encoder_only` gives the first training stage's 1/8-resolution output."""

    def __init__(self, num_classes: int, variant: str = "sequential") -> None:
        super().__init__()
        self.encoder = Encoder(variant)
        self.encoder_head = nn.Conv2d(128, num_classes, 1)  # stage 1 (encoder) classifier
        self.decoder = PSPDecoder(128, num_classes)
        self.encoder_only = False

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        feats = self.encoder(x)
        if self.encoder_only:
            out: torch.Tensor = self.encoder_head(feats)
            return out
        logits = self.decoder(feats)
        return F.interpolate(logits, size=x.shape[2:], mode="bilinear", align_corners=False)
