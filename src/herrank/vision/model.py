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


#: (kernel, channels out) of :class:`SmallCNN`'s stride-2 convs.
SMALL_CONVS = ((5, 16), (3, 32), (3, 64), (3, 64))


class SmallCNN(nn.Module):
    """A small ER-CNN for ranking inside RL on a CPU: four stride-2 convs (5x5/16, 3x3/32,
    3x3/64, 3x3/64, each with BatchNorm and ReLU) and a linear layer over the flattened last map.

    The flatten keeps where things are in the image (the groups are distances), so the model is
    built for one input shape ``input_hw`` (a ``side+top`` image is twice as wide as it is high).
    At 64x128 it is about 9 M multiply-adds per image, against about 100 M for
    :class:`PaperCNN` at 64x64.
    """

    def __init__(self, n_classes: int, input_hw: tuple[int, int], batch_norm: bool = True,
                 in_channels: int = 3) -> None:
        super().__init__()
        if n_classes < 2:
            raise ValueError(f"n_classes must be >= 2, got {n_classes}")
        self.n_classes = int(n_classes)
        self.batch_norm = bool(batch_norm)
        self.input_hw = (int(input_hw[0]), int(input_hw[1]))
        layers: list[nn.Module] = []
        c, (h, w) = in_channels, self.input_hw
        for k, out in SMALL_CONVS:
            layers += [nn.Conv2d(c, out, k, stride=2, padding=(k - 1) // 2, bias=not batch_norm)]
            if batch_norm:
                layers.append(nn.BatchNorm2d(out))
            layers.append(nn.ReLU(inplace=True))
            c, h, w = out, conv_out(h, k, 2, (k - 1) // 2), conv_out(w, k, 2, (k - 1) // 2)
        if h < 1 or w < 1:
            raise ValueError(f"input {self.input_hw} is too small for {len(SMALL_CONVS)} stride-2 convs")
        layers += [nn.Flatten(), nn.Linear(c * h * w, n_classes)]
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(N, n_classes)``."""
        if tuple(x.shape[2:]) != self.input_hw:
            raise ValueError(f"SmallCNN built for {self.input_hw} inputs, got {tuple(x.shape[2:])}")
        return self.net(x)  # type: ignore[no-any-return]

    @torch.no_grad()
    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax probabilities."""
        return torch.softmax(self.forward(x), dim=-1)


#: Architectures by name (``FitConfig.arch``).
ARCHS = ("paper", "small")
CNN = PaperCNN | SmallCNN


def make_cnn(arch: str, n_classes: int, batch_norm: bool, input_hw: tuple[int, int]) -> CNN:
    """The CNN ``arch`` names (``paper`` ignores ``input_hw``: it takes any size)."""
    if arch == "paper":
        return PaperCNN(n_classes, batch_norm)
    if arch == "small":
        return SmallCNN(n_classes, input_hw, batch_norm)
    raise ValueError(f"unknown CNN architecture {arch!r}; choose from {', '.join(ARCHS)}")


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
