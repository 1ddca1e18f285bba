"""``FitSpec(initial="window")``: a recording cut from a running multisine, against oracles.

The window is simulated exactly (``pilotmodel.simulate``) from rest through a run-in of the
multisine, then cut out, so the input before the window's start is unknown to the fit.  Oracles:
the truth of a noise-free window; the closed forms of VAF, RMSE and fit % over the samples after
the first ``M = ceil(tau_max / dt)``; the in-memory fit for the command line.
"""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.cli import main
from pilotmodel.errors import DataError, ParameterError, PilotModelError
from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify.closed_loop import fit_closed_loop
from pilotmodel.io import read_recording, write_csv
from pilotmodel.model import get_structure
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate

RATE, DURATION, RUNIN = 50.0, 10.24, 5.12
#: Seven sines on whole periods of the window (0.6 to 32.5 rad/s).
PERIODS = (1, 3, 7, 13, 23, 37, 53)
PILOTS = {
    "gain-nm": {"K": 1.5, "omega_nm": 10.0, "zeta_nm": 0.3, "tau": 0.3},
    "lead-nm": {"K": 1.2, "TL": 0.4, "omega_nm": 12.0, "zeta_nm": 0.25, "tau": 0.22},
    "precision": {"K": 1.8, "TL": 0.5, "TI": 1.5, "omega_nm": 11.0, "zeta_nm": 0.3, "tau": 0.25},
}
#: The samples the default delay bound (1.5 s) leaves out at 50 Hz.
M_DEFAULT = 75


@cache
def window(name: str, noise: float = 0.0, seed: int = 3, periods: tuple[int, ...] = PERIODS,
           values: tuple[tuple[str, float], ...] | None = None) -> Recording:
    """A 10.24 s, 50 Hz window of ``name``'s pilot after 5.12 s of a running multisine (unit RMS),
    white output noise of ``noise`` x the output's std."""
    dt = 1.0 / RATE
    n, n0 = round(DURATION * RATE), round(RUNIN * RATE)
    t = dt * np.arange(n0 + n)
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.asarray(periods) / DURATION
    u = np.sin(w[:, None] * t[None, :] + rng.uniform(0, 2 * np.pi, w.size)[:, None]).sum(axis=0)
    u = u * math.sqrt(2 / w.size)
    model = get_structure(name).model(dict(values) if values else PILOTS[name])
    y = simulate(model, t, u).y[n0:]
    if noise:
        y = y + noise * np.std(y) * np.random.default_rng(seed + 1000).standard_normal(n)
    return Recording(t=dt * np.arange(n), u=u[n0:], y=y)


def rel_errors(res: object, truth: dict[str, float]) -> dict[str, float]:
    return {k: abs(res.values[k] - v) / abs(v) for k, v in truth.items()}   # type: ignore[attr-defined]


@pytest.mark.parametrize("name", list(PILOTS))
def test_noise_free_window_recovers_the_pilot(name: str) -> None:
    """The window's fit is exact; the held-input assumption of the default is measurably off."""
    rec = window(name)
    win = fit(rec, FitSpec(structure=name, initial="window"))
    est = fit(rec, FitSpec(structure=name))
    assert max(rel_errors(win, PILOTS[name]).values()) < 1e-4
    # measured on this window: 1.2e-2 (gain-nm), 8.3e-2 (lead-nm), 4.5e-2 (precision)
    assert max(rel_errors(est, PILOTS[name]).values()) > 3e-3
    assert win.vaf > 100 - 1e-6 and est.vaf < 100 - 1e-4


def test_the_first_m_samples_do_not_count() -> None:
    """Garbage in y[:M] leaves the window's fit unchanged; in y[M] it does not; the default moves."""
    rec = window("lead-nm", noise=0.05)
    spec = FitSpec(structure="lead-nm", initial="window")
    base = fit(rec, spec)
    y = np.array(rec.y)
    y[:M_DEFAULT] = 5.0 * np.random.default_rng(9).standard_normal(M_DEFAULT)
    junk = fit(rec.replace(y=y), spec)
    for k in base.names:
        assert junk.values[k] == pytest.approx(base.values[k], rel=1e-8, abs=1e-12), k
    assert junk.vaf == pytest.approx(base.vaf, rel=1e-8) and junk.bic == pytest.approx(base.bic, rel=1e-8)
    y2 = np.array(rec.y)
    y2[M_DEFAULT] += 0.5 * np.std(y2)          # the first sample used
    moved = fit(rec.replace(y=y2), spec)
    assert max(abs(moved.values[k] - base.values[k]) / abs(base.values[k]) for k in base.names) > 1e-5
    est = fit(rec, FitSpec(structure="lead-nm"))
    est_junk = fit(rec.replace(y=y), FitSpec(structure="lead-nm"))
    assert max(abs(est_junk.values[k] - est.values[k]) / abs(est.values[k]) for k in est.names) > 1e-2


def test_metrics_are_over_the_samples_used() -> None:
    """``FitResult.n_samples`` = N - M (the recording's own ``n_samples`` N, ``skipped`` M);
    residuals and model output keep every sample; VAF, fit %, RMSE are the closed forms over
    samples M.., the result's and the recording's."""
    rec = window("gain-nm", noise=0.05)
    n = rec.n_samples
    for spec, m in ((FitSpec(structure="gain-nm", initial="window"), M_DEFAULT),
                    (FitSpec(structure="gain-nm", initial="window", bounds={"tau": (0.0, 0.5)}), 25),
                    (FitSpec(structure="gain-nm", initial="window", fixed={"tau": 0.3}), 15)):
        res = fit(rec, spec)
        r0 = res.recordings[0]
        assert res.n_samples == n - m and r0.n_samples == n and r0.skipped == m
        e = np.asarray(r0.residuals)
        assert e.size == n and np.asarray(r0.y_model).size == n
        np.testing.assert_allclose(e, np.asarray(rec.y) - np.asarray(r0.y_model), rtol=0, atol=1e-12)
        y = np.asarray(rec.y)[m:]
        eu = e[m:]
        assert res.vaf == r0.vaf == pytest.approx(100 * (1 - np.var(eu) / np.var(y)), rel=1e-9)
        assert res.rmse == pytest.approx(math.sqrt(np.mean(eu ** 2)), rel=1e-9)
        assert res.fit_percent == pytest.approx(
            100 * (1 - np.linalg.norm(eu) / np.linalg.norm(y - y.mean())), rel=1e-9)
        assert res.values["omega_nm"] == pytest.approx(10.0, rel=0.02)
        assert res.values["tau"] == pytest.approx(0.3, abs=0.01)


def test_auto_picks_the_true_structure_on_a_short_window() -> None:
    """A gain-nm pilot, 5 % noise: with the held-input assumption precision wins by BIC (by about
    90 on this window); as a window, auto takes gain-nm."""
    truth = (("K", 1.0), ("omega_nm", 9.0), ("zeta_nm", 0.35), ("tau", 0.2))
    rec = window("gain-nm", noise=0.05, seed=7, values=truth)
    g = fit(rec, FitSpec(structure="gain-nm"))
    p = fit(rec, FitSpec(structure="precision"))
    assert p.bic < g.bic - 20
    auto = fit(rec, FitSpec(structure="auto", initial="window"))
    assert auto.structure == "gain-nm"
    for k, v in truth:
        assert auto.values[k] == pytest.approx(v, rel=0.05), k


def test_command_line_gives_the_same_numbers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "window.csv"
    write_csv(path, window("precision", noise=0.05))
    rec = read_recording(path)
    want = fit(rec, FitSpec(structure="precision", initial="window", bounds={"tau": (0.0, 0.5)}))
    assert main(["fit", str(path), "--structure", "precision", "--initial", "window", "--bound", "tau=0:0.5",
                 "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["n_samples"] == want.n_samples == rec.n_samples - 25
    for k in want.names:
        assert obj["params"][k] == pytest.approx(want.values[k], rel=1e-9), k
        assert obj["ci95"][k] == pytest.approx(list(want.ci95[k]), rel=1e-9), k
    for k in ("vaf", "fit_percent", "rmse", "bic"):
        assert obj[k] == pytest.approx(getattr(want, k), rel=1e-9), k


def test_refusals_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Too few samples after the first M; the paper's bootstrap of a window; the closed-loop ML
    (it flies the loop from rest) of a window."""
    rec = window("gain-nm", noise=0.05)
    short = Recording(t=rec.t[:80], u=rec.u[:80], y=rec.y[:80])   # 1.6 s: M = ceil(1.44 / 0.02) = 72
    with pytest.raises(DataError) as exc:
        fit(short, FitSpec(structure="gain-nm", initial="window"))
    msg = str(exc.value)
    assert "\n" not in msg and "72" in msg and "window" in msg
    with pytest.raises(ParameterError) as exc2:
        fit(rec, FitSpec(initial="window", bootstrap=20))
    assert "\n" not in str(exc2.value) and "window" in str(exc2.value)
    assert isinstance(exc.value, PilotModelError) and isinstance(exc2.value, ValueError)
    looped = rec.replace(channels={"ft": np.asarray(rec.u)})
    with pytest.raises(ParameterError) as exc3:
        fit_closed_loop(looped, FitSpec(initial="window"), external_col="ft", method="ml")
    assert "\n" not in str(exc3.value) and "window" in str(exc3.value)
    path = tmp_path / "short.csv"
    write_csv(path, short)
    out = tmp_path / "never.json"
    assert main(["fit", str(path), "--structure", "gain-nm", "--initial", "window", "--json",
                 "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "window" in lines[0] and "Traceback" not in cap.err
    assert cap.out == "" and not out.exists()


#: Paper pilots on short windows with coloured remnant (the windows benchmark, seed 6200: case seeds
#: and remnant levels; the pilots as ``identify_structures.draw`` drew them).  The general path's
#: grid took seeds whose eliminated lead T3 lay past its 10 s bound; the bounded refinement ended
#: 11 %, 8 % and 0.8 % above a refinement started at the truth (whose optimum has T3 on the bound).
PAPER_WINDOWS = [
    (1826484761, 0.3, {"K": 2.766620565708245, "T1": 0.560916426752288, "T2": 0.16428324194522342,
                       "T3": 0.3998552040919353, "tau": 0.17109440565733072}),
    (547866161, 0.2, {"K": 2.8020932566241856, "T1": 0.593560326664923, "T2": 0.07819629476679944,
                      "T3": 0.6069214134971492, "tau": 0.2057886897304991}),
    (744751374, 0.2, {"K": 1.818830926526267, "T1": 0.7526098804894401, "T2": 0.05402069932568479,
                      "T3": 0.7266761578888812, "tau": 0.32997029876719}),
]


def benchmark_window(seed: int, level: float, values: dict[str, float]) -> Recording:
    """The windows benchmark's short window (its ``window_recording``): the case's generator past
    the pilot's five draws, seven sines of random phase, the remnant white noise through
    1/(0.2 s + 1) carrying ``level`` of the window's output variance."""
    rng = np.random.default_rng(seed)
    for _ in values:
        rng.uniform(0.0, 1.0)
    dt = 1.0 / RATE
    n, n0 = round(DURATION * RATE), round(RUNIN * RATE)
    t = dt * np.arange(n0 + n)
    w = 2 * np.pi * np.asarray(PERIODS, float) / DURATION
    ph = rng.uniform(0, 2 * np.pi, w.size)
    u = np.sin(w[:, None] * t[None, :] + ph[:, None]).sum(axis=0)
    u = u / np.sqrt(np.mean(u[n0:] ** 2))
    y = simulate(get_structure("paper").model(values), t, u).y
    a = math.exp(-dt / 0.2)
    from scipy.signal import lfilter
    noise = lfilter([1 - a], [1, -a], rng.standard_normal(t.size))[n0:]
    clean = y[n0:]
    noise = noise * math.sqrt(level / (1 - level) * np.var(clean) / np.var(noise))
    return Recording(t=dt * np.arange(n), u=u[n0:], y=clean + noise)


@pytest.mark.parametrize(("seed", "level", "values"), PAPER_WINDOWS, ids=["6200-a", "6200-b", "6200-c"])
def test_paper_window_fit_reaches_the_truth_start_cost(seed: int, level: float,
                                                       values: dict[str, float]) -> None:
    from pilotmodel.identify._general import _Problem, _refine
    from pilotmodel.identify._prep import prepare
    from pilotmodel.identify.fit import window_skip

    rec = benchmark_window(seed, level, values)
    spec = FitSpec(structure="paper", initial="window")
    res = fit(rec, spec)
    st = get_structure("paper")
    bounds = dict(spec.bounds)
    bounds["tau"] = (bounds["tau"][0], min(bounds["tau"][1], 0.9 * rec.duration))
    prob = _Problem([prepare(rec, offsets=True, estimate_initial=True, skip=window_skip(spec, rec, [rec]))],
                    st, st.names, {}, None)
    ref = _refine(prob, np.array([values[k] for k in st.names]), np.array([bounds[k][0] for k in st.names]),
                  np.array([bounds[k][1] for k in st.names]))[1]
    assert res.cost <= ref * (1 + 1e-6), (res.cost / ref - 1, res.values)


def test_paper_window_orders_its_lags_but_never_moves_a_held_one() -> None:
    """The general path's paper fit names the slower lag T1 (with its own standard error); a held
    T1 keeps its value and its zero standard error even when the fitted T2 is the slower one (the
    model is symmetric in the lags: T1 0.2 s and T2 0.7 s is the same pilot)."""
    values = {"K": 0.7333, "T1": 0.7, "T2": 0.2, "T3": 1.3667, "tau": 0.3}
    rec = benchmark_window(11, 0.0, values)        # noise-free
    spec = FitSpec(structure="paper", initial="window", bounds={"tau": (0.0, 0.6)}, noise="white")
    free = fit(rec, spec)
    for k, v in values.items():
        assert free.values[k] == pytest.approx(v, rel=1e-4), k
    assert free.std["T1"] > 0 and free.std["T2"] > 0
    held = fit(rec, spec.replace(fixed={"T1": 0.2}))
    assert held.values["T1"] == 0.2 and held.std["T1"] == 0.0
    assert held.values["T2"] == pytest.approx(0.7, rel=1e-4) and held.std["T2"] > 0
