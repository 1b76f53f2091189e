"""The CNN fit's settings and presets, without torch: ``herrank fit-cnn``'s flags are built from
them, and building the CLI's parser must not import torch."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PRESETS", "FitConfig"]


@dataclass(frozen=True)
class FitConfig:
    """Training settings; the presets (:data:`PRESETS`) are ``paper``, ``cpu`` and ``keypoint``."""

    epochs: int = 500
    batch_size: int = 16
    samples_per_epoch: int = 1000
    lr: float = 1e-3
    lr_schedule: str = "constant"
    optimizer: str = "sgd"
    momentum: float = 0.0
    weight_decay: float = 0.0
    input_size: int = 256
    crop: str = ""
    batch_norm: bool = False
    balanced: bool = False
    augment: str = "auto"
    threads: int = 1
    seed: int = 0
    arch: str = "paper"
    select: str = "accuracy"
    head: str = "classes"
    distance_weight: float = 1.0


#: ``paper``: the paper's table (batch 16, SGD at 0.001, 1000 samples per epoch, 500 epochs,
#: 256x256). ``cpu``: what reaches its accuracy in minutes on this 2-core CPU: 128x128 input (the
#: CNN is fully convolutional; 4x fewer pixels), BatchNorm, Adam, class-balanced sampling.
#: ``keypoint``: the ER-CNN for ranking inside RL: :class:`~herrank.vision.model.KeypointCNN`
#: (spatial soft-argmax keypoints) with the distance head at 64 pixels per view, the cpu preset's
#: optimiser, small random shifts (a shift keeps every distance in the image; flips and colour
#: changes are left out) and the kept epoch chosen by balanced validation accuracy.
PRESETS: dict[str, FitConfig] = {
    "paper": FitConfig(),
    "cpu": FitConfig(epochs=12, batch_size=32, lr=1e-3, optimizer="adam", input_size=128,
                     batch_norm=True, balanced=True, weight_decay=1e-4),
    "keypoint": FitConfig(epochs=60, batch_size=32, lr=1e-3, optimizer="adam", input_size=64,
                          batch_norm=True, balanced=True, weight_decay=1e-4, arch="keypoint",
                          head="distance", select="balanced",
                          augment="flip=0,rotation=0,translate=0.06,brightness=0,contrast=0,"
                                  "saturation=0,hue=0,color_p=0"),
}
