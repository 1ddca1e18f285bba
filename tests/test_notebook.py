"""The example notebook runs from top to bottom in a fresh kernel, offline, and shows the right tables."""

from __future__ import annotations

import os
import re
from pathlib import Path

import nbclient
import nbformat
import pytest

from tests.conftest import PAPER_DICT as PAPER

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "paper_model.ipynb"


@pytest.fixture(scope="module")
def executed() -> object:
    nb = nbformat.read(NOTEBOOK, as_version=4)
    env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        client = nbclient.NotebookClient(nb, timeout=180, kernel_name="python3",
                                         resources={"metadata": {"path": str(NOTEBOOK.parent)}})
        client.execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return nb


def _outputs(nb: object, source_start: str) -> list[dict[str, object]]:
    for cell in nb.cells:  # type: ignore[attr-defined]
        if cell.cell_type == "code" and cell.source.startswith(source_start):
            return list(cell.outputs)
    raise AssertionError(f"no cell starting {source_start!r}")


def _html(nb: object, source_start: str) -> str:
    for out in _outputs(nb, source_start):
        data = out.get("data", {})
        if "text/html" in data:  # type: ignore[operator]
            return str(data["text/html"])  # type: ignore[index]
    raise AssertionError(f"the cell {source_start!r} showed no HTML")


def _cell_after(page: str, label: str) -> str:
    m = re.search(rf"<td>{re.escape(label)}</td><td>([^<]*)</td>", page)
    assert m, f"no row {label!r} in {page[:300]}"
    return m.group(1)


def test_no_cell_failed(executed: object) -> None:
    for cell in executed.cells:  # type: ignore[attr-defined]
        if cell.cell_type == "code":
            assert all(o.get("output_type") != "error" for o in cell.outputs), cell.source


def test_model_tables(executed: object) -> None:
    page = _html(executed, "import numpy as np")
    for name, value in PAPER.items():
        assert float(_cell_after(page, name)) == pytest.approx(value, rel=1e-9)
    coeffs = _html(executed, "params.to_coeffs()")
    assert float(_cell_after(coeffs, "A1")) == pytest.approx(0.9 / 0.14, rel=1e-4)  # (T1+T2)/(T1 T2)
    dec = _html(executed, "params.decomposition()")
    assert float(_cell_after(dec, "lowpass_dc_gain")) == pytest.approx(0.7333, rel=1e-4)


def test_recording_table(executed: object) -> None:
    page = _html(executed, "rng = np.random")
    assert _cell_after(page, "samples") == "1500"
    assert float(_cell_after(page, "rate")) == pytest.approx(50.0, rel=1e-9)


def test_fit_table_recovers_the_model(executed: object) -> None:
    page = _html(executed, "result = pm.fit")
    for name in PAPER:
        assert f"<td>{name}</td>" in page
    # 1500 samples with 1 % smoothed noise: each estimate within 3 % of the truth.
    for name, value in PAPER.items():
        assert float(_cell_after(page, name)) == pytest.approx(value, rel=0.03), name
    assert float(_cell_after(page, "fit (NRMSE)")) > 95.0
    text = "".join(str(o.get("text", "")) for o in _outputs(executed, "print(repr(result))"))
    assert text.startswith("FitResult(K=0.73") and "Pilot model fit" in text
