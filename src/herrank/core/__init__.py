"""The bottom layer every other part may import: episodes, env facts and atomic file writes
(beside :mod:`herrank.errors` and :mod:`herrank.config`)."""

from herrank.core.envinfo import EnvInfo
from herrank.core.episode import Episodes
from herrank.core.io import atomic_savez, atomic_torch_save, deferred_signals

__all__ = ["EnvInfo", "Episodes", "atomic_savez", "atomic_torch_save", "deferred_signals"]
