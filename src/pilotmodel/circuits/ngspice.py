"""Running SPICE decks: the :class:`SpiceRunner` interface, the real ngspice runner and a fake.

:class:`NgspiceRunner` writes the deck and its files into a fresh temporary
folder, runs ``ngspice -n -b`` there with a timeout, and decides success by
parsing the output (error lines, aborted simulations, missing result files),
not by the exit code (ngspice 39 returns 1 for a ``.control`` block that ends
without ``quit``, and 0 for some failed decks).  The log is kept in the
result.  :class:`FakeSpiceRunner` answers from a function, for unit tests.

The run is insulated from the user's ngspice set-up: ``-n`` (``--no-spiceinit``) skips
``.spiceinit`` (which may hold ``shell`` commands), ``HOME`` is an empty folder inside the
run folder, and every ``SPICE_*`` / ``NGSPICE_*`` variable is removed from the environment
(they move the init scripts, the code models and the raw-file format).  The system init
file (``spinit``, which loads the XSPICE code models) still runs.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

from ..errors import ExternalToolError
from .spice import Deck, sanitize_file_name

__all__ = [
    "FakeSpiceRunner",
    "NgspiceRunner",
    "SpiceRun",
    "SpiceRunner",
    "error_lines",
    "ngspice_environment",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class SpiceRun:
    """The result of one deck run.

    Attributes
    ----------
    outputs : Mapping[str, str]
        Output file name -> its text (the deck's ``outputs``).
    log : str
        ngspice's stdout and stderr.
    returncode : int
    elapsed : float
        Wall time, s.
    warnings : tuple of str
        The log's lines that start with ``warning``.

    Examples
    --------
    >>> SpiceRun(outputs={"tran.txt": "time v(out)\\n"}, log="", returncode=0).elapsed
    0.0
    """

    outputs: Mapping[str, str]
    log: str
    returncode: int
    elapsed: float = 0.0
    warnings: tuple[str, ...] = field(default_factory=tuple)


class SpiceRunner(Protocol):
    r"""Anything that runs a :class:`~pilotmodel.circuits.spice.Deck` and returns a :class:`SpiceRun`.

    :class:`NgspiceRunner` runs ngspice; :class:`FakeSpiceRunner` answers from a function.

    Examples
    --------
    >>> runner: SpiceRunner = FakeSpiceRunner(respond=lambda deck: {})
    >>> runner.run(Deck(text="* x\n.end\n")).returncode
    0
    """

    def run(self, deck: Deck, *, files: Mapping[str, str] | None = None) -> SpiceRun:
        """Run ``deck`` (with ``deck.files`` plus ``files`` beside it); raise on failure."""
        ...


_ERROR_MARKS = (
    "simulation(s) aborted",
    "timestep too small",
    "singular matrix",
    "no such vector",
    "fatal",
    "could not find",
    "unknown subckt",
    "cannot open",
)


def error_lines(log: str) -> list[str]:
    """Lines of an ngspice log that report an error.

    A line counts when it starts with ``error`` or contains ``error:`` (any
    case), or reports an aborted simulation, a too-small time step, a singular
    matrix, a missing vector, a fatal error or a file that cannot be opened.

    Examples
    --------
    >>> error_lines("Circuit: x\\nError: unknown subckt: foo\\nwarning: slow\\n")
    ['Error: unknown subckt: foo']
    """
    out = []
    for ln in log.splitlines():
        low = ln.strip().lower()
        if low.startswith("error") or "error:" in low or any(m in low for m in _ERROR_MARKS):
            out.append(ln.strip())
    return out


def ngspice_environment(home: str, environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment ngspice runs in: ``environ`` (default ``os.environ``) without any
    ``SPICE_*`` or ``NGSPICE_*`` variable, and ``HOME`` set to ``home``.

    Examples
    --------
    >>> env = ngspice_environment("/tmp/x", {"PATH": "/bin", "SPICE_SCRIPTS": "/evil", "HOME": "/root"})
    >>> sorted(env.items())
    [('HOME', '/tmp/x'), ('PATH', '/bin')]
    """
    src = os.environ if environ is None else environ
    env = {k: v for k, v in src.items() if not k.upper().startswith(("SPICE_", "NGSPICE_"))}
    env["HOME"] = home
    return env


@dataclass(frozen=True, kw_only=True, slots=True)
class NgspiceRunner:
    r"""Run decks with the ``ngspice`` program in batch mode.

    Parameters
    ----------
    executable : str
        Program name or path (default ``"ngspice"``, looked up on PATH).
    timeout : float
        Seconds before the run is killed (ExternalToolError).
    keep_dir : str, optional
        Copy the run folder here (deck, inputs, outputs, ``ngspice.log``) after the run.

    Examples
    --------
    >>> runner = NgspiceRunner(timeout=60)
    >>> run = runner.run(Deck(text="* divider\nV1 a 0 2\nR1 a b 1k\nR2 b 0 1k\n.control\nop\n"
    ...                           "print v(b) > b.txt\nquit 0\n.endc\n.end\n", outputs=("b.txt",)))
    >>> run.outputs["b.txt"].split("=")[-1].strip()
    '1.000000e+00'
    """

    executable: str = "ngspice"
    timeout: float = 300.0
    keep_dir: str | None = None

    def available(self) -> bool:
        """True when the program is found."""
        return shutil.which(self.executable) is not None

    def run(self, deck: Deck, *, files: Mapping[str, str] | None = None) -> SpiceRun:
        """Run ``deck`` in a fresh temporary folder and return its outputs.

        Raises
        ------
        ExternalToolError
            ngspice is missing, the run timed out, the log has an error line,
            or an output file was not written.
        """
        exe = shutil.which(self.executable)
        if exe is None:
            raise ExternalToolError(
                f"ngspice program {self.executable!r} not found on PATH: install "
                "ngspice (e.g. apt-get install ngspice) or pass executable="
            )
        all_files = dict(deck.files)
        all_files.update(files or {})
        with tempfile.TemporaryDirectory(prefix="pilotmodel-ngspice-") as tmp:
            home = os.path.join(tmp, ".home")  # the deck's files cannot start with a dot
            os.mkdir(home)
            for name, text in all_files.items():
                with open(os.path.join(tmp, sanitize_file_name(name)), "w", encoding="utf-8") as fh:
                    fh.write(text)
            with open(os.path.join(tmp, deck.name), "w", encoding="utf-8") as fh:
                fh.write(deck.text if deck.text.endswith("\n") else deck.text + "\n")
            t0 = time.monotonic()
            try:
                proc = subprocess.run(
                    [exe, "-n", "-b", deck.name],
                    cwd=tmp,
                    env=ngspice_environment(home),
                    capture_output=True,
                    text=True,
                    timeout=self.timeout,
                    stdin=subprocess.DEVNULL,
                    check=False,
                )
            except subprocess.TimeoutExpired:
                raise ExternalToolError(
                    f"ngspice timed out after {self.timeout:g} s on {deck.name}"
                ) from None
            elapsed = time.monotonic() - t0
            log = (proc.stdout or "") + (proc.stderr or "")
            with open(os.path.join(tmp, "ngspice.log"), "w", encoding="utf-8") as fh:
                fh.write(log)
            if self.keep_dir:
                shutil.copytree(tmp, self.keep_dir, dirs_exist_ok=True)
            bad = error_lines(log)
            if bad:
                raise ExternalToolError(f"ngspice reported an error in {deck.name}: {bad[0][:200]}")
            outputs: dict[str, str] = {}
            for name in deck.outputs:
                path = os.path.join(tmp, name)
                if not os.path.isfile(path):
                    raise ExternalToolError(
                        f"ngspice wrote no {name} for {deck.name} "
                        f"(exit status {proc.returncode}); last log line: "
                        f"{(log.strip().splitlines() or [''])[-1][:200]}"
                    )
                with open(path, encoding="utf-8") as fh:
                    outputs[name] = fh.read()
            warns = tuple(ln.strip() for ln in log.splitlines() if ln.strip().lower().startswith("warning"))
        return SpiceRun(outputs=outputs, log=log, returncode=proc.returncode, elapsed=elapsed, warnings=warns)


@dataclass(kw_only=True, slots=True)
class FakeSpiceRunner:
    """A runner for unit tests: ``respond(deck) -> {output name: text}``.

    The responder gets the :class:`~pilotmodel.circuits.spice.Deck` itself, whose ``spec``
    holds what the deck simulates as values (the design, the input samples, the transient
    and AC settings, the op-amp model, the Monte Carlo draws), as httpx's ``MockTransport``
    hands its handler a parsed request: a fake computes its answer from these, never from
    the deck's text.  Every deck run is recorded in ``calls``.

    Examples
    --------
    >>> fake = FakeSpiceRunner(respond=lambda deck: {"tran.txt": "time v(out)\\n0 0\\n1 1\\n"})
    >>> run = fake.run(Deck(text="* x\\n.end\\n", outputs=("tran.txt",)))
    >>> run.outputs["tran.txt"].splitlines()[-1], len(fake.calls)
    ('1 1', 1)
    """

    respond: Callable[[Deck], Mapping[str, str]]
    calls: list[Deck] = field(default_factory=list)

    def run(self, deck: Deck, *, files: Mapping[str, str] | None = None) -> SpiceRun:
        """Record the deck (with ``files`` added to its files) and return the responder's outputs."""
        if files:
            deck = Deck(text=deck.text, files={**deck.files, **files}, outputs=deck.outputs, name=deck.name,
                        spec=deck.spec)
        self.calls.append(deck)
        outputs = dict(self.respond(deck))
        missing = [n for n in deck.outputs if n not in outputs]
        if missing:
            raise ExternalToolError(f"fake ngspice wrote no {missing[0]} for {deck.name}")
        return SpiceRun(outputs=outputs, log="fake ngspice run\n", returncode=0)
