"""Monte Carlo over part tolerances: our own seeded sampling, run in ngspice and analytically.

Each resistor and capacitor is drawn as ``nominal (1 + tol z)``, z a standard
normal with the tolerance taken as 3 sigma and truncated at +-tol (so no part
is outside its tolerance band).  The SPICE runs share one ngspice process: the
deck holds the nominal circuit and its ``.control`` block ``alter``s every part
before each transient (ngspice's own loop; the values are ours, so a seed
reproduces them).  The error of a run is the NRMSE of its output against the
model with the same rational delay (fraction of the output's range); the yield
is the fraction of runs within a user limit.  The same samples are also
evaluated analytically (ideal op-amps, exact rational response) in a few
milliseconds each, which separates tolerance effects from op-amp effects.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..progress import Progress
from .design import Design
from .ngspice import SpiceRunner
from .opamps import ModelKind, OpAmpModel, OpAmpSpec
from .references import rational_output, transfer_output
from .spec import MonteCarloSpec
from .spice import Deck, DeckSpec, design_deck
from .verify import nrmse, parse_wrdata, tran_settings

__all__ = ["MonteCarlo", "MonteCarloSpec", "draw_samples", "monte_carlo", "monte_carlo_deck"]


def draw_samples(design: Design, n: int, *, seed: int | None = 0) -> dict[str, NDArray[np.float64]]:
    """``n`` draws of every passive part: reference -> values (Ω or F).

    Parameters
    ----------
    design : Design
    n : int
        Number of draws, >= 1.
    seed : int or None
        Seed (an integer >= 0), or None for fresh entropy.

    Returns
    -------
    dict
        Part reference -> ``n`` values, each ``nominal (1 + tol z / 3)`` with z a standard
        normal truncated at +-3 (no part outside its tolerance band).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> draws = draw_samples(d, 4, seed=1)
    >>> c1 = next(p for p in d.parts if p.ref == "C1")
    >>> len(draws["R1"]), bool(abs(draws["C1"] / c1.value - 1).max() <= c1.tolerance)
    (4, True)
    """
    spec = MonteCarloSpec(runs=n, seed=seed)  # checks n and seed
    rng = np.random.default_rng(spec.seed)
    out: dict[str, NDArray[np.float64]] = {}
    for p in design.parts:
        if p.kind == "OPAMP":
            continue
        z = np.clip(rng.standard_normal(int(n)), -3.0, 3.0)
        out[p.ref] = p.value * (1.0 + p.tolerance * z / 3.0)
    return out


@dataclass(frozen=True, kw_only=True, slots=True)
class MonteCarlo:
    """Monte Carlo result.

    Attributes
    ----------
    n_runs : int
    errors : ndarray
        NRMSE of each SPICE run against the rational-delay model (fraction of range).
    errors_analytic : ndarray
        Same for the exact rational response of the drawn values (ideal op-amps).
    limit : float
        Yield limit on the NRMSE.
    yield_fraction, yield_analytic : float
        Fraction of runs with error <= limit.
    seed : int or None
    model_kind : str
        Op-amp model used in the SPICE runs.
    r_tolerance, c_tolerance : float

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> import numpy as np
    >>> from pilotmodel.circuits import MonteCarloSpec, get_opamp, monte_carlo
    >>> t = np.arange(0.0, 10.0, 0.01)
    >>> u = (t >= 0.5).astype(float)
    >>> mc = monte_carlo(design, t, u, runner=None, opamp=get_opamp("TL072"),
    ...                  spec=MonteCarloSpec(runs=40, seed=1))
    >>> isinstance(mc, MonteCarlo), mc.n_runs, mc.errors_analytic.shape
    (True, 40, (40,))
    >>> 0.0 <= mc.yield_analytic <= 1.0
    True
    """

    n_runs: int
    errors: NDArray[np.float64]
    errors_analytic: NDArray[np.float64]
    limit: float
    yield_fraction: float
    yield_analytic: float
    seed: int | None
    model_kind: ModelKind
    r_tolerance: float
    c_tolerance: float
    elapsed: float = 0.0

    def to_dict(self) -> dict[str, object]:
        """Summary figures (the ``monte_carlo`` block of summary.json)."""

        def stats(e: NDArray[np.float64]) -> dict[str, float]:
            if e.size == 0:
                return {}
            return {
                "median": float(np.median(e)),
                "p95": float(np.percentile(e, 95)),
                "max": float(np.max(e)),
                "mean": float(np.mean(e)),
            }

        return {
            "n_runs": self.n_runs,
            "limit_nrmse": self.limit,
            "yield": self.yield_fraction,
            "yield_analytic": self.yield_analytic,
            "seed": self.seed,
            "opamp_model": self.model_kind,
            "r_tolerance": self.r_tolerance,
            "c_tolerance": self.c_tolerance,
            "nrmse_vs_rational": stats(self.errors),
            "nrmse_vs_rational_analytic": stats(self.errors_analytic),
            "ngspice_seconds": self.elapsed,
        }


def monte_carlo_deck(
    design: Design,
    samples: dict[str, NDArray[np.float64]],
    *,
    t: ArrayLike,
    u: ArrayLike,
    opamp: OpAmpModel,
    max_step: float,
) -> Deck:
    """One deck running every sample: ``alter`` the parts, ``tran``, write ``mc_NNNN.txt``."""
    tt, uu = np.asarray(t, float), np.asarray(u, float)
    tran = tran_settings(tt, max_step=max_step)
    base = design_deck(
        design,
        opamp=opamp,
        t=tt,
        u=uu,
        tran=tran,
        ac=None,
        name="montecarlo.cir",
        title="pilotmodel Monte Carlo",
    )
    n = len(next(iter(samples.values())))
    ctrl = [".control", "set wr_singlescale", "set wr_vecnames", "option numdgt=10"]
    outputs = []
    for i in range(n):
        for ref, vals in samples.items():
            ctrl.append(f"alter {ref[0].lower()}.xdut.{ref.lower()} = {vals[i]:.9g}")
        ctrl += [
            f"tran {tran.tstep:.9g} {tran.tstop:.9g} 0 {tran.tstep:.9g}",
            "linearize v(out)",
            f"wrdata mc_{i:04d}.txt v(out)",
            "destroy all",
        ]
        outputs.append(f"mc_{i:04d}.txt")
    ctrl += ["quit 0", ".endc"]
    head = base.text.split(".control\n")[0]
    assert base.spec is not None
    spec = DeckSpec(kind="montecarlo", design=design, t=tt, u=uu, tran=tran, opamp=opamp, samples=samples)
    return Deck(
        text=head + "\n".join(ctrl) + "\n.end\n",
        files=base.files,
        outputs=tuple(outputs),
        name="montecarlo.cir",
        spec=spec,
    )


def monte_carlo(
    design: Design,
    t: ArrayLike,
    u: ArrayLike,
    *,
    runner: SpiceRunner | None,
    opamp: OpAmpSpec | None,
    spec: MonteCarloSpec | None = None,
    progress: Progress | None = None,
) -> MonteCarlo:
    """Monte Carlo of the design over its part tolerances.

    Parameters
    ----------
    design : Design
    t, u : array_like
        Uniform input samples.
    runner : SpiceRunner or None
        None: analytic runs only (``errors`` is then empty).
    opamp : OpAmpSpec or None
        The part in the SPICE runs, modelled as ``spec.opamp_kind`` says (None only with
        ``opamp_kind="ideal"``).
    spec : MonteCarloSpec, optional
        Runs, seed, yield limit, op-amp model, step, chunks (default ``MonteCarloSpec()``:
        200 runs, seed 0, limit 2 %, single-pole op-amps).
    progress : Progress, optional
        Called as ``progress(runs finished, runs, "monte carlo")`` after each chunk.

    Returns
    -------
    MonteCarlo

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> t = np.arange(0.0, 5.0, 0.02)
    >>> mc = monte_carlo(d, t, (t >= 0.3).astype(float), runner=None, opamp=None,
    ...                  spec=MonteCarloSpec(runs=20, seed=1, opamp_kind="ideal"))
    >>> mc.n_runs, mc.errors.size, bool(0 < mc.errors_analytic.max() < 0.05)
    (20, 0, True)
    """
    spec = spec or MonteCarloSpec()
    n, seed, limit, max_step, chunk = spec.runs, spec.seed, spec.limit, spec.max_step, spec.chunk
    op = OpAmpModel(part=opamp, kind=spec.opamp_kind)
    tt, uu = np.asarray(t, float), np.asarray(u, float)
    samples = draw_samples(design, n, seed=seed)
    tran = tran_settings(tt, max_step=max_step)
    m = round(tran.tstop / tran.tstep) + 1
    grid = np.arange(m) * tran.tstep
    ug = np.interp(grid, tt - tt[0], uu)
    ref = rational_output(design, grid, ug)
    # analytic: exact rational response of each drawn circuit (ideal op-amps)
    ea = np.empty(n)
    for i in range(n):
        y = transfer_output(design.transfer({k: v[i] for k, v in samples.items()}), grid, ug)
        ea[i] = nrmse(y, ref)
    es = np.empty(0)
    elapsed = 0.0
    if runner is not None:
        # chunks of runs, each one ngspice process, two at a time (ngspice is single-threaded)
        starts = list(range(0, n, chunk))

        def one(lo: int) -> tuple[int, NDArray[np.float64], float]:
            hi = min(lo + chunk, n)
            part = {k: v[lo:hi] for k, v in samples.items()}
            deck = monte_carlo_deck(design, part, t=tt, u=uu, opamp=op, max_step=max_step)
            run = runner.run(deck)
            out = np.empty(hi - lo)
            for i in range(hi - lo):
                tab = parse_wrdata(run.outputs[f"mc_{i:04d}.txt"], what=f"mc_{i:04d}.txt")
                out[i] = nrmse(np.interp(grid, tab[:, 0], tab[:, 1]), ref)
            return lo, out, run.elapsed

        es = np.empty(n)
        done = 0
        with ThreadPoolExecutor(max_workers=spec.workers) as pool:
            for lo, errs, el in pool.map(one, starts):
                es[lo : lo + errs.size] = errs
                elapsed += el
                done += errs.size
                if progress is not None:
                    progress(done, n, "monte carlo")
    parts = design.spec
    return MonteCarlo(
        n_runs=int(n),
        errors=es,
        errors_analytic=ea,
        limit=float(limit),
        yield_fraction=float(np.mean(es <= limit)) if es.size else float(np.mean(ea <= limit)),
        yield_analytic=float(np.mean(ea <= limit)),
        seed=seed,
        model_kind=spec.opamp_kind,
        r_tolerance=parts.resistor_tolerance,
        c_tolerance=parts.capacitor_tolerance,
        elapsed=elapsed,
    )
