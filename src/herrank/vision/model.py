"""The paper's CNN (both the ER-CNN and the handle detector), as a PyTorch module.

The paper's table (filter, number, stride):

    Conv+ReLU 20x20, 24, /2 -> MaxPool 7x7 -> Conv+ReLU 15x15, 48, /2 -> MaxPool 4x4
    -> Conv+ReLU 10x10, 96, /2 -> Conv 1x1, 2 (5 for the ER-CNN), /2 -> Softmax

Read literally (no padding, pool stride = pool size) a 256x256 input shrinks to zero before the
last layer (256 -> 119 -> 17 -> 2 -> 0). We keep every listed filter size, count and stride and
choose:

* "same"-style padding ``(k - 1) // 2`` on every conv, so a stride-2 conv halves the size;
* pool strides of 2 (with padding ``(k - 1) // 2``), i.e. overlapping pools, the usual choice
  for large pool windows (AlexNet's 3x3/2);
* a global average pool after the 1x1 conv, so the output is one logit per class for any input
  size (the softmax lives in the cross-entropy loss; :meth:`PaperCNN.predict_proba` applies it).

For 256x256 the maps are 128 (conv1) -> 64 (pool1) -> 32 (conv2) -> 16 (pool2) -> 8 (conv3)
-> 4 (conv4) -> 1 (global pool). ``batch_norm=True`` (the ``cpu`` fitting preset) adds a
BatchNorm after each ReLU conv, which trains much faster on a CPU budget; the ``paper`` preset
keeps the plain table.
"""

from __future__ import annotations

import torch
from torch import nn

#: (kernel, channels out, stride) of the three ReLU convs, and the two max pools' kernels.
CONVS = ((20, 24, 2), (15, 48, 2), (10, 96, 2))
POOLS = (7, 4)
POOL_STRIDE = 2


def conv_out(size: int, kernel: int, stride: int, padding: int) -> int:
    """Output size of a conv or pool along one axis."""
    return (size + 2 * padding - kernel) // stride + 1


class PaperCNN(nn.Module):
    """The paper's CNN with ``n_classes`` outputs (5 for the ER-CNN, 2 for the handle detector).

    Input: ``(N, 3, H, W)`` float images scaled to about [-0.5, 0.5] (see :func:`to_input`).
    Output: ``(N, n_classes)`` logits.
    """

    def __init__(self, n_classes: int, batch_norm: bool = False, in_channels: int = 3) -> None:
        super().__init__()
        if n_classes < 2:
            raise ValueError(f"n_classes must be >= 2, got {n_classes}")
        self.n_classes = int(n_classes)
        self.batch_norm = bool(batch_norm)
        layers: list[nn.Module] = []
        c = in_channels
        for i, (k, out, s) in enumerate(CONVS):
            layers += [nn.Conv2d(c, out, k, stride=s, padding=(k - 1) // 2), nn.ReLU(inplace=True)]
            if batch_norm:
                layers.append(nn.BatchNorm2d(out))
            if i < len(POOLS):
                p = POOLS[i]
                layers.append(nn.MaxPool2d(p, stride=POOL_STRIDE, padding=(p - 1) // 2))
            c = out
        layers += [nn.Conv2d(c, n_classes, 1, stride=2), nn.AdaptiveAvgPool2d(1), nn.Flatten()]
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(N, n_classes)``."""
        return self.net(x)  # type: ignore[no-any-return]

    @torch.no_grad()
    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax probabilities (the paper's last layer)."""
        return torch.softmax(self.forward(x), dim=-1)


def feature_sizes(size: int) -> list[int]:
    """Spatial size after each stage for a square ``size`` input (conv1, pool1, ..., conv4)."""
    out = []
    for i, (k, _, s) in enumerate(CONVS):
        size = conv_out(size, k, s, (k - 1) // 2)
        out.append(size)
        if i < len(POOLS):
            size = conv_out(size, POOLS[i], POOL_STRIDE, (POOLS[i] - 1) // 2)
            out.append(size)
    out.append(conv_out(size, 1, 2, 0))
    return out


def to_input(images: torch.Tensor) -> torch.Tensor:
    """``(N, H, W, 3)`` uint8 -> ``(N, 3, H, W)`` float in [-0.5, 0.5]."""
    return images.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)
