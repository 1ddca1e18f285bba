"""Shared pieces of the command line: a one-line-error parser, JSON output, progress."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Any, NoReturn

from .._json import dumps, to_jsonable
from ..errors import FileFormatError

__all__ = ["OneLineParser", "Progress", "check_files", "print_json", "to_jsonable"]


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
    """ArgumentParser whose usage errors are one line on stderr with exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see --help)\n")


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON on stdout."""
    print(dumps(obj, indent=2))


class Progress:
    """A progress display on stderr: a bar with rate and time left on a terminal,
    a line every few seconds otherwise (logs, CI).  ``quiet=True`` silences it.

    Examples
    --------
    >>> p = Progress(3, "work", quiet=True)
    >>> for _ in range(3):
    ...     p.advance()
    >>> p.done
    3
    """

    def __init__(self, total: int, label: str, *, quiet: bool = False, interval: float = 2.0) -> None:
        self.total = max(int(total), 0)
        self.label = label
        self.quiet = quiet
        self.done = 0
        self.start = time.monotonic()
        self.interval = interval
        self._last = -math.inf
        self._tty = sys.stderr.isatty()

    def advance(self, n: int = 1, *, note: str = "") -> None:
        """Record ``n`` more units done and redraw when due."""
        self.done += n
        now = time.monotonic()
        if self.quiet:
            return
        if self._tty or now - self._last >= self.interval or self.done >= self.total:
            self._last = now
            self._draw(now, note)

    def _draw(self, now: float, note: str) -> None:
        el = now - self.start
        rate = self.done / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(24 * frac) + "-" * (24 - int(24 * frac))
        eta = f"{left:5.1f}s left" if math.isfinite(left) else "  ?  left"
        line = (f"{self.label} [{bar}] {self.done}/{self.total} {rate:6.2f}/s {eta}"
                + (f"  {note}" if note else ""))
        end = "\r" if self._tty and self.done < self.total else "\n"
        print(line, end=end, file=sys.stderr, flush=True)

    def stage(self, text: str) -> None:
        """Print a stage line (for multi-stage jobs)."""
        if not self.quiet:
            print(f"{self.label}: {text}", file=sys.stderr, flush=True)
