"""The example files shipped in the package and the test data: where they come from and how to get them."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.data import EXAMPLES, copy_examples, example_path
from pilotmodel.errors import ParameterError
from pilotmodel.io import read_model, read_recording

from .conftest import DATA, run_cli

ROOT = Path(__file__).resolve().parents[1]


def _make_data() -> object:
    spec = importlib.util.spec_from_file_location("make_data", DATA / "make_data.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _columns(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)


def test_the_files_are_what_make_data_writes() -> None:
    """Provenance: tests/data/make_data.py regenerates every committed number (six decimals)."""
    md = _make_data()
    for gen, path in ((md.circuit_recording, DATA / "circuits" / "recording.csv"),  # type: ignore[attr-defined]
                      (md.step_trial, example_path("step_trial.csv"))):  # type: ignore[attr-defined]
        t, u, y = gen()
        committed = _columns(path)
        assert committed.shape == (t.size, 3)
        np.testing.assert_allclose(committed, np.column_stack([t, u, y]), rtol=0, atol=6e-7)
    paper = md.PAPER_PARAMS  # type: ignore[attr-defined]
    assert json.loads((DATA / "circuits" / "model.json").read_text()) == paper
    assert json.loads(example_path("paper_model.json").read_text()) == paper


def test_example_recording_reads_as_described() -> None:
    rec = read_recording(example_path("step_trial.csv"))
    assert rec.n_samples == 2001 and rec.rate_hz == pytest.approx(50.0)
    assert rec.duration == pytest.approx(40.0)
    model = read_model(example_path("paper_model.json"))
    assert model.to_params().K == pytest.approx(0.7333)
    # the output is the model's response plus 30 dB noise: within a few per cent of its RMS
    from pilotmodel import simulate

    clean = np.asarray(simulate(model, rec.t, rec.u).y)
    noise = np.asarray(rec.y) - clean
    snr_db = 20 * np.log10(np.sqrt(np.mean(clean**2)) / np.std(noise))
    assert snr_db == pytest.approx(30.0, abs=1.0)


def test_unknown_example_is_refused_with_the_names() -> None:
    with pytest.raises(ParameterError, match=r"step_trial\.csv"):
        example_path("nope.csv")


def test_copy_examples_copies_identical_bytes(tmp_path: Path) -> None:
    paths = copy_examples(tmp_path / "ex")
    assert sorted(p.name for p in paths) == sorted(EXAMPLES)
    for p in paths:
        assert p.read_bytes() == example_path(p.name).read_bytes()


def test_cli_examples_lists_and_copies(tmp_path: Path) -> None:
    r = run_cli(["examples", "--json"])
    assert r.rc == 0, r.err
    listed = {f["name"]: Path(f["path"]) for f in json.loads(r.out)["files"]}
    assert set(listed) == set(EXAMPLES) and all(p.is_file() for p in listed.values())
    r = run_cli(["examples", "--out", tmp_path / "ex"])
    assert r.rc == 0, r.err
    assert sorted(p.name for p in (tmp_path / "ex").iterdir()) == sorted(EXAMPLES)
    r = run_cli(["examples", "--out", tmp_path / "ex" / "step_trial.csv"], cwd=tmp_path)
    assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and "Traceback" not in r.err
