"""``pilotmodel examples``: list or copy the example files shipped in the package."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import print_json

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``examples`` subcommand."""
    p = sub.add_parser(
        "examples", help="list or copy the example recording and model shipped in the package",
        description="List the example files installed with pilotmodel (a step-trial recording of the "
                    "paper's pilot and its model) with their paths, or copy them into a folder to try "
                    "the commands on: pilotmodel examples --out ex/ && pilotmodel fit ex/step_trial.csv",
    )
    p.add_argument("--out", metavar="DIR", help="copy the files into DIR (created if needed)")
    p.add_argument("--json", action="store_true", help="print the names and paths as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """List (or copy) the example files."""
    from ..data import EXAMPLES, copy_examples, example_path

    if args.out:
        paths = {p.name: str(p) for p in copy_examples(args.out)}
    else:
        paths = {name: str(example_path(name)) for name in sorted(EXAMPLES)}
    if args.json:
        print_json({"files": [{"name": n, "path": p, "description": EXAMPLES[n]} for n, p in paths.items()]})
    else:
        for name, path in paths.items():
            print(f"{path}\n    {EXAMPLES[name]}")
    return 0
