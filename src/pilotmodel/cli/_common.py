"""Shared pieces of the command line: a one-line-error parser, JSON output, file checks.

The progress display of every command is :class:`pilotmodel.progress.TerminalProgress`.
"""

from __future__ import annotations

import argparse
import os
from typing import Any, NoReturn

from .._json import dumps, to_jsonable
from ..errors import FileFormatError

__all__ = ["OneLineParser", "check_files", "json_text", "print_json", "to_jsonable"]


def check_files(*paths: str | os.PathLike[str] | None) -> None:
    """Refuse a missing input file at once, before the command imports its implementation.

    The message is the readers' own (``PATH: no such file``); whatever else is wrong with a file
    is left to its reader.  ``None`` (an option not given) is skipped.

    Examples
    --------
    >>> check_files(None, __file__)
    >>> check_files("no/such.csv")
    Traceback (most recent call last):
    ...
    pilotmodel.errors.FileFormatError: no/such.csv: no such file
    """
    for path in paths:
        if path is not None and not os.path.lexists(path):
            raise FileFormatError(f"{os.fspath(path)}: no such file")


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr with exit status 2.

    Abbreviated options are refused (``allow_abbrev=False``): with ``--structure`` and
    ``--structures`` both in one command's family, an abbreviation silently meant another option.

    Examples
    --------
    >>> p = OneLineParser(prog="x")
    >>> _ = p.add_argument("--structures")
    >>> p.parse_known_args(["--structure", "paper"])[1]
    ['--structure', 'paper']
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see --help)\n")


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON text with a final newline, for a file (the one serializer)."""
    return dumps(obj, indent=2) + "\n"


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON on stdout."""
    print(dumps(obj, indent=2))
