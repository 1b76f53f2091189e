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

import copy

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


#: (kernel, channels out, stride) of :class:`KeypointCNN`'s convs; the last one's channels are
#: the keypoints.
KEYPOINT_CONVS = ((5, 16, 2), (3, 32, 1), (3, 32, 2), (3, 16, 1))


class KeypointCNN(nn.Module):
    """Convs, then a spatial soft-argmax per feature map and view, then a small MLP.

    The spatial soft-argmax (Levine et al. 2016, "End-to-End Training of Deep Visuomotor
    Policies") turns each of the last conv's maps into the expected image coordinates of its
    softmax, a learned keypoint such as the tool tip or the handle, with sub-pixel precision. An
    image of ``k`` square views side by side is split into its views first, so every keypoint
    has coordinates in each view. The MLP reads the ``2 x keypoints x k`` coordinates: positions,
    which is what the groups (distances) are about, from few parameters.
    """

    def __init__(self, n_classes: int, input_hw: tuple[int, int], batch_norm: bool = True,
                 in_channels: int = 3, hidden: int = 64) -> None:
        super().__init__()
        if n_classes < 2:
            raise ValueError(f"n_classes must be >= 2, got {n_classes}")
        h, w = int(input_hw[0]), int(input_hw[1])
        if w % h:
            raise ValueError(f"input {input_hw}: the width must be a whole number of square views")
        self.n_classes = int(n_classes)
        self.batch_norm = bool(batch_norm)
        self.input_hw = (h, w)
        self.views = w // h
        layers: list[nn.Module] = []
        c = in_channels
        for k, out, s in KEYPOINT_CONVS:
            layers.append(nn.Conv2d(c, out, k, stride=s, padding=(k - 1) // 2, bias=not batch_norm))
            if batch_norm:
                layers.append(nn.BatchNorm2d(out))
            layers.append(nn.ReLU(inplace=True))
            c = out
        self.convs = nn.Sequential(*layers[:-1])  # no ReLU before the softmax
        self.keypoints = c
        self.head = nn.Sequential(nn.Linear(2 * c * self.views, hidden), nn.ReLU(inplace=True),
                                  nn.Linear(hidden, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, n_classes))

    def coordinates(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, views, keypoints, 2)`` expected (x, y) in [-1, 1] of each map's softmax, per view."""
        if tuple(x.shape[2:]) != self.input_hw:
            raise ValueError(f"KeypointCNN built for {self.input_hw} inputs, got {tuple(x.shape[2:])}")
        h = x.shape[2]
        views = torch.cat([x[..., i * h:(i + 1) * h] for i in range(self.views)], dim=0)
        f = self.convs(views)
        n, c, fh, fw = f.shape
        p = torch.softmax(f.reshape(n, c, fh * fw), dim=-1).reshape(n, c, fh, fw)
        ys = torch.linspace(-1.0, 1.0, fh, device=x.device)
        xs = torch.linspace(-1.0, 1.0, fw, device=x.device)
        coords = torch.stack([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=-1)  # (n, c, 2)
        return coords.reshape(self.views, -1, c, 2).transpose(0, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(N, n_classes)``."""
        return self.head(self.coordinates(x).flatten(1))  # type: ignore[no-any-return]

    @torch.no_grad()
    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax probabilities."""
        return torch.softmax(self.forward(x), dim=-1)


#: Unit of the distance head's regression loss (m): a 2 cm error costs about as much as a group.
DISTANCE_SCALE = 0.02


class DistanceGroups(nn.Module):
    """A rank head that reads the groups off a predicted distance (``FitConfig.head="distance"``).

    The groups are not five unrelated classes: group 0 is "opened" (or "moved"), and groups 1-4
    are bins of one distance between three ``edges``. The backbone (a CNN with 3 outputs)
    predicts the logit of "opened" and a Normal distribution over the distance (mean ``mu`` in
    metres, scale ``sigma = softplus(.) + 1 mm``). The output is the log-probability of each
    group: ``p(0) = sigmoid(logit)``, ``p(k) = (1 - p(0)) P(edge_{k-1} <= d < edge_k)``, so the
    arg-max, the softmax and a cross-entropy loss all work as for a plain 5-class CNN, while a
    neighbouring group costs less than a far one. :meth:`distance_loss` adds the distance itself
    as a dense target.
    """

    def __init__(self, backbone: nn.Module, edges: tuple[float, ...]) -> None:
        super().__init__()
        self.backbone = backbone
        self.n_classes = len(edges) + 2
        self.batch_norm = bool(getattr(backbone, "batch_norm", False))
        if hasattr(backbone, "input_hw"):
            self.input_hw = backbone.input_hw
        self.edges: torch.Tensor
        self.register_buffer("edges", torch.tensor(edges, dtype=torch.float32))

    def params(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(opened logit, mu, sigma), each ``(N,)``."""
        out = self.backbone(x)
        return out[:, 0], out[:, 1], nn.functional.softplus(out[:, 2]) + 1e-3

    def group_log_probs(self, logit: torch.Tensor, mu: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
        """``(N, n_classes)`` log-probabilities of the groups."""
        cdf = torch.special.ndtr((self.edges[None, :] - mu[:, None]) / sigma[:, None])
        zeros, ones = torch.zeros_like(mu)[:, None], torch.ones_like(mu)[:, None]
        bins = torch.diff(torch.cat([zeros, cdf, ones], dim=1), dim=1).clamp_min(1e-12)
        closed = nn.functional.logsigmoid(-logit)[:, None]
        return torch.cat([nn.functional.logsigmoid(logit)[:, None], closed + bins.log()], dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Log-probabilities ``(N, n_classes)`` (used as logits)."""
        return self.group_log_probs(*self.params(x))

    def distance_loss(self, x: torch.Tensor, distance: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(group log-probabilities, mean Huber loss of ``mu`` against ``distance`` in units of
        :data:`DISTANCE_SCALE`). The scale ``sigma`` learns from the group loss alone."""
        logit, mu, sigma = self.params(x)
        loss = nn.functional.smooth_l1_loss(mu / DISTANCE_SCALE, distance / DISTANCE_SCALE)
        return self.group_log_probs(logit, mu, sigma), loss

    @torch.no_grad()
    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """Group probabilities."""
        return self.forward(x).exp()


#: Architectures by name (``FitConfig.arch``) and heads (``FitConfig.head``).
ARCHS = ("paper", "keypoint")
HEADS = ("classes", "distance")
CNN = PaperCNN | KeypointCNN | DistanceGroups


def make_cnn(arch: str, n_classes: int, batch_norm: bool, input_hw: tuple[int, int],
             head: str = "classes", edges: tuple[float, ...] | None = None) -> CNN:
    """The CNN ``arch`` names (``paper`` ignores ``input_hw``: it takes any size), with a plain
    class head or, for ``head="distance"``, :class:`DistanceGroups` over ``edges``."""
    if head not in HEADS:
        raise ValueError(f"unknown head {head!r}; choose from {', '.join(HEADS)}")
    outputs = n_classes
    if head == "distance":
        if edges is None or len(edges) + 2 != n_classes:
            raise ValueError(f"the distance head needs {n_classes - 2} bin edges, got {edges}")
        outputs = 3
    if arch == "paper":
        backbone: PaperCNN | KeypointCNN = PaperCNN(outputs, batch_norm)
    elif arch == "keypoint":
        backbone = KeypointCNN(outputs, input_hw, batch_norm)
    else:
        raise ValueError(f"unknown CNN architecture {arch!r}; choose from {', '.join(ARCHS)}")
    return backbone if head == "classes" else DistanceGroups(backbone, tuple(float(e) for e in edges or ()))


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


def for_inference(model: nn.Module) -> nn.Module:
    """An evaluation copy of ``model`` that computes the same function in fewer CPU cycles:
    every BatchNorm that follows a conv is folded into the conv's weights, and the weights are
    stored channels-last (feed it :func:`to_input` made channels-last). Predictions agree with
    the original's up to float rounding; ``model`` itself is not changed."""
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    def fold(module: nn.Module) -> None:
        for name, child in module.named_children():
            if isinstance(child, nn.Sequential):
                layers, out = list(child), []
                while layers:
                    layer = layers.pop(0)
                    if isinstance(layer, nn.Conv2d) and layers and isinstance(layers[0], nn.BatchNorm2d):
                        layer = fuse_conv_bn_eval(layer, layers.pop(0))  # type: ignore[arg-type]
                    out.append(layer)
                setattr(module, name, nn.Sequential(*out))
            else:
                fold(child)

    fast = copy.deepcopy(model).eval()
    fold(fast)
    return fast.to(memory_format=torch.channels_last)  # type: ignore[call-overload,no-any-return]


def to_input(images: torch.Tensor) -> torch.Tensor:
    """``(N, H, W, 3)`` uint8 -> ``(N, 3, H, W)`` float in [-0.5, 0.5]."""
    return images.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)
