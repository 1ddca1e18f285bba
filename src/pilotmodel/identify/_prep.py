"""One recording made ready for the fit: relative time, input reference, nuisance layout."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..signals import Recording

__all__ = ["Prepared", "prepare"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Prepared:
    """A recording as the fit uses it.

    ``v`` is the input the model sees: ``u - u[0]`` when the initial state is estimated (the
    input is taken as held at ``u[0]`` before the record and the state at t0 is free) and when
    offsets are estimated at rest (the input offset is then ``u[0] + delta``, delta a
    parameter); ``u`` itself at rest without offsets (input 0 before t0).

    ``skip``: the first ``skip`` output samples are left out of the criterion (a window of a
    running experiment, ``FitSpec(initial="window")``: the output there is driven by input from
    before t0, which the fit does not know; with the state at t0 free, what the samples after
    them see of that input is a free response, so nothing is assumed about it).  The arrays keep
    every sample; the fit's residual rows start at ``skip``.
    """

    t_rel: NDArray[np.float64]
    dt: float
    v: NDArray[np.float64]
    y: NDArray[np.float64]
    u_ref: float
    offsets: bool
    estimate_initial: bool
    name: str
    skip: int = 0

    @property
    def n(self) -> int:
        return int(self.y.size)

    @property
    def nuisance_names(self) -> tuple[str, ...]:
        """Per-recording linear (or, for u_off, bilinear) parameters, in vector order."""
        names: list[str] = []
        if self.offsets:
            names.append("y_off")
        if self.estimate_initial:
            names += ["c1", "c2"]
        elif self.offsets:
            names.append("u_off")
        return tuple(names)


def prepare(rec: Recording, *, offsets: bool, estimate_initial: bool, skip: int = 0) -> Prepared:
    """Build the :class:`Prepared` form of ``rec`` (``skip``: see :class:`Prepared`)."""
    t_rel = rec.dt * np.arange(rec.n_samples, dtype=np.float64)  # exactly uniform, as the kernels assume
    u = np.asarray(rec.u, dtype=float)
    u_ref = float(u[0]) if (estimate_initial or offsets) else 0.0
    return Prepared(t_rel=t_rel, dt=rec.dt, v=u - u_ref, y=np.asarray(rec.y, dtype=float), u_ref=u_ref,
                    offsets=offsets, estimate_initial=estimate_initial,
                    name=rec.provenance.file or "recording", skip=int(skip))
