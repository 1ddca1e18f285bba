"""Closed-loop identification with the recorded external signal: maximum likelihood, direct PEM, two stages.

When the pilot closes the loop, the remnant moves the aircraft, so the pilot's input is
correlated with the noise on its output and a direct output-error fit (a fixed, white noise
model) is biased (Forssell & Ljung, "Closed-loop identification revisited", Automatica 35(7),
1999).  A signal from outside the loop (the instructor's altitude events; a tracking task's
target and disturbance) is not moved by the remnant.  The methods:

* ``"ml"`` (the default for the paper's structure with events): the closed-loop maximum
  likelihood of :mod:`pilotmodel.identify.closed_loop_ml` — the prediction-error fit with an AR
  model of the remnant, which is the likelihood of the whole record because the pilot's input
  depends on its output only through the (noise-free) aircraft — with intervals from a
  parametric bootstrap *in closed loop*: the aircraft identified from the pilot's output to its
  input (``loop_model``, an open-loop noise-free problem), the loop re-flown with the external
  signal and new remnant drawn from the fitted AR model, every replicate refitted by the same
  global search.  The external signal is what makes the re-flown loops the experiment's.
* ``"pem"`` — the direct prediction-error fit of :func:`~pilotmodel.identify.fit`
  (``FitSpec(noise="ar")``, any structure; intervals from the curvature); the default for the
  other structures with events.
* ``"projection"`` — two stages for multisine forcing on whole periods of the record: the
  input's DFT kept at the forcing bins (Forssell & Ljung, IEEE TAC 45(11), 2000), then the pilot
  fitted from it (Van den Hof & Schrama, Automatica 29(6), 1993).  No noise model is needed.
  With the default output-error stage 2 a third stage follows, the indirect fit at the forcing
  lines (:func:`indirect_line_fit`): the input kept at the lines still carries the remnant that
  the loop fed back there, ``-Hc N/(1 + H Hc)``, which pulls a fit at few lines (where the loop
  gain is high the gain comes out low and the lead high); the residual divided by the loop's
  return difference, ``(U - H E)/(1 + H Hc) = U - T Ft``, has only the external forcing in its
  regressor.  The loop ``Hc`` is read off the bins without forcing, where only the remnant moves
  it (``-E/U``).  The criterion's scale comes from the remnant's spectrum at the lines (the
  stage-2 residuals would not do: away from the lines they are the remnant through the loop's
  sensitivity); its 95 % intervals are profile-likelihood intervals (:func:`line_profile`), its
  covariance from the Jacobian.  The default for multisine forcing.
* ``"loop"`` — two stages for events (``u = c r + w``): the input ``u_hat`` the loop would have
  had without remnant, iterated with the pilot estimate; then the pilot fitted from ``u_hat``.

Chosen by measurement (BENCHMARKS.md, Closed loop) on JSBSim trials of the paper's protocol, 40
independent trials per remnant level: one altitude drop per trial, and the remnant's share of
the input's variance is small, so what limits the fit is the information of one drop, not the
feedback.  The two-stage fits keep only the drop's excitation and measured worse than the direct
fits; instrumental variables built from the event (two-stage least squares) were measured too: at
remnant 0.1 less precise than the maximum likelihood (T1's median absolute error 37 % against
23 %, the delay's 15 ms against 7.6 ms), at 0.2 as biased as the direct fit (T1 -32 %, T2 +27 %).
The maximum likelihood uses all of the record.  Its intervals from the curvature covered
the delay in 70-80 % of trials at remnant 0.1-0.2 (the lag-delay ridge is not quadratic over
one drop's interval); the re-flown loops' percentile intervals are the ones kept.

For multisine forcing (a tracking task's target or disturbance on whole periods) the choice was
measured on exact periodic tracking recordings with a K/s element, the remnant fed back through
the loop (BENCHMARKS.md, model structures on multisine tracking): the remnant the loop feeds back
into the pilot's input lies mostly off the forcing lines, and the projection removes it; the
direct fits keep it.  The direct output-error fit is biased there (200 lead-nm pilots: K -13.6 %,
delay +3.5 %, coverage 73.9 %; coeffs 54.7 %), and so is the direct prediction-error fit when its
AR noise model is taken from the biased output-error residuals (lead-nm zeta_nm covered in 7 of 30
draws of one pilot, coeffs 57 % over 6 pilots).  The projection alone still lost gain with the
remnant (lead-nm K -2.5 / -9.8 / -12.7 % at remnant 10 / 30 / 50 %): the part fed back at the
lines.  With the indirect third stage, 200 pilots per structure: coverage precision 93.6 %,
gain-nm 95.4 %, lead-nm 95.1 % (K +0.6 %), paper 93.8 %, coeffs 88.0 %.  The line fit has a
search of its own (the stage-2 start, the delay moved by -+0.05 s, the best local minima of a grid
at the lines): on those 1000 cases it reaches the criterion of a refinement started at the truth
in all but the 8 cases whose stage-2 search already missed (without the search: 37 more).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace as dc_replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from scipy.signal import lfilter

from ..errors import ConvergenceError, DataError, ParameterError
from ..progress import Progress
from ..signals import Recording
from ._profile import NO_PROFILE_NOTE
from ._profile import line_bins as _line_bins
from .fit import fit
from .result import FitResult
from .spec import FitSpec

__all__ = ["DEFAULT_EXTERNAL", "LoopModel", "external_columns", "fit_closed_loop", "fit_recordings",
           "fits_directly", "indirect_line_fit", "line_profile", "loop_input", "loop_model",
           "projected_input", "projection_covariance"]

Method = Literal["auto", "ml", "pem", "projection", "loop"]

#: Re-flown loops of the closed-loop bootstrap (method "ml").
BOOTSTRAP_DRAWS = 60

#: External-signal columns looked for when none is named: the drop protocol's events, then a
#: tracking task's forcing functions.
DEFAULT_EXTERNAL: tuple[tuple[str, ...], ...] = (("event_ft",), ("target", "disturbance"), ("ft", "fd"),
                                                 ("ft",))


def external_columns(rec: Recording, external_col: str | Sequence[str] | None = None) -> tuple[str, ...]:
    """The external-signal columns of ``rec``: the named ones (comma-separated or a sequence), or
    the first of :data:`DEFAULT_EXTERNAL` present; () when there is none.

    Examples
    --------
    >>> r = Recording(t=np.arange(4.0), u=np.zeros(4), y=np.zeros(4), channels={"event_ft": np.zeros(4)})
    >>> external_columns(r)
    ('event_ft',)
    """
    where = rec.provenance.file or "recording"
    if external_col is not None:
        names = tuple(s.strip() for s in (external_col.split(",") if isinstance(external_col, str)
                                          else external_col) if s.strip())
        if not names:
            raise ParameterError("external_col names no column")
        missing = [n for n in names if n not in rec.channels]
        if missing:
            raise DataError(f"{where}: no external-signal column {missing[0]!r} (channels: "
                            f"{', '.join(sorted(rec.channels)) or 'none'})")
        return names
    for group in DEFAULT_EXTERNAL:
        if all(n in rec.channels for n in group):
            return group
    return ()


def projected_input(rec: Recording, columns: Sequence[str]) -> NDArray[np.float64]:
    """Stage 1 for multisine forcing: the input kept at the external signals' DFT bins.

    Raises
    ------
    DataError
        When an external signal is not a line spectrum on whole periods of the record.

    Examples
    --------
    >>> t = np.arange(1000) * 0.01
    >>> f = np.sin(2 * np.pi * 3 * t / 10.0)
    >>> u = 0.5 * f + 0.1 * np.sin(2 * np.pi * 7 * t / 10.0)      # a line the forcing does not have
    >>> r = Recording(t=t, u=u, y=u, channels={"ft": f})
    >>> bool(np.allclose(projected_input(r, ["ft"]), 0.5 * f))
    True
    """
    where = rec.provenance.file or "recording"
    bins: set[int] = set()
    for c in columns:
        b = _line_bins(np.asarray(rec.channels[c], dtype=float))
        if b is None:
            raise DataError(f"{where}: external signal {c!r} is not a multisine on whole periods of the "
                            "record; the projection needs one (use method='loop' for events)")
        bins.update(int(k) for k in b)
    U = np.fft.rfft(rec.u)
    mask = np.zeros(U.size, dtype=bool)
    mask[sorted(bins)] = True
    mask[0] = True                   # keep the mean (the fit estimates offsets)
    return np.asarray(np.fft.irfft(np.where(mask, U, 0.0), rec.n_samples), dtype=np.float64)


class LoopModel:
    """What the loop does to the pilot's input: ``u = c r + P[y]`` (P discrete, strictly proper).

    Attributes
    ----------
    c : float
        The input's jump per unit of the external signal.
    b, a : ndarray
        P's numerator and denominator in ``z^-1`` (``b[0] = 0``).
    order : int
    rel_error : float
        RMS simulation error of ``P[y]`` against ``w = u - c r``, relative to ``w``'s rms.
    """

    __slots__ = ("a", "b", "c", "order", "rel_error")

    def __init__(self, c: float, b: NDArray[np.float64], a: NDArray[np.float64], order: int,
                 rel_error: float) -> None:
        self.c, self.b, self.a, self.order, self.rel_error = c, b, a, order, rel_error


def _arx(y: NDArray[np.float64], w: NDArray[np.float64], n: int) -> tuple[NDArray[np.float64],
                                                                          NDArray[np.float64]]:
    N = w.size
    Phi = np.column_stack([-w[n - i:N - i] for i in range(1, n + 1)]
                          + [y[n - j:N - j] for j in range(1, n + 1)])
    th, *_ = np.linalg.lstsq(Phi, w[n:], rcond=None)
    return np.r_[0.0, th[n:]], np.r_[1.0, th[:n]]


def _stable(a: NDArray[np.float64]) -> bool:
    return bool(np.all(np.abs(np.roots(a)) < 1.0 + 1e-6))


def loop_model(rec: Recording, column: str, *, orders: Sequence[int] = (2, 3, 4, 5, 6),
               iterations: int = 25) -> LoopModel:
    """Stage 1 for events: ``c`` from the jumps, ``P`` by Steiglitz-McBride (output error).

    Raises
    ------
    DataError
        No event in the column, or the input does not jump with it.
    """
    where = rec.provenance.file or "recording"
    r = np.asarray(rec.channels[column], dtype=float)
    u, y = np.asarray(rec.u, dtype=float), np.asarray(rec.y, dtype=float)
    dr = np.diff(r)
    k = np.flatnonzero(dr != 0.0) + 1
    if k.size == 0:
        raise DataError(f"{where}: the external signal {column!r} never changes: nothing to identify from")
    big = k[np.argmax(np.abs(dr[k - 1]))]
    jump = u[big] - u[big - 1]
    if big >= 2 and r[big - 1] == r[big - 2]:
        jump -= u[big - 1] - u[big - 2]          # less the smooth part's own step (w is continuous)
    c = float(jump / (r[big] - r[big - 1]))
    if not math.isfinite(c) or c == 0.0:
        raise DataError(f"{where}: the input does not jump with the external signal {column!r}")
    w = u - c * r                    # the aircraft's part, from rest at the trim (y = 0 there)
    sw = float(np.std(w)) or 1.0
    best: LoopModel | None = None
    for n in orders:
        b, a = _arx(y, w, n)
        for _ in range(iterations):
            if not _stable(a):
                break
            yf, wf = lfilter([1.0], a, y), lfilter([1.0], a, w)
            b2, a2 = _arx(yf, wf, n)
            if not _stable(a2):
                break
            b, a = b2, a2
        if not _stable(a):
            continue
        err = float(np.sqrt(np.mean((lfilter(b, a, y) - w) ** 2))) / sw
        if best is None or err < 0.7 * best.rel_error:
            best = LoopModel(c, b, a, n, err)
    if best is None:
        raise DataError(f"{where}: no stable model of the loop from the output to the input was found")
    return best


def _impulse(model: object, n: int, dt: float) -> NDArray[np.float64]:
    """Response to one sample of 1 read linearly between samples (a full hat: put at the second
    sample, since the first would be a jump from the zero before the record)."""
    from ..simulation import simulate
    t = np.arange(n + 1) * dt
    d = np.zeros(n + 1)
    d[1] = 1.0
    return np.asarray(simulate(model, t, d).y[1:], dtype=np.float64)  # type: ignore[arg-type]


def loop_input(rec: Recording, column: str, lm: LoopModel, pilot: object) -> NDArray[np.float64]:
    """The noise-free closed-loop input ``u_hat = c r + P[G u_hat]`` for the pilot ``pilot``."""
    n = rec.n_samples
    r = np.asarray(rec.channels[column], dtype=float)
    g = _impulse(pilot, n, rec.dt)
    ell = lfilter(lm.b, lm.a, g)              # impulse response of the loop P G (ell[0] = 0)
    col = -ell
    col[0] = 1.0
    # (I - L) u_hat = c r, L lower-triangular Toeplitz
    idx = np.arange(n)
    T = np.where(idx[:, None] >= idx[None, :], col[np.abs(idx[:, None] - idx[None, :])], 0.0)
    return np.asarray(solve_triangular(T, lm.c * r, lower=True, unit_diagonal=True), dtype=np.float64)


def _with_input(rec: Recording, u: NDArray[np.float64], note: str = "") -> Recording:
    prov = dc_replace(rec.provenance, notes=(*rec.provenance.notes, note)) if note else rec.provenance
    return Recording(t=rec.t, u=u, y=rec.y, input_unit=rec.input_unit, output_unit=rec.output_unit,
                     provenance=prov)


def _line_spectra(r: Recording, cols: Sequence[str], st: Any, values: Mapping[str, float]
                  ) -> tuple[list[int], NDArray[np.float64], NDArray[np.complex128], NDArray[np.complex128],
                             NDArray[np.float64]]:
    """One recording's forcing lines (DFT bins of the columns ``cols``, DC left out), the bins'
    frequencies, the DFTs of the input and output (means removed), and the spectrum at the lines
    of the AR model of the remnant ``u - H[e]`` with ``H`` the structure ``st`` at ``values``."""
    from ._noise import fit_ar

    n = r.n_samples
    lines: set[int] = set()
    for x in cols:
        b = _line_bins(np.asarray(r.channels[x], float))
        lines.update(int(k) for k in (b if b is not None else ()))
    bins = sorted(lines - {0})
    E = np.fft.rfft(np.asarray(r.u, float) - float(np.mean(r.u)))
    U = np.fft.rfft(np.asarray(r.y, float) - float(np.mean(r.y)))
    w = np.asarray(2.0 * np.pi * np.arange(E.size) / (n * r.dt), dtype=np.float64)
    ar = fit_ar(np.fft.irfft(U - st.freqresp(values, w) * E, n))
    S = ar.spectrum(n)[bins] if n > ar.order else np.full(len(bins), ar.sigma2)
    return bins, w, E, U, np.asarray(S, dtype=np.float64)


def projection_covariance(recs: Sequence[Recording], cols: Sequence[Sequence[str]], res: FitResult
                          ) -> NDArray[np.float64]:
    """Covariance of the two-stage (projection) estimate, from the remnant at the forcing lines.

    On whole periods the stage-2 output-error fit is the least-squares fit of
    ``U_k = H(j w_k; theta) E_k + N_k`` at the forcing bins k (the projected input is zero
    elsewhere), with ``E_k`` the recorded input's DFT and ``N_k`` the pilot's remnant there.  The
    stage-2 residuals are not that remnant: away from the forcing lines they are the control
    signal itself, the remnant through the loop's sensitivity ``N/(1 + H Hc)``, so their spectrum
    is wrong at the lines by ``|1 + H Hc|^2``.  The remnant is ``n = u - H[e]`` at every bin with
    the recorded (not projected) input; its AR spectrum S gives the sandwich
    ``A^-1 B A^-1``, ``A = sum_k Re(G_k^H G_k)``, ``B = sum_k (N S(w_k)/2) Re(G_k^H G_k)``,
    ``G_k = dH/dtheta (j w_k) E_k`` (the delay's column exact, the others by central differences;
    fixed parameters get zero rows).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import get_structure
    >>> t = np.arange(4096) * 0.01
    >>> f = sum(np.sin(2 * np.pi * k * t / 40.96 + k) for k in (3, 7, 13, 29, 61, 127))
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2)
    >>> from pilotmodel.simulation import simulate
    >>> n = 0.05 * np.random.default_rng(1).standard_normal(t.size)
    >>> r = Recording(t=t, u=f, y=np.real(np.fft.irfft(np.fft.rfft(f) * m.freqresp(
    ...     2 * np.pi * np.arange(2049) / 40.96), 4096)) + n, channels={"ft": f})
    >>> res = fit_closed_loop(r, structure="gain-nm", method="projection")
    >>> C = projection_covariance([r], [("ft",)], res)
    >>> C.shape, bool(np.all(np.diag(C) > 0))
    ((4, 4), True)
    """
    from ..model import get_structure

    st = get_structure(res.structure)
    names = st.names
    values = dict(res.values)
    free = [k for k in names if k not in res.spec.fixed]
    p = len(free)
    A = np.zeros((p, p))
    B = np.zeros((p, p))
    for r, c in zip(recs, cols, strict=True):
        n = r.n_samples
        bins, w, E, _, S = _line_spectra(r, c, st, values)
        wk, Ek = w[bins], E[bins]
        G = np.empty((len(bins), p), dtype=complex)
        for j, k in enumerate(free):
            if k == "tau":
                G[:, j] = -1j * wk * st.freqresp(values, wk) * Ek
                continue
            h = 1e-6 * max(abs(values[k]), 1e-3)
            up, dn = dict(values), dict(values)
            up[k] += h
            dn[k] -= h
            G[:, j] = (st.freqresp(up, wk) - st.freqresp(dn, wk)) / (2 * h) * Ek
        GG = np.real(np.conj(G).T @ G)
        A += GG
        B += np.real(np.conj(G).T @ ((0.5 * n * S)[:, None] * G))
    d = np.sqrt(np.maximum(np.diag(A), 1e-300))
    inv = np.linalg.pinv(A / np.outer(d, d), rcond=1e-13) / np.outer(d, d)
    cf = inv @ B @ inv
    cov = np.zeros((len(names), len(names)))
    idx = [names.index(k) for k in free]
    cov[np.ix_(idx, idx)] = 0.5 * (cf + cf.T)
    return cov


def _loop_at_lines(E: NDArray[np.complex128], U: NDArray[np.complex128], w: NDArray[np.float64],
                   bins: Sequence[int], half: int = 3) -> NDArray[np.complex128]:
    """The loop from the pilot's output to minus its input, ``Hc = -E/U``, at the forcing lines,
    read off the neighbouring bins without forcing (only the remnant moves the loop there, so
    the ratio is the loop's own response), log-log linear through ``half`` bins on either side
    (more where the lines are dense, until there are at least 4 such bins)."""
    lines = set(bins)
    out = np.empty(len(bins), dtype=complex)
    for j, k in enumerate(bins):
        nb: list[int] = []
        for h in range(half, 4 * half + 1):
            nb = [b for b in range(max(1, k - h), min(U.size - 1, k + h) + 1)
                  if b not in lines and abs(U[b]) > 0.0]
            if len(nb) >= 4:
                break
        if len(nb) < 2:
            raise DataError("the loop's response next to a forcing line cannot be read (too few bins "
                            "without forcing)")
        r = -E[nb] / U[nb]
        X = np.column_stack([np.ones(len(nb)), np.log(w[nb])])
        mag = np.linalg.lstsq(X, np.log(np.abs(r)), rcond=None)[0]
        ph = np.linalg.lstsq(X, np.unwrap(np.angle(r)), rcond=None)[0]
        lw = math.log(w[k])
        out[j] = np.exp(mag[0] + mag[1] * lw + 1j * (ph[0] + ph[1] * lw))
    return out


#: Function evaluations of the short refinements of :func:`indirect_line_fit`'s other starts.
_SHORT_NFEV = 8


def indirect_line_fit(recs: Sequence[Recording], cols: Sequence[Sequence[str]], structure: str,
                      start: dict[str, float], *, fixed: dict[str, float] | None = None,
                      bounds: dict[str, tuple[float, float]] | None = None,
                      weights_at: dict[str, float] | None = None, search: bool = True,
                      n_seeds: int = 12, keep: int = 1,
                      basins: list[tuple[dict[str, float], float]] | None = None
                      ) -> tuple[dict[str, float], NDArray[np.float64], float]:
    """Stage 3 for multisine forcing: the indirect fit at the forcing lines.

    The direct residual at a line, ``U_k - H E_k``, has the remnant ``N_k`` in its regressor
    too (``E_k`` carries ``-Hc N_k/(1 + H Hc)``), which biases a fit at few lines where the
    loop gain is high (the low lines: the gain low, the lead high).  Divided by the loop's
    return difference it is ``U_k - T Ft_k`` with ``T = H/(1 + H Hc)`` and the forcing ``Ft``
    outside the loop: no remnant in the regressor.  ``Hc`` is read off the bins without forcing
    (:func:`_loop_at_lines`); the criterion
    ``sum_k |(U_k - H E_k)/(1 + H Hc_k)|^2 / (|S0_k|^2 S(w_k))`` with the sensitivity ``S0`` and the
    remnant spectrum ``S`` (AR model of ``u - H[e]``) fixed at ``start``; its covariance
    ``(N/2) (J'J)^-1``.

    Global over its own basins (``search``): the refinement runs from ``start`` to convergence,
    and briefly from ``start`` with the delay moved by +-0.05 s and from the best local minima of a
    grid (:func:`_line_seeds`: denominators x delays, the numerator by linear least squares, the
    return difference frozen at ``weights_at``), the best of these then to convergence; the lowest
    criterion is kept (the refinement from the stage-2 estimate alone ended above the one from the
    truth in about 4 % of the closed-loop benchmark cases: other basins in the delay and the poles).

    Parameters
    ----------
    recs : sequence of Recording
        Closed-loop recordings on whole periods of the forcing.
    cols : sequence of sequence of str
        Each recording's external-signal columns (multisines; their DFT bins are the lines).
    structure : str
        The structure fitted.
    start : dict of str to float
        Start values (the stage-2 estimate), every parameter of the structure.
    fixed : dict of str to float, optional
        Parameters held at their values.
    bounds : dict of str to (float, float), optional
        Bounds (default: the parameter table's).
    weights_at : dict of str to float, optional
        The values at which ``S0`` and ``S`` are taken (default ``start``), so that refinements
        from other starts minimize the same criterion.
    search : bool, optional
        Refine from the grid's seeds and the delay offsets too (default); ``False``: from
        ``start`` only (a reference refinement from given values).
    n_seeds : int, optional
        The grid's local minima used as starts (best first).
    keep : int, optional
        How many of the other starts, after a short refinement (a few function evaluations),
        are refined to convergence (the lowest criteria).
    basins : list, optional
        When given, every start refined to convergence is appended to it as (values, criterion)
        (at least 3 of the other starts are then refined): the other local minima, for the
        profile intervals of :func:`line_profile`.

    Returns
    -------
    values : dict of str to float
    cov : ndarray
        Covariance in the structure's parameter order (zero rows for fixed parameters).
    criterion : float
        The weighted sum of squares at ``values``.

    Examples
    --------
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=11.0, zeta_nm=0.3, tau=0.2)
    >>> n, dt, lines = 4096, 0.01, np.array([3, 7, 13, 29, 61, 127])
    >>> w = 2 * np.pi * np.arange(n // 2 + 1) / (n * dt); s = 1j * w; s[0] = 1e-12j
    >>> rng = np.random.default_rng(2)
    >>> Ft = np.zeros(w.size, complex); Ft[lines] = n / 2 * np.exp(1j * rng.uniform(0, 6, lines.size))
    >>> N = 0.05 * n ** 0.5 * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size)); N[0] = 0
    >>> H, Hc = m.freqresp(w), 1 / s
    >>> E, U = (Ft - Hc * N) / (1 + H * Hc), (H * Ft + N) / (1 + H * Hc)
    >>> r = Recording(t=dt * np.arange(n), u=np.fft.irfft(E, n), y=np.fft.irfft(U, n),
    ...               channels={"ft": np.fft.irfft(Ft, n)})
    >>> v, C, crit = indirect_line_fit([r], [("ft",)], "gain-nm", dict(K=1.5, omega_nm=9.0, zeta_nm=0.4,
    ...                                                                    tau=0.15))
    >>> round(v["K"], 1), round(v["tau"], 2), C.shape
    (2.0, 0.2, (4, 4))
    """
    from scipy.optimize import least_squares

    from ..model import PARAMETERS, get_structure

    st = get_structure(structure)
    names = st.names
    fixed = dict(fixed or {})
    free = [k for k in names if k not in fixed]
    data, sig, resid = _line_problem(recs, cols, structure, start, fixed, weights_at)
    bnd = dict(bounds or {})
    lo = np.array([bnd.get(k, PARAMETERS[k].bounds)[0] for k in free], dtype=float)
    hi = np.array([bnd.get(k, PARAMETERS[k].bounds)[1] for k in free], dtype=float)
    starts = [dict(start)]
    if search:
        tb = bnd.get("tau", PARAMETERS["tau"].bounds)
        if "tau" not in fixed:
            starts += [dict(start, tau=min(max(start["tau"] + dt, tb[0]), tb[1])) for dt in (-0.05, 0.05)]
        wk = np.concatenate([d[0] for d in data])
        starts += _line_seeds(structure, wk, np.concatenate([d[1] for d in data]),
                              np.concatenate([d[2] for d in data]), np.concatenate(sig),
                              {k: bnd.get(k, PARAMETERS[k].bounds) for k in names}, fixed, n_seeds)
    # the start refined to convergence (the stage-2 estimate: never worse than from it alone); every
    # other start a few iterations (a start wandering along a flat valley stops there), the best
    # ``keep`` of them then to convergence; the lowest criterion wins
    def refine(x0: NDArray[np.float64], nfev: int | None) -> Any:
        x0 = np.clip(np.where(np.isfinite(x0), x0, 1.0), lo, hi)
        try:
            r = least_squares(resid, x0, bounds=(lo, hi), x_scale="jac", method="trf", max_nfev=nfev)
        except (ValueError, FloatingPointError, ZeroDivisionError):
            return None
        return r if np.all(np.isfinite(r.fun)) else None

    def crit_of(r: Any) -> float:
        return math.inf if r is None else float(r.fun @ r.fun)

    xs = [np.clip(np.where(np.isfinite(x), x, 1.0), lo, hi)
          for x in (np.array([s0[k] for k in free], dtype=float) for s0 in starts)]
    sol = refine(xs[0], None)
    short = sorted((refine(x, _SHORT_NFEV) for x in xs[1:]), key=crit_of)[:keep if basins is None
                                                                            else max(keep, 3)]
    done = [sol]
    for j, cand in enumerate(short):
        if cand is not None:
            full = refine(cand.x, None)
            done.append(full)
            if j < keep and crit_of(full) < crit_of(sol):
                sol = full
    if basins is not None:
        for r in done:
            if r is not None and math.isfinite(crit_of(r)):
                basins.append((dict(start, **fixed, **dict(zip(free, map(float, r.x), strict=True))),
                               crit_of(r)))
    if sol is None:
        raise ValueError("the indirect fit at the lines found no finite criterion from any start")
    J = sol.jac
    d = np.sqrt(np.maximum(np.einsum("ij,ij->j", J, J), 1e-300))
    cf = np.linalg.pinv((J / d).T @ (J / d), rcond=1e-13) / np.outer(d, d)
    cov = np.zeros((len(names), len(names)))
    idx = [names.index(k) for k in free]
    cov[np.ix_(idx, idx)] = 0.5 * (cf + cf.T)
    values = dict(start, **fixed, **dict(zip(free, map(float, sol.x), strict=True)))
    if structure == "paper" and "T1" not in fixed and "T2" not in fixed and values["T1"] < values["T2"]:
        # the model is symmetric in its two lags: the other starts may end on the swapped pair;
        # the estimate is reported as the direct fit reports it (T1 the larger lag)
        values["T1"], values["T2"] = values["T2"], values["T1"]
        i, j = names.index("T1"), names.index("T2")
        perm = list(range(len(names)))
        perm[i], perm[j] = j, i
        cov = cov[np.ix_(perm, perm)]
    return {k: values[k] for k in names}, cov, float(sol.fun @ sol.fun)


def _line_problem(recs: Sequence[Recording], cols: Sequence[Sequence[str]], structure: str,
                  start: Mapping[str, float], fixed: Mapping[str, float],
                  weights_at: Mapping[str, float] | None
                  ) -> tuple[list[tuple[NDArray[np.float64], NDArray[np.complex128], NDArray[np.complex128],
                                        NDArray[np.complex128], NDArray[np.float64]]],
                             list[NDArray[np.float64]], Callable[[NDArray[np.float64]], NDArray[np.float64]]]:
    """The line criterion of :func:`indirect_line_fit`: per recording (lines, input and output DFTs
    there, the loop, the weights), the remnant's std at the lines, and the weighted residuals as a
    function of the free parameters (the structure's order, ``fixed`` left out)."""
    from ..model import get_structure

    st = get_structure(structure)
    free = [k for k in st.names if k not in fixed]
    data = []
    sig: list[NDArray[np.float64]] = []
    at = dict(weights_at or start)
    for r, c in zip(recs, cols, strict=True):
        n = r.n_samples
        bins, w, E, U, S = _line_spectra(r, c, st, at)
        Hc = _loop_at_lines(E, U, w, bins)
        ret0 = 1.0 + st.freqresp(at, w[bins]) * Hc
        data.append((w[bins], E[bins], U[bins], Hc, np.abs(ret0) / np.sqrt(0.5 * n * S)))
        sig.append(np.sqrt(0.5 * n * S))
    base = dict(start, **fixed)

    def resid(x: NDArray[np.float64]) -> NDArray[np.float64]:
        v = dict(base, **dict(zip(free, map(float, x), strict=True)))
        parts = []
        for wk, Ek, Uk, Hc, wt in data:
            H = st.freqresp(v, wk)
            rr = (Uk - H * Ek) / (1.0 + H * Hc) * wt
            parts += [rr.real, rr.imag]
        return np.concatenate(parts)

    return data, sig, resid


def line_profile(recs: Sequence[Recording], cols: Sequence[Sequence[str]], structure: str,
                 values: Mapping[str, float], cov: NDArray[np.float64], *,
                 weights_at: Mapping[str, float], fixed: Mapping[str, float] | None = None,
                 bounds: Mapping[str, tuple[float, float]] | None = None,
                 basins: Sequence[tuple[Mapping[str, float], float]] = ()
                 ) -> dict[str, tuple[float, float]]:
    """95 % profile-likelihood intervals of the indirect line fit's estimate.

    The line criterion of :func:`indirect_line_fit` (its weights at ``weights_at``, as in the fit)
    is a sum of squares with a known scale (the remnant's spectrum at the lines), so ``-2 ln`` of
    the likelihood ratio of a parameter held at ``t`` is the rise of the criterion minimized over
    the others, and the interval is where it stays below 3.84
    (:func:`~pilotmodel.identify._profile.profile_intervals`).  It follows the criterion where it
    is not quadratic in the parameters: measured on the closed-loop structures benchmark
    (BENCHMARKS.md, model structures), the coefficients' Wald intervals missed on one side.  The
    interval returned is the hull of the profile interval and the Wald interval of ``cov`` (within
    the bounds), as the open-loop fit's is: where a lag rides its bound and trades with the
    delay, the rise is not chi-square(1) and the profile alone was too short (the paper
    structure's delay), and the coefficients' profile alone covered 90.5 % (A2, A4).  The paper
    structure's gain, lags and lead keep the profile alone: their Wald intervals span the bounds
    where the lead cancels a lag, and with them the lags covered 99.0-99.5 % (one seed of the
    closed-loop benchmark), with the profile alone the gain and the lags 94.5-97.5 % (two seeds;
    BENCHMARKS.md, model structures).

    Parameters
    ----------
    recs, cols
        As for :func:`indirect_line_fit`.
    structure : str
    values : dict of str to float
        The line fit's estimate (every parameter).
    cov : ndarray
        Its covariance (the structure's order).
    weights_at : dict of str to float
        The values the fit's weights were taken at.
    fixed, bounds : optional
        As for :func:`indirect_line_fit`.
    basins : sequence of (dict, float), optional
        Other local minima of the criterion (values, criterion), as :func:`indirect_line_fit`
        collects them: those whose criterion is within the threshold of the minimum are in the
        confidence region too, and each parameter's interval is the hull of the profile
        intervals from each of them (the region can be disjoint: the delay's and the poles'
        basins).

    Returns
    -------
    dict of str to (float, float)
        Every parameter's interval (a fixed one: its value twice).

    Examples
    --------
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=11.0, zeta_nm=0.3, tau=0.2)
    >>> n, dt, lines = 4096, 0.01, np.array([3, 7, 13, 29, 61, 127])
    >>> w = 2 * np.pi * np.arange(n // 2 + 1) / (n * dt); s = 1j * w; s[0] = 1e-12j
    >>> rng = np.random.default_rng(2)
    >>> Ft = np.zeros(w.size, complex); Ft[lines] = n / 2 * np.exp(1j * rng.uniform(0, 6, lines.size))
    >>> N = 0.05 * n ** 0.5 * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size)); N[0] = 0
    >>> H, Hc = m.freqresp(w), 1 / s
    >>> E, U = (Ft - Hc * N) / (1 + H * Hc), (H * Ft + N) / (1 + H * Hc)
    >>> r = Recording(t=dt * np.arange(n), u=np.fft.irfft(E, n), y=np.fft.irfft(U, n),
    ...               channels={"ft": np.fft.irfft(Ft, n)})
    >>> st0 = dict(K=1.5, omega_nm=9.0, zeta_nm=0.4, tau=0.15)
    >>> v, C, _ = indirect_line_fit([r], [("ft",)], "gain-nm", st0)
    >>> ci = line_profile([r], [("ft",)], "gain-nm", v, C, weights_at=st0)
    >>> lo, hi = ci["K"]
    >>> bool(lo < v["K"] < hi), bool(lo < 2.0 < hi)
    (True, True)
    """
    from ..model import PARAMETERS, get_structure
    from ._general import Z_95
    from ._profile import profile_intervals

    st = get_structure(structure)
    names = st.names
    fixed = dict(fixed or {})
    free = [k for k in names if k not in fixed]
    _, _, resid = _line_problem(recs, cols, structure, values, fixed, weights_at)
    bnd = dict(bounds or {})
    lo = np.array([bnd.get(k, PARAMETERS[k].bounds)[0] for k in free], dtype=float)
    hi = np.array([bnd.get(k, PARAMETERS[k].bounds)[1] for k in free], dtype=float)
    idx = [names.index(k) for k in free]
    x = np.array([values[k] for k in free], dtype=float)
    paired = structure == "paper" and {"T1", "T2"} <= set(free)
    order = [(free.index("T1"), free.index("T2"))] if paired else []
    cf = np.asarray(cov, float)[np.ix_(idx, idx)]
    if paired:
        # the model is symmetric in its two lags: a basin found on the swapped pair is the fit's own
        # minimum, and profiled from there with the order kept it stretched T1's interval down to T2
        # and T2's up to T1 (closed-loop paper: T1 100 %, T2 99.5 % coverage; BENCHMARKS.md)
        basins = [(dict(bv, T1=max(bv["T1"], bv["T2"]), T2=min(bv["T1"], bv["T2"])), bc)
                  for bv, bc in basins]
    others = [np.array([bv[k] for k in free], dtype=float) for bv, _ in basins]
    p = profile_intervals(resid, x, lo, hi, cf, order=order, starts=others)
    lower, upper = p.lower.copy(), p.upper.copy()
    r0 = resid(x)
    c0 = float(r0 @ r0)
    seen = [x]
    for bv, bc in sorted(basins, key=lambda b: b[1]):
        xb = np.array([bv[k] for k in free], dtype=float)
        if bc - c0 > float(p.threshold.max()) or any(
                np.all(np.abs(xb - z) <= 1e-3 * np.maximum(np.abs(z), 1e-3)) for z in seen):
            continue
        seen.append(xb)
        q = profile_intervals(resid, xb, lo, hi, cf, order=order, c_min=c0, starts=[x, *others])
        lower, upper = np.minimum(lower, q.lower), np.maximum(upper, q.upper)
    # never narrower than the Wald interval of ``cov`` (within the bounds): the profile's
    # chi-square(1) calibration fails where a lag rides its bound and trades with the delay (paper
    # tau in closed loop: profile alone 87.5 %, the hull 93.3 %; BENCHMARKS.md, model structures);
    # but not on the paper's gain, lags and lead, where the hull over-covered (see the docstring)
    se = Z_95 * np.sqrt(np.maximum(np.diag(cf), 0.0))
    if structure == "paper":
        se = np.where([k == "tau" for k in free], se, 0.0)
    lower = np.maximum(np.minimum(lower, x - se), lo)
    upper = np.minimum(np.maximum(upper, x + se), hi)
    out = {k: (float(values[k]), float(values[k])) for k in names}
    for j, k in enumerate(free):
        out[k] = (float(lower[j]), float(upper[j]))
    return out


def _line_seeds(structure: str, w: NDArray[np.float64], E: NDArray[np.complex128],
                U: NDArray[np.complex128], sig: NDArray[np.float64],
                bounds: dict[str, tuple[float, float]], fixed: dict[str, float], n_seeds: int = 12,
                per_decade: int = 12, tau_step: float = 0.01) -> list[dict[str, float]]:
    """Start values for :func:`indirect_line_fit` from a grid at the lines: denominators (the
    structure's grid axes, ``paper`` its two lags) x delays, the numerator by weighted linear least
    squares of ``sum_k |U_k - H E_k|^2 / sig_k^2`` (the line criterion with its return difference
    frozen at the weights' model); the ``n_seeds`` best local minima of the lattice of
    denominators x delays (the open-loop line intervals' seeding,
    :func:`~pilotmodel.identify._profile._grid_seeds`, on the weighted lines)."""
    from ._profile import _grid_seeds

    return _grid_seeds(structure, w, E / sig, U / sig, bounds, fixed, n_seeds, per_decade, tau_step)


def _with_line_fit(res: FitResult, recs: Sequence[Recording], stage: Sequence[Recording],
                   values: dict[str, float], cov: NDArray[np.float64], crit: float,
                   ci95: Mapping[str, tuple[float, float]]) -> FitResult:
    """``res`` (the stage-2 fit) with the indirect line fit's estimate: model outputs, residuals and
    metrics of the new model on the stage-2 input (periodic, so its steady state bin by bin); its
    intervals ``ci95`` (:func:`line_profile`)."""
    from ..model import get_structure
    from ._noise import fit_ar
    from .metrics import fit_metrics
    from .result import metrics

    st = get_structure(res.structure)
    per = []
    ys, rs, innov = [], [], []
    n_ar = 0
    for r, sr, old in zip(recs, stage, res.recordings, strict=True):
        n = r.n_samples
        y = np.asarray(r.y, float)
        V = np.fft.rfft(np.asarray(sr.u, float) - float(np.mean(sr.u)))
        H = st.freqresp(values, 2.0 * np.pi * np.arange(V.size) / (n * r.dt))
        ym = np.fft.irfft(H * V, n) + float(np.mean(y))
        fp, vaf, rmse = metrics(y, ym)
        per.append(dc_replace(old, fit_percent=fp, vaf=vaf, rmse=rmse, y_model=ym, residuals=y - ym,
                              initial_output=float(ym[0]), output_offset=float(np.mean(y)), skipped=0))
        ys.append(y)
        rs.append(y - ym)
        ar = fit_ar(y - ym)
        innov.append((ar.sigma2, n))
        n_ar += ar.order
    # the line model's own parameters: the structure's free ones, one output offset per recording and
    # the residuals' AR orders; it has no initial state (periodic steady state), so nothing goes uncharged
    k_line = sum(k not in res.spec.fixed for k in res.names) + len(recs) + n_ar
    fm = fit_metrics(ys, rs, cost=float(sum(x @ x for x in rs)), n_eff=sum(y.size for y in ys),
                     n_params=k_line, innovations=innov)
    std = {k: float(math.sqrt(max(cov[i, i], 0.0))) for i, k in enumerate(res.names)}
    noise = {**res.noise, "covariance": "indirect fit at the forcing lines", "line_criterion": crit,
             "stage2_values": dict(res.values), "stage2_cost": res.cost,
             "intervals": "profile likelihood of the line criterion"}
    return dc_replace(res, params=st.model(values).to_pilot(), cov=cov, std=std, ci95=dict(ci95),
                      noise=noise, recordings=tuple(per), fit_percent=fm.fit_percent, vaf=fm.vaf,
                      rmse=fm.rmse, aic=fm.aic, bic=fm.bic, loglik=fm.loglik, n_params=k_line,
                      cost=float(sum(x @ x for x in rs)), n_samples=sum(y.size for y in ys))


def _with_covariance(res: FitResult, cov: NDArray[np.float64]) -> FitResult:
    """``res`` with the covariance ``cov`` (in ``res.names`` order), its std and intervals."""
    from ._general import wald

    std = {k: float(math.sqrt(max(cov[i, i], 0.0))) for i, k in enumerate(res.names)}
    noise = {**res.noise, "covariance": "sandwich (remnant at the forcing lines)"}
    return dc_replace(res, cov=cov, std=std, ci95=wald(res.values, std), noise=noise)


def fit_closed_loop(recordings: Recording | Sequence[Recording], spec: FitSpec | None = None, *,
                    external_col: str | Sequence[str] | None = None, method: Method = "auto",
                    structure: str | None = None, iterations: int = 4,
                    progress: Progress | None = None) -> FitResult:
    """Fit the pilot from closed-loop recordings with their external signal.

    Parameters
    ----------
    recordings : Recording or sequence of Recording
        ``u`` the pilot's input, ``y`` its output, and the external signal as channel(s).
    spec : FitSpec, optional
        Options of the stage-2 fit (structure, bounds, noise model...).
    external_col : str or sequence of str, optional
        The external signal's column(s) (comma-separated); default: ``event_ft``, else
        ``target`` and ``disturbance`` (see :data:`DEFAULT_EXTERNAL`).
    method : {"auto", "ml", "pem", "projection", "loop"}
        "ml": the closed-loop maximum likelihood with the closed-loop bootstrap's intervals
        (paper structure, events; ``spec.bootstrap`` draws, default :data:`BOOTSTRAP_DRAWS`);
        "pem": the direct prediction-error fit (``noise="ar"``), the external signal checked to
        excite the loop; "projection" and "loop": the two-stage fits of the module notes.
        "auto" (default): "ml" for the paper structure with events (no fixed parameters),
        "projection" when every external signal is a multisine on whole periods of its
        record, else "pem".
    structure : str, optional
        Overrides ``spec.structure``.
    iterations : int
        Most stage-1/stage-2 rounds of the loop method (it stops when the estimate settles).
    progress : callable, optional
        ``progress(done, total, message)`` after each round.

    Returns
    -------
    FitResult
        The stage-2 fit; ``method`` and ``warnings`` say how stage 1 was done.  Its model output
        and residuals are those of ``u_hat``.

    Raises
    ------
    DataError
        A recording without an external signal, or one stage 1 cannot use.

    Examples
    --------
    A pilot ``y = 2 e^(-0.1 s) u`` on a multisine, with loop noise that also moves its input:

    >>> t = np.arange(2000) * 0.01
    >>> f = sum(np.sin(2 * np.pi * k * t / 20.0 + k) for k in (3, 7, 13, 29, 61, 127, 251))
    >>> n = np.convolve(np.random.default_rng(0).standard_normal(2000), np.ones(25) / 25, "same")
    >>> u = f - 0.5 * n                                   # the noise fed back into the input
    >>> from pilotmodel.simulation import simulate
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=30.0, zeta_nm=0.7, tau=0.1)
    >>> y = simulate(m, t, u).y + n
    >>> res = fit_closed_loop(Recording(t=t, u=u, y=y, channels={"ft": f}), structure="gain-nm",
    ...                       method="projection")
    >>> round(res.values["K"], 1), round(res.values["tau"], 2)
    (2.0, 0.1)
    """
    spec = spec or FitSpec()
    if structure is not None:
        spec = spec.replace(structure=str(structure))
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    if not recs:
        raise ParameterError("fit_closed_loop needs at least one recording, got none")
    if method not in ("auto", "ml", "pem", "projection", "loop"):
        raise ParameterError(f"method must be 'auto', 'ml', 'pem', 'projection' or 'loop', got {method!r}")
    cols = []
    for r in recs:
        c = external_columns(r, external_col)
        if not c:
            raise DataError(f"{r.provenance.file or 'recording'}: no external-signal column (looked for "
                            f"{', '.join('+'.join(g) for g in DEFAULT_EXTERNAL)}); name one with "
                            "external_col")
        cols.append(c)
    for r, c in zip(recs, cols, strict=True):
        if all(np.ptp(np.asarray(r.channels[x], dtype=float)) == 0.0 for x in c):
            raise DataError(f"{r.provenance.file or 'recording'}: the external signal ({', '.join(c)}) never "
                            "changes: nothing from outside excites the loop, closed-loop data are not "
                            "informative about the pilot")
    fallback = ""
    if method == "auto":
        events = all(len(c) == 1 and _line_bins(np.asarray(r.channels[c[0]], dtype=float)) is None
                     for r, c in zip(recs, cols, strict=True))
        # the closed-loop ML flies the loop from rest: not for a window of a running experiment
        if spec.structure == "paper" and events and not spec.fixed and spec.initial != "window":
            try:
                return _fit_ml(recs, spec, [c[0] for c in cols], draws=spec.bootstrap or BOOTSTRAP_DRAWS,
                               seed=spec.seed, progress=progress)
            except (DataError, ConvergenceError) as exc:
                fallback = f"; the closed-loop maximum likelihood was not possible ({exc})"
        multisine = all(all(_line_bins(np.asarray(r.channels[x], dtype=float)) is not None for x in c)
                        for r, c in zip(recs, cols, strict=True))
        method = "projection" if multisine else "pem"
    if method == "ml":
        if spec.initial == "window":
            raise ParameterError("method 'ml' flies the loop from rest at the record's start: initial "
                                 "'window' (a window of a running experiment) is not available with it; use "
                                 "method 'pem' or 'projection'")
        return _fit_ml(recs, spec, [c[0] for c in cols], draws=spec.bootstrap or BOOTSTRAP_DRAWS,
                       seed=spec.seed, progress=progress)
    if method == "pem":
        res = fit(recs, spec.replace(noise="ar"))
        note = (f"closed loop: direct prediction-error fit (AR model of the remnant) on the loop excited by "
                f"the external signal {', '.join(cols[0])}{fallback}")
        return dc_replace(res, method=f"closed-loop PEM; {res.method}", warnings=(*res.warnings, note))
    kinds = []
    for r, c in zip(recs, cols, strict=True):
        kind = method
        if kind == "loop" and len(c) != 1:
            raise DataError(f"{r.provenance.file or 'recording'}: the loop method takes one external "
                            f"column (events), got {', '.join(c)}")
        kinds.append(kind)
    if all(k == "projection" for k in kinds):
        # the line fit below gives the intervals: the stage-2 fit skips its own profile
        line_fit = spec.noise == "sandwich" and not spec.bootstrap
        stage = [_with_input(r, projected_input(r, c), NO_PROFILE_NOTE if line_fit else "")
                 for r, c in zip(recs, cols, strict=True)]
        res = fit(stage, spec)
        note = (f"closed loop, two stages: input projected on the forcing bins of {', '.join(cols[0])} "
                "(stage 1), then the pilot fitted from it")
        if line_fit:   # the default output-error stage 2
            try:
                b = {k: v for k, v in res.spec.for_structure(res.structure).bounds.items()}
                basins: list[tuple[dict[str, float], float]] = []
                vals, cov, crit = indirect_line_fit(recs, cols, res.structure, dict(res.values),
                                                    fixed=dict(res.spec.fixed), bounds=b, basins=basins)
                ci = line_profile(recs, cols, res.structure, vals, cov, weights_at=dict(res.values),
                                  fixed=dict(res.spec.fixed), bounds=b, basins=basins)
                res = _with_line_fit(res, recs, stage, vals, cov, crit, ci)
                note += "; then the indirect fit at the forcing lines (the loop read off the other bins)"
            except (DataError, ValueError, np.linalg.LinAlgError) as exc:
                res = _with_covariance(res, projection_covariance(recs, cols, res))
                note += f"; the indirect fit at the lines was not possible ({exc})"
        return dc_replace(res, method=f"two-stage (projection); {res.method}", warnings=(*res.warnings, note))
    loops = {i: loop_model(r, c[0]) for i, (r, c, k) in enumerate(zip(recs, cols, kinds, strict=True))
             if k == "loop"}
    fixed_u = {i: projected_input(r, c) for i, (r, c, k) in enumerate(zip(recs, cols, kinds, strict=True))
               if k == "projection"}
    res = fit(recs, spec)
    done = 0
    for it in range(max(1, int(iterations))):
        stage = []
        for i, r in enumerate(recs):
            u_hat = fixed_u[i] if i in fixed_u else loop_input(r, cols[i][0], loops[i], res.params)
            stage.append(_with_input(r, u_hat))
        new = fit(stage, spec)
        change = max(abs(new.values[k] - res.values[k]) / max(abs(res.values[k]), 1e-3) for k in new.names)
        res = new
        done = it + 1
        if progress is not None:
            progress(done, iterations, "closed-loop rounds")
        if change < 1e-3:
            break
    worst = max(lm.rel_error for lm in loops.values())
    note = (f"closed loop, two stages: noise-free input from the external signal {cols[0][0]!r} through a "
            f"model of the loop (order {max(lm.order for lm in loops.values())}, simulation error "
            f"{100 * worst:.2g} %), {done} round(s); then the pilot fitted from it")
    return dc_replace(res, method=f"two-stage (loop model); {res.method}", warnings=(*res.warnings, note))


def _fit_ml(recs: list[Recording], spec: FitSpec, columns: list[str], *, draws: int,
            seed: int, progress: Progress | None = None) -> FitResult:
    """Method "ml": the closed-loop maximum likelihood with the closed-loop bootstrap's intervals."""
    from ..model import PilotParams
    from .closed_loop_ml import NAMES, bootstrap_intervals, fit_paper_ml
    from .metrics import fit_metrics
    from .result import RecordingFit, metrics

    if spec.structure != "paper":
        raise ParameterError(f"method 'ml' fits the 'paper' structure only, got {spec.structure!r}")
    dt = recs[0].dt
    for r in recs[1:]:
        if abs(r.dt - dt) > 1e-9 * dt:
            raise DataError(f"{r.provenance.file or 'recording'}: method 'ml' needs one sampling step for "
                            f"every recording ({r.dt:g} s against {dt:g} s)")
    est = fit_paper_ml([(np.asarray(r.u, float), np.asarray(r.y, float)) for r in recs], dt)
    loops = [loop_model(r, c) for r, c in zip(recs, columns, strict=True)]
    ci, D, fails = bootstrap_intervals(est, [(np.asarray(r.channels[c], float), r.n_samples)
                                            for r, c in zip(recs, columns, strict=True)],
                                       loops, dt, draws=draws, seed=seed, progress=progress)
    v = est.values
    params = PilotParams(K=v["K"], T1=v["T1"], T2=v["T2"], T3=v["T3"], tau=v["tau"])
    per = []
    for r, res_r in zip(recs, est.residuals, strict=True):
        y = np.asarray(r.y, dtype=np.float64)
        ym = y - res_r
        fp, vaf_r, rmse_r = metrics(y, ym)
        per.append(RecordingFit(file=r.provenance.file or "", n_samples=r.n_samples, output_offset=0.0,
                                input_offset=0.0, initial_output=0.0, initial_slope=0.0, fit_percent=fp,
                                vaf=vaf_r, rmse=rmse_r, y_model=ym, residuals=res_r))
    n_ar = est.ar.size - 1
    k_all = 5 + n_ar
    fm = fit_metrics([np.asarray(r.y, np.float64) for r in recs], est.residuals,
                     cost=float(sum(x @ x for x in est.residuals)), n_eff=est.n_samples, n_params=k_all,
                     innovations=[(est.sigma2, est.n_samples)])
    cov = np.cov(D.T)
    std = {k: float(np.sqrt(cov[i, i])) for i, k in enumerate(NAMES)}
    ci95 = {k: (min(lo, v[k]), max(hi, v[k])) for k, (lo, hi) in ci.items()}
    note = (f"closed loop: maximum likelihood (AR({n_ar}) remnant) with intervals from {D.shape[0]} re-flown "
            f"loops (the aircraft identified from the output to the input, order "
            f"{max(lm.order for lm in loops)}, simulation error "
            f"{100 * max(lm.rel_error for lm in loops):.2g} %; "
            f"the external signal {', '.join(dict.fromkeys(columns))})")
    warns = [note]
    if abs(v["T1"] - v["T2"]) < 1e-3 * max(v["T1"], 1e-9):
        warns.insert(0, f"T1 ~ T2 ({v['T1']:.4g} s): the two lags are not told apart (their sum is)")
    boot = {"kind": "closed-loop parametric", "draws": int(D.shape[0]), "failures": int(fails),
            "seed": int(seed), "interval": "percentile (Weibull plotting positions)"}
    return FitResult(params=params, std=std, ci95=ci95, fit_percent=fm.fit_percent, vaf=fm.vaf, rmse=fm.rmse,
                     aic=fm.aic, bic=fm.bic, n_samples=int(sum(r.n_samples for r in recs)),
                     warnings=tuple(warns), recordings=tuple(per), cov=cov, spec=spec.replace(noise="ar"),
                     cost=est.cost, n_params=k_all,
                     noise={"model": "AR", "ar_order": [n_ar] * len(recs),
                            "ar_coefficients": [est.ar[1:].tolist()] * len(recs),
                            "innovation_variance": [est.sigma2] * len(recs), "covariance": "bootstrap"},
                     method="closed-loop ML with a closed-loop bootstrap", bootstrap=boot, structure="paper",
                     loglik=fm.loglik)


def fit_recordings(recordings: Recording | Sequence[Recording], spec: FitSpec | None = None, *,
                   external_col: str | Sequence[str] | None = None, closed_loop: bool | None = None,
                   progress: Progress | None = None) -> FitResult:
    """The fit ``pilotmodel fit`` runs: closed loop when the recordings carry an external signal.

    ``closed_loop=None`` (default): :func:`fit_closed_loop` when every recording has the named
    external column(s) (or one of :data:`DEFAULT_EXTERNAL`), else the direct
    :func:`~pilotmodel.identify.fit`; True requires the external signal, False always fits directly.
    A named ``external_col`` that a recording lacks is refused (DataError).
    """
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    if fits_directly(recs, external_col=external_col, closed_loop=closed_loop):
        return fit(recs, spec, progress=progress)
    return fit_closed_loop(recs, spec, external_col=external_col, progress=progress)


def fits_directly(recordings: Sequence[Recording], *, external_col: str | Sequence[str] | None = None,
                  closed_loop: bool | None = None) -> bool:
    """Whether :func:`fit_recordings` fits these recordings directly (:func:`~pilotmodel.identify.fit`,
    the output-error fit that ``compare`` also makes) rather than in closed loop.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 10.0, 0.1)
    >>> r = Recording(t=t, u=np.sin(t), y=np.cos(t))
    >>> fits_directly([r]), fits_directly([Recording(t=t, u=r.u, y=r.y, channels={'event_ft': 0 * t})])
    (True, False)
    """
    have = bool(recordings) and all(external_columns(r, external_col) for r in recordings)
    return closed_loop is False or (closed_loop is None and not have and external_col is None)
