"""Parameter and multiply-accumulate counts of a model at an input size (forward hooks), and
the one-pass probe that runs such hooks."""

from __future__ import annotations

import torch
from torch import nn
from torch.utils.hooks import RemovableHandle


def count_params(model: nn.Module) -> int:
    """Parameters used at inference (the ERF-PSPNet stage-1 head is excluded)."""
    return sum(
        p.numel() for name, p in model.named_parameters() if not name.startswith("encoder_head")
    )


def count_macs(model: nn.Module, width: int, height: int) -> int:
    """Multiply-accumulates of convolutions and linear layers for one image."""
    total = 0

    def conv_hook(mod: nn.Module, inputs: tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
        nonlocal total
        assert isinstance(mod, nn.Conv2d)
        k = mod.kernel_size[0] * mod.kernel_size[1] * (mod.in_channels // mod.groups)
        total += int(out[0].numel()) * k

    def deconv_hook(mod: nn.Module, inputs: tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
        nonlocal total
        assert isinstance(mod, nn.ConvTranspose2d)
        k = mod.kernel_size[0] * mod.kernel_size[1] * (mod.out_channels // mod.groups)
        total += int(inputs[0][0].numel()) * k

    def linear_hook(mod: nn.Module, inputs: tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
        nonlocal total
        assert isinstance(mod, nn.Linear)
        total += int(out[0].numel()) * mod.in_features

    hooks = []
    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            hooks.append(m.register_forward_hook(conv_hook))
        elif isinstance(m, nn.ConvTranspose2d):
            hooks.append(m.register_forward_hook(deconv_hook))
        elif isinstance(m, nn.Linear):
            hooks.append(m.register_forward_hook(linear_hook))
    probe(model, hooks, width, height)
    return total


def probe(model: nn.Module, hooks: list[RemovableHandle], width: int, height: int) -> None:
    """One eval-mode pass of a black `width` x `height` image through `model`, for what its
    `hooks` record; the hooks are removed and the model's mode restored afterwards."""
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            model(torch.zeros(1, 3, height, width))
    finally:
        for h in hooks:
            h.remove()
        model.train(was_training)
