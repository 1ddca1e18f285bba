"""Exact simulation with transport delay, state-space realizations and their verification.

The module is ``pilotmodel.simulation`` (not ``simulate``)
so that ``pilotmodel.simulate`` can be the function, the toolkit's main entry point.
"""

from .exact import Hold, Initial, resample_uniform, simulate, simulate_ss, simulate_tf
from .interop import from_control, from_scipy, rational_tf, to_control, to_scipy
from .statespace import (
    Form,
    StateSpace,
    Verification,
    realize,
    realize_rational,
    simulate_state_space,
    verify,
)

__all__ = [
    "Form",
    "Hold",
    "Initial",
    "StateSpace",
    "Verification",
    "from_control",
    "from_scipy",
    "rational_tf",
    "realize",
    "realize_rational",
    "resample_uniform",
    "simulate",
    "simulate_ss",
    "simulate_state_space",
    "simulate_tf",
    "to_control",
    "to_scipy",
    "verify",
]
