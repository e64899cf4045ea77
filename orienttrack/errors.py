"""The library's own exception types, and the one guard of its optional heavy dependencies.

* :class:`FormatError` -- a file is not a valid orienttrack file;
* :class:`MissingDependencyError` -- torch, gtsam or matplotlib is needed and not installed;
  raised by :func:`missing_dependency`, the guard used where the package loads them: the
  lazy names of :mod:`orienttrack.learn` and :mod:`orienttrack.data` (torch), the gtsam
  smoothers' constructors and :func:`orienttrack.quaternion.to_gtsam` / ``from_gtsam``
  (gtsam), and the experiments' check before any work
  (:func:`orienttrack.experiments.reproduce.preflight`).
"""

from __future__ import annotations

import contextlib

__all__ = ["FormatError", "MissingDependencyError", "missing_dependency", "OPTIONAL_DEPENDENCIES"]

#: The heavy dependencies ``import orienttrack`` never imports: module name -> pip package.
OPTIONAL_DEPENDENCIES = {"torch": "torch", "gtsam": "gtsam", "matplotlib": "matplotlib"}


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


class MissingDependencyError(ImportError):
    """An optional dependency (:data:`OPTIONAL_DEPENDENCIES`) is needed and not installed.

    A subclass of :class:`ImportError`; the message names the package, what needs it and
    how to install it. The ``orienttrack`` command reports it as a usage error (status 2).

    Parameters
    ----------
    package : str
        The missing package (``"torch"``).
    purpose : str
        What needs it (``"orienttrack.learn.IsotropicBinghamRegression"``).
    """

    def __init__(self, package: str, purpose: str):
        self.package = package
        self.purpose = purpose
        pip = OPTIONAL_DEPENDENCIES.get(package, package)
        super().__init__(f"{purpose} needs {package}, which is not installed (pip install {pip})", name=package)


@contextlib.contextmanager
def missing_dependency(purpose: str):
    """Turn the import failure of an optional dependency inside the block into a clear error.

    Parameters
    ----------
    purpose : str
        What the block loads, for the message.

    Raises
    ------
    MissingDependencyError
        When a module of :data:`OPTIONAL_DEPENDENCIES` (or one of its submodules) cannot be
        found; any other ``ImportError`` propagates unchanged.

    Examples
    --------
    >>> with missing_dependency("the figures"):
    ...     import matplotlib  # doctest: +SKIP
    """
    try:
        yield
    except ModuleNotFoundError as exc:
        top = (exc.name or "").partition(".")[0]
        if top not in OPTIONAL_DEPENDENCIES:
            raise
        raise MissingDependencyError(top, purpose) from exc
