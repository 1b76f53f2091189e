"""``Episodes`` lives in :mod:`herrank.core.episode`; this name is kept for imports."""

from herrank.core.episode import Episodes

__all__ = ["Episodes"]
