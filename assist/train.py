"""`assist train`: the paper's recipe (Sec. 4B) driven by a YAML config (config/train/*.yaml).

Focal loss with gamma 2 (Eq. 5, as NLL of (1 - p)^gamma log p with optional class weights) or
cross-entropy; two stages (the encoder on 1/8-resolution labels, then the whole network); Adam
with exponential learning-rate decay per epoch and weight decay; the paper's augmentations.
Checkpoints (`last.pt` every epoch, `best.pt` on the best validation mIoU) resume exactly and
load with `weights_only=True`. Each epoch appends to `log.jsonl` and redraws `curves.png`.
Runs unchanged under `torchrun --nproc_per_node N` (DistributedDataParallel; gloo on CPU).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch import nn
from torch.utils.data import DataLoader, Dataset, DistributedSampler, SequentialSampler
from tqdm import tqdm

from assist.curbs import CurbCache
from assist.data.augment import AugmentConfig, augment_soft, per_channels
from assist.data.datasets import Mixture, SourceConfig, open_source
from assist.eval.metrics import confusion, iou, mean_defined
from assist.export import load_checkpoint, save_checkpoint
from assist.models import REGISTRY, create_model
from assist.models.erfpspnet import ERFPSPNet
from assist.runtime import ModelMeta
from assist.teach import TeacherCache, merge_labels
from devices.labels import LabelSet, load_label_set
from devices.schema import ConfigError, load_yaml, spec


@dataclass(kw_only=True)
class StageConfig:
    # "encoder" (ERF-PSPNet encoder on 1/8-resolution labels) or "full".
    name: str = spec(choices=("encoder", "full"))
    # Epochs in this stage.
    epochs: int = spec(range=(0, 10000))


@dataclass(kw_only=True)
class LossConfig:
    # focal (the paper) or ce (cross-entropy).
    kind: str = spec(default="focal", choices=("focal", "ce"))
    # Focal exponent gamma.
    gamma: float = spec(default=2.0, range=(0.0, 10.0))
    # Optional per-class weights (one per class of the label set).
    class_weights: list[float] | None = spec(default=None, range=(0.0, 1000.0))
    # Weight of a soft Dice term (`dice_loss`) beside the focal or cross-entropy loss, on
    # `dice_classes`: a thin class (the curb) is a sliver of the pixels, so a per-pixel loss
    # says little about its overlap, which Dice scores directly. 0: none.
    dice_weight: float = spec(default=0.0, range=(0.0, 100.0))
    # The classes the Dice term is taken over, by name (each scored apart, then averaged).
    dice_classes: list[str] = spec(default=[])


@dataclass(kw_only=True)
class OptimConfig:
    # Adam learning rate at the start of each stage.
    lr: float = spec(default=5e-5, range=(1e-7, 1.0))
    # Exponential decay factor per epoch (the paper: "decreases exponentially").
    lr_decay: float = spec(default=0.98, range=(0.5, 1.0))
    weight_decay: float = spec(default=2e-4, range=(0.0, 1.0))
    # Learning-rate multiplier of the classifier (the model's last 1x1 convolution). Adam moves
    # each weight about `lr` per step, so a classifier row started from a related class (a curb
    # from the sidewalk, assist.models.pretrained) moves a few tenths in a fine-tuning run:
    # too little to part the new class from the one it was seeded from.
    head_lr_scale: float = spec(default=1.0, range=(0.01, 1000.0))


@dataclass(kw_only=True)
class SyntheticConfig:
    # Camera profiles to render walks through.
    profiles: list[str] = spec()
    # Walk seeds (each rendered through every profile).
    seeds: list[int] = spec()
    # Frames per walk.
    frames: int = spec(default=300, range=(1, 100000))
    # Render size [width, height].
    size: tuple[int, int] = spec(default=(320, 240), range=(16, 4096))
    # Folder the walks are rendered into (reused if already complete).
    out: str = spec(default="assist-data/synthetic")


@dataclass(kw_only=True)
class TieConfig:
    # Epochs over which each per-channel PReLU's slopes are drawn to their layer's mean, a
    # little after every optimiser step (linearly in steps); tied from then on.
    epochs: int = spec(range=(1, 1000))
    # The one-slope variant of the recipe's model (its ModelSpec.base is the recipe's model):
    # once the slopes are tied, best.pt holds the model converted into it, which exports as
    # LeakyRelu (assist.export.fast_prelus). Only tied epochs can become best.pt; last.pt
    # stays the recipe's model, for --resume.
    variant: str = spec()


@dataclass(kw_only=True)
class InitConfig:
    # Weights to start from (relative paths: from the working directory): published weights as
    # a plain state dict (e.g. the Cityscapes ESPNetv2 files in ../shared/weights/), every tensor
    # loaded strictly but the classifier, mapped onto the label set (assist.models.pretrained);
    # or an `assist train` checkpoint (.pt) of the same model and label set, loaded whole, to
    # fine-tune an earlier run; or an `assist export` ONNX file of the same model and label set
    # (e.g. config/models/default.onnx), its weights read back (assist.models.reimport), to
    # continue from a shipped model whose checkpoint is gone.
    weights: str = spec()


@dataclass(kw_only=True)
class CurbsConfig:
    # Curb cache written by `assist teach --curb-teacher XML` (assist/curbs.py).
    cache: str = spec()
    # Teacher probability from which a pixel of an `over` class becomes curb.
    confident: float = spec(default=0.5, range=(0.05, 1.0))
    # Ground-truth classes the teacher's curbs may replace (where datasets put their curbs).
    over: list[str] = spec(default=["sidewalk", "road"])
    # Weight of the teacher's confidence as a soft target beside the relabelling: on the taught
    # photos' `over` and relabelled curb pixels, a binary cross-entropy of the student's curb
    # probability against the teacher's (soft_curb_loss). 0: the hard relabelling only.
    soft: float = spec(default=0.0, range=(0.0, 100.0))


@dataclass(kw_only=True)
class DistillConfig:
    # Teacher cache written by `assist teach` (soft labels per training image).
    cache: str = spec()
    # Weight of the soft-label term (KL to the teacher at temperature T) beside the main loss.
    weight: float = spec(default=1.0, range=(0.0, 100.0))
    # Softmax temperature of the student in the KL term (the teacher's is baked into the cache).
    temperature: float = spec(default=1.0, range=(0.1, 20.0))
    # Classes the teacher never learnt (its rows for them are untrained copies of others): their
    # soft labels are dropped and the rest renormalised, so the student is not taught, on every
    # pixel, the teacher's untrained guess at them.
    skip: list[str] = spec(default=[])


@dataclass(kw_only=True)
class TrainConfig:
    # Model name (assist models).
    model: str = spec()
    # Label set the model predicts.
    label_set: str = spec(default="assist")
    # Training crop and export size, pixels.
    width: int = spec(default=320, range=(16, 4096))
    height: int = spec(default=240, range=(16, 4096))
    # Training crop size (default: the export size); with a crop, images are homogenised to
    # width x height first, so the deployed view is the largest scale the model saw.
    crop_width: int | None = spec(default=None, range=(16, 4096))
    crop_height: int | None = spec(default=None, range=(16, 4096))
    # Size images are homogenised to before rescaling and cropping, relative to the export size:
    # above 1 the crops also see scales larger than the deployed view (multi-scale training at
    # the deployed size).
    base_scale: float = spec(default=1.0, range=(0.25, 4.0))
    # Start from published weights instead of a random initialisation.
    init: InitConfig | None = spec(default=None)
    # Soft labels of a teacher beside the ground truth (knowledge distillation).
    distill: DistillConfig | None = spec(default=None)
    # Real curbs from a curb teacher, on the real photos whose labels have none.
    curbs: CurbsConfig | None = spec(default=None)
    # Tie the PReLU slopes of each layer during training (a model onnxruntime runs faster).
    tie_slopes: TieConfig | None = spec(default=None)
    # fp32, or bf16 autocast for the forward pass (the loss and the optimiser stay fp32);
    # auto: bf16 where the CPU computes it natively (AMX or AVX512-BF16), else fp32.
    precision: str = spec(default="fp32", choices=("fp32", "bf16", "auto"))
    # Channels-last memory format for the model and its inputs.
    channels_last: bool = spec(default=False)
    batch_size: int = spec(default=8, range=(1, 4096))
    # Samples drawn (with the source weights) per epoch.
    samples_per_epoch: int = spec(default=512, range=(1, 10**7))
    # DataLoader worker processes.
    workers: int = spec(default=0, range=(0, 64))
    seed: int = spec(default=0)
    # Validation: at most this many images per source (0 = all).
    val_max: int = spec(default=0, range=(0, 10**6))
    # Training sources and their weights.
    train: list[SourceConfig] = spec()
    # Validation sources (mIoU per epoch).
    val: list[SourceConfig] = spec(default=[])
    # What decides the best checkpoint: the first validation source's mIoU, or the mean of all.
    select: str = spec(default="first", choices=("first", "mean"))
    # Synthetic walks rendered before training (referenced by a `walks` source).
    synthetic: SyntheticConfig | None = spec(default=None)
    augment: AugmentConfig = spec(default=AugmentConfig())
    loss: LossConfig = spec(default=LossConfig())
    optim: OptimConfig = spec(default=OptimConfig())
    stages: list[StageConfig] = spec()
    # Stop after this many optimiser steps in total (0 = no limit; for smoke tests).
    max_steps: int = spec(default=0, range=(0, 10**9))


MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)
# Training samples an exported model's folded batch norms are recalibrated on (init: *.onnx).
RECALIBRATE_IMAGES = 128


def focal_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    gamma: float,
    weight: torch.Tensor | None,
    ignore: int,
) -> torch.Tensor:
    """The paper's Eq. 5: NLL of (1 - p)^gamma * log p, averaged over labelled pixels."""
    logp = F.log_softmax(logits, dim=1)
    return F.nll_loss(
        (1.0 - logp.exp()) ** gamma * logp, target, weight=weight, ignore_index=ignore
    )


def dice_loss(
    logits: torch.Tensor, target: torch.Tensor, ids: list[int], ignore: int
) -> torch.Tensor:
    """Mean over `ids` of 1 - soft Dice (2 sum(p g) / (sum(p) + sum(g))) of the softmax
    probability p of each class against its ground-truth mask g, over the batch's labelled
    pixels; 0 when prediction and labels agree exactly, 1 when they share nothing. A class
    absent from the batch and not predicted scores 0 (the +1 in both sums), one absent but
    predicted still costs its false positives."""
    prob = F.softmax(logits, dim=1)
    known = (target != ignore).unsqueeze(1).float()
    terms = []
    for c in ids:
        p = prob[:, c : c + 1] * known
        g = (target == c).unsqueeze(1).float()
        terms.append(1.0 - (2.0 * (p * g).sum() + 1.0) / (p.sum() + g.sum() + 1.0))
    return torch.stack(terms).mean()


class TrainSet(Dataset[tuple[torch.Tensor, ...]]):
    """Augmented, normalised samples of a Mixture; randomness from (seed, epoch, index).

    With a teacher cache each sample also carries the teacher's soft labels (float32 KxHxW,
    all zero where the teacher saw nothing), and ground truth stays where it exists: pixels the
    ground truth leaves unlabelled take the teacher's class where it is confident. With a curb
    cache the real photos' labels first get the curb teacher's curbs (assist/curbs.py), before
    augmentation, so both move together."""

    def __init__(
        self,
        mix: Mixture,
        cfg: TrainConfig,
        ignore: int,
        teacher: TeacherCache | None = None,
        curbs: CurbCache | None = None,
    ) -> None:
        self.mix, self.cfg, self.ignore, self.teacher = mix, cfg, ignore, teacher
        self.curbs = curbs
        self.epoch = 0
        self.mean = np.asarray(MEAN, np.float32) * 255
        self.std = np.asarray(STD, np.float32) * 255

    def __len__(self) -> int:
        return len(self.mix)

    def __getitem__(self, i: int) -> tuple[torch.Tensor, ...]:
        rgb, lab = self.mix.load(i)
        prob = None
        if self.curbs is not None:
            prob = self.curbs.probability(*self.mix.index[i], lab.shape)
            lab = self.curbs.relabel(lab, prob)
        soft = None if self.teacher is None else self.teacher.load(*self.mix.index[i])
        soft_curbs = self.curbs is not None and self.cfg.curbs is not None and self.cfg.curbs.soft
        if soft_curbs:  # the curb probability and where it holds ride along as 2 more channels
            soft = with_curb_channels(soft, prob, lab.shape)
        rng = np.random.default_rng([self.cfg.seed, self.epoch, i])
        c = self.cfg
        crop = (c.crop_width or c.width, c.crop_height or c.height)
        base = (
            (round(c.width * c.base_scale), round(c.height * c.base_scale))
            if c.crop_width or c.base_scale != 1.0
            else None
        )
        rgb, lab, soft = augment_soft(rgb, lab, crop, c.augment, rng, self.ignore, base, soft)
        x = (rgb.astype(np.float32) - self.mean) / self.std
        xt = torch.from_numpy(x.transpose(2, 0, 1).copy())
        extra: list[torch.Tensor] = []
        if soft is not None and soft_curbs:
            assert self.curbs is not None
            ids = [self.curbs.curb_id, *self.curbs.over_ids]
            extra.append(torch.from_numpy(curb_soft_target(soft[..., -2], soft[..., -1], lab, ids)))
            soft = soft[..., :-2] if soft.shape[-1] > 2 else None
        if soft is not None:
            assert self.teacher is not None
            lab = merge_labels(lab, soft, self.ignore, self.teacher.confident)
            extra.insert(0, torch.from_numpy(soft.transpose(2, 0, 1).astype(np.float32) / 255.0))
        return (xt, torch.from_numpy(lab.astype(np.int64)), *extra)


def with_curb_channels(
    soft: np.ndarray | None, prob: np.ndarray | None, shape: tuple[int, ...]
) -> np.ndarray:
    """The teacher's soft labels (uint8 hxwxK, or none) at the labels' size `shape` with two
    channels more: the curb teacher's probability and 255 where it holds (0 for an image the
    curb teacher did not label), so the augmentation moves them with everything else."""
    h, w = shape[:2]
    have = prob is not None
    p = prob if prob is not None else np.zeros((h, w), np.uint8)
    extra = np.stack([p, np.full((h, w), 255 if have else 0, np.uint8)], axis=-1)
    if soft is None:
        return extra
    if soft.shape[:2] != (h, w):
        soft = per_channels(lambda a: cv2.resize(a, (w, h), interpolation=cv2.INTER_LINEAR), soft)
    return np.concatenate([soft, extra], axis=-1)


def curb_soft_target(
    prob: np.ndarray, holds: np.ndarray, labels: np.ndarray, ids: list[int]
) -> np.ndarray:
    """float32 HxW: the curb teacher's probability (0-1) where it holds and the label is curb
    or an `over` class after augmentation, -1 elsewhere (no soft curb target there)."""
    out = np.where(
        (holds >= 128) & np.isin(labels, ids), prob.astype(np.float32) / 255.0, np.float32(-1.0)
    )
    return np.ascontiguousarray(out, dtype=np.float32)


def soft_curb_loss(logits: torch.Tensor, target: torch.Tensor, curb: int) -> torch.Tensor:
    """Binary cross-entropy of the student's curb probability (softmax channel `curb`) against
    the curb teacher's (`target` NxHxW, -1 where there is none), averaged over the pixels that
    have one; logits are resized to the target's size."""
    if logits.shape[-2:] != target.shape[-2:]:
        logits = F.interpolate(logits, size=target.shape[-2:], mode="bilinear", align_corners=False)
    seen = target >= 0
    if not bool(seen.any()):
        return logits.sum() * 0.0
    total = torch.logsumexp(logits, dim=1)
    log_curb = logits[:, curb] - total
    others = torch.cat([logits[:, :curb], logits[:, curb + 1 :]], dim=1)
    log_rest = torch.logsumexp(others, dim=1) - total
    t = target.clamp(0.0, 1.0)
    per_pixel = -(t * log_curb + (1.0 - t) * log_rest)
    return per_pixel[seen].mean()


def distill_loss(
    logits: torch.Tensor,
    soft: torch.Tensor,
    temperature: float,
    target: torch.Tensor | None = None,
    ignore: int = 255,
    skip: list[int] | None = None,
) -> torch.Tensor:
    """Cross-entropy of the student (softmax at `temperature`) against the teacher's soft labels
    (NxKxhxw, at any resolution: the student's logits are resized to it), averaged over pixels
    the teacher saw (soft labels summing to more than 0.5), scaled by T^2 (Hinton et al.).

    With `target` (NxHxW ground truth at the soft labels' size) the teacher is only heard where
    it does not contradict the ground truth: pixels without ground truth, or whose ground-truth
    class is the teacher's own top class. A teacher weaker than the labels somewhere (the
    synthetic walks' curbs) then never pulls the student away from them.

    `skip`: channels the teacher never learnt; their soft labels are set to 0 and each pixel's
    remaining ones rescaled to the sum they had, so the student learns those classes from the
    ground truth alone."""
    if logits.shape[-2:] != soft.shape[-2:]:
        logits = F.interpolate(logits, size=soft.shape[-2:], mode="bilinear", align_corners=False)
    if skip:  # a pixel whose teacher spoke only of skipped classes is then unseen
        total = soft.sum(1)
        soft = soft.clone()
        soft[:, skip] = 0.0
        soft = soft * (total / soft.sum(1).clamp_min(1e-6))[:, None]
    seen = soft.sum(1) > 0.5
    if target is not None and target.shape[-2:] == soft.shape[-2:]:
        seen &= (target == ignore) | (soft.argmax(1) == target)
    if not bool(seen.any()):
        return logits.sum() * 0.0
    logp = F.log_softmax(logits / temperature, dim=1)
    per_pixel = -(soft * logp).sum(1)
    return per_pixel[seen].mean() * temperature**2


def class_ids(labels: LabelSet, names: list[str], field: str) -> list[int]:
    """The ids of `names` in `labels`; ConfigError naming `field` for a class it lacks."""
    ids = {c.name: c.id for c in labels.classes}
    unknown = [n for n in names if n not in ids]
    if unknown:
        raise ConfigError(
            f"{field}: {', '.join(unknown)} not in label set '{labels.name}' "
            f"(classes: {', '.join(ids)})"
        )
    return [ids[n] for n in names]


def param_groups(model: nn.Module, head_lr_scale: float) -> list[dict[str, Any]]:
    """Adam parameter groups, each with its `lr_scale`: the classifier's own group at
    `head_lr_scale` where it differs from 1, everything else at 1."""
    params = list(model.parameters())
    if head_lr_scale == 1.0:
        return [{"params": params, "lr_scale": 1.0}]
    classifier = getattr(model, "classifier", None)
    if not isinstance(classifier, nn.Module):
        raise ConfigError(
            f"optim.head_lr_scale: {type(model).__name__} has no classifier layer to scale"
        )
    head = {id(p) for p in classifier.parameters()}
    return [
        {"params": [p for p in params if id(p) not in head], "lr_scale": 1.0},
        {"params": list(classifier.parameters()), "lr_scale": head_lr_scale},
    ]


def selection_score(entry: dict[str, Any], names: list[str], select: str) -> float:
    """The figure that decides the best checkpoint: the first validation source's mIoU, or
    the mean over every source (`select: mean`); without validation, minus the loss."""
    if not names:
        return -float(entry["loss"])
    val = entry.get("val", {})
    scores = [float(val.get(n, {}).get("miou", -1.0)) for n in names]
    return scores[0] if select == "first" else float(np.mean(scores))


def native_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """Whether this CPU computes bf16 natively (AMX or AVX512-BF16); elsewhere torch emulates
    it, and a bf16 training step is slower than fp32 (measured: about 3x on an AVX2 EPYC)."""
    try:
        flags = cpuinfo.read_text()
    except OSError:
        return False
    return any(f in flags.split() for f in ("amx_bf16", "avx512_bf16"))


def resolve_precision(precision: str) -> str:
    """The recipe's precision, with `auto` made fp32 or bf16 for this CPU."""
    if precision != "auto":
        return precision
    return "bf16" if native_bf16() else "fp32"


def prepare_synthetic(cfg: SyntheticConfig, progress: bool) -> list[Path]:
    """Render (or reuse) the configured synthetic walks."""
    from devices.synthetic.record import render_walk
    from devices.walk import Walk, WalkError

    out = []
    for profile in cfg.profiles:
        for seed in cfg.seeds:
            path = Path(cfg.out) / f"{profile}-seed{seed}"
            try:
                if Walk.open(path).meta.complete and len(Walk.open(path)) == cfg.frames:
                    out.append(path)
                    continue
            except WalkError:
                pass
            render_walk(
                path, profile, seed, cfg.frames, size=cfg.size, overwrite=True, progress=progress
            )
            out.append(path)
    return out


def evaluate(
    model: nn.Module, sources: list[Any], cfg: TrainConfig, labels: LabelSet
) -> dict[str, Any]:
    """mIoU (over classes present) per validation source, at the label resolution."""
    import cv2

    model.eval()
    n = len(labels.classes)
    results: dict[str, Any] = {}
    mean = np.asarray(MEAN, np.float32) * 255
    std = np.asarray(STD, np.float32) * 255
    with torch.inference_mode():
        for ds in sources:
            conf = np.zeros((n, n), np.int64)
            count = len(ds) if not cfg.val_max else min(len(ds), cfg.val_max)
            for k in np.linspace(0, len(ds) - 1, count).round().astype(int):
                rgb, lab = ds.load(int(k))
                small = cv2.resize(rgb, (cfg.width, cfg.height), interpolation=cv2.INTER_AREA)
                x = torch.from_numpy(
                    ((small.astype(np.float32) - mean) / std).transpose(2, 0, 1)[None].copy()
                )
                logits = model(x)
                logits = F.interpolate(logits, size=lab.shape, mode="bilinear", align_corners=False)
                conf += confusion(logits[0].argmax(0).numpy(), lab, n, labels.ignore_index)
            per = iou(conf)
            labelled = [
                c for c in range(n) if conf[c].sum() > 0
            ]  # as assist eval: labelled classes
            results[ds.name] = {
                "miou": mean_defined(per, labelled),
                "iou": {
                    labels.names[c]: (None if math.isnan(v) else round(float(v), 4))
                    for c, v in enumerate(per)
                },
            }
    model.train()
    return results


def _plot(history: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    ep = [h["global_epoch"] for h in history]
    a.plot(ep, [h["loss"] for h in history], marker=".")
    a.set_xlabel("epoch")
    a.set_ylabel("training loss")
    a.grid(alpha=0.3)
    names = list(history[-1].get("val", {}))
    for name in names:
        b.plot(
            ep,
            [h.get("val", {}).get(name, {}).get("miou", float("nan")) for h in history],
            marker=".",
            label=name,
        )
    b.set_xlabel("epoch")
    b.set_ylabel("validation mIoU")
    b.grid(alpha=0.3)
    if names:
        b.legend()
    for h in history:
        if h["epoch"] == 1 and h["global_epoch"] > 1:
            for ax in (a, b):
                ax.axvline(h["global_epoch"] - 0.5, color="grey", ls="--", lw=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def train(
    cfg: TrainConfig, out: Path, resume: bool = False, progress: bool = True
) -> dict[str, Any]:
    """Run the recipe; returns the last history entry. Rank 0 writes everything."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("gloo")
    main = rank == 0
    torch.manual_seed(cfg.seed)
    labels = load_label_set(cfg.label_set)
    n = len(labels.classes)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.synthetic is not None:
        if main:
            prepare_synthetic(cfg.synthetic, progress)
        if world > 1:
            dist.barrier()
    train_sets = [open_source(s, labels) for s in cfg.train]
    val_sets = [open_source(s, labels) for s in cfg.val]
    mix = Mixture(train_sets, [s.weight for s in cfg.train], cfg.samples_per_epoch, cfg.seed)
    teacher = (
        TeacherCache.open(Path(cfg.distill.cache), cfg.train, train_sets, labels)
        if cfg.distill is not None
        else None
    )
    curbs = (
        CurbCache.open(
            Path(cfg.curbs.cache),
            cfg.train,
            train_sets,
            labels,
            cfg.curbs.over,
            cfg.curbs.confident,
        )
        if cfg.curbs is not None
        else None
    )
    data = TrainSet(mix, cfg, labels.ignore_index, teacher, curbs)
    sampler = (
        DistributedSampler(data, num_replicas=world, rank=rank, shuffle=True, seed=cfg.seed)
        if world > 1
        else SequentialSampler(data)  # the Mixture already draws a fresh, seeded order each epoch
    )
    loader = DataLoader(
        data, batch_size=cfg.batch_size, sampler=sampler, num_workers=cfg.workers, drop_last=True
    )
    model = create_model(cfg.model, n)
    if cfg.init is not None and not (resume and (out / "last.pt").exists()):
        fresh = _init(model, cfg, labels, data)
        if main and progress:
            print(
                f"started from {cfg.init.weights}"
                + (f"; fresh classifier rows: {', '.join(fresh)}" if fresh else ""),
                flush=True,
            )
    if cfg.channels_last:  # what Module.to(memory_format=...) does, for the 4-d weights
        for param in model.parameters():
            if param.dim() == 4:
                param.data = param.data.contiguous(memory_format=torch.channels_last)
    meta = ModelMeta(
        model=cfg.model, label_set=labels, width=cfg.width, height=cfg.height, mean=MEAN, std=STD
    )
    skip = class_ids(labels, cfg.distill.skip, "distill.skip") if cfg.distill else []
    dice = class_ids(labels, cfg.loss.dice_classes, "loss.dice_classes")
    if cfg.loss.dice_weight and not dice:
        raise ConfigError("loss.dice_weight is set but loss.dice_classes names no class")
    tie = cfg.tie_slopes
    if tie is not None:
        spec_v = REGISTRY.get(tie.variant)
        if spec_v is None or spec_v.base != cfg.model or spec_v.convert is None:
            raise ConfigError(
                f"tie_slopes.variant: '{tie.variant}' is not a one-slope variant of {cfg.model} "
                f"(variants: {', '.join(k for k, v in REGISTRY.items() if v.base == cfg.model) or 'none'})"
            )
    tie_total = (tie.epochs * len(loader)) if tie is not None else 0
    weight = (
        torch.tensor(cfg.loss.class_weights, dtype=torch.float32)
        if cfg.loss.class_weights
        else None
    )
    if weight is not None and len(weight) != n:
        raise ValueError(
            f"loss.class_weights has {len(weight)} values, the label set '{labels.name}' has {n} classes"
        )
    stages = [
        s for s in cfg.stages if s.epochs > 0 and (s.name == "full" or isinstance(model, ERFPSPNet))
    ]
    history: list[dict[str, Any]] = []
    start_stage, start_epoch, best, steps = 0, 0, -1.0, 0
    opt_state: dict[str, Any] | None = None
    if resume and (out / "last.pt").exists():
        ck = load_checkpoint(out / "last.pt")
        model.load_state_dict(ck.model.state_dict())
        st = ck.state
        start_stage, start_epoch, best, steps = st["stage"], st["epoch"], st["best"], st["steps"]
        history = json.loads(st["history"])
        opt_state = st["optimizer"]
    ddp: nn.Module = (
        nn.parallel.DistributedDataParallel(model, find_unused_parameters=True)
        if world > 1
        else model
    )
    global_epoch = len(history)
    bf16 = resolve_precision(cfg.precision) == "bf16"
    if main and progress:
        print(f"precision: {'bf16 autocast' if bf16 else 'fp32'} (recipe: {cfg.precision})")
    for si in range(start_stage, len(stages)):
        stage = stages[si]
        if isinstance(model, ERFPSPNet):
            model.encoder_only = stage.name == "encoder"
        first = start_epoch if si == start_stage else 0
        if first >= stage.epochs:
            continue  # finished in an earlier run
        optim = torch.optim.Adam(
            param_groups(model, cfg.optim.head_lr_scale), weight_decay=cfg.optim.weight_decay
        )
        scales = [g["lr_scale"] for g in optim.param_groups]
        if opt_state is not None and si == start_stage:
            if len(opt_state["param_groups"]) != len(scales):
                raise ConfigError(
                    f"optim.head_lr_scale: {out / 'last.pt'} was saved with "
                    f"{len(opt_state['param_groups'])} parameter group(s), this recipe makes "
                    f"{len(scales)}; resume with the recipe it was started with"
                )
            optim.load_state_dict(opt_state)
            for group, scale in zip(optim.param_groups, scales, strict=True):
                group["lr_scale"] = scale
        for group in optim.param_groups:
            group["lr"] = cfg.optim.lr * group["lr_scale"] * cfg.optim.lr_decay**first
        for epoch in range(first, stage.epochs):
            global_epoch += 1
            data.epoch = global_epoch
            mix.set_epoch(global_epoch)
            if isinstance(sampler, DistributedSampler):
                sampler.set_epoch(global_epoch)
            t0 = time.time()
            losses = []
            bar = tqdm(
                loader,
                desc=f"{stage.name} {epoch + 1}/{stage.epochs}",
                unit="batch",
                disable=not (progress and main),
                leave=False,
            )
            ddp.train()
            for batch in bar:
                x, y = batch[0], batch[1]
                if cfg.channels_last:
                    x = x.contiguous(memory_format=torch.channels_last)
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    logits = ddp(x)
                logits = logits.float()
                if logits.shape[-2:] != y.shape[-2:]:  # encoder stage: labels at 1/8 resolution
                    y = F.interpolate(y[:, None].float(), size=logits.shape[-2:], mode="nearest")[
                        :, 0
                    ].long()
                if cfg.loss.kind == "focal":
                    loss = focal_loss(logits, y, cfg.loss.gamma, weight, labels.ignore_index)
                else:
                    loss = F.cross_entropy(
                        logits, y, weight=weight, ignore_index=labels.ignore_index
                    )
                if cfg.loss.dice_weight:
                    loss = loss + cfg.loss.dice_weight * dice_loss(
                        logits, y, dice, labels.ignore_index
                    )
                if cfg.distill is not None and stage.name == "full":
                    loss = loss + cfg.distill.weight * distill_loss(
                        logits, batch[2], cfg.distill.temperature, y, labels.ignore_index, skip
                    )
                if curbs is not None and cfg.curbs is not None and cfg.curbs.soft:
                    loss = loss + cfg.curbs.soft * soft_curb_loss(logits, batch[-1], curbs.curb_id)
                optim.zero_grad(set_to_none=True)
                loss.backward()
                optim.step()
                losses.append(float(loss.detach()))
                steps += 1
                if tie is not None:
                    tie_step(model, steps, tie_total)
                bar.set_postfix(loss=f"{np.mean(losses[-20:]):.4f}")
                if cfg.max_steps and steps >= cfg.max_steps:
                    break
            for group in optim.param_groups:
                group["lr"] *= cfg.optim.lr_decay
            entry: dict[str, Any] = {
                "stage": stage.name,
                "epoch": epoch + 1,
                "global_epoch": global_epoch,
                "loss": float(np.mean(losses)) if losses else float("nan"),
                "lr": optim.param_groups[0]["lr"] / optim.param_groups[0]["lr_scale"],
                "steps": steps,
                "world": world,
            }
            if main:
                if val_sets:
                    entry["val"] = evaluate(model, val_sets, cfg, labels)
                entry["time_s"] = round(time.time() - t0, 1)
                history.append(entry)
                with open(out / "log.jsonl", "a") as fh:
                    fh.write(json.dumps(entry) + "\n")
                score = selection_score(entry, [ds.name for ds in val_sets], cfg.select)
                state = {
                    "stage": si,
                    "epoch": epoch + 1,
                    "best": best,
                    "steps": steps,
                    "history": json.dumps(history),
                    "optimizer": optim.state_dict(),
                }
                tied = tie is None or steps >= tie_total
                if stage.name == "full" and score > best and tied:
                    best = state["best"] = score
                    if tie is None:
                        save_checkpoint(out / "best.pt", model, meta, **state)
                    else:
                        variant = REGISTRY[tie.variant]
                        assert variant.convert is not None
                        one = variant.convert(copy.deepcopy(model))
                        vmeta = dataclasses.replace(meta, model=tie.variant)
                        save_checkpoint(out / "best.pt", one, vmeta, **state)
                save_checkpoint(out / "last.pt", model, meta, **state)
                _plot(history, out / "curves.png")
                if progress:
                    val = " ".join(
                        f"{k} mIoU {v['miou']:.3f}" for k, v in entry.get("val", {}).items()
                    )
                    print(
                        f"[{stage.name} {epoch + 1}/{stage.epochs}] loss {entry['loss']:.4f} {val} ({entry['time_s']} s)",
                        flush=True,
                    )
            if world > 1:
                dist.barrier()
            if cfg.max_steps and steps >= cfg.max_steps:
                break
        if cfg.max_steps and steps >= cfg.max_steps:
            break
    if isinstance(model, ERFPSPNet):
        model.encoder_only = False
    if world > 1:
        dist.destroy_process_group()
    return history[-1] if history else {}


def _init(model: nn.Module, cfg: TrainConfig, labels: LabelSet, data: TrainSet) -> list[str]:
    """Load `init.weights` into `model`; the classes whose classifier rows start fresh. An
    exported model's folded batch norms are recalibrated on the first `RECALIBRATE_IMAGES`
    training samples (assist/models/reimport.py). A variant (`ModelSpec.base`) starts from
    its base model's weights too, or from published weights for it: they are loaded into the
    base model, which the variant's conversion then turns into this model."""
    assert cfg.init is not None
    path = Path(cfg.init.weights)
    spec = REGISTRY[cfg.model]
    if spec.base is not None and spec.convert is not None and _weights_model(path) != cfg.model:
        base = create_model(spec.base, len(labels.classes))
        fresh = _load_init(base, path, spec.base, cfg, labels, data)
        model.load_state_dict(spec.convert(base).state_dict())
        return fresh
    return _load_init(model, path, cfg.model, cfg, labels, data)


def tie_step(model: nn.Module, step: int, total: int) -> None:
    """Step `step` of `total` of drawing each per-channel PReLU's slopes to their mean: their
    spread about it is scaled so that it falls linearly to nothing at `total`, then stays
    nothing (the optimiser's step in between is undone only in the spread, not the mean)."""
    keep = 0.0 if step >= total else (total - step) / (total - step + 1)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.PReLU) and m.num_parameters > 1:
                mean = m.weight.mean()
                m.weight.copy_(mean + keep * (m.weight - mean))


def _weights_model(path: Path) -> str | None:
    """The model an assist export or checkpoint was made for (None for published weights)."""
    if path.suffix == ".onnx":
        from assist.models.reimport import read_meta

        return read_meta(path).model
    if path.suffix == ".pt":
        return load_checkpoint(path).meta.model
    return None


def _load_init(
    model: nn.Module, path: Path, name: str, cfg: TrainConfig, labels: LabelSet, data: TrainSet
) -> list[str]:
    """Load `path` into `model`, built as `name`; the classes whose rows start fresh."""
    if path.suffix == ".onnx":
        from assist.models.reimport import load_onnx_weights, recalibrate

        done = load_onnx_weights(model, path, labels, name)
        count = min(RECALIBRATE_IMAGES, len(data))
        batches = (
            torch.stack([data[i][0] for i in range(start, min(start + cfg.batch_size, count))])
            for start in range(0, count, cfg.batch_size)
        )
        recalibrate(model, done.folded, batches)
        return []
    if path.suffix != ".pt":
        from assist.models.pretrained import load_pretrained

        return load_pretrained(model, path, labels)
    ck = load_checkpoint(path)
    if ck.meta.model != name or ck.meta.label_set.name != labels.name:
        raise ConfigError(
            f"init.weights: {path} is a {ck.meta.model} checkpoint for label set "
            f"'{ck.meta.label_set.name}'; the recipe trains {name} for '{labels.name}'"
        )
    model.load_state_dict(ck.model.state_dict())
    return []


def load_config(path: Path | str) -> TrainConfig:
    return load_yaml(path, TrainConfig)
