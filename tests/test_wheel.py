"""The package as a user gets it: ``python -m build`` makes a wheel and an sdist, the wheel installs
into a fresh virtual environment (no system site-packages) with pip, and real commands run from
there in a folder outside the source tree: the packaged example recording is fitted and its circuit
realized in ngspice.  This proves the package carries its data files and does not lean on the
checkout.  Nothing is downloaded: the wheel is installed without its dependencies, and the fresh
environment reaches numpy, scipy and threadpoolctl through a path file naming the test
environment's site-packages folder (a plain path entry: the ``.pth`` files there, among them the
editable install of the checkout, are not run).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

from tests.conftest import PAPER_DICT as PAPER

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.slow, pytest.mark.ngspice, pytest.mark.wheel]


def _clean_env() -> dict[str, str]:
    """The environment without anything that would let the checkout leak into the fresh venv."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def _run(cmd: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(cmd, cwd=cwd, env=_clean_env(), capture_output=True, text=True, timeout=timeout,
                          check=False)
    assert proc.returncode == 0, f"{' '.join(cmd)}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def dist(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Wheel and sdist built from a copy of the tree (the build writes build/ and egg-info)."""
    base = tmp_path_factory.mktemp("build")
    src = base / "src-copy"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "src", src / "src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
    out = base / "dist"
    # --no-isolation: the build backend (setuptools >= 77, from the test extra) is already installed
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(src)], cwd=base)
    wheels, sdists = sorted(out.glob("*.whl")), sorted(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, list(out.iterdir())
    return {"wheel": wheels[0], "sdist": sdists[0]}


def test_wheel_and_sdist_carry_the_package_and_its_data(dist: dict[str, Path]) -> None:
    with zipfile.ZipFile(dist["wheel"]) as zf:
        names = set(zf.namelist())
        entry_points = next(zf.read(n).decode() for n in names if n.endswith(".dist-info/entry_points.txt"))
        metadata = next(zf.read(n).decode() for n in names if n.endswith(".dist-info/METADATA"))
    sources = {p.relative_to(ROOT / "src").as_posix() for p in (ROOT / "src" / "pilotmodel").rglob("*")
               if p.is_file() and "__pycache__" not in p.parts}
    data = {n for n in sources if n.startswith("pilotmodel/data/")}
    assert {"pilotmodel/data/step_trial.csv", "pilotmodel/data/paper_model.json"} <= data
    missing = sorted(n for n in sources if n.endswith((".py", ".csv", ".json", ".typed")) and n not in names)
    assert not missing, f"the wheel lacks {missing}"
    assert "pilotmodel = pilotmodel.cli:main" in entry_points
    for dep in ("numpy", "scipy", "threadpoolctl"):
        assert f"Requires-Dist: {dep}" in metadata, dep
    with tarfile.open(dist["sdist"]) as tf:
        members = {m.split("/", 1)[1] for m in tf.getnames() if "/" in m}
    assert {f"src/{n}" for n in data} <= members
    assert {"pyproject.toml", "README.md", "LICENSE"} <= members


@pytest.fixture(scope="module")
def venv(dist: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh virtual environment (no system site-packages) with only the wheel and its dependencies."""
    env_dir = tmp_path_factory.mktemp("venv") / "env"
    _run([sys.executable, "-m", "venv", str(env_dir)], cwd=env_dir.parent)
    py = str(env_dir / "bin" / "python")
    _run([py, "-m", "pip", "install", "-q", "--no-index", "--no-deps", str(dist["wheel"])],
         cwd=env_dir.parent, timeout=900)
    fresh = _run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                 cwd=env_dir.parent).stdout.strip()
    deps = sysconfig.get_paths()["purelib"]  # this environment's numpy, scipy, threadpoolctl
    Path(fresh, "pilotmodel_test_deps.pth").write_text(deps + "\n")
    return env_dir / "bin"


def test_installed_wheel_runs_outside_the_tree(venv: Path, tmp_path: Path) -> None:
    assert ROOT not in tmp_path.parents
    where = _run([str(venv / "python"), "-c", "import pilotmodel, sys; print(pilotmodel.__file__); "
                  "print(sys.flags.no_site, sys.prefix != sys.base_prefix)"], cwd=tmp_path).stdout.split()
    assert Path(where[0]).is_relative_to(venv.parent) and where[2] == "True", where
    pm = str(venv / "pilotmodel")

    model = json.loads(_run([pm, "model", "--params", "0.7333", "0.7", "0.2", "1.3667", "0.66667", "--json"],
                            cwd=tmp_path).stdout)
    assert model["coefficients"]["A1"] == pytest.approx(6.4286, abs=1e-3)  # the paper's coefficients
    assert model["coefficients"]["A4"] == pytest.approx(5.2381, abs=1e-3)

    _run([pm, "examples", "--out", "ex"], cwd=tmp_path)
    assert (tmp_path / "ex" / "step_trial.csv").is_file() and (tmp_path / "ex" / "paper_model.json").is_file()

    fitted = json.loads(_run([pm, "fit", "ex/step_trial.csv", "--json", "--quiet", "--out", "fitted.json"],
                             cwd=tmp_path).stdout)
    # 40 s at 50 Hz, 30 dB noise: the fit recovers the generating model to a few per cent
    for name in ("K", "T1", "T2", "T3"):
        assert fitted[name] == pytest.approx(PAPER[name], rel=0.05), name
    assert fitted["tau"] == pytest.approx(PAPER["tau"], abs=0.02)

    summary = json.loads(_run([pm, "realize", "fitted.json", "--out", "circuit", "--spice", "--no-ac",
                               "--delay-order", "2", "--input", "ex/step_trial.csv", "--json", "--quiet"],
                              cwd=tmp_path).stdout)
    assert summary["spice"]["nrmse_vs_rational"] <= 0.01
    assert (tmp_path / "circuit" / "circuit.cir").is_file()
