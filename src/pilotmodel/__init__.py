"""pilotmodel: the human-pilot model from flight-simulator tests to working hardware.

The pilot is modelled as (Boril, Zaplatilek, Jalovecky, eq. 1-2)::

    F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)
         = (A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)

Examples
--------
>>> import numpy as np, pilotmodel as pm
>>> c = pm.PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
>>> p = c.to_params()
>>> round(p.K, 4), round(p.T1, 3), round(p.T2, 3), round(p.T3, 4)
(0.7333, 0.7, 0.2, 1.3667)
>>> t = np.arange(0.0, 20.0, 0.01)
>>> r = pm.simulate(p, t, np.where(t >= 1.0, -1.0, 0.0))
>>> round(float(r.y[-1]), 3)
-0.733
"""

from ._version import __version__
from .errors import PilotModelError, PilotModelWarning
from .model import (
    Decomposition,
    PilotCoeffs,
    PilotModel,
    PilotParams,
    impulse_response,
    model_from_dict,
    step_response,
)
from .signals import Provenance, Recording, TimeResponse
from .simulation import simulate, simulate_tf

__all__ = [
    "Decomposition",
    "PilotCoeffs",
    "PilotModel",
    "PilotModelError",
    "PilotModelWarning",
    "PilotParams",
    "Provenance",
    "Recording",
    "TimeResponse",
    "__version__",
    "impulse_response",
    "model_from_dict",
    "simulate",
    "simulate_tf",
    "step_response",
]
