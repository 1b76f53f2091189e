"""Vision: the paper's CNN, ER-CNN data sets (Algorithm 2), fitting, and the CNN ranker.

``herrank dataset`` builds data sets from training logs; ``herrank fit-cnn`` fits the CNN;
``--ranker cnn:PATH`` ranks episodes with it inside RL.
"""

from herrank.vision.model import PaperCNN, feature_sizes

__all__ = ["PaperCNN", "feature_sizes"]
