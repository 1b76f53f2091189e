"""Image augmentation as in the paper (horizontal flip, random rotation, translation, colour
distortion), built from kornia's augmentation modules (kornia runs on the CPU torch pinned here;
torchvision does not import beside it).

A spec string configures it: ``"none"``; ``"paper"`` (the defaults below); or comma-separated
overrides of the paper defaults, e.g. ``"paper,rotation=10,hue=0"`` or ``"flip=0,translate=0.2"``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from herrank.errors import UsageError


@dataclass(frozen=True)
class AugmentConfig:
    """Augmentation strengths (the paper's kinds; values are ours: the paper gives none)."""

    flip: float = 0.5  # probability of a horizontal flip
    rotation: float = 15.0  # degrees, uniform in [-rotation, rotation]
    translate: float = 0.1  # fraction of the image size, each axis
    brightness: float = 0.3
    contrast: float = 0.3
    saturation: float = 0.3
    hue: float = 0.05
    color_p: float = 0.8  # probability of the colour distortion


def parse_augment(spec: str) -> AugmentConfig | None:
    """``"none"``/``""`` -> None, ``"paper"`` -> defaults, ``"k=v,..."`` -> overridden defaults."""
    spec = spec.strip()
    if spec in ("", "none"):
        return None
    fields = {f.name for f in dataclasses.fields(AugmentConfig)}
    values: dict[str, float] = {}
    for part in spec.split(","):
        part = part.strip()
        if part in ("paper", ""):
            continue
        key, sep, val = part.partition("=")
        if not sep or key not in fields:
            raise UsageError(f"bad augmentation {part!r}: use 'none', 'paper' or "
                             f"key=value with keys {', '.join(sorted(fields))}")
        try:
            values[key] = float(val)
        except ValueError:
            raise UsageError(f"bad augmentation value {part!r}: not a number") from None
        if values[key] < 0:
            raise UsageError(f"augmentation {key} must be >= 0, got {values[key]}")
    cfg = AugmentConfig(**values)
    for key in ("flip", "color_p"):
        if getattr(cfg, key) > 1:
            raise UsageError(f"augmentation {key} is a probability, got {getattr(cfg, key)}")
    return cfg


def make_augmenter(cfg: AugmentConfig) -> nn.Module:
    """A kornia pipeline on ``(N, 3, H, W)`` float images in [0, 1]."""
    import kornia.augmentation as K

    return K.AugmentationSequential(
        K.RandomHorizontalFlip(p=cfg.flip),
        K.RandomAffine(degrees=cfg.rotation, translate=(cfg.translate, cfg.translate),
                       padding_mode="reflection", p=1.0),
        K.ColorJitter(cfg.brightness, cfg.contrast, cfg.saturation, cfg.hue, p=cfg.color_p),
    )


def augment_batch(augmenter: nn.Module, images: np.ndarray) -> torch.Tensor:
    """``(N, H, W, 3)`` uint8 -> augmented ``(N, 3, H, W)`` CNN input (as :func:`to_input`)."""
    x = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float().div_(255.0)
    with torch.no_grad():
        x = augmenter(x).clamp_(0.0, 1.0)
    return x.sub_(0.5)


def sample_grid(images: np.ndarray, augmenter: nn.Module, path: Path, variants: int = 5,
                title: str = "augmentation samples") -> None:
    """PNG grid: each row is one original image followed by ``variants`` augmented copies."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(images)
    fig, axes = plt.subplots(n, variants + 1, figsize=(1.6 * (variants + 1), 1.6 * n + 0.4),
                             squeeze=False)
    for i in range(n):
        aug = augment_batch(augmenter, np.repeat(images[i:i + 1], variants, axis=0)).add(0.5)
        row = [images[i]] + [(a.permute(1, 2, 0).numpy() * 255).astype(np.uint8) for a in aug]
        for j, im in enumerate(row):
            ax = axes[i, j]
            ax.imshow(im)
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title("original" if j == 0 else f"aug {j}", fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
