"""Vision: the paper's CNN, ER-CNN data sets (Algorithm 2), fitting, the CNN ranker, and the
door-handle detector (segmentation labels, domain randomisation, augmentation, online
fine-tuning, the detection-gated controller).

``herrank dataset`` builds data sets (``--task rank`` from training logs, ``--task handle`` from
the end-effector camera); ``herrank fit-cnn`` fits the CNN; ``--ranker cnn:PATH`` ranks episodes
with it inside RL; ``--handle-detector PATH --detector-online`` fine-tunes a detector during RL;
``herrank run --gate`` pushes only once the detector sees the handle.
"""

from herrank.vision.model import DistanceGroups, KeypointCNN, PaperCNN, feature_sizes

__all__ = ["DistanceGroups", "KeypointCNN", "PaperCNN", "feature_sizes"]
