"""Circuits benchmark: accuracy and cost of the analog realization and its delay.

Run: ``.venv/bin/python benchmarks/circuits_realize.py`` (about a minute on 2 cores).

Measured in one run, on the paper's model (A1..A4 = 6.4286, 7.1429, 7.1587, 5.2381,
tau = 0.66667 s), E96 resistors, E24 capacitors:

1. Delay approximations: our Padé vs python-control's ``control.pade`` (coefficients and time),
   and the response of F(s) times an order-n Padé to a step, computed three ways: our series
   realization (``pilotmodel.delay.simulate_factors``), ``scipy.signal.lsim`` on the expanded
   polynomial, and ``pilotmodel.simulation.simulate_tf`` on the expanded polynomial; each against
   a reference that splits the same system into sections and runs it on a 10x finer grid.
2. The circuit in ngspice on the default step input, for both topologies and each op-amp model:
   NRMSE against the model with the same rational delay and against the exact delay, and the
   ngspice wall time.
3. Monte Carlo, 200 runs (R 1 %, C 5 %): ngspice runs (single-pole op-amps, one process,
   ``alter``) vs the analytic (exact rational) evaluation of the same draws: time per run and
   agreement of the error figures.
4. The cascade topology on models of other structures (precision, gain-nm, lead-nm, a third
   order with a right-half-plane zero) and on the paper's model: op-amps, response deviation of
   the snapped values, ngspice NRMSE (TL072 macromodel) against the same rational delay and the
   exact delay, the largest op-amp output against its swing and the largest noise gain (order
   and gains chosen by measured peak on the input).
5. On a recording's input (tests/data/circuits/recording.csv: an altitude step and its recovery,
   50 Hz, 30 s): coefficient models (A3 s + A4)/(s^2 + A1 s + A2) with Q 0.3 .. 5 and models
   with complex zeros in the cascade, the same figures, and the cost of choosing the order by
   measured peak (synthesis with the input against without, same run).
"""

from __future__ import annotations

import time
from pathlib import Path

import control
import numpy as np
from scipy import signal

from pilotmodel._blas import limit_blas_threads
from pilotmodel.circuits import (
    MonteCarloSpec,
    NgspiceRunner,
    OpAmpModel,
    SynthesisSpec,
    default_input,
    get_opamp,
    monte_carlo,
    realized,
    synthesize,
    verify_spice,
)
from pilotmodel.circuits.swing import swing_check
from pilotmodel.circuits.target import RationalModel
from pilotmodel.delay import model_factors, pade, pade_approximation, simulate_factors, step_window
from pilotmodel.io import read_csv
from pilotmodel.model import PilotCoeffs, get_structure
from pilotmodel.simulation import simulate_tf

PAPER = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)


def best_of(fn, n: int = 5) -> float:  # type: ignore[no-untyped-def]
    """Best wall time of ``n`` calls, s."""
    out = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return float(out)


def delay_section() -> None:
    print("## 1. Delay approximations\n")
    print(
        "| n | coeff. rel. diff vs control.pade | ours µs | control.pade µs | ratio | step max err: "
        "series (ours) | lsim on polynomial | simulate_tf on polynomial |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    t = step_window(PAPER)
    tf = np.linspace(t[0], t[-1], 10 * (t.size - 1) + 1)
    one = np.ones_like(t)
    for n in (2, 3, 4, 6, 8, 10):
        num, den = pade(PAPER.tau, n)
        cn, cd = control.pade(PAPER.tau, n)
        diff = max(np.max(np.abs(num - cn) / np.abs(cd).max()), np.max(np.abs(den - cd) / np.abs(cd).max()))
        t_ours = best_of(lambda n=n: pade(PAPER.tau, n), 50)
        t_ctrl = best_of(lambda n=n: control.pade(PAPER.tau, n), 50)
        approx = pade_approximation(PAPER.tau, n)
        factors = model_factors(PAPER, approx)
        ref = simulate_factors(factors, tf, np.ones_like(tf))[::10]
        y_ser = simulate_factors(factors, t, one)
        pn = np.polymul(PAPER.num, approx.num)
        pd = np.polymul(PAPER.den, approx.den)
        _, y_lsim, _ = signal.lsim((pn, pd), one, t, interp=True)
        y_stf = simulate_tf(pn, pd, t, one).y
        errs = [float(np.max(np.abs(y - ref))) for y in (y_ser, y_lsim, y_stf)]
        print(
            f"| {n} | {diff:.1e} | {t_ours * 1e6:.1f} | {t_ctrl * 1e6:.1f} | {t_ctrl / t_ours:.1f}x | "
            + " | ".join(f"{e:.1e}" for e in errs)
            + " |"
        )
    print()


def spice_section(runner: NgspiceRunner) -> None:
    print("## 2. Circuit in ngspice vs the models (default step input, delay Padé order 3)\n")
    print(
        "| topology | op-amps | op-amp model | NRMSE vs rational | NRMSE vs exact | response deviation "
        "(snapped values) | ngspice s |"
    )
    print("|---|---:|---|---:|---:|---:|---:|")
    rec = default_input(PAPER)
    t, u = rec.t, rec.u
    for topo in ("paper", "state-variable"):
        d = synthesize(PAPER, SynthesisSpec(topology=topo))
        dev = realized(d).response_deviation
        for kind in ("ideal", "single-pole", "boyle"):
            v = verify_spice(d, t, u, runner=runner, opamp=OpAmpModel.named("TL072", kind=kind), ac=False)
            print(
                f"| {topo} | {d.n_opamps} | TL072 {kind} | {v.nrmse_vs_rational:.2e} | "
                f"{v.nrmse_vs_exact:.3f} | {dev:.2e} | {v.elapsed:.2f} |"
            )
    print()


def mc_section(runner: NgspiceRunner) -> None:
    print("## 3. Monte Carlo, 200 runs (R 1 %, C 5 %), paper topology\n")
    rec = default_input(PAPER)
    t, u = rec.t, rec.u
    d = synthesize(PAPER, SynthesisSpec())
    t0 = time.perf_counter()
    mcs = MonteCarloSpec(runs=200, seed=1)
    monte_carlo(d, t, u, runner=None, opamp=get_opamp("TL072"), spec=mcs)
    t_an = time.perf_counter() - t0
    t0 = time.perf_counter()
    mc = monte_carlo(d, t, u, runner=runner, opamp=get_opamp("TL072"), spec=mcs)
    t_sp = time.perf_counter() - t0 - t_an
    agree = float(np.max(np.abs(mc.errors - mc.errors_analytic)))
    print(
        "| runs | ngspice wall s (2 processes) | ngspice process s (sum) | ngspice ms/run (wall) | "
        "analytic ms/run | ratio | median NRMSE | p95 | max | yield (NRMSE <= 2 %) | "
        "max abs(spice - analytic) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    print(
        f"| {mc.n_runs} | {t_sp:.1f} | {mc.elapsed:.1f} | {t_sp / mc.n_runs * 1e3:.0f} | "
        f"{t_an / mc.n_runs * 1e3:.1f} | {t_sp / t_an:.1f}x | "
        f"{np.median(mc.errors):.2e} | {np.percentile(mc.errors, 95):.2e} | {np.max(mc.errors):.2e} | "
        f"{mc.yield_fraction:.1%} | {agree:.1e} |"
    )
    print()


def cascade_section(runner: NgspiceRunner) -> None:
    print("## 4. Cascade topology (any num/den), default step input, TL072 macromodel\n")
    print("| model | order | op-amps | delay order | response deviation | NRMSE vs rational | NRMSE vs exact "
          "| largest op-amp peak / swing | max noise gain | ngspice s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    models = {
        "precision K=3 TL=0.5 TI=1 wn=12 z=0.3 tau=0.2": get_structure("precision").model(
            K=3.0, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2),
        "gain-nm K=2 wn=10 z=0.2 tau=0.15": get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.2,
                                                                             tau=0.15),
        "lead-nm K=1.5 TL=0.3 wn=8 z=0.5 tau=0.25": get_structure("lead-nm").model(
            K=1.5, TL=0.3, omega_nm=8.0, zeta_nm=0.5, tau=0.25),
        "(6 - 2s)/((s+1)(s+2)(s+3)) tau=0.3": RationalModel(
            num=[-2.0, 6.0], den=np.polymul([1, 1], np.polymul([1, 2], [1, 3])), tau=0.3),
        "paper's model": PAPER,
    }
    for name, m in models.items():
        rec = default_input(m)
        _cascade_row(name, m, rec, runner)
    print()


def _cascade_row(name: str, m, rec, runner: NgspiceRunner) -> None:  # type: ignore[no-untyped-def]
    d = synthesize(m, SynthesisSpec(topology="cascade"), drive=rec)
    v = verify_spice(d, rec.t, rec.u, runner=runner, opamp=OpAmpModel.named("TL072"), ac=False)
    sw = swing_check(d, rec.t, rec.u, swing=13.5)
    print(
        f"| {name} | {len(d.target.den) - 1} | {d.n_opamps} | {d.delay.order} | "
        f"{realized(d).response_deviation:.2e} | {v.nrmse_vs_rational:.2e} | {v.nrmse_vs_exact:.3f} | "
        f"{sw.worst.peak:.3g} V / 13.5 V ({sw.worst.ratio:.1%}) | {sw.max_noise_gain:.2f} | {v.elapsed:.2f} |"
    )


def recording_section(runner: NgspiceRunner) -> None:
    rec = read_csv(Path(__file__).resolve().parents[1] / "tests" / "data" / "circuits" / "recording.csv",
                   require_output=False)
    print(f"## 5. Q 0.3-5 and complex zeros, cascade, on a recording's input ({rec.n_samples} samples, "
          f"{rec.dt * 1e3:g} ms, peak {np.max(np.abs(rec.u)):.3g} V), TL072 macromodel\n")
    print("| model | order | op-amps | delay order | response deviation | NRMSE vs rational | NRMSE vs exact "
          "| largest op-amp peak / swing | max noise gain | ngspice s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    w0 = 4.0
    for q in (0.3, 0.7, 1.5, 3.0, 5.0):
        m = PilotCoeffs(A1=w0 / q, A2=w0 * w0, A3=2.0, A4=0.8 * w0 * w0, tau=0.3)
        _cascade_row(f"(2 s + 12.8)/(s^2 + {w0 / q:.3g} s + 16), Q = {q:g}, tau 0.3", m, rec, runner)
    cz = {
        "3 (s^2 + 0.8 s + 16)(s + 2) / ((s + 1)(s^2 + 2.4 s + 36)(s^2 + 4 s + 9)), tau 0.2": RationalModel(
            num=3.0 * np.polymul([1.0, 0.8, 16.0], [1.0, 2.0]),
            den=np.polymul([1.0, 1.0], np.polymul([1.0, 2.4, 36.0], [1.0, 4.0, 9.0])), tau=0.2),
        "(0.5 s + 1)(s^2 + 2 s + 50) / ((s + 1)(s^2 + 3.6 s + 144)), tau 0.15": RationalModel(
            num=np.polymul([0.5, 1.0], [1.0, 2.0, 50.0]), den=np.polymul([1.0, 1.0], [1.0, 3.6, 144.0]),
            tau=0.15),
    }
    for name, m in cz.items():
        _cascade_row(name, m, rec, runner)
    m = cz[next(iter(cz))]
    spec = SynthesisSpec(topology="cascade", delay_order=2)
    with_drive = best_of(lambda: synthesize(m, spec, drive=rec), n=3)
    without = best_of(lambda: synthesize(m, spec), n=3)
    print(f"\nOrder and gains by measured peak (3 sections, 6 orders tried): synthesis {with_drive:.2f} s "
          f"with the input against {without:.2f} s without (static order), {with_drive / without:.1f}x "
          "(best of 3).\n")


def main() -> None:
    limit_blas_threads(1)  # the process is ours: one BLAS thread for small-matrix work (pilotmodel._blas)
    runner = NgspiceRunner(timeout=600)
    delay_section()
    spice_section(runner)
    mc_section(runner)
    cascade_section(runner)
    recording_section(runner)


if __name__ == "__main__":
    main()
