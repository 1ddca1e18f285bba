"""The ``pilotmodel`` command line: argument parsing only, no logic of its own.

Each subcommand lives in its own module ``pilotmodel.cli._NAME`` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
``func(args) -> int``; :data:`COMMANDS` lists the modules, one line each.  Any
:class:`~pilotmodel.errors.PilotModelError` (and any OSError about a file) becomes one
line on stderr and exit status 2.

Start-up time: a departure from the project's rule that imports sit at the top of a
module.  ``pilotmodel --help``, ``pilotmodel CMD --help`` and a refused input must answer
in about the time Python takes to import numpy, so the modules of this package import at
module level only the standard library and the light modules (``pilotmodel.errors``,
``pilotmodel._version``, ``pilotmodel._json``, ``pilotmodel._blas``, ``cli._common``);
each command imports its implementation (numpy, scipy and the packages built on them)
inside its ``run`` function, and names used only in annotations sit under
``if TYPE_CHECKING:``.  ``tests/test_cli_startup.py`` checks it for every command.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Sequence
from importlib import import_module

from .._blas import blas_limits
from .._version import __version__
from ..errors import ParameterError, PilotModelError
from ._common import OneLineParser

#: Subcommand modules (``pilotmodel.cli._<name>``), in the order ``pilotmodel --help`` lists
#: them.  A new command is one more line here.
COMMANDS = (
    "model",
    "simulate",
    "fit",
    "frf",
    "compare",
    "experiment",
    "stability",
    "batch",
    "study",
    "realize",
    "export",
    "report",
    "demo",
    "examples",
    "xplane",
)

__all__ = ["COMMANDS", "build_parser", "main"]


def build_parser(only: str | None = None) -> OneLineParser:
    """Return the top-level parser with every subcommand registered (or only the command ``only``)."""
    parser = OneLineParser(
        prog="pilotmodel",
        description="Human-pilot model toolkit: identification, simulation, analog realization.",
    )
    parser.add_argument("--version", action="version", version=f"pilotmodel {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        if only is None or name == only:
            import_module(f"{__name__}._{name}").register(sub)
    return parser


def _blas_threads() -> int:
    raw = os.environ.get("PILOTMODEL_BLAS_THREADS", "1")
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ParameterError(f"PILOTMODEL_BLAS_THREADS={raw!r}: expected an integer >= 1")
    return n


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # `pilotmodel CMD ...` needs CMD's parser only: the other command modules are not imported
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    try:
        # The fits and simulations work on small matrices, where a multi-threaded BLAS spends
        # more time synchronizing than computing (2x-14x slower on 2 cores); parallelism belongs
        # to processes (`batch --workers`).  The process is ours: one BLAS thread, unless
        # PILOTMODEL_BLAS_THREADS says otherwise.
        with blas_limits(_blas_threads()):
            return int(args.func(args) or 0)
    except PilotModelError as exc:
        print(f"pilotmodel {args.command}: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `pilotmodel model ... | head`: the reader left, not an error
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # stdout must stay valid until exit
        return 0
    except OSError as exc:
        name = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"pilotmodel {args.command}: error: {name}{_one_line(exc.strerror or str(exc))}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pilotmodel {args.command}: interrupted", file=sys.stderr)
        return 130


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
