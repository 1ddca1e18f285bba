"""Library code leaves the caller's process state alone: no matplotlib backend switch, no global
warning-filter change (filters only inside ``warnings.catch_warnings()``, which restores them), no
BLAS thread switch (that is for the edges: the CLI, batch workers and benchmarks, see
``pilotmodel._blas``).
"""

from __future__ import annotations

import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "pilotmodel"

#: Modules that own a process (or its start-up) and may set process-wide state.
EDGES = {"cli", "_blas.py", "studies/local_pool.py", "studies/dask_backend.py", "studies/dask_worker.py"}


def _library_files() -> list[Path]:
    out = []
    for p in sorted(SRC.rglob("*.py")):
        rel = p.relative_to(SRC).as_posix()
        if not any(rel == e or rel.startswith(e + "/") for e in EDGES):
            out.append(p)
    return out


def _lines(pattern: str) -> list[str]:
    rx = re.compile(pattern)
    return [f"{p.relative_to(SRC)}:{n}: {line.strip()}"
            for p in _library_files()
            for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
            if rx.search(line) and not line.lstrip().startswith("#")]


def test_the_library_is_listed() -> None:
    names = {p.relative_to(SRC).as_posix() for p in _library_files()}
    assert "simulation/exact.py" in names and "cli/__init__.py" not in names


def test_no_matplotlib_backend_switch() -> None:
    hits = _lines(r"\b(matplotlib|mpl|plt)\.(use|switch_backend)\(")
    assert not hits, "library code picks the matplotlib backend:\n" + "\n".join(hits)


def test_warning_filters_only_inside_catch_warnings() -> None:
    bad = []
    for p in _library_files():
        lines = p.read_text(encoding="utf-8").splitlines()
        for n, line in enumerate(lines):
            if re.search(r"\bwarnings\.(simplefilter|filterwarnings|resetwarnings)\(", line):
                if not any("catch_warnings(" in prev for prev in lines[max(0, n - 3):n]):
                    bad.append(f"{p.relative_to(SRC)}:{n + 1}: {line.strip()}")
    assert not bad, "library code changes the caller's warning filters:\n" + "\n".join(bad)


def test_no_blas_thread_switch_in_library_code() -> None:
    hits = _lines(r"threadpool_limits|openblas_set_num_threads|limit_blas_threads|blas_limits")
    assert not hits, "library code switches BLAS threads (edges only):\n" + "\n".join(hits)
