"""The grid-and-refinement fit finds the global optimum on recordings where it once did not.

Two seeded multisine tracking recordings of the structures benchmark (81.92 s at 100 Hz, closed
loop) on which the fit used to end above the cost of a refinement started at the true pilot:

- ``coeffs`` at 10 % remnant ended 0.35 % above it, in a basin with a negative numerator zero:
  the true basin was a local minimum of the whole grid that neither the delay profile nor the
  first-axis profile showed, so it was never seeded;
- ``precision`` at 50 % remnant ended 1.1e-5 above it, its lag TI on its 10 s bound and its
  resonance running towards the 50 rad/s bound: the forward-difference steps stopped on their
  size in that flat valley;
- ``precision`` at 50 % remnant (TI 2.34 s, omega_nm 13.2 rad/s) ended 0.58 % above it on a
  spurious light resonance (omega_nm 40.9 rad/s, zeta_nm on its bound), and at 10 % remnant (TI
  2.47 s, omega_nm 13.1 rad/s) 5.0 % above it with TI and zeta_nm on their bounds: the true basin
  lay between the grid's TI points (2 per decade) and omega_nm points (3 per decade), where the
  eliminated lead came out negative or the cost high; the grid now has 3 TI and 6 omega_nm points
  per decade;
- ``precision`` on the projected input of a 30 % remnant recording (what the closed-loop
  two-stage fit refines) ended 1.9e-4 above it at omega_nm 43.6 rad/s with the denser grid (the
  sparser one happened to seed the true basin): the cost is flat along
  omega_nm (grid points 18.9, 27.5 and 40 rad/s within 1.5 noise variances), the true basin (18.7
  rad/s) lies behind a ridge from the best grid point and is no local minimum of the grid; the
  best point at each frequency within 3 noise variances now seeds a refinement too.

The oracle is the benchmark's: a bounded refinement from the truth (output error, the same
projected problem), the fit's cost at most that cost times (1 + 1e-6).
"""

from __future__ import annotations

import numpy as np
import pytest

from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify._general import _Problem, _refine
from pilotmodel.identify._prep import prepare
from pilotmodel.model import get_structure

from .tracking import tracking_recording

#: (structure, remnant share, recording seed, true parameters): cases of the structures benchmark
#: (seed 2026, closed loop, cases 138 and 152 of their structure; seed 2026 precision case 110; seed
#: 2028 with ``--cases 60 --open 30 --structures precision coeffs``, precision case 6).
CASES = [
    ("coeffs", 0.1, 673846416,
     {"A1": 10.457169693613258, "A2": 25.01165346795781, "A3": 8.21185271194002,
      "A4": 44.99797398992881, "tau": 0.34868599680943496}),
    ("precision", 0.5, 243909408,
     {"K": 1.8383238124108539, "TL": 0.39661352146696727, "TI": 1.3115780605540666,
      "omega_nm": 10.215163912144194, "zeta_nm": 0.3069166919928229, "tau": 0.19248929471588097}),
    ("precision", 0.5, 630699122,
     {"K": 1.9478975163955052, "TL": 0.3069300768694578, "TI": 2.34205761960665,
      "omega_nm": 13.232227946727523, "zeta_nm": 0.4064949242941863, "tau": 0.15368623353732927}),
    ("precision", 0.1, 1066296436,
     {"K": 1.2449708793078504, "TL": 0.3343656479926203, "TI": 2.473578028829474,
      "omega_nm": 13.147504064291983, "zeta_nm": 0.453450450266467, "tau": 0.3085223484190056}),
]


def truth_start_cost(rec, name: str, values: dict[str, float], spec: FitSpec) -> float:
    """Output-error cost of a bounded refinement started at the true parameters."""
    st = get_structure(name)
    bounds = dict(spec.for_structure(name).bounds)
    bounds["tau"] = (bounds["tau"][0], min(bounds["tau"][1], 0.9 * rec.duration))
    lo = np.array([bounds[k][0] for k in st.names])
    hi = np.array([bounds[k][1] for k in st.names])
    prob = _Problem([prepare(rec, offsets=True, estimate_initial=True)], st, st.names, {}, None)
    return _refine(prob, np.array([values[k] for k in st.names]), lo, hi)[1]


#: Projected inputs (the two-stage fit's stage 2): seed 3102 (``--cases 90 --open 30 --structures
#: precision``) closed-loop case 73, the flat-omega case above; seed 5150 (``--cases 200 --open 40``)
#: case 110, a light resonance (zeta_nm 0.10 at 10.8 rad/s, between the omega_nm points) that a
#: grid with 2 zeta_nm points per decade missed (1.2e-3 above) and 3 per decade seeds.
STAGE2 = [("precision", 0.3, 665178744,
           {"K": 2.0541775534744167, "TL": 0.3815095506750074, "TI": 2.0550156293991364,
            "omega_nm": 12.66434825468694, "zeta_nm": 0.34259070685638765, "tau": 0.33627184075187655}),
          ("precision", 0.5, 772965965,
           {"K": 1.700683472398555, "TL": 0.4056888313098203, "TI": 2.3220338793550424,
            "omega_nm": 10.62559068580111, "zeta_nm": 0.18162867354155857, "tau": 0.18567468263165562})]


@pytest.mark.parametrize(("name", "remnant", "seed", "values"), STAGE2, ids=["3102-73", "5150-110"])
def test_stage2_fit_reaches_the_truth_start_cost(name: str, remnant: float, seed: int,
                                                 values: dict[str, float]) -> None:
    from pilotmodel.identify.closed_loop import projected_input
    rec, _ = tracking_recording(get_structure(name).model(values).to_pilot(), remnant=remnant, seed=seed)
    stage = rec.replace(u=projected_input(rec, ["ft"]))
    spec = FitSpec()
    res = fit(stage, spec, structure=name)
    ref = truth_start_cost(stage, name, values, spec)
    assert res.cost <= ref * (1 + 1e-6), (res.cost / ref - 1, res.values)


@pytest.mark.parametrize(("name", "remnant", "seed", "values"), CASES,
                         ids=["coeffs-138", "precision-152", "precision-110", "precision-2028-6"])
def test_fit_reaches_the_truth_start_cost(name: str, remnant: float, seed: int,
                                          values: dict[str, float]) -> None:
    pilot = get_structure(name).model(values).to_pilot()
    rec, _ = tracking_recording(pilot, remnant=remnant, seed=seed)
    spec = FitSpec()
    res = fit(rec, spec, structure=name)
    ref = truth_start_cost(rec, name, values, spec)
    assert res.cost <= ref * (1 + 1e-6), (res.cost / ref - 1, res.values)
