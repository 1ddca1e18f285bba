"""The command line starts light: parsing imports no numpy, scipy or implementation package.

Timings are in ``benchmarks/cli_startup.py``; here the structure that makes them hold is checked
in fresh processes, command by command, so a heavy top-level import in a (new) command module
fails with the module named.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pilotmodel import __version__
from pilotmodel.cli import COMMANDS

#: Modules that `pilotmodel --help` and `pilotmodel CMD --help` must not load.
HEAVY = (
    "numpy", "scipy", "matplotlib", "jsbsim", "dask", "distributed", "pyarrow", "h5py", "control",
    "schemdraw", "threadpoolctl",
    "pilotmodel.model", "pilotmodel.io", "pilotmodel.signals", "pilotmodel.simulation", "pilotmodel.delay",
    "pilotmodel.identify", "pilotmodel.circuits", "pilotmodel.flightsim", "pilotmodel.report",
    "pilotmodel.studies", "pilotmodel.export", "pilotmodel.xplane",
)

_PROBE = """
import contextlib, io, json, sys
from pilotmodel.cli import main
argv = json.loads(sys.argv[1])
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
heavy = json.loads(sys.argv[2])
loaded = sorted(m for m in sys.modules if any(m == h or m.startswith(h + ".") for h in heavy))
print(json.dumps({"rc": rc, "loaded": loaded, "out": out.getvalue()}))
"""


def _probe(argv: list[str], cwd: Path | None = None) -> dict[str, object]:
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(HEAVY)],
                          capture_output=True, text=True, check=False, timeout=120, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    result: dict[str, object] = json.loads(proc.stdout.splitlines()[-1])
    result["err"] = proc.stderr
    return result


def test_top_level_help_imports_nothing_heavy() -> None:
    r = _probe(["--help"])
    assert r["rc"] == 0
    assert r["loaded"] == [], f"`pilotmodel --help` imported {r['loaded']}"
    for name in COMMANDS:
        assert name in str(r["out"]), name


@pytest.mark.parametrize("command", COMMANDS)
def test_command_help_imports_nothing_heavy(command: str) -> None:
    r = _probe([command, "--help"])
    assert r["rc"] == 0
    assert r["loaded"] == [], f"`pilotmodel {command} --help` imported {r['loaded']}: move them into run()"
    assert "%%" not in str(r["out"]), "a '%%' in a description (descriptions are not %-formatted)"


def test_version() -> None:
    r = _probe(["--version"])
    assert r["rc"] == 0 and str(r["out"]).strip() == f"pilotmodel {__version__}"
    assert r["loaded"] == []


def test_fit_help_prints_percent_once() -> None:
    out = str(_probe(["fit", "--help"])["out"])
    assert "95 % intervals" in " ".join(out.split())


@pytest.mark.parametrize(
    "argv",
    [
        ["fit", "missing.csv"],
        ["simulate", "--model", "missing.json", "--input", "missing.csv", "--out", "o.csv"],
        ["model", "--model", "missing.json"],
        ["realize", "missing.json", "--out", "o"],
    ],
)
def test_missing_file_is_one_line_and_exit_2(tmp_path: Path, argv: list[str]) -> None:
    r = _probe(argv, cwd=tmp_path)
    assert r["rc"] == 2
    err = str(r["err"]).strip()
    assert len(err.splitlines()) == 1 and "missing." in err and "Traceback" not in err
    assert not any(tmp_path.iterdir()), "a refused input left a file"
    # the files are read before the implementation's imports: a refused file costs numpy, not scipy
    assert not [m for m in r["loaded"] if m == "scipy" or m.startswith("scipy.")], r["loaded"]


def test_realize_choices_match_the_circuits_package() -> None:
    from pilotmodel.circuits import OPAMPS, SERIES, TOPOLOGIES
    from pilotmodel.cli import _realize

    assert _realize.SERIES_CHOICES == tuple(sorted(SERIES))
    assert _realize.OPAMP_CHOICES == tuple(sorted(OPAMPS))
    assert _realize.TOPOLOGY_CHOICES == tuple(TOPOLOGIES)


def test_import_pilotmodel_loads_neither_numpy_nor_scipy() -> None:
    code = ("import sys, pilotmodel; print(','.join(m for m in ('numpy', 'scipy') if m in sys.modules)); "
            "pilotmodel.simulate; print('scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         timeout=120).stdout.split()
    assert out == ["True"], out  # nothing heavy before first use; pilotmodel.simulate then loads scipy
