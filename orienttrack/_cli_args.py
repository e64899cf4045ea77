"""Argument checking shared by the ``orienttrack`` commands (internal API).

Every command validates all of its arguments before doing any work, and a bad argument
ends in one line on standard error and exit status 2:

* single values are checked by the argparse ``type`` factories here
  (:func:`int_at_least`, :func:`int_between`, :func:`output_folder`) and by
  ``choices=`` built from the library's registries (:func:`names_of`);
* checks that involve several arguments or the environment are *validators*: functions
  ``validate(args)`` registered on a subparser with :func:`add_validator`, run by
  :func:`run_validators` after parsing, each raising :class:`UsageError`
  (:func:`check_cache_writable` is one).

:class:`Parser` is the ``ArgumentParser`` that prints one line per usage error.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

__all__ = [
    "Parser",
    "UsageError",
    "int_at_least",
    "int_between",
    "output_folder",
    "names_of",
    "add_validator",
    "run_validators",
    "check_cache_writable",
]


class UsageError(Exception):
    """A bad command-line argument found after parsing (printed as one line, exit 2)."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line: ``prog: error: message``."""

    def error(self, message):  # noqa: D401 - argparse's hook
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def int_at_least(minimum: int, maximum: int | None = None):
    """An argparse type: an integer ``>= minimum`` (and ``<= maximum`` when given)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            bound = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"
            raise argparse.ArgumentTypeError(f"expected an integer {bound}, got {value}")
        return value

    parse.__name__ = "integer"
    return parse


def int_between(minimum: int, maximum: int):
    """An argparse type: an integer in ``[minimum, maximum]``."""
    return int_at_least(minimum, maximum)


def output_folder(text: str) -> str:
    """An argparse type: a folder to write to (it may not exist yet, but must not be a file).

    Its nearest existing ancestor must be a writable folder. Returns ``text`` unchanged.
    """
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {text!r}: {str(parent)!r} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write to {str(parent)!r}")
    return text


output_folder.__name__ = "folder"


def names_of(registry_loader) -> list[str] | None:
    """The names a registry offers, for ``choices=``; ``None`` when the registry is unavailable.

    ``registry_loader`` is a function returning an iterable of names (called once, at
    parser construction); an ImportError means that part of the library is missing, and the
    command then reports it when run.
    """
    try:
        return sorted(registry_loader())
    except ImportError:
        return None


def add_validator(parser: argparse.ArgumentParser, validate) -> None:
    """Register ``validate(args)`` to run on ``parser``'s arguments after parsing."""
    existing = parser.get_default("validators") or ()
    parser.set_defaults(validators=(*existing, validate))


def run_validators(args) -> None:
    """Run every validator registered for the parsed command (raise :class:`UsageError`)."""
    for validate in getattr(args, "validators", ()) or ():
        validate(args)


def check_cache_writable(args) -> None:
    """Validator: the data cache folder can be created and written (unless ``--no-cache``)."""
    if getattr(args, "no_cache", False):
        return
    from .data.cache import cache_dir

    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-test-"):
            pass
    except OSError as exc:
        where = os.environ.get("ORIENTTRACK_CACHE")
        source = f"ORIENTTRACK_CACHE={where!r}" if where else str(folder)
        raise UsageError(f"cannot write the data cache ({source}): {exc.strerror or exc}") from None


def report_usage_error(prog: str, message: str) -> int:
    """Print ``prog: error: message`` on standard error; return exit status 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2
