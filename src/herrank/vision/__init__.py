"""Vision: the paper's CNN, ER-CNN data sets (Algorithm 2), fitting, the CNN ranker, and the
door-handle detector (segmentation labels, domain randomisation, augmentation, online
fine-tuning, the detection-gated controller).

``herrank dataset`` builds data sets (``--task rank`` from training logs, ``--task handle`` from
the end-effector camera); ``herrank fit-cnn`` fits the CNN; ``--ranker cnn:PATH`` ranks episodes
with it inside RL; ``--handle-detector PATH --detector-online`` fine-tunes a detector during RL;
``herrank run --gate`` pushes only once the detector sees the handle.

The models below are imported on first use: the CLI imports ``herrank.vision.cli`` to build its
parser, and that must not import torch (``herrank --help`` stays fast, and ``herrank train``
forks its plot process before torch is imported).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from herrank.vision.model import DistanceGroups, KeypointCNN, PaperCNN, feature_sizes

__all__ = ["DistanceGroups", "KeypointCNN", "PaperCNN", "feature_sizes"]


def __getattr__(name: str) -> Any:
    """The models of :mod:`herrank.vision.model`, imported when first asked for."""
    if name in __all__:
        return getattr(importlib.import_module("herrank.vision.model"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
