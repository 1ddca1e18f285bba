"""Exact simulation with transport delay, state-space realizations and their verification.

The module is ``pilotmodel.simulation`` (not ``simulate``) so that
``pilotmodel.simulate`` can be the function, the toolkit's main entry point.
"""

from .exact import Hold, Initial, resample_uniform, simulate, simulate_ss, simulate_tf

__all__ = ["Hold", "Initial", "resample_uniform", "simulate", "simulate_ss", "simulate_tf"]
