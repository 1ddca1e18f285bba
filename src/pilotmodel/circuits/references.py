"""The model outputs a circuit is compared with, all from the one simulator.

* ``exact``: the model with its true delay, :func:`pilotmodel.simulation.simulate`;
* ``rational``: the model with the rational delay the circuit builds, F(s) times the
  all-pass sections, simulated as a chain of low-order factors
  (:func:`pilotmodel.simulation.series.simulate_factors`, the same exact first-order-hold
  blocks of :mod:`pilotmodel.simulation.discretize`);
* a drawn circuit's own rational transfer function (the Monte Carlo's analytic runs).

Every output is the exact response to the piecewise-linear input through the samples, from
the steady state of the first sample (ngspice's operating point).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..delay import model_factors
from ..simulation import simulate
from ..simulation.series import simulate_factors
from .design import Design
from .stages import Rational

__all__ = ["exact_output", "rational_output", "transfer_output"]


def exact_output(design: Design, t: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
    """Output of the target model with its true delay on ``u(t)`` (uniform t, from steady state).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> t = np.arange(0.0, 10.0, 0.01)
    >>> round(float(exact_output(d, t, np.ones_like(t))[-1]), 4)  # steady state: K = A4/A2
    0.7333
    """
    return np.asarray(simulate(design.target, t, u, initial="steady").y, dtype=np.float64)


def rational_output(design: Design, t: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
    """Output of the target with the rational delay the design builds, F(s) P(s), on ``u(t)``.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> t = np.arange(0.0, 15.0, 0.01)
    >>> u = (t >= 0.5).astype(float)
    >>> y = rational_output(design, t, u)
    >>> round(float(y[-1]), 3)                         # settles at K (the all-pass keeps DC)
    0.733
    """
    factors = model_factors(design.target, design.delay)
    return np.asarray(simulate_factors(factors, t, u, initial="steady"), dtype=np.float64)


def transfer_output(transfer: Rational, t: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
    """Output of one rational transfer function ``(num, den)`` on ``u(t)``, from steady state.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 5.0, 0.01)
    >>> y = transfer_output((np.array([1.0]), np.array([1.0, 1.0])), t, np.ones_like(t))  # 1/(s+1)
    >>> float(y[0]), bool(abs(y[-1] - 1.0) < 1e-12)    # from the steady state of u[0] = 1
    (1.0, True)
    """
    return np.asarray(simulate_factors([transfer], t, u, initial="steady"), dtype=np.float64)
