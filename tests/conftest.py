"""Shared test helpers: run the CLI in-process or as a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import settings

# CI runs the property tests on a fixed example sequence (derandomized), so a run is
# reproducible and cannot fail on a draw no one can replay; locally they stay random
# and keep looking for new counterexamples (found ones are kept as explicit cases).
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parents[1]
ACCEPTANCE_DATA = ROOT.parent / "shared" / "acceptance" / "data"


@dataclass(frozen=True)
class CliResult:
    """Exit status and captured streams of one CLI run."""

    rc: int
    out: str
    err: str


def run_cli(args: Sequence[str], *, cwd: Path | None = None, timeout: float = 300) -> CliResult:
    """Run ``python -m pilotmodel.cli ARGS`` in a subprocess (the real entry point)."""
    proc = subprocess.run([sys.executable, "-m", "pilotmodel.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout, check=False)
    return CliResult(proc.returncode, proc.stdout, proc.stderr)


@pytest.fixture
def cli() -> object:
    """The :func:`run_cli` helper as a fixture."""
    return run_cli
