"""Batch and study for every structure, with the real reader and the real fit.

Six short multisine recordings of two gain-nm pilots (exact simulation with its delay, 5 % white
output noise) are fitted by ``pilotmodel batch --structure gain-nm`` on the local process pool:
the table has the structure's columns, every estimate is near the pilot's truth, and each row
holds exactly the numbers :func:`pilotmodel.identify.fit` gives for the same file.  A table is
never resumed with another ``--structure`` (one line, exit 2, the file untouched); the default
table keeps its old columns; Parquet holds the same layout; ``study`` analyses the structure's
parameters and refuses a table that mixes structures unless one is chosen.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pilotmodel.cli import main
from pilotmodel.identify import FitSpec, fit
from pilotmodel.io import read_recording, write_csv
from pilotmodel.model import get_structure
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate
from pilotmodel.studies.batch_driver import lock_path, run_batch
from pilotmodel.studies.discovery import StudyItem
from pilotmodel.studies.fit_task import BatchSpec, BatchTask
from pilotmodel.studies.parquet import write_parquet_rows
from pilotmodel.studies.store import open_store, read_results
from pilotmodel.studies.table import (
    AUTO_PARAMS,
    COLUMNS,
    ResultsTable,
    TableLayout,
    fit_layout,
    format_csv_rows,
    layout_for,
)

RATE_HZ = 50.0
WINDOW_S = 20.48  # 1024 samples
#: (pilot, trial) -> gain-nm truth; p01's delay falls 0.03 s per trial (a planted learning trend)
TRUTH: dict[tuple[str, int], dict[str, float]] = {
    **{("p01", k): {"K": 2.0, "omega_nm": 10.0, "zeta_nm": 0.30, "tau": 0.23 - 0.03 * k} for k in (1, 2, 3)},
    **{("p02", k): {"K": 1.5, "omega_nm": 12.0, "zeta_nm": 0.25, "tau": 0.25} for k in (1, 2, 3)},
}
GAIN_NM_HEADER = ("file,pilot,session,trial,structure,K,omega_nm,zeta_nm,tau,K_std,omega_nm_std,zeta_nm_std,"
                  "tau_std,K_lo,omega_nm_lo,zeta_nm_lo,tau_lo,K_hi,omega_nm_hi,zeta_nm_hi,tau_hi,fit_percent,"
                  "vaf,rmse,aic,bic,n_samples,n_recordings,rate_hz,duration_s,warnings,wall_time_s,status,error")
#: the default table's columns before structures existed (results files written then stay valid)
PAPER_COLUMNS = (
    "file", "pilot", "session", "trial", "K", "T1", "T2", "T3", "tau", "K_std", "T1_std", "T2_std", "T3_std",
    "tau_std", "K_lo", "T1_lo", "T2_lo", "T3_lo", "tau_lo", "K_hi", "T1_hi", "T2_hi", "T3_hi", "tau_hi",
    "fit_percent", "vaf", "rmse", "aic", "bic", "n_samples", "n_recordings", "rate_hz", "duration_s",
    "warnings", "wall_time_s", "status", "error")


def _multisine(seed: int, duration_s: float = WINDOW_S) -> tuple[np.ndarray, np.ndarray]:
    """Seven sines on integer periods of the window (TU Delft style), random phases, unit RMS."""
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    rng = np.random.default_rng(seed)
    periods = np.array([1, 3, 7, 13, 23, 37, 53])
    u = sum(np.sin(2 * np.pi * k / duration_s * t + rng.uniform(0, 2 * np.pi)) for k in periods)
    return t, np.asarray(u) * math.sqrt(2.0 / len(periods))


def _write_pilot(path: Path, structure: str, values: dict[str, float], seed: int,
                 duration_s: float = WINDOW_S) -> None:
    """The pilot's response to the multisine, the input held at its first value for 5 s before the
    record (the default fit's assumption; simulated from rest with the jump to u[0] at t0 instead,
    the record would not be what the fit assumes, and a fit's error would be the data's)."""
    t, u = _multisine(seed, duration_s)
    pre = int(5.0 * RATE_HZ)
    tt = np.arange(pre + t.size) / RATE_HZ
    uu = np.concatenate([np.full(pre, u[0]), u])
    y = simulate(get_structure(structure).model(values), tt, uu).y[pre:]
    noise = 0.05 * np.std(y) * np.random.default_rng(seed + 1000).standard_normal(y.size)
    write_csv(path, Recording(t=t, u=u, y=y + noise))


@pytest.fixture(scope="module")
def gain_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("gain_nm") / "data"
    d.mkdir()
    for i, ((pilot, trial), values) in enumerate(sorted(TRUTH.items())):
        _write_pilot(d / f"{pilot}_trial{trial:02d}.csv", "gain-nm", values, seed=100 + i)
    return d


@pytest.fixture(scope="module")
def gain_table(gain_dir: Path) -> tuple[Path, str]:
    """``pilotmodel batch DIR --structure gain-nm --workers 2`` (the local process pool), its JSON."""
    out = gain_dir.parent / "results.csv"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["batch", str(gain_dir), "--structure", "gain-nm", "--workers", "2", "--quiet", "--json",
                   "--out", str(out)])
    assert rc == 0, buf.getvalue()
    return out, buf.getvalue()


def test_the_batch_fits_the_structure_and_recovers_the_truth(gain_table: tuple[Path, str]) -> None:
    out, printed = gain_table
    summary = json.loads(printed)
    assert summary["structure"] == "gain-nm" and summary["backend"] == "process-pool"
    assert (summary["n_files"], summary["n_ok"], summary["n_error"]) == (6, 6, 0)
    assert out.read_text().splitlines()[0] == GAIN_NM_HEADER
    tab = read_results(out)
    assert tab.structure == "gain-nm" and tab.params == ("K", "omega_nm", "zeta_nm", "tau")
    for r in tab.rows:
        assert r["status"] == "ok" and r["structure"] == "gain-nm", r["error"]
        stem = Path(r["file"]).stem
        truth = TRUTH[(stem[:3], int(stem[-2:]))]
        # 5 % white noise on 1024 samples with seven sines: the fits' standard errors are 0.1-0.3 %
        # of K and omega_nm, 0.001 of zeta_nm and < 1 ms of tau (seen); the tolerances are ~5 of them
        assert r["K"] == pytest.approx(truth["K"], rel=0.01), (stem, r["K"])
        assert r["omega_nm"] == pytest.approx(truth["omega_nm"], rel=0.01), (stem, r["omega_nm"])
        assert r["zeta_nm"] == pytest.approx(truth["zeta_nm"], abs=0.01), (stem, r["zeta_nm"])
        assert r["tau"] == pytest.approx(truth["tau"], abs=0.003), (stem, r["tau"])
        for p in tab.params:
            assert 0 < r[f"{p}_std"] < 0.05 * abs(truth[p]) and r[f"{p}_lo"] < r[p] < r[f"{p}_hi"], (stem, p)
        assert r["n_samples"] == 1024 and r["n_recordings"] == 1 and r["rate_hz"] == RATE_HZ


def test_each_row_is_identify_fit_of_its_file(gain_table: tuple[Path, str], gain_dir: Path) -> None:
    """The pool worker and this process fit the same file with the same options: the same numbers
    (the CSV keeps every float's shortest exact form, so they compare equal)."""
    rows = {Path(r["file"]).name: r for r in read_results(gain_table[0]).rows}
    for name in ("p01_trial01.csv", "p02_trial03.csv"):
        # the CLI batch's default noise model is fit's (sandwich)
        res = fit(read_recording(gain_dir / name), FitSpec(structure="gain-nm"))
        row = rows[name]
        assert res.structure == "gain-nm"
        for p, v in res.values.items():
            assert row[p] == v and row[f"{p}_std"] == res.std[p], (name, p)
            assert (row[f"{p}_lo"], row[f"{p}_hi"]) == tuple(res.ci95[p]), (name, p)
        assert (row["fit_percent"], row["vaf"], row["bic"], row["n_samples"]) == (
            res.fit_percent, res.vaf, res.bic, res.n_samples)


def test_another_structure_never_resumes_the_table(gain_table: tuple[Path, str], gain_dir: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = gain_table[0]
    before = out.read_bytes()
    for asked in ("paper", "auto", "precision"):
        rc = main(["batch", str(gain_dir), "--structure", asked, "--workers", "1", "--quiet",
                   "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        assert str(out) in err and "--structure gain-nm" in err and f"--structure {asked}" in err
        assert "one results table holds the fits of one --structure" in err
    # the default (paper) too, and the file and its lock are as they were
    assert main(["batch", str(gain_dir), "--quiet", "--out", str(out)]) == 2
    assert "asks for --structure paper" in capsys.readouterr().err
    assert out.read_bytes() == before and not lock_path(out).exists()
    # the same structure resumes: everything is done
    res = run_batch(gain_dir, out=out, workers=1, handle_signals=False,
                    spec=BatchSpec(fit_spec=FitSpec(structure="gain-nm", noise="ar")))
    assert (res.n_skipped, res.n_fitted, res.structure) == (6, 0, "gain-nm") and out.read_bytes() == before


def test_a_paper_table_refuses_a_structure_and_keeps_its_old_columns(tmp_path: Path, gain_dir: Path) -> None:
    assert COLUMNS == PAPER_COLUMNS and layout_for("paper").columns == PAPER_COLUMNS
    out = tmp_path / "old.csv"
    with open_store(out):  # a default table: the header it always had, no 'structure' column
        pass
    assert out.read_text() == ",".join(PAPER_COLUMNS) + "\n"
    with pytest.raises(Exception, match=r"written with --structure paper, this batch asks for --structure "
                                        r"gain-nm") as info:
        run_batch(gain_dir, out=out, workers=1, handle_signals=False,
                  spec=BatchSpec(fit_spec=FitSpec(structure="gain-nm")))
    assert isinstance(info.value, ValueError) and str(out) in str(info.value)
    assert out.read_text() == ",".join(PAPER_COLUMNS) + "\n"
    # the joint table is checked before any fit as well
    jt = tmp_path / "new_joint.csv"
    with open_store(jt, layout="precision"):
        pass
    with pytest.raises(ValueError, match=r"new_joint\.csv: the table was written with --structure precision"):
        run_batch(gain_dir, out=tmp_path / "new.csv", workers=1, joint=True, handle_signals=False,
                  spec=BatchSpec(fit_spec=FitSpec(structure="gain-nm")))
    assert not (tmp_path / "new.csv").exists() or read_results(tmp_path / "new.csv").n_rows == 0


def test_an_auto_table_of_other_parameter_columns_is_read_and_resumed(tmp_path: Path) -> None:
    """An auto table written when the toolkit had other structures (here: only paper's and gain-nm's
    parameters) is still a results table: read back with its own columns, resumed by an auto batch."""
    old = TableLayout(structure="auto", params=("K", "T1", "T2", "T3", "omega_nm", "zeta_nm", "tau"))
    path = tmp_path / "old_auto.csv"
    row = {"file": "/d/a.csv", "pilot": "a", "structure": "gain-nm", "K": 2.0, "omega_nm": 9.5,
           "zeta_nm": 0.3, "tau": 0.2, "status": "ok"}
    path.write_text(format_csv_rows([row], header=True, layout=old))
    tab = read_results(path)
    assert tab.structure == "auto" and tab.params == old.params and tab.rows[0]["omega_nm"] == 9.5
    assert math.isnan(tab.rows[0]["T1"]) and tab.of_structure("gain-nm").rows[0]["K"] == 2.0
    with open_store(path, layout="auto") as store:  # the same --structure: resumed with its own columns
        assert store.layout.params == old.params and [r["file"] for r in store.rows] == ["/d/a.csv"]
        store.append([row | {"file": "/d/b.csv"}])
    assert read_results(path).files() == ("/d/a.csv", "/d/b.csv")
    with pytest.raises(ValueError, match="with --structure auto, this batch asks for --structure gain-nm"):
        open_store(path, layout="gain-nm")
    with pytest.raises(ValueError, match="has the parameter columns"):
        TableLayout(structure="gain-nm", params=("K", "tau"))
    # what the batch does with a fit the old columns cannot hold: its error row, the values not dropped
    prec = layout_for("auto").empty() | {"file": "/d/c.csv", "pilot": "c", "structure": "precision",
                                         "K": 1.0, "TL": 0.3, "TI": 0.1, "omega_nm": 9.0, "status": "ok",
                                         "n_recordings": 1}
    bad = fit_layout(prec, old)
    assert (bad["status"], bad["file"], bad["n_recordings"]) == ("error", "/d/c.csv", 1)
    assert math.isnan(bad["K"])
    assert "no column for TL, TI of the fitted structure 'precision'" in bad["error"]
    assert fit_layout(row, old)["omega_nm"] == 9.5  # a gain-nm fit fits


def test_a_torn_last_row_of_a_structure_table_is_cut_off(gain_table: tuple[Path, str],
                                                         tmp_path: Path) -> None:
    path = tmp_path / "torn.csv"
    whole = gain_table[0].read_bytes()
    path.write_bytes(whole + b"/somewhere/p01_trial09.csv,p01,,09,gain-nm,2.0")  # a hard kill mid-write
    with open_store(path, layout="gain-nm") as store:
        assert len(store.rows) == 6
    assert path.read_bytes() == whole


def test_the_task_carries_the_structure_to_workers(gain_dir: Path) -> None:
    spec = BatchSpec(fit_spec=FitSpec(structure="lead-nm", bounds={"omega_nm": (2.0, 30.0)}, noise="white"))
    task = BatchTask(items=(StudyItem(file=str(gain_dir / "p01_trial01.csv"), pilot="p01"),), spec=spec)
    back = pickle.loads(pickle.dumps(task))  # the pool's pickling; Dask's cloudpickle uses __reduce__ too
    assert back.spec.structure == "lead-nm" and back.spec.fit_spec.bounds["omega_nm"] == (2.0, 30.0)
    assert back.spec.fit_spec.noise == "white" and back.spec.layout.params == ("K", "TL", "omega_nm",
                                                                               "zeta_nm", "tau")
    cloudpickle = pytest.importorskip("cloudpickle")
    assert cloudpickle.loads(cloudpickle.dumps(task)).spec.fit_spec.structure == "lead-nm"


def test_dask_carries_the_structure(gain_table: tuple[Path, str], gain_dir: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")  # the 'dask' extra; installed by `make test`
    out = tmp_path / "dask.csv"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as cluster:
        spec = BatchSpec(fit_spec=FitSpec(structure="gain-nm"))     # the CLI batch's options
        res = run_batch(str(gain_dir / "p02_trial0[12].csv"), out=out, scheduler=cluster.scheduler_address,
                        handle_signals=False, spec=spec)
    assert (res.backend, res.structure, res.n_ok) == ("dask", "gain-nm", 2)
    pool = {r["file"]: r for r in read_results(gain_table[0]).rows}
    for r in read_results(out).rows:
        assert r["structure"] == "gain-nm" and r["status"] == "ok"
        for p in ("K", "omega_nm", "zeta_nm", "tau", "K_std", "tau_hi", "bic"):
            # another process on another machine may round a sum differently (see conftest._same)
            assert r[p] == pytest.approx(pool[r["file"]][p], rel=1e-6), p


def test_parquet_holds_the_structure_table(gain_table: tuple[Path, str], tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    tab = read_results(gain_table[0])
    pq = tmp_path / "results.parquet"
    write_parquet_rows(pq, tab.rows, layout=tab.layout)
    back = read_results(pq)
    assert back.structure == "gain-nm" and back.columns == tab.columns
    assert [r.to_dict() for r in back.rows] == [r.to_dict() for r in tab.rows]  # type: ignore[attr-defined]
    # a Parquet table is refused for another structure like a CSV one
    with pytest.raises(ValueError, match=r"results.parquet: the table was written with --structure gain-nm, "
                                         r"this batch asks for --structure paper"):
        open_store(pq, layout="paper")


def test_auto_rows_name_their_structure(tmp_path: Path) -> None:
    d = tmp_path / "data"
    d.mkdir()
    _write_pilot(d / "p03_trial01.csv", "gain-nm", {"K": 1.0, "omega_nm": 9.0, "zeta_nm": 0.35, "tau": 0.2},
                 seed=7, duration_s=10.24)
    out = tmp_path / "auto.csv"
    res = run_batch(d, out=out, workers=1, handle_signals=False,
                    spec=BatchSpec(fit_spec=FitSpec(structure="auto", noise="ar")))
    assert res.n_ok == 1 and res.structure == "auto"
    with out.open() as fh:
        header = next(csv.reader(fh))
    assert header[4] == "structure" and tuple(header[5:5 + len(AUTO_PARAMS)]) == AUTO_PARAMS
    (row,) = read_results(out).rows
    ref = fit(read_recording(d / "p03_trial01.csv"), FitSpec(structure="auto", noise="ar"))
    assert row["structure"] == ref.structure  # the lowest-BIC structure of the same fit
    for p in AUTO_PARAMS:
        if p in ref.values:
            assert row[p] == ref.values[p] and row[f"{p}_std"] == ref.std[p], p
        else:  # a column of another structure: empty
            assert math.isnan(row[p]) and math.isnan(row[f"{p}_hi"]), p


def _study_json(args: list[str], capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    assert main(["study", *args, "--quiet", "--json"]) == 0
    return json.loads(capsys.readouterr().out)  # type: ignore[no-any-return]


def test_study_analyses_the_structures_parameters(gain_table: tuple[Path, str], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    tab = read_results(gain_table[0])
    st = _study_json([str(gain_table[0]), "--out", str(tmp_path / "study")], capsys)
    assert st["structure"] == "gain-nm" and st["params"] == ["K", "omega_nm", "zeta_nm", "tau"]
    assert st["units"] == {"K": "", "omega_nm": "rad/s", "zeta_nm": "", "tau": "s"}
    assert (st["n_ok"], st["n_error"], st["n_other"]) == (6, 0, 0)
    for ps in st["pilots"]:
        assert set(ps["params"]) == {"K", "omega_nm", "zeta_nm", "tau"}
        mine = [r for r in tab.rows if r["pilot"] == ps["pilot"]]
        for p in ("omega_nm", "zeta_nm"):  # the summaries are of the table's own columns
            assert ps["params"][p]["mean"] == pytest.approx(np.mean([r[p] for r in mine]), rel=1e-12)
    truth_w = {"p01": 10.0, "p02": 12.0}
    assert {ps["pilot"]: round(ps["params"]["omega_nm"]["mean"], 1) for ps in st["pilots"]} == truth_w
    # p01's planted learning: tau falls 0.03 s per trial; the trend's slope is least squares over trials
    tr = next(t for t in st["trends"] if t["pilot"] == "p01" and t["param"] == "tau")
    rows = sorted((r for r in tab.rows if r["pilot"] == "p01"), key=lambda r: int(r["trial"]))
    slope = np.polyfit([1.0, 2.0, 3.0], [r["tau"] for r in rows], 1)[0]
    assert tr["slope"] == pytest.approx(slope, rel=1e-9) and tr["slope"] == pytest.approx(-0.03, abs=0.003)
    assert {t["param"] for t in st["trends"]} == {"K", "omega_nm", "zeta_nm", "tau"}
    page = (tmp_path / "study" / "study.html").read_text()
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", page)  # the figures' bytes are not text
    assert "ω_nm (rad/s)" in text and "neuromuscular natural frequency" in text and "T1" not in text
    assert "gain-nm" in text and "K omega_nm^2/(s^2 + 2 zeta_nm omega_nm s + omega_nm^2)" in text
    assert {Path(f).name for f in st.get("figures", [])} <= {"slopes.png", "trends.png", "variance.png",
                                                            "spread.png"}
    assert (tmp_path / "study" / "trends.png").read_bytes()[:4] == b"\x89PNG"
    with (tmp_path / "study" / "pilots.csv").open() as fh:
        head = next(csv.reader(fh))
    assert "omega_nm_mean" in head and "T1_mean" not in head


def test_study_of_mixed_structures_refuses_unless_one_is_chosen(gain_table: tuple[Path, str], tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    tab = read_results(gain_table[0])
    paper = {"file": "/d/p09_trial01.csv", "pilot": "p09", "trial": "1", "structure": "paper", "status": "ok",
             "K": 1.0, "T1": 0.5, "T2": 0.1, "T3": 1.0, "tau": 0.3, "fit_percent": 95.0}
    mixed = tmp_path / "mixed.csv"
    mixed.write_text(format_csv_rows([*tab.rows, paper], header=True, layout="auto"))
    assert ResultsTable(rows=read_results(mixed).rows).structures() == ("gain-nm", "paper")
    rc = main(["study", str(mixed), "--out", str(tmp_path / "s"), "--no-plots", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "mixed.csv: the fits are of 2 structures (gain-nm 6 rows, paper 1 row)" in err
    assert "--structure NAME" in err and not (tmp_path / "s" / "study.json").exists()
    st = _study_json([str(mixed), "--structure", "gain-nm", "--out", str(tmp_path / "s"), "--no-plots"],
                     capsys)
    counts = (st["structure"], st["n_rows"], st["n_ok"], st["n_other"], st["n_error"])
    assert counts == ("gain-nm", 7, 6, 1, 0)
    assert any("1 fit(s) of other structures left out (paper 1)" in n for n in st["notes"])
    rc = main(["study", str(mixed), "--structure", "precision", "--out", str(tmp_path / "s"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "no fit of structure 'precision'" in err and len(err.strip().splitlines()) == 1
    # an auto table whose fits all chose one structure is that structure's study, nothing to choose
    one = tmp_path / "one.csv"
    one.write_text(format_csv_rows(tab.rows, header=True, layout="auto"))
    st1 = _study_json([str(one), "--out", str(tmp_path / "s1"), "--no-plots"], capsys)
    assert (st1["structure"], st1["n_ok"], st1["n_other"]) == ("gain-nm", 6, 0)
    assert st1["pilots"] == st["pilots"] and st1["trends"] == st["trends"]
