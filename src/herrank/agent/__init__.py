"""The DDPG learner: networks, running normalisers and the update."""

from herrank.agent.ddpg import DDPG
from herrank.agent.normalizer import Normalizer

__all__ = ["DDPG", "Normalizer"]
