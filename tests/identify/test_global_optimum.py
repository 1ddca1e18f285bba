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

On the structures benchmark's seed 2033 (200 closed-loop and 80 open-loop pilots per structure),
five precision fits ended above that cost (pinned in ``SEED_2033``):

- the best grid point's refinement followed the ridge where the lead-lag pair nearly cancels to
  the 10 s bound of TI (closed loop, 50 % remnant: TL 3.1 s on TI 10 s, 0.43 % above; TL 9.9 s on
  TI 10 s, 5.4e-4 above), or to a neighbouring basin along TI (TI 1.37 s against the truth
  start's 0.35 s, 8.4e-4 above); the other TI basins were no local minima of the coarse grid:
  the best point of each other TI value within 15 noise variances now seeds a refinement too;
- open loop at 50 % remnant ended at tau 0 with omega_nm 4.9 rad/s, 1.1e-3 above; the polish's
  four places had gone to the coarse optima of two basins, each reached twice (parameters 2-9 %
  apart, delays 0.002 s): coarse optima within 10 % (the delay within half a grid step) are now
  one basin.  The fit now ends in the truth start's basin (omega_nm 9.1 rad/s, tau 0.003 s),
  seeded by the local grid below; a basin 5.6e-4 lower still (TI 7.3 s, TL and zeta_nm on their
  bounds), reached from a TI seed, ranks fifth on the coarse samples and is not polished;
- closed loop at 30 % remnant ended at omega_nm 15.8 rad/s, 2.7e-4 above the basin at 11.4
  rad/s (a lower frequency with a shorter delay): on the coarse grid that basin is a slope, on a
  local grid of the resonance around the coarse optimum (omega_nm steps of 15 % up to a factor 3
  each way, zeta_nm steps of 40 %) it is a local minimum, which now seeds a refinement (a
  development run's case, 3.7e-5 above at 20.1 rad/s against 8.1, is pinned beside them).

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


#: Seed 2033 of the structures benchmark (all five structures, ``--cases 200 --open 80``):
#: (loop, remnant share, recording seed, true parameters) of precision cases closed 155, 142, 8, 59
#: and open 71; then one case of a development run.
SEED_2033 = [
    ("closed", 0.5, 963769069,
     {"K": 1.1504116184851456, "TL": 0.5917626339018125, "TI": 0.902617633428661,
      "omega_nm": 7.721902265483684, "zeta_nm": 0.10240707459119527, "tau": 0.2229521337921827}),
    ("closed", 0.3, 135307715,
     {"K": 2.253025294050564, "TL": 0.3961576433817553, "TI": 2.2432752413142314,
      "omega_nm": 12.876432071624837, "zeta_nm": 0.3172013858742452, "tau": 0.3387880310086936}),
    ("closed", 0.5, 98686947,
     {"K": 1.6488998678026463, "TL": 0.6098830758975271, "TI": 0.8343505523203668,
      "omega_nm": 14.985092320760968, "zeta_nm": 0.18662646417045312, "tau": 0.30592102261898535}),
    ("closed", 0.5, 398136228,
     {"K": 1.4600304624916665, "TL": 0.6543495181645178, "TI": 0.7583976182912787,
      "omega_nm": 9.259420243360204, "zeta_nm": 0.44296073070402076, "tau": 0.18682297069005502}),
    ("open", 0.5, 1030198344,
     {"K": 2.1142504661181043, "TL": 0.42423494926093946, "TI": 2.5348664866654342,
      "omega_nm": 13.686291515797254, "zeta_nm": 0.4449469853126452, "tau": 0.308732068343818}),
    # seed 7102 with ``--structures precision --cases 300 --open 120``, closed case 257: the basin
    # at 8.1 rad/s (tau 0.20 s) lies 2.9 times below the coarse optimum's 23.7 rad/s (tau 0.32 s)
    ("closed", 0.5, 132537798,
     {"K": 2.0009840328633777, "TL": 0.3148277129823875, "TI": 2.252886837560255,
      "omega_nm": 7.624746078223987, "zeta_nm": 0.3917734007515141, "tau": 0.17671729454594123}),
]


@pytest.mark.parametrize(("loop", "remnant", "seed", "values"), SEED_2033,
                         ids=["closed-155-TI-bound", "closed-142-omega", "closed-8-TI-basin",
                              "closed-59-TL-TI-bound", "open-71-tau-0", "7102-closed-257-omega"])
def test_precision_ridge_cases_reach_the_truth_start_cost(loop: str, remnant: float, seed: int,
                                                           values: dict[str, float]) -> None:
    pilot = get_structure("precision").model(values).to_pilot()
    rec, _ = tracking_recording(pilot, remnant=remnant, seed=seed, open_loop=loop == "open")
    spec = FitSpec()
    res = fit(rec, spec, structure="precision")
    ref = truth_start_cost(rec, "precision", values, spec)
    assert res.cost <= ref * (1 + 1e-6), (res.cost / ref - 1, res.values)


#: Open-loop paper cases at 50 % remnant (seeds 2040 and 2041 of the structures benchmark with
#: ``--cases 0 --open 120``, paper cases 2, 95 of 2040 and 32, 23 of 2041): the grid's best points
#: had a negative lead T3 (the numerator's least squares knows no bounds) with a negative gain and a
#: lag on its 10 s bound, which the bounded refinement cannot follow; they ended 64 %, 3.6 %,
#: 1.1 % and 2.1 % above the truth start's cost.  The grid now seeds only leads within the bounds.
PAPER_OPEN = [
    (71243347, {"K": 2.236720515474314, "T1": 0.5713909164014914, "T2": 0.07224908287000703,
                "T3": 0.7869396695674462, "tau": 0.20336281893959549}),
    (1011763318, {"K": 2.1959945063640425, "T1": 0.4778525379116094, "T2": 0.11228091007373836,
                  "T3": 0.2392062613789959, "tau": 0.2203986669353778}),
    (670793148, {"K": 1.937664784713024, "T1": 0.705606246918197, "T2": 0.06451604580781359,
                 "T3": 0.7163746849636213, "tau": 0.2299011679449298}),
    (168800992, {"K": 1.4490470277385787, "T1": 1.3619934224858081, "T2": 0.16660251653270414,
                 "T3": 0.23888850637061354, "tau": 0.22911324574784697}),
]


@pytest.mark.parametrize(("seed", "values"), PAPER_OPEN, ids=["2040-2", "2040-95", "2041-32", "2041-23"])
def test_paper_grid_seeds_leads_within_the_bounds(seed: int, values: dict[str, float]) -> None:
    pilot = get_structure("paper").model(values).to_pilot()
    rec, _ = tracking_recording(pilot, remnant=0.5, seed=seed, open_loop=True)
    spec = FitSpec()
    res = fit(rec, spec)
    ref = truth_start_cost(rec, "paper", values, spec)
    assert res.cost <= ref * (1 + 1e-6), (res.cost / ref - 1, res.values)
