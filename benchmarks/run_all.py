"""Run every benchmark script in this folder, one after the other, with its default settings.

Each script prints its own Markdown table; the figures quoted in BENCHMARKS.md come from
these runs.  ``python benchmarks/run_all.py [NAME ...]`` runs only the named scripts
(e.g. ``core_simulate identify_recovery``).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    scripts = sorted(p for p in HERE.glob("*.py") if p.name != Path(__file__).name)
    if argv:
        wanted = {a.removesuffix(".py") for a in argv}
        scripts = [p for p in scripts if p.stem in wanted]
    failed = 0
    for script in scripts:
        print(f"\n===== {script.name}", flush=True)
        start = time.perf_counter()
        rc = subprocess.run([sys.executable, str(script)], check=False).returncode
        print(f"===== {script.name}: exit {rc}, {time.perf_counter() - start:.0f} s", flush=True)
        failed += rc != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
