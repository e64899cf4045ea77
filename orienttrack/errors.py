"""The library's own exception types."""

from __future__ import annotations

__all__ = ["FormatError"]


class FormatError(ValueError):
    """A file (or serialised dict) is not a valid orienttrack file.

    Raised by every loader in the library for truncated or corrupt archives, missing or
    malformed entries, unknown kinds, nesting that is too deep and sizes that do not match
    the arrays present. The message names the file and what is wrong. A subclass of
    :class:`ValueError`, so ``except ValueError`` keeps working.

    Parameters
    ----------
    source : str or os.PathLike
        The file (or ``"dict"`` for in-memory data) being read.
    problem : str
        What is wrong with it.
    """

    def __init__(self, source, problem: str):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")
