"""One progress protocol for long work, a silent implementation and a terminal display.

Long-running functions (fits with a bootstrap, reports, studies, the demo, batches) take
``progress: Progress | None = None`` and call it as ``progress(done, total, message)``:

* ``done`` — units of work finished so far (stages, draws, files);
* ``total`` — how many there will be, or ``None`` when that is not known (a list of stages);
* ``message`` — what is happening now (may be empty).

Any callable with that signature is a :class:`Progress` (a lambda, a bound method, a
GUI's callback).  :class:`NullProgress` does nothing; :class:`TerminalProgress` draws
on stderr for the command line.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Protocol, TextIO, runtime_checkable

__all__ = ["NullProgress", "Progress", "TerminalProgress", "as_progress"]


@runtime_checkable
class Progress(Protocol):
    """Receives progress reports: ``progress(done, total, message)``.

    Examples
    --------
    >>> seen = []
    >>> def record(done: int, total: int | None, message: str = "") -> None:
    ...     seen.append((done, total, message))
    >>> p: Progress = record
    >>> p(1, 3, "draw 1")
    >>> seen
    [(1, 3, 'draw 1')]
    """

    def __call__(self, done: int, total: int | None, message: str = "") -> None:
        """Report that ``done`` of ``total`` units are finished; ``message`` says what is going on."""


class NullProgress:
    """A :class:`Progress` that ignores every report.

    Examples
    --------
    >>> NullProgress()(1, 2, "ignored")
    """

    __slots__ = ()

    def __call__(self, done: int, total: int | None, message: str = "") -> None:
        return None


def as_progress(progress: Progress | None) -> Progress:
    """``progress``, or a :class:`NullProgress` when it is ``None``.

    Examples
    --------
    >>> isinstance(as_progress(None), NullProgress)
    True
    """
    return NullProgress() if progress is None else progress


class TerminalProgress:
    """A progress display on a text stream (stderr by default), for the command line.

    On a terminal, a report with a known ``total`` redraws one bar line in place
    (``label [####----] 3/8  1.20/s  4.2s left  message``); a report without a total
    prints ``label: message`` on its own line when the message changes.  Off a
    terminal (a log, CI) nothing is drawn unless ``force=True``; forced, the bar is
    printed as a line at most every ``interval`` seconds and at the end, and each new
    message once.  ``quiet=True`` silences it whatever the stream.

    Parameters
    ----------
    label : str
        Prefix of every line (e.g. the command's name).
    force : bool
        Draw even when the stream is not a terminal.
    quiet : bool
        Never draw (the CLI's ``--quiet`` and ``--json``).
    stream : text stream, optional
        Where to draw (default ``sys.stderr`` at the time of the call).
    interval : float
        Seconds between bar lines off a terminal.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> show = TerminalProgress("demo", force=True, stream=out)
    >>> show(0, None, "flight tests")
    >>> show(1, None, "fitting the model")
    >>> out.getvalue().splitlines()
    ['demo: flight tests', 'demo: fitting the model']
    """

    __slots__ = ("_last", "_last_message", "_start", "_stream", "_tty", "enabled", "interval", "label")

    def __init__(self, label: str, *, force: bool = False, quiet: bool = False,
                 stream: TextIO | None = None, interval: float = 2.0) -> None:
        self.label = label
        self._stream = stream
        out = self.stream
        try:
            self._tty = bool(out.isatty())
        except (AttributeError, ValueError):  # a closed or minimal stream
            self._tty = False
        self.enabled = not quiet and (self._tty or force)
        self.interval = float(interval)
        self._start = time.monotonic()
        self._last = -math.inf
        self._last_message = ""

    @property
    def stream(self) -> TextIO:
        """The stream drawn on."""
        return self._stream if self._stream is not None else sys.stderr

    def __call__(self, done: int, total: int | None, message: str = "") -> None:
        if not self.enabled:
            return
        if total is None:
            if message and message != self._last_message:
                self._last_message = message
                self._write(f"{self.label}: {message}\n")
            return
        now = time.monotonic()
        finished = done >= total
        if not (self._tty or finished or now - self._last >= self.interval):
            return
        self._last = now
        elapsed = now - self._start
        rate = done / elapsed if elapsed > 0 else 0.0
        left = (total - done) / rate if rate > 0 else math.inf
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        bar = "#" * int(24 * frac) + "-" * (24 - int(24 * frac))
        eta = f"{left:5.1f}s left" if math.isfinite(left) else "  ?  left"
        line = f"{self.label} [{bar}] {done}/{total} {rate:6.2f}/s {eta}"
        if message:
            line += f"  {message}"
        self._write(line + ("\r" if self._tty and not finished else "\n"))

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (BrokenPipeError, ValueError):  # the terminal went away: progress is not worth a crash
            self.enabled = False
