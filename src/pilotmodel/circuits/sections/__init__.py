"""Op-amp sections: each realizes one rational factor of the transfer function as one stage.

A :class:`Section` builds a :class:`~pilotmodel.circuits.stages.Stage` for a factor
``num(s)/den(s)`` with standard part values, and says which sign the stage realizes
(``+1``: the stage is ``num/den``; ``-1``: it is ``-num/den``, as for the inverting
multiple-feedback band-pass).  Signs are derived from the stage equations, never found by
trying: a topology chains sections, multiplies their signs and adds an inverter only when
the product is negative.

================== ============================================ ======== =====
section            factor                                       stage    sign
================== ============================================ ======== =====
SallenKeyLowPass   k w2 / (s^2 + bw s + w2), 0 < k <= 1         sk_lp    +1
MfbBandPass        b s / (s^2 + bw s + w2), b > 0               mfb_bp   -1
AllPass1           (p - s) / (p + s)                            allpass1 +1
AllPass2           (s^2 - a s + b) / (s^2 + a s + b)            allpass2 -1
TowThomasBiquad    (n2 s^2 + n1 s + n0) / (s^2 + A1 s + A2)     tow_thomas derived
                   (+ its summer; complex zeros included)
================== ============================================ ======== =====

The summing stages (buffer, inverting summer, difference amplifier, inverter) that join the
sections are in :mod:`pilotmodel.circuits.sections.summing`.

Examples
--------
>>> import numpy as np
>>> from pilotmodel.circuits import SynthesisSpec
>>> built = MfbBandPass().build(SynthesisSpec(), np.array([1.1, 0.0]), np.array([1.0, 6.4, 7.1]),
...                             label="bp", src="buf", dst="bpn")
>>> built.stage.kind, built.sign, built.in_range
('mfb_bp', -1, True)
"""

from __future__ import annotations

from .allpass import AllPass1, AllPass2, allpass_chain
from .bandpass import MfbBandPass
from .base import Section, SectionBuild, Sign, sign_of, times
from .biquad import TowThomasBiquad
from .lowpass import SallenKeyLowPass

__all__ = [
    "AllPass1",
    "AllPass2",
    "MfbBandPass",
    "SallenKeyLowPass",
    "Section",
    "SectionBuild",
    "Sign",
    "TowThomasBiquad",
    "allpass_chain",
    "sign_of",
    "times",
]
