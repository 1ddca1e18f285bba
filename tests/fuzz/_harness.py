"""Run the command line in-process under the fuzzing layer's rules, and judge the outcome.

A run passes when

* nothing escapes ``pilotmodel.cli.main`` (an escaping exception is a traceback for a user);
* it exits 0, or 2 with exactly one line on stderr that names the command (``pilotmodel X:``
  or ``pilotmodel X: error:``); progress bars are not counted, warning lines are; with exit 0,
  stderr holds no Python warning, traceback or error line (the commands' own ``warning:``
  advice lines are allowed);
* with exit 0, nothing it printed or wrote holds a NaN or an infinity (``nan``, ``inf``,
  ``Infinity``), and ``--json`` output parses as strict JSON;
* it ends within its time bound (a SIGALRM interrupts a run that does not).

``check(argv)`` runs one command and returns a :class:`Verdict`; ``assert_clean`` fails the
test with the command line and the reason, so a counterexample can be replayed by hand.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import sys
import time
import traceback
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pilotmodel.cli import main

#: Tokens that must not appear in what a successful run prints or writes.
NONFINITE = re.compile(r"(?<![A-Za-z_/.-])(nan|-?inf(inity)?)(?![A-Za-z_]|\.[A-Za-z])", re.IGNORECASE)
#: A Python warning as the warnings module prints it.
PY_WARNING = re.compile(r"\b\w*Warning: ")
#: A progress bar line (pilotmodel.progress.TerminalProgress), not an error line.
PROGRESS = re.compile(r"\[[#-]{24}\] \d+/\d+")
#: File kinds whose text is checked for non-finite numbers after a successful run.
TEXT_SUFFIXES = {".csv", ".json", ".txt", ".cir", ".net", ".md"}


class RunTooLong(BaseException):
    """Raised by the alarm inside a run that passed its time bound (not caught by the CLI)."""


@dataclass
class Verdict:
    """What one run did and what is wrong with it ("" when nothing)."""

    argv: list[str]
    rc: int | None
    out: str
    err: str
    seconds: float
    problem: str = ""
    written: list[Path] = field(default_factory=list)

    def describe(self) -> str:
        cmd = "pilotmodel " + " ".join(_quote(a) for a in self.argv)
        tail = (self.err.strip().splitlines() or [""])[-6:]
        return f"{self.problem}\n  command: {cmd}\n  exit: {self.rc}  ({self.seconds:.1f} s)\n  " \
               + "\n  ".join(tail)


def _quote(a: str) -> str:
    return a if re.fullmatch(r"[\w./=:+,@%-]+", a) else repr(a)


@contextlib.contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    def fire(signum: int, frame: object) -> None:
        raise RunTooLong(f"ran past {seconds:g} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run(argv: Sequence[str], *, bound_s: float = 30.0, outputs: Sequence[Path] = (),
        finished: Sequence[int] = (0,)) -> Verdict:
    """Run ``pilotmodel ARGV`` in-process and judge it (see the module docstring).

    ``finished`` lists the exit statuses that mean "ran to the end" (``batch`` exits 1 when some
    recordings could not be fitted): their output is judged like a success's.
    """
    argv = [str(a) for a in argv]
    out, err = io.StringIO(), io.StringIO()
    rc: int | None = None
    problem = ""
    start = time.monotonic()
    cwd = os.getcwd()
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # as a user sees them: printed, each counted
        warnings.showwarning = _print_warning  # printed to the captured stderr (pytest records them)
        try:
            with _alarm(bound_s), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    rc = main(argv)
                except SystemExit as exc:  # argparse: usage errors and --help
                    rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except RunTooLong as exc:
            problem = f"hang: {exc}"
        except Exception:
            problem = "traceback: " + traceback.format_exc(limit=-3).strip().splitlines()[-1]
            err.write(traceback.format_exc(limit=-4))
        finally:
            os.chdir(cwd)
    seconds = time.monotonic() - start
    v = Verdict(argv=argv, rc=rc, out=out.getvalue(), err=err.getvalue(), seconds=seconds, problem=problem)
    if not v.problem:
        v.problem = _judge(v, outputs, finished)
    return v


def _print_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                   file: object = None, line: str | None = None) -> None:
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _judge(v: Verdict, outputs: Sequence[Path], finished: Sequence[int]) -> str:
    lines = [ln for ln in v.err.splitlines() if ln.strip() and not PROGRESS.search(ln)]
    if v.rc not in (2, *finished):
        return f"exit status {v.rc} (expected {', '.join(map(str, (*finished, 2)))})"
    if v.rc == 2:
        if len(lines) != 1:
            return f"error output of {len(lines)} lines (expected one)"
        if not lines[0].startswith("pilotmodel"):
            return f"error line does not name the command: {lines[0][:120]!r}"
        return ""
    # a Python warning (``file.py:12: RuntimeWarning: ...``), a traceback or an error line; the
    # commands' own advice lines (``pilotmodel realize: warning: ...``) are output, not errors
    bad = [ln for ln in lines if PY_WARNING.search(ln) or "Traceback" in ln or ": error:" in ln]
    if bad:
        return f"exit 0 but stderr holds {bad[0][:160]!r}"
    if v.argv[:1] != ["examples"] and NONFINITE.search(v.out):
        m = NONFINITE.search(v.out)
        assert m is not None
        ctx = v.out[max(0, m.start() - 60):m.end() + 20].replace("\n", " | ")
        return f"exit 0 with a non-finite number on stdout: ...{ctx}..."
    if "--json" in v.argv and v.out.strip():
        try:
            json.loads(v.out, parse_constant=_refuse_constant)
        except ValueError as exc:
            return f"--json output is not strict JSON ({exc})"
    for root in outputs:
        for f in _files(root):
            v.written.append(f)
            try:
                text = f.read_text(errors="replace")
            except OSError:
                continue
            m = NONFINITE.search(text)
            if m:
                ctx = text[max(0, m.start() - 60):m.end() + 20].replace("\n", " | ")
                return f"exit 0 with a non-finite number written to {f.name}: ...{ctx}..."
    return ""


def _refuse_constant(name: str) -> object:
    raise ValueError(f"non-finite constant {name}")


def _files(root: Path) -> Iterator[Path]:
    if root.is_file() and root.suffix.lower() in TEXT_SUFFIXES:
        yield root
    elif root.is_dir():
        for f in sorted(root.rglob("*")):
            if f.is_file() and f.suffix.lower() in TEXT_SUFFIXES and f.stat().st_size < 5_000_000:
                yield f


def assert_clean(v: Verdict) -> None:
    """Fail the test when the run broke a rule."""
    assert not v.problem, v.describe()
