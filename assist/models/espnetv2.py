"""ESPNetv2 (Mehta et al., CVPR 2019) for segmentation: the EESP encoder and its decoder of
efficient pyramid pooling blocks with encoder skip merges.

Written from the paper and the tensor contract of the published Cityscapes weights
(`../shared/weights/espnetv2-cityscapes/keys_s2.0.txt`): module names and shapes match, so
those state dicts load with `strict=True` into `ESPNetv2(20, scale)`. Two deviations from the
published code keep it exportable and size-agnostic:
- adaptive average pooling to sizes that do not divide the map (the pyramid's 1.5x and 0.1x
  levels) is computed exactly, as two constant averaging matrices (`adaptive_average`), which
  ONNX exports as MatMul; torch's exporter refuses `adaptive_avg_pool2d` there;
- the input reinforcement pools the image until both its height and width match the level
  (the published code compares the height only, assuming square inputs).

The decoder's pyramid width is the Cityscapes model's (10 channels) whatever the number of
output classes, so a model for the assist label set keeps every pretrained tensor but the last
1x1 classifier (see `assist.models.pretrained`).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

# Encoder channels per level for each width scale s (level1 .. level4).
CHANNELS = {1.0: (32, 64, 128, 256), 2.0: (32, 128, 256, 512)}
# EESP units after each strided level (level3, level4).
REPEATS = (3, 7)
# Largest receptive field (kernel size of an undilated 3x3 equivalent) per level.
RECEPTIVE_LIMIT = (13, 11, 9, 7)
BRANCHES = 4
REINFORCE_CHANNELS = 3
# The Cityscapes decoder: base width 16, pyramid projection min(20 // 2, 16) = 10.
DECODER_BASE = 16
PYRAMID_PLANES = 10
PYRAMID_SCALES = (2.0, 1.5, 1.0, 0.5, 0.1)


class CBR(nn.Module):
    """Conv (no bias), BN, PReLU: the encoder's layout (`conv`, `bn`, `act`)."""

    def __init__(
        self, c_in: int, c_out: int, k: int, stride: int = 1, groups: int = 1, act: bool = True
    ) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, k, stride, (k - 1) // 2, bias=False, groups=groups)
        self.bn = nn.BatchNorm2d(c_out)
        self.act: nn.Module = nn.PReLU(c_out) if act else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.act(self.bn(self.conv(x)))
        return out


class DilatedDW(nn.Module):
    """Depthwise 3x3 with dilation d (and stride), no bias, no normalisation."""

    def __init__(self, c: int, d: int, stride: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c, c, 3, stride, d, dilation=d, groups=c, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.conv(x)
        return out


class BNAct(nn.Module):
    """BN then PReLU (`bn`, `act`)."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.bn = nn.BatchNorm2d(c)
        self.act = nn.PReLU(c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.act(self.bn(x))
        return out


def branch_dilations(k: int, receptive_limit: int) -> list[int]:
    """Dilation of each of k depthwise branches: kernel sizes 3, 5, 7, ... (dilation 1, 2, 3,
    ...), those past the level's receptive limit falling back to 3, sorted ascending."""
    sizes = sorted(3 + 2 * i if 3 + 2 * i <= receptive_limit else 3 for i in range(k))
    return [(s - 1) // 2 for s in sizes]


class EESP(nn.Module):
    """Reduce (grouped 1x1), split into k dilated depthwise branches fused hierarchically (each
    adds the previous one), concatenate, BN + PReLU, grouped 1x1 expansion (BN, no activation).
    At stride 1 the input is added and PReLU applied; at stride 2 the expansion is returned for
    the down-sampler to merge."""

    def __init__(self, c_in: int, c_out: int, stride: int, receptive_limit: int) -> None:
        super().__init__()
        k = BRANCHES
        n = c_out // k
        if n * k != c_out:
            raise ValueError(f"EESP output channels {c_out} must divide into {k} branches")
        self.stride = stride
        self.proj_1x1 = CBR(c_in, n, 1, groups=k)
        self.spp_dw = nn.ModuleList(
            DilatedDW(n, d, stride) for d in branch_dilations(k, receptive_limit)
        )
        self.conv_1x1_exp = CBR(c_out, c_out, 1, groups=k, act=False)
        self.br_after_cat = BNAct(c_out)
        self.module_act = nn.PReLU(c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        reduced = self.proj_1x1(x)
        outs = [self.spp_dw[0](reduced)]
        for branch in list(self.spp_dw)[1:]:
            outs.append(branch(reduced) + outs[-1])
        expanded: torch.Tensor = self.conv_1x1_exp(self.br_after_cat(torch.cat(outs, 1)))
        if self.stride == 2:
            return expanded
        out: torch.Tensor = self.module_act(expanded + x)
        return out


class DownSampler(nn.Module):
    """Strided EESP concatenated with a 3x3 average pool of the input; plus, with input
    reinforcement, a CBR + CB projection of the image pooled to the same size; PReLU."""

    def __init__(self, c_in: int, c_out: int, receptive_limit: int, reinforce: bool) -> None:
        super().__init__()
        self.eesp = EESP(c_in, c_out - c_in, 2, receptive_limit)
        self.avg = nn.AvgPool2d(3, stride=2, padding=1)
        self.inp_reinf: nn.Sequential | None = None
        if reinforce:
            self.inp_reinf = nn.Sequential(
                CBR(3, REINFORCE_CHANNELS, 3),
                CBR(REINFORCE_CHANNELS, c_out, 1, act=False),
            )
        self.act = nn.PReLU(c_out)

    def forward(self, x: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
        avg = self.avg(x)
        out = torch.cat([avg, self.eesp(x)], 1)
        if self.inp_reinf is not None:
            while image.shape[2] > avg.shape[2] or image.shape[3] > avg.shape[3]:
                image = F.avg_pool2d(image, 3, stride=2, padding=1)
            out = out + self.inp_reinf(image)
        result: torch.Tensor = self.act(out)
        return result


class Encoder(nn.Module):
    """ESPNetv2's EESPNet without its ImageNet level 5 and classifier."""

    def __init__(self, scale: float) -> None:
        super().__init__()
        if scale not in CHANNELS:
            raise ValueError(f"ESPNetv2 width scale {scale} not supported: {sorted(CHANNELS)}")
        c = CHANNELS[scale]
        lim = RECEPTIVE_LIMIT
        self.level1 = CBR(3, c[0], 3, stride=2)
        self.level2_0 = DownSampler(c[0], c[1], lim[0], reinforce=True)
        self.level3_0 = DownSampler(c[1], c[2], lim[1], reinforce=True)
        self.level3 = nn.ModuleList(EESP(c[2], c[2], 1, lim[2]) for _ in range(REPEATS[0]))
        self.level4_0 = DownSampler(c[2], c[3], lim[2], reinforce=True)
        self.level4 = nn.ModuleList(EESP(c[3], c[3], 1, lim[3]) for _ in range(REPEATS[1]))
        self.channels = c

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        """Feature maps at 1/2, 1/4, 1/8 and 1/16 of the input."""
        l1 = self.level1(image)
        l2 = self.level2_0(l1, image)
        l3 = self.level3_0(l2, image)
        for unit in self.level3:
            l3 = unit(l3)
        l4 = self.level4_0(l3, image)
        for unit in self.level4:
            l4 = unit(l4)
        return [l1, l2, l3, l4]


def _averaging_matrix(n_in: int, n_out: int) -> torch.Tensor:
    """n_out x n_in matrix whose row i averages the cells adaptive pooling gives output i:
    [floor(i * n_in / n_out), ceil((i + 1) * n_in / n_out))."""
    m = torch.zeros(n_out, n_in)
    for i in range(n_out):
        lo = (i * n_in) // n_out
        hi = -((-(i + 1) * n_in) // n_out)
        m[i, lo:hi] = 1.0 / (hi - lo)
    return m


def adaptive_average(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Exactly `F.adaptive_avg_pool2d(x, size)`, for any sizes, as two matrix products (so it
    exports to ONNX at a fixed input size)."""
    h, w = int(x.shape[2]), int(x.shape[3])
    if (h, w) == size:
        return x
    if h % size[0] == 0 and w % size[1] == 0:
        k = (h // size[0], w // size[1])
        return F.avg_pool2d(x, k, stride=k)
    rows = _averaging_matrix(h, size[0]).to(x)
    cols = _averaging_matrix(w, size[1]).to(x)
    return torch.matmul(torch.matmul(rows, x), cols.t())


class DecCBR(nn.Module):
    """The decoder's Conv-BN-PReLU layout (`cbr.0`, `cbr.1`, `cbr.2`)."""

    def __init__(self, c_in: int, c_out: int, k: int, groups: int = 1) -> None:
        super().__init__()
        self.cbr = nn.Sequential(
            nn.Conv2d(c_in, c_out, k, 1, (k - 1) // 2, bias=False, groups=groups),
            nn.BatchNorm2d(c_out),
            nn.PReLU(c_out),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.cbr(x)
        return out


class DecBR(nn.Module):
    """The decoder's BN-PReLU layout (`br.0`, `br.1`)."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.br = nn.Sequential(nn.BatchNorm2d(c), nn.PReLU(c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.br(x)
        return out


class ChannelShuffle(nn.Module):
    def __init__(self, groups: int) -> None:
        super().__init__()
        self.groups = groups

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = (int(s) for s in x.shape)
        x = x.reshape(b, self.groups, c // self.groups, h, w).transpose(1, 2)
        return x.reshape(b, c, h, w)


class PyramidPool(nn.Module):
    """Efficient pyramid pooling: project to p channels, one depthwise 3x3 per scale (2, 1.5, 1,
    0.5, 0.1 of the map, at least 5 cells; up-scales are resized, convolved and pooled back,
    down-scales pooled, convolved and resized up), BN + PReLU over all, shuffle, grouped 3x3 to
    p, 1x1 to the output (with BN + PReLU unless it is the classifier)."""

    def __init__(self, c_in: int, c_out: int, last: bool = False) -> None:
        super().__init__()
        p = PYRAMID_PLANES
        n = len(PYRAMID_SCALES)
        self.projection_layer = DecCBR(c_in, p, 1)
        self.stages = nn.ModuleList(
            nn.Conv2d(p, p, 3, padding=1, groups=p, bias=False) for _ in PYRAMID_SCALES
        )
        self.merge_layer = nn.Sequential(
            DecBR(p * n),
            ChannelShuffle(n),
            DecCBR(p * n, p, 3, groups=p),
            nn.Conv2d(p, c_out, 1, bias=last),
        )
        self.br: nn.Module = nn.Identity() if last else DecBR(c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.projection_layer(x)
        h, w = int(x.shape[2]), int(x.shape[3])
        levels = []
        for scale, stage in zip(PYRAMID_SCALES, self.stages, strict=True):
            size = (max(5, math.ceil(h * scale)), max(5, math.ceil(w * scale)))
            if scale > 1.0:
                up = F.interpolate(x, size, mode="bilinear", align_corners=True)
                levels.append(adaptive_average(stage(up), (h, w)))
            elif scale < 1.0:
                low = stage(adaptive_average(x, size))
                levels.append(F.interpolate(low, (h, w), mode="bilinear", align_corners=True))
            else:
                levels.append(stage(x))
        out: torch.Tensor = self.br(self.merge_layer(torch.cat(levels, 1)))
        return out


class SkipMerge(nn.Module):
    """Encoder skip into the decoder: a grouped 3x3 CBR (groups = gcd of the widths) gated
    channel-wise by a sigmoid of the globally pooled input."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.wt_layer = nn.Sequential(
            nn.AdaptiveAvgPool2d(1), nn.Conv2d(c_in, c_out, 1, bias=False), nn.Sigmoid()
        )
        self.expansion_layer = DecCBR(c_in, c_out, 3, groups=math.gcd(c_in, c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.expansion_layer(x) * self.wt_layer(x)
        return out


def share_slopes(model: nn.Module) -> nn.Module:
    """`model` with each per-channel PReLU replaced by a PReLU of one slope, started at the
    mean of the channels' slopes (in place; returns `model`). The published network learns a
    slope per channel; one per layer exports as LeakyRelu (`assist.export.fast_prelus`),
    which onnxruntime fuses into the convolution before it, where a per-channel PRelu runs as a
    pass of its own between memory-layout reorders (`docs/training.md` has the timings)."""
    for parent in list(model.modules()):
        for key, child in list(parent.named_children()):
            if isinstance(child, nn.PReLU) and child.num_parameters > 1:
                shared = nn.PReLU(1, init=float(child.weight.detach().mean()))
                setattr(parent, key, shared)
    return model


class ESPNetv2(nn.Module):
    """The segmentation network; logits at the input size."""

    def __init__(self, num_classes: int, scale: float = 2.0) -> None:
        super().__init__()
        self.base_net = Encoder(scale)
        c = self.base_net.channels
        d = (4 * DECODER_BASE, 3 * DECODER_BASE, 2 * DECODER_BASE)
        self.bu_dec_l1 = PyramidPool(c[3], d[0])
        self.bu_dec_l2 = PyramidPool(d[0], d[1])
        self.bu_dec_l3 = PyramidPool(d[1], d[2])
        self.bu_dec_l4 = PyramidPool(d[2], num_classes, last=True)
        self.merge_enc_dec_l2 = SkipMerge(c[2], d[0])
        self.merge_enc_dec_l3 = SkipMerge(c[1], d[1])
        self.merge_enc_dec_l4 = SkipMerge(c[0], d[2])
        self.bu_br_l2 = nn.Sequential(nn.BatchNorm2d(d[0]), nn.PReLU(d[0]))
        self.bu_br_l3 = nn.Sequential(nn.BatchNorm2d(d[1]), nn.PReLU(d[1]))
        self.bu_br_l4 = nn.Sequential(nn.BatchNorm2d(d[2]), nn.PReLU(d[2]))
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out")
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    @property
    def classifier(self) -> nn.Conv2d:
        """The last 1x1 convolution (the only tensors that depend on the class count)."""
        conv = self.bu_dec_l4.merge_layer[3]
        assert isinstance(conv, nn.Conv2d)
        return conv

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        l1, l2, l3, l4 = self.base_net(x)
        steps = (
            (self.merge_enc_dec_l2, self.bu_br_l2, self.bu_dec_l2, l3),
            (self.merge_enc_dec_l3, self.bu_br_l3, self.bu_dec_l3, l2),
            (self.merge_enc_dec_l4, self.bu_br_l4, self.bu_dec_l4, l1),
        )
        out = self.bu_dec_l1(l4)
        for merge, br, dec, skip in steps:
            up = F.interpolate(out, size=skip.shape[2:], mode="bilinear", align_corners=True)
            out = dec(br(merge(skip) + up))
        return F.interpolate(out, size=x.shape[2:], mode="bilinear", align_corners=True)
