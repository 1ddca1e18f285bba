"""The measured frequency response at the forcing frequencies, and structures fitted to it.

For multisine tracking data (every sine on an integer number of periods of the record, so each
falls on one DFT bin), the pilot's frequency response at a forcing bin k is
``H(j w_k) = U(k) / E(k)`` (U: the pilot's output, E: its input, the tracking error).  In closed
loop this is consistent: ``U - H E = N`` (the remnant) exactly, so ``H_hat(k) - H(j w_k) =
N(k)/E(k)``, small and zero-mean at bins where the forcing dominates E.  Only forcing bins may
be used: elsewhere the ratio returns the inverse of the controlled element.

Several runs are averaged through their cross-spectra with the forcing signal (or with E when no
forcing signal is given): ``H = sum_r U_r F_r* / sum_r E_r F_r*``.  The variance of each point
comes from the remnant at the neighbouring, non-excited bins, ``N(j) = U(j) - H(w_j) E(j)``
with H interpolated between forcing bins: ``var H(k) = S_NN(k) sum_r |F_r(k)|^2 /
|sum_r E_r(k) F_r(k)*|^2``.  Two corrections make it honest (see :func:`measure_frf`): the
interpolated H carries the line's own error, which in closed loop shrinks the neighbours'
residual exactly when the line's error is large (a factor ``1 + 2 c^2 + 6 c^4``), and the level
is an average of ``nu`` real squares (``nu = 2 x neighbours x runs``), so it is scaled by
``nu/(nu - 2)``: ``E[1/var] = 1/E|H_hat - H|^2``, the right inverse-variance weight.  The
points' ``|H_hat - H|^2 / var`` then follow ``(nu - 2)/nu F(2, nu)`` (mean 1), which gives the
95 % circle (:attr:`FRF.circle95`).

:func:`fit_frf` fits model structures to the measured points: weighted complex least squares
(weights 1/var), the numerator eliminated linearly on a grid of the denominator and the delay
(no start values), then a bounded refinement; covariance from the weighted Jacobian.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .._display import interval_text
from ..errors import DataError, ParameterError
from ..model import PARAMETERS, STRUCTURE_NAMES, as_structure_model, get_structure
from ..signals import Recording
from ._general import _axes, _den, _n_num, _values, wald
from .spec import FitSpec

__all__ = ["FRF", "FrequencyFit", "fit_frf", "measure_frf", "median_error_db"]

_DB = 20.0 / math.log(10.0)


@dataclass(frozen=True, kw_only=True, slots=True)
class FRF:
    """A measured frequency response at the forcing frequencies.

    Attributes
    ----------
    omega : ndarray
        Forcing frequencies, rad/s (ascending).
    H : ndarray of complex
        The estimate ``U/E`` at each frequency (averaged over runs).
    var : ndarray
        Its variance ``E|H_hat - H|^2`` (complex), from the remnant at neighbouring bins
        (scaled so that ``1/var`` is an unbiased weight; see :func:`measure_frf`).
    n_runs : int
        Runs (recordings) averaged.
    bins : ndarray of int
        The DFT bins used.
    source : str
        Where the frequencies came from (a forcing column or the input's line spectrum).
    input_name, output_name : str
        The signals' names (input: the pilot's input, e.g. the tracking error).
    dof : int
        Real degrees of freedom ``nu`` of each variance estimate (0: the variance is known).

    Examples
    --------
    >>> import numpy as np
    >>> f = FRF(omega=np.array([1.0]), H=np.array([2.0 + 0j]), var=np.array([0.04]), n_runs=1,
    ...         bins=np.array([13]))
    >>> round(float(f.mag_db[0]), 3), round(float(f.mag_db_std[0]), 3)
    (6.021, 0.614)
    >>> from dataclasses import replace
    >>> round(float(f.circle95[0]), 4), round(float(replace(f, dof=16).circle95[0]), 4)
    (0.3462, 0.3566)
    """

    omega: NDArray[np.float64]
    H: NDArray[np.complex128]
    var: NDArray[np.float64]
    n_runs: int
    bins: NDArray[np.int64]
    source: str = ""
    input_name: str = "input"
    output_name: str = "output"
    dof: int = 0

    @property
    def circle95(self) -> NDArray[np.float64]:
        """Radius of the 95 % circle around each point, ``sqrt(q var)``.

        With a known variance ``|H_hat - H|^2 / var`` is ``chi2_2 / 2``, ``q = -ln 0.05``; with one
        estimated from ``nu`` real squares and scaled by ``nu/(nu - 2)`` it is
        ``(nu - 2)/nu F(2, nu)``, whose 95 % point is ``q = (nu - 2)/2 (0.05^(-2/nu) - 1)``.
        """
        nu = self.dof
        q = -math.log(0.05) if nu <= 2 else (nu - 2) / 2.0 * (0.05 ** (-2.0 / nu) - 1.0)
        return np.asarray(np.sqrt(q * self.var))

    @property
    def mag_db(self) -> NDArray[np.float64]:
        """|H| in dB."""
        return np.asarray(_DB * np.log(np.abs(self.H)))

    @property
    def phase_deg(self) -> NDArray[np.float64]:
        """Phase of H, degrees, unwrapped along frequency."""
        return np.asarray(np.degrees(np.unwrap(np.angle(self.H))))

    @property
    def mag_db_std(self) -> NDArray[np.float64]:
        """Standard deviation of the magnitude, dB (first order: sigma/(sqrt 2 |H|))."""
        return np.asarray(_DB * np.sqrt(self.var / 2.0) / np.abs(self.H))

    @property
    def phase_deg_std(self) -> NDArray[np.float64]:
        """Standard deviation of the phase, degrees (first order)."""
        return np.asarray(np.degrees(np.sqrt(self.var / 2.0) / np.abs(self.H)))

    def to_dict(self) -> dict[str, Any]:
        """JSON keys: omega, mag_db, phase_deg, re, im, mag_db_std, phase_deg_std, n_runs (and more)."""
        return {"omega": self.omega.tolist(), "mag_db": self.mag_db.tolist(),
                "phase_deg": self.phase_deg.tolist(), "re": self.H.real.tolist(), "im": self.H.imag.tolist(),
                "mag_db_std": self.mag_db_std.tolist(), "phase_deg_std": self.phase_deg_std.tolist(),
                "var": self.var.tolist(), "circle95": self.circle95.tolist(), "dof": self.dof,
                "n_runs": self.n_runs, "bins": self.bins.tolist(),
                "source": self.source, "input": self.input_name, "output": self.output_name}

    def summary(self) -> str:
        """A text table of the points."""
        lines = [f"Measured frequency response {self.output_name}/{self.input_name} "
                 f"({self.n_runs} run(s), {self.omega.size} frequencies; {self.source})",
                 f"  {'omega rad/s':>11s} {'|H| dB':>9s} {'± dB':>7s} {'phase deg':>10s} {'± deg':>7s}"]
        for w, m, sm, ph, sp in zip(self.omega, self.mag_db, self.mag_db_std, self.phase_deg,
                                    self.phase_deg_std, strict=True):
            lines.append(f"  {w:11.4g} {m:9.3f} {sm:7.3f} {ph:10.2f} {sp:7.2f}")
        return "\n".join(lines)


def _forcing_bins(X: NDArray[np.complex128], *, line: bool) -> NDArray[np.int64]:
    """Bins carrying a forcing line: far above the median level (a forcing signal) or far above
    their neighbours (the input's own line spectrum)."""
    P = np.abs(X) ** 2
    P[0] = 0.0
    top = float(P.max())
    if top <= 0:
        return np.zeros(0, dtype=np.int64)
    if not line:
        med = float(np.median(P[1:]))
        keep = (P > 1e-8 * top) & (P > 1e4 * max(med, 1e-300 * top))
        return np.flatnonzero(keep).astype(np.int64)
    n = P.size
    out = []
    for k in range(1, n):
        lo, hi = max(1, k - 10), min(n, k + 11)
        nb = np.concatenate([P[lo:k], P[k + 1:hi]])
        if nb.size and P[k] > 20.0 * np.median(nb) and P[k] > 1e-6 * top:
            out.append(k)
    return np.asarray(out, dtype=np.int64)


def measure_frf(recordings: Recording | Sequence[Recording], *, forcing: str | None = None,
                neighbours: int = 4, input_name: str = "", output_name: str = "") -> FRF:
    """The pilot's frequency response at the forcing frequencies (see the module docstring).

    Parameters
    ----------
    recordings : Recording or sequence of Recording
        Runs of one pilot with the same forcing frequencies: same sample step and length (the
        window must hold whole periods of every sine).  ``u`` is the pilot's input (the
        tracking error), ``y`` its output (the control).
    forcing : str, optional
        A channel of the recordings holding a forcing signal (target or disturbance) whose
        lines give the frequencies; default: the lines of the input's own spectrum.
    neighbours : int
        Non-excited bins on each side used for the remnant level at a forcing bin.

    Notes
    -----
    The remnant level at forcing bin k is ``S = mean_j |U(j) - H_i(j) E(j)|^2`` over its 2
    x ``neighbours`` non-excited neighbours j (all runs).  ``H_i(j)`` interpolates the estimates,
    with weight ``w_j`` on line k's own ``H_hat(k) = H + eps``.  In closed loop E(j) is the
    remnant fed back, so the residual is ``N(j) (1 - w_j eps E(j)/N(j))``: it is correlated with
    the line's error, and ``|H_hat - H|^2 / var`` is inflated by ``E[|n|^2/|1 - c n|^2] = 1 + 2 c^2
    + 6 c^4 + ...`` (n standard complex normal) with ``c^2 = mean_j w_j^2 mean_r |E_r(j)|^2 x
    sum_r |F_r(k)|^2 / |sum_r E_r(k) F_r(k)*|^2``, the neighbours' input power against the
    line's; the variance carries the first two terms.  The level is an average of
    ``nu = 2 x (neighbours used) x runs`` real squares: ``var`` is scaled by ``nu/(nu - 2)``
    (``E[1/chi2_nu] = 1/(nu - 2)``), so that ``1/var`` is an unbiased weight and
    ``|H_hat - H|^2/var`` has mean 1 (distribution ``(nu - 2)/nu F(2, nu)``; ``nu`` is stored
    as ``dof``).  In open loop E(j) is zero, ``c = 0``.
    input_name, output_name : str
        The signals' names for tables and plots (e.g. the recording's column names; default
        "input", "output").

    Raises
    ------
    DataError
        Runs of different length or step, no forcing line found, a missing forcing channel.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.signals import Recording
    >>> t = np.arange(4096) * 0.01
    >>> w = 2 * np.pi * np.array([3, 7, 17]) / 40.96
    >>> e = np.sin(np.outer(t, w)).sum(axis=1)
    >>> u = 2.0 * e                                             # a pure gain of 2
    >>> f = measure_frf(Recording(t=t, u=e, y=u))
    >>> [round(float(x), 6) for x in f.mag_db]
    [6.0206, 6.0206, 6.0206]
    """
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    if not recs:
        raise ParameterError("measure_frf needs at least one recording")
    n, dt = recs[0].n_samples, recs[0].dt
    for r in recs[1:]:
        if r.n_samples != n or abs(r.dt - dt) > 1e-9 * dt:
            raise DataError(f"{r.provenance.file or 'recording'}: {r.n_samples} samples at {r.dt:.6g} s; the "
                            f"runs must share the first's length and step ({n} at {dt:.6g} s) so their "
                            "forcing lines fall on the same frequency bins")
    Fs = []
    for r in recs:
        if forcing is not None:
            if forcing not in r.channels:
                raise DataError(f"{r.provenance.file or 'recording'}: no forcing channel {forcing!r} "
                                f"(channels: {', '.join(sorted(r.channels)) or 'none'})")
            Fs.append(np.fft.rfft(np.asarray(r.channels[forcing]) - np.mean(r.channels[forcing])))
    Es: list[NDArray[np.complex128]] = [np.fft.rfft(r.u - r.u.mean()) for r in recs]
    Us: list[NDArray[np.complex128]] = [np.fft.rfft(r.y - r.y.mean()) for r in recs]
    if forcing is not None:
        bins = _forcing_bins(np.sum([np.abs(F) for F in Fs], axis=0).astype(complex), line=False)
        src = f"forcing column {forcing!r}"
    else:
        bins = _forcing_bins(np.sqrt(np.sum([np.abs(E) ** 2 for E in Es], axis=0)).astype(complex), line=True)
        src = "lines of the input's spectrum"
        Fs = Es
    if bins.size == 0:
        raise DataError(f"{recs[0].provenance.file or 'recording'}: no forcing line found ({src}); the "
                        "frequency response needs multisine forcing on whole periods of the record")
    Suf = np.sum([U * np.conj(F) for U, F in zip(Us, Fs, strict=True)], axis=0)
    Sef = np.sum([E * np.conj(F) for E, F in zip(Es, Fs, strict=True)], axis=0)
    Sff = np.sum([np.abs(F) ** 2 for F in Fs], axis=0)
    H = Suf[bins] / Sef[bins]
    # remnant at the non-excited neighbours: N = U - H E, H interpolated (log-frequency, per part)
    kall = np.arange(Es[0].size)
    logk = np.log(np.maximum(kall, 0.5))
    Hi = (np.interp(logk, np.log(bins), H.real) + 1j * np.interp(logk, np.log(bins), H.imag))
    excited = np.zeros(kall.size, dtype=bool)
    excited[bins] = True
    excited[0] = True
    SNN = np.zeros(kall.size)
    for U, E in zip(Us, Es, strict=True):
        SNN += np.abs(U - Hi * E) ** 2
    SNN /= len(recs)
    EE = np.sum([np.abs(E) ** 2 for E in Es], axis=0) / len(recs)
    lb = np.log(bins)
    unit = np.eye(bins.size)
    var = np.empty(bins.size)
    nus = np.empty(bins.size, dtype=np.int64)
    for i, k in enumerate(bins):
        nb: list[int] = []
        step = 1
        while len(nb) < 2 * neighbours and step < kall.size:
            for j in (k - step, k + step):
                if 0 < j < kall.size and not excited[j]:
                    nb.append(j)
            step += 1
        level = float(np.mean(SNN[nb])) if nb else float("nan")
        # H_hat - H = sum_r N_r F_r* / sum_r E_r F_r*: variance S_NN sum_r |F_r|^2 / |sum_r E_r F_r*|^2
        # (with F = E when no forcing column is given: S_NN / sum_r |E_r|^2)
        g = float(Sff[k]) / float(np.abs(Sef[k]) ** 2)
        c2 = float(np.mean(np.interp(logk[nb], lb, unit[i]) ** 2 * EE[nb]) * g) if nb else 0.0
        nu = 2 * len(nb) * len(recs)
        nus[i] = nu
        var[i] = level * (1.0 + 2.0 * c2 + 6.0 * c2 * c2) * g * (nu / (nu - 2.0) if nu > 2 else 1.0)
    omega = np.asarray(2.0 * np.pi * bins / (n * dt), dtype=np.float64)
    return FRF(omega=omega, H=np.asarray(H, dtype=np.complex128), var=np.asarray(var), n_runs=len(recs),
               bins=bins, source=src, input_name=input_name or "input", output_name=output_name or "output",
               dof=int(nus.min()))


def median_error_db(frf: FRF, model: Any) -> float:
    """The median miss of ``model`` against the measured points, dB.

    At each forcing frequency the complex relative error ``|H_meas - H_model| / |H_model|`` is
    expressed as ``20 log10(1 + |dH|/|H_model|)`` (magnitude and phase errors both count: a
    10 % magnitude error alone gives 0.83 dB, a 6 degree phase error alone 0.83 dB too); the
    median over the frequencies is returned.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=1.0, omega_nm=10.0, zeta_nm=0.5, tau=0.1)
    >>> w = np.array([1.0, 2.0, 4.0])
    >>> f = FRF(omega=w, H=1.1 * m.freqresp(w), var=np.ones(3), n_runs=1, bins=np.arange(3))
    >>> round(median_error_db(f, m), 3)
    0.828
    """
    h = np.asarray(as_structure_model(model).freqresp(frf.omega))
    return float(np.median(_DB * np.log1p(np.abs(frf.H - h) / np.abs(h))))


# -- fitting structures to the measured response ---------------------------------------------

@dataclass(frozen=True, kw_only=True, slots=True)
class FrequencyFit:
    """A structure fitted to a measured frequency response.

    Attributes
    ----------
    structure : str
    params : PilotParams or StructureModel
    std, ci95 : dict
        Standard errors and 95 % intervals (Wald, from the weighted Jacobian; inflated by the
        reduced chi-square when the model does not fit within the points' noise).
    chi2 : float
        Weighted cost ``sum |H_hat - H|^2 / var``.
    loglik, aic, bic : float
        Complex-Gaussian log-likelihood of the points and its criteria (k = free parameters,
        N = 2 x points).
    median_db : float
        Median of ``|20 log10 |1 + dH/H_model||`` over the points (dB): the typical miss.
    comparison : tuple of dict
        With ``structure="auto"``: one row per structure.
    """

    structure: str
    params: Any
    std: Mapping[str, float]
    ci95: Mapping[str, tuple[float, float]]
    chi2: float
    loglik: float
    aic: float
    bic: float
    median_db: float
    n_points: int
    warnings: tuple[str, ...] = ()
    comparison: tuple[Mapping[str, Any], ...] = ()
    frf: FRF | None = field(default=None, repr=False)

    @property
    def values(self) -> dict[str, float]:
        return dict(as_structure_model(self.params).values)

    def to_dict(self) -> dict[str, Any]:
        sm = as_structure_model(self.params)
        out: dict[str, Any] = dict(self.values)
        out.update(structure=self.structure, params=dict(self.values), num=sm.num.tolist(),
                   den=sm.den.tolist(),
                   tau=sm.tau, std=dict(self.std), ci95={k: list(v) for k, v in self.ci95.items()},
                   chi2=self.chi2, loglik=self.loglik, aic=self.aic, bic=self.bic, median_db=self.median_db,
                   n_points=self.n_points, warnings=list(self.warnings), domain="frequency")
        if self.comparison:
            out["comparison"] = [dict(r) for r in self.comparison]
        if self.frf is not None:
            out["frf"] = self.frf.to_dict()
        return out

    def summary(self) -> str:
        st = get_structure(self.structure)
        lines = [f"Frequency-domain fit ({self.structure})  F(s) = {st.formula}",
                 f"  points: {self.n_points}   chi2 {self.chi2:.4g}   median miss {self.median_db:.3f} dB   "
                 f"AIC {self.aic:.2f}   BIC {self.bic:.2f}",
                 f"  {'param':8s} {'estimate':>11s} {'std':>10s}   95% interval         unit"]
        vals = self.values
        for k in st.names:
            lo, hi = self.ci95[k]
            lines.append(f"  {k:8s} {vals[k]:11.5g} {self.std[k]:10.3g}   {interval_text(lo, hi, 5)}   "
                         f"{PARAMETERS[k].unit}")
        for r in self.comparison:
            mark = "*" if r.get("chosen") else " "
            lines.append(f"   {mark} {r['structure']:10s} BIC {r['bic']:10.2f}  "
                         f"median miss {r['median_db']:.3f} dB")
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _fit_one(frf: FRF, name: str, spec: FitSpec) -> FrequencyFit:
    st = get_structure(name)
    sp = spec.for_structure(name) if spec.structure != name else spec
    bounds = dict(sp.bounds)
    fixed = dict(sp.fixed)
    w = frf.omega
    s = 1j * w
    sig = np.sqrt(np.maximum(frf.var, 1e-300 * np.max(np.abs(frf.H)) ** 2))
    if not np.all(np.isfinite(sig)):
        raise DataError("the frequency response has points without a variance estimate")
    H = frf.H
    m = _n_num(name) if name != "paper" else 2
    # grid: denominators x delays, numerator by weighted linear least squares
    if name == "paper":
        T = np.geomspace(bounds["T1"][0], bounds["T1"][1], 25)
        dens = [(np.polymul([a, 1.0], [b, 1.0]), {"T1": a, "T2": b}) for i, a in enumerate(T) for b in T[:i]]
    else:
        axes = _axes(name, bounds, fixed, 12, fine=2.0 if name == "precision" else 3.0)  # cheap here
        mesh = np.meshgrid(*[a for _, a in axes], indexing="ij")
        pts = np.stack([x.ravel() for x in mesh], axis=-1)
        dens = []
        for row in pts:
            gv = dict(zip([k for k, _ in axes], map(float, row), strict=True))
            dens.append((_den(name, gv), gv))
    tlo, thi = bounds["tau"]
    taus = np.array([fixed["tau"]]) if "tau" in fixed else np.arange(tlo, min(thi, 1.5) + 1e-9, 0.005)
    E = np.exp(-np.outer(taus, s))                                     # (T, K)
    best: tuple[float, Any, Any, float] = (math.inf, None, None, 0.0)
    b = np.concatenate([H.real / sig, H.imag / sig])
    for den, gv in dens:
        D = np.polyval(den, s)
        basis = np.stack([s ** i / D for i in range(m)], axis=-1)          # (K, m)
        A = basis[None, :, :] * E[:, :, None] / sig[None, :, None]          # (T, K, m)
        Ar = np.concatenate([A.real, A.imag], axis=1)                       # (T, 2K, m)
        G = np.einsum("tki,tkj->tij", Ar, Ar)
        rhs = np.einsum("tki,k->ti", Ar, b)
        dg = np.sqrt(np.maximum(np.einsum("tii->ti", G), 1e-300))
        Gn = G / dg[:, :, None] / dg[:, None, :] + 1e-12 * np.eye(m)[None]
        c = np.linalg.solve(Gn, (rhs / dg)[..., None])[..., 0] / dg
        cost = float(b @ b) - np.einsum("ti,ti->t", rhs, c)
        ti = int(np.argmin(cost))
        if cost[ti] < best[0]:
            best = (float(cost[ti]), gv, c[ti], float(taus[ti]))
    _, gv, c, tau0 = best
    if name == "paper":
        a, b2 = gv["T1"], gv["T2"]
        # num = c0 + c1 s over (T1 s + 1)(T2 s + 1): K = c0, T3 = c1/c0
        vals0 = {"K": float(c[0]), "T1": a, "T2": b2, "T3": float(c[1] / c[0]) if c[0] else 1.0}
    else:
        vals0 = _values(name, gv, np.asarray(c))
    vals0["tau"] = tau0
    vals0.update(fixed)
    free = tuple(k for k in st.names if k not in fixed)
    lo = np.array([bounds[k][0] for k in free])
    hi = np.array([bounds[k][1] for k in free])
    hi = np.where(np.array([k == "tau" for k in free]), np.minimum(hi, 5.0), hi)
    x0 = np.array([vals0[k] for k in free], dtype=float)
    span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(x0) + 1.0)
    x0 = np.clip(np.where(np.isfinite(x0), x0, 1.0), lo + 1e-9 * span, hi - 1e-9 * span)

    def resid(x: NDArray[np.float64]) -> NDArray[np.float64]:
        v = dict(fixed)
        v.update(zip(free, map(float, x), strict=True))
        try:
            h = st.freqresp(v, w)
        except (ValueError, ZeroDivisionError, FloatingPointError):
            return np.full(2 * w.size, 1e10)
        r = (h - H) / sig
        return np.concatenate([r.real, r.imag])

    sol = least_squares(resid, x0, bounds=(lo, hi), x_scale="jac", method="trf", max_nfev=400)
    r = sol.fun
    chi2 = float(r @ r)
    K = w.size
    dof = max(2 * K - len(free), 1)
    J = sol.jac
    try:
        cov = np.linalg.pinv(J.T @ J, rcond=1e-12) * max(1.0, chi2 / dof)
    except np.linalg.LinAlgError:
        cov = np.full((len(free), len(free)), np.nan)
    vals = dict(fixed)
    vals.update(zip(free, map(float, sol.x), strict=True))
    vals = {k: vals[k] for k in st.names}
    std = {k: 0.0 for k in st.names}
    for i, k in enumerate(free):
        std[k] = float(math.sqrt(max(cov[i, i], 0.0)))
    ci = wald(vals, std)
    model = st.model(vals).to_pilot()
    ll = -float(chi2) - float(np.sum(np.log(math.pi * sig ** 2)))
    warnings: list[str] = []
    for i, k in enumerate(free):
        span_k = (hi[i] - lo[i]) if math.isfinite(hi[i] - lo[i]) else abs(sol.x[i]) + 1.0
        for side, bnd in (("lower", lo[i]), ("upper", hi[i])):
            if math.isfinite(bnd) and abs(sol.x[i] - bnd) <= 1e-4 * span_k:
                warnings.append(f"{k} = {sol.x[i]:.4g} is on its {side} bound ({bnd:.4g})")
    if chi2 / dof > 4.0:
        warnings.append(f"the model misses the measured points by more than their noise (reduced chi2 "
                        f"{chi2 / dof:.2f}); intervals inflated by it")
    return FrequencyFit(structure=name, params=model, std=std, ci95=ci, chi2=chi2, loglik=ll,
                        aic=-2 * ll + 2 * len(free), bic=-2 * ll + len(free) * math.log(2 * K),
                        median_db=median_error_db(frf, model), n_points=K, warnings=tuple(warnings), frf=frf)


@dataclass(frozen=True, slots=True)
class _Ranked:
    fit: FrequencyFit

    @property
    def bic(self) -> float:
        return self.fit.bic

    @property
    def structure(self) -> str:
        return self.fit.structure

    @property
    def n_params(self) -> int:
        return sum(1 for v in self.fit.std.values() if v > 0) or len(self.fit.std)


def fit_frf(frf: FRF, spec: FitSpec | None = None, *, structure: str | None = None) -> FrequencyFit:
    """Fit a structure (or every structure, ``auto``) to a measured frequency response.

    Weighted complex least squares ``sum_k |H_hat(k) - H(j w_k; theta)|^2 / var_k`` (frequency-domain
    maximum likelihood for the points' complex-Gaussian errors); global over the denominator and
    the delay (numerator linear), then refined.  With ``auto`` the lowest BIC is chosen:
    ``loglik = -sum_k |r_k|^2/var_k - sum_k ln(pi var_k)``, ``BIC = -2 loglik + k ln(2K)``, the
    variances taken as known.  They are estimated (``frf.dof`` real degrees of freedom each), but
    scaled by ``nu/(nu - 2)`` so that ``1/var_k`` is an unbiased weight (see
    :func:`measure_frf`); the Student-t likelihood of points with an estimated variance is not
    used.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import get_structure
    >>> w = np.geomspace(0.4, 18, 12)
    >>> true = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.3, tau=0.2)
    >>> f = FRF(omega=w, H=true.freqresp(w), var=np.full(w.size, 1e-6), n_runs=1, bins=np.arange(12))
    >>> r = fit_frf(f, structure="gain-nm")
    >>> [round(r.values[k], 3) for k in ("K", "omega_nm", "zeta_nm", "tau")]
    [2.0, 10.0, 0.3, 0.2]
    """
    spec = spec or FitSpec()
    name = structure or spec.structure
    if frf.omega.size < 3:
        raise DataError(f"the frequency response has {frf.omega.size} point(s): at least 3 needed")
    if name != "auto":
        if name not in STRUCTURE_NAMES:
            raise ParameterError(f"unknown model structure {name!r}")
        return _fit_one(frf, name, spec if spec.structure == name else spec.replace(structure=name))
    fits = []
    for n in STRUCTURE_NAMES:
        k = len(get_structure(n).names)
        if 2 * frf.omega.size <= k:
            continue
        fits.append(_fit_one(frf, n, spec.for_structure(n)))
    from .fit import choose
    best = choose([_Ranked(f) for f in fits]).fit
    rows = tuple({"structure": f.structure, "params": f.values, "bic": f.bic, "aic": f.aic, "chi2": f.chi2,
                  "median_db": f.median_db, "chosen": f is best} for f in fits)
    from dataclasses import replace
    return replace(best, comparison=rows)
