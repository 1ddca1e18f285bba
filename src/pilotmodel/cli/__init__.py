"""The ``pilotmodel`` command line: argument parsing only, no logic of its own.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
``func(args) -> int``.  Any :class:`~pilotmodel.errors.PilotModelError` (and
any OSError about a file) becomes one line on stderr and exit status 2.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Sequence

from .._blas import limit_blas_threads
from .._version import __version__
from ..errors import PilotModelError
from . import _batch, _demo, _experiment, _fit, _model, _realize, _report, _simulate, _stability, _study
from ._common import OneLineParser

# Subcommand modules, in the order `pilotmodel --help` lists them.
COMMANDS = [_model, _simulate, _fit, _experiment, _stability, _batch, _study, _realize, _report, _demo]

__all__ = ["build_parser", "main"]


def build_parser() -> OneLineParser:
    """Return the top-level parser with every subcommand registered."""
    parser = OneLineParser(
        prog="pilotmodel",
        description="Human-pilot model toolkit: identification, simulation, analog realization.",
    )
    parser.add_argument("--version", action="version", version=f"pilotmodel {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in COMMANDS:
        module.register(sub)
    return parser



def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # The fits and simulations work on small matrices, where a multi-threaded BLAS
    # spends more time synchronizing than computing (2x-14x slower on 2 cores);
    # parallelism belongs to processes (`batch --workers`).  PILOTMODEL_BLAS_THREADS overrides.
    limit_blas_threads(int(os.environ.get("PILOTMODEL_BLAS_THREADS", "1")))
    try:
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
