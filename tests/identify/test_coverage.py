"""Honest intervals on multisine tracking data: seeded Monte Carlos of the stated against the
empirical spread, open loop (the output-error sandwich) and closed loop (the projection's
covariance from the remnant at the forcing lines), and the 95 % interval's log-scale widening.

Bands: with R draws the empirical standard deviation's ratio to the true one has a relative
spread of about 1/sqrt(2 (R - 1)); the bands below are about three times that wide.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify._general import Z_95, wald
from pilotmodel.identify.closed_loop import (
    _loop_at_lines,
    fit_closed_loop,
    fit_recordings,
    indirect_line_fit,
    projection_covariance,
)
from pilotmodel.model import get_structure

from .tracking import BINS, tracking_recording

#: A lead-nm pilot with a light resonance: in closed loop the direct fits are biased on it.
LEAD = get_structure("lead-nm").model(K=0.954, TL=0.4, omega_nm=11.812, zeta_nm=0.111, tau=0.18)
#: A gain-nm pilot (the simplest structure; fast fits).
GAIN = get_structure("gain-nm").model(K=2.562, omega_nm=11.847, zeta_nm=0.384, tau=0.168)


def _draws(model, *, seeds, open_loop: bool, fitter):
    est, sd = [], []
    for s in seeds:
        rec, _ = tracking_recording(model, remnant=0.3, seed=s, open_loop=open_loop)
        res = fitter(rec)
        est.append([res.values[k] for k in model.structure.names])
        sd.append([res.std[k] for k in model.structure.names])
    return np.array(est), np.array(sd)


def test_open_loop_sandwich_std_matches_the_spread_of_the_estimates():
    """Output error with the AR-spectrum sandwich, 16 open-loop draws of one pilot: empirical
    over stated standard deviation within [0.6, 1.5] for every parameter, and no bias beyond
    1 standard deviation (a 60-draw run of the same pilot gave ratios 0.93-1.06)."""
    est, sd = _draws(GAIN, seeds=range(100, 116), open_loop=True,
                     fitter=lambda r: fit(r, FitSpec(), structure="gain-nm"))
    truth = np.array([GAIN.values[k] for k in GAIN.structure.names])
    ratio = est.std(axis=0, ddof=1) / np.median(sd, axis=0)
    assert np.all((ratio > 0.6) & (ratio < 1.5)), dict(zip(GAIN.structure.names, ratio.round(2), strict=True))
    bias = (est.mean(axis=0) - truth) / est.std(axis=0, ddof=1)
    assert np.all(np.abs(bias) < 1.0), bias


def test_projection_covariance_is_the_sandwich_in_open_loop():
    """Without feedback the input has only the forcing lines, so the two-stage fit is the direct
    one and its frequency-domain covariance must equal the time-domain sandwich (the estimator's
    own, from its Jacobian): agreement within 5 % per standard deviation."""
    rec, _ = tracking_recording(LEAD, remnant=0.3, seed=5, open_loop=True)
    res = fit(rec, FitSpec(), structure="lead-nm")
    C = projection_covariance([rec], [("ft",)], res)
    for i, k in enumerate(res.names):
        assert math.sqrt(C[i, i]) == pytest.approx(res.std[k], rel=0.05), k


def test_projection_is_honest_in_closed_loop_where_the_direct_fit_is_biased():
    """16 closed-loop draws (remnant fed back through K/s): the two-stage fit with the indirect
    fit at the lines is unbiased within 0.6 of its spread and its stated std within [0.5, 1.6] of
    it; the direct output-error fit of the same recordings is biased by more than 1.5 spreads in
    some parameter (measured: K, zeta_nm and tau by 2-2.7 standard errors)."""
    seeds = range(300, 316)
    truth = np.array([LEAD.values[k] for k in LEAD.structure.names])
    est, sd = _draws(LEAD, seeds=seeds, open_loop=False,
                     fitter=lambda r: fit_closed_loop(r, FitSpec(), structure="lead-nm", method="projection"))
    spread = est.std(axis=0, ddof=1)
    assert np.all(np.abs(est.mean(axis=0) - truth) < 0.6 * spread), (est.mean(axis=0) - truth) / spread
    ratio = spread / np.median(sd, axis=0)
    assert np.all((ratio > 0.5) & (ratio < 1.6)), ratio
    d_est, d_sd = _draws(LEAD, seeds=seeds, open_loop=False,
                         fitter=lambda r: fit(r, FitSpec(), structure="lead-nm"))
    z = (np.median(d_est, axis=0) - truth) / np.median(d_sd, axis=0)
    assert np.max(np.abs(z)) > 1.5, z


def test_fit_of_a_multisine_recording_runs_the_projection():
    rec, _ = tracking_recording(GAIN, remnant=0.2, seed=3)
    res = fit_recordings(rec, FitSpec(structure="gain-nm"))
    assert res.method.startswith("two-stage (projection)")
    assert res.noise["covariance"] == "indirect fit at the forcing lines"
    for k in res.names:
        lo, hi = res.ci95[k]
        assert lo < res.values[k] < hi


def test_interval_is_the_hull_of_the_wald_and_the_log_scale_intervals():
    v, s = 10.0, 2.0
    ci = wald({"omega_nm": v, "zeta_nm": 0.1, "tau": 0.2, "K": -3.0, "A3": 0.5},
              {"omega_nm": s, "zeta_nm": 0.2, "tau": 0.05, "K": 0.5, "A3": 1.0})
    assert ci["omega_nm"] == pytest.approx((v - Z_95 * s, v * math.exp(Z_95 * s / v)), rel=1e-12)
    # a damping whose Wald interval would go negative: clipped at 0 below, log-scale above
    assert ci["zeta_nm"] == pytest.approx((0.0, 0.1 * math.exp(Z_95 * 2.0)), rel=1e-12)
    assert ci["tau"] == pytest.approx((0.2 - Z_95 * 0.05, 0.2 + Z_95 * 0.05), rel=1e-12)   # the delay: Wald
    # a negative gain of known sign: widened away from 0; a gain of uncertain sign: Wald
    assert ci["K"] == pytest.approx((-3.0 * math.exp(Z_95 * 0.5 / 3.0), -3.0 + Z_95 * 0.5), rel=1e-12)
    assert ci["A3"] == pytest.approx((0.5 - Z_95, 0.5 + Z_95), rel=1e-12)


def test_the_loop_is_read_off_the_bins_without_forcing():
    """The controlled element K/s (Kc = 1.5) at the forcing lines, from -E/U at the other bins:
    exact in the simulation (only the remnant moves the loop there), a power law fitted exactly."""
    rec, _ = tracking_recording(GAIN, remnant=0.3, seed=8, Kc=1.5)
    n = rec.n_samples
    E, U = np.fft.rfft(rec.u), np.fft.rfft(rec.y)
    w = 2 * np.pi * np.arange(E.size) / (n * rec.dt)
    Hc = _loop_at_lines(E, U, w, list(BINS))
    assert Hc == pytest.approx(1.5 / (1j * w[BINS]), rel=1e-6)
    # dense lines (a target and a disturbance on interleaved bins): the neighbourhood widens
    dense = sorted({int(b) for k in BINS for b in (k - 1, k, k + 1)})
    assert _loop_at_lines(E, U, w, dense) == pytest.approx(1.5 / (1j * w[dense]), rel=1e-6)


def test_indirect_fit_moves_the_projection_towards_the_truth_at_high_remnant():
    """At 50 % remnant the lines' input carries the fed-back remnant, which pulls the projection's
    gain down (its stage-2 estimate is kept in the result): the indirect fit raises K towards the
    truth in at least 10 of 12 draws, and its median error is the smaller (measured on these
    draws: median K error -28 % for the stage-2 fit, -17 % for the indirect fit, raised in 11 of 12;
    the gain of this pilot is poorly determined, spread 22 %)."""
    k_ind, k_proj = [], []
    for s in range(400, 412):
        rec, _ = tracking_recording(LEAD, remnant=0.5, seed=s)
        res = fit_closed_loop(rec, FitSpec(), structure="lead-nm", method="projection")
        k_ind.append(res.values["K"] / LEAD.values["K"] - 1)
        k_proj.append(res.noise["stage2_values"]["K"] / LEAD.values["K"] - 1)
    up = sum(a > b for a, b in zip(k_ind, k_proj, strict=True))
    assert up >= 10, (k_ind, k_proj)
    assert abs(np.median(k_ind)) < abs(np.median(k_proj)) - 0.05, (np.median(k_ind), np.median(k_proj))


def _line_fitter(structure, truth, stage2, *, seed):
    """The line fit on a closed-loop tracking recording of ``truth`` (10 % remnant, ``seed``), from
    any start, with the structure's default bounds and its weights taken at ``stage2``."""
    rec, _ = tracking_recording(get_structure(structure).model(truth), remnant=0.1, seed=seed)
    bounds = dict(FitSpec().for_structure(structure).bounds)

    def line_fit(start, **kw):
        return indirect_line_fit([rec], [("ft",)], structure, start, bounds=bounds, weights_at=stage2, **kw)

    return line_fit


def test_indirect_line_fit_is_global_where_its_stage_2_start_is_in_another_basin():
    """A closed-loop benchmark case (lead-nm, 10 % remnant) whose stage-2 estimate (kept here as
    the start: a light resonance at 9.3 rad/s with a 0.81 s delay) lies in another basin of the
    line criterion: refined from it alone the line fit ends 3.3 times above the refinement from
    the truth under the same weights; with its search (delay offsets, the grid's local minima) it
    reaches that criterion within 1e-6 relative, near the true delay and resonance."""
    truth = {"K": 1.9356270727941287, "TL": 0.2739470229509021, "omega_nm": 13.663983735357377,
             "zeta_nm": 0.1560584186714823, "tau": 0.25725965892736724}
    stage2 = {"K": 0.15151679786808336, "TL": 0.2403107522327459, "omega_nm": 9.286895681073656,
              "zeta_nm": 0.020000000000000004, "tau": 0.8058230008006919}
    line_fit = _line_fitter("lead-nm", truth, stage2, seed=687286880)
    _, _, at_truth = line_fit(truth, search=False)
    _, _, local = line_fit(stage2, search=False)
    assert local > 2.0 * at_truth, (local, at_truth)
    v, C, crit = line_fit(stage2)
    assert crit <= at_truth * (1 + 1e-6), (crit, at_truth)
    assert abs(v["tau"] - truth["tau"]) < 0.03 and abs(v["omega_nm"] / truth["omega_nm"] - 1) < 0.1, v
    assert np.all(np.isfinite(C)) and np.all(np.diag(C) > 0)


def test_indirect_line_fit_reports_the_paper_lags_in_order():
    """A paper case (10 % remnant) whose stage-2 estimate sits on the T1 = T2 fold: from it alone
    the line fit ends 5.8 % above the truth-start refinement; with its search it reaches that
    criterion (1e-6 relative), and since the model is symmetric in the lags, whichever pair a
    start ends on, the estimate is reported with T1 the larger lag (as the direct fit does), its
    covariance permuted with it (T1's variance the one of the larger lag)."""
    truth = {"K": 1.2369024731559735, "T1": 1.2551246731795422, "T2": 0.09223484035488705,
             "T3": 0.1753309092679496, "tau": 0.17876670902166755}
    stage2 = {"K": 1.159200069280598, "T1": 0.8722849274043102, "T2": 0.8720601584261584,
              "T3": 0.6190421577688828, "tau": 0.10566431952828681}
    line_fit = _line_fitter("paper", truth, stage2, seed=1050390603)
    _, _, at_truth = line_fit(truth, search=False)
    assert line_fit(stage2, search=False)[2] > 1.03 * at_truth
    v, C, crit = line_fit(stage2)
    assert crit <= at_truth * (1 + 1e-6), (crit, at_truth)
    assert v["T1"] >= v["T2"] and abs(v["T1"] / truth["T1"] - 1) < 0.2, v
    # the swapped start ends on the swapped pair: reported in order, the same criterion and variances
    w, Cw, crit_w = line_fit(dict(v, T1=v["T2"], T2=v["T1"]), search=False)
    assert w["T1"] == pytest.approx(v["T1"], rel=1e-4) and crit_w == pytest.approx(crit, rel=1e-6)
    assert np.diag(Cw) == pytest.approx(np.diag(C), rel=1e-3)


def test_line_fit_profile_intervals_cover_a_skewed_coeffs_pilot_that_wald_misses():
    """A closed-loop benchmark case (coeffs, 30 % remnant, a development seed): the line fit's
    Wald intervals (hull with the log-scale ones) miss A1, A2 and A4 on the high side (the
    estimate near a pole pair at 2.2 rad/s, the truth at 5.6); the profile likelihood of the line
    criterion covers the three."""
    truth = {"A1": 9.077217801512894, "A2": 31.638967770677358, "A3": 5.0210381716445545,
             "A4": 33.058330279173234, "tau": 0.23813429985942805}
    rec, _ = tracking_recording(get_structure("coeffs").model(truth), remnant=0.3, seed=868180566)
    res = fit_recordings(rec, FitSpec(structure="coeffs"))
    assert res.noise["intervals"] == "profile likelihood of the line criterion"
    w = wald(res.values, res.std)
    assert {k for k in res.names if not w[k][0] <= truth[k] <= w[k][1]} >= {"A1", "A2", "A4"}, w
    assert all(res.ci95[k][0] <= truth[k] <= res.ci95[k][1] for k in ("A1", "A2", "A4")), (res.ci95, truth)
    # the profile interval still holds the estimate, and is not the Wald interval
    assert all(res.ci95[k][0] <= res.values[k] <= res.ci95[k][1] for k in res.names)
    assert abs(res.ci95["A1"][1] - w["A1"][1]) > 0.05 * (w["A1"][1] - w["A1"][0])


def test_line_fit_delay_interval_is_never_narrower_than_wald_where_a_lag_rides_its_bound():
    """A closed-loop benchmark case (paper, 30 % remnant, seed 2031's case 109): the line fit puts
    T2 on its 0.01 s bound and takes the lag into the delay (tau 0.389 s against the true 0.313 s).
    Held at the true delay the others refit to a criterion 4.8 above the minimum, past the
    chi-square(1) threshold 3.84, so the profile alone excludes the truth; the delay's interval is
    the hull with the Wald interval (within the bounds), which holds it.  The gain, lags and lead
    keep the profile alone (with the hull the lags over-covered, 99-99.5 %): T1's interval here is
    narrower than its Wald interval."""
    truth = {"K": 2.308396776001403, "T1": 1.3766703235674456, "T2": 0.1498004378434423,
             "T3": 0.2764120222205838, "tau": 0.3134275269036597}
    rec, _ = tracking_recording(get_structure("paper").model(truth), remnant=0.3, seed=459701369)
    res = fit_recordings(rec, FitSpec(structure="paper"))
    assert res.noise["intervals"] == "profile likelihood of the line criterion"
    assert res.values["T2"] == pytest.approx(0.01, abs=1e-6) and res.values["tau"] > truth["tau"] + 0.05
    # the profile at the true delay: the others refitted (same weights) rise past 3.84
    start = dict(res.values, tau=truth["tau"], T2=0.1)
    bounds = FitSpec().for_structure("paper").bounds
    _, _, held = indirect_line_fit([rec], [("ft",)], "paper", start, fixed={"tau": truth["tau"]},
                                   weights_at=dict(res.noise["stage2_values"]), bounds=dict(bounds),
                                   search=False)
    assert held - res.noise["line_criterion"] > 3.84, (held, res.noise["line_criterion"])
    w = {k: (res.values[k] - Z_95 * res.std[k], res.values[k] + Z_95 * res.std[k]) for k in res.names}
    lo, hi = bounds["tau"]     # the delay's interval holds its Wald interval, clipped to the bounds
    assert res.ci95["tau"][0] <= max(w["tau"][0], lo) + 1e-12
    assert res.ci95["tau"][1] >= min(w["tau"][1], hi) - 1e-12
    assert res.ci95["tau"][0] <= truth["tau"] <= res.ci95["tau"][1], res.ci95["tau"]
    assert res.ci95["T1"][0] > w["T1"][0] + 0.05, (res.ci95["T1"], w["T1"])
    assert res.ci95["T1"][0] <= truth["T1"] <= res.ci95["T1"][1], res.ci95["T1"]


def test_line_fit_profile_ignores_the_swapped_lag_pair():
    """A closed-loop benchmark case (paper, 10 % remnant, seed 2033's case 24): the model is
    symmetric in its two lags, so the line fit's other local minima include the swapped pair at the
    same criterion.  Profiled from there it stretched T1's interval down to T2's estimate and T2's
    up to T1's ([0.080, 1.62] and [0.010, 1.31] s): the lags' coverage was 100 % and 99.5 % on that
    seed.  A swapped basin is the fit's own minimum, and the intervals do not change with it."""
    from pilotmodel.identify.closed_loop import line_profile

    truth = {"K": 2.1010911406393857, "T1": 1.2103533708191927, "T2": 0.07349037891794422,
             "T3": 0.24060477389693463, "tau": 0.31542685863527664}
    rec, _ = tracking_recording(get_structure("paper").model(truth), remnant=0.1, seed=63397364)
    res = fit_recordings(rec, FitSpec(structure="paper"))
    v = res.values
    assert res.noise["intervals"] == "profile likelihood of the line criterion"
    assert res.ci95["T1"][0] > 4 * v["T2"] and res.ci95["T2"][1] < 0.5 * v["T1"], res.ci95
    for k in res.names:
        assert res.ci95[k][0] <= truth[k] <= res.ci95[k][1], (k, res.ci95[k], truth[k])
    at = dict(res.noise["stage2_values"])
    bounds = dict(FitSpec().for_structure("paper").bounds)
    alone = line_profile([rec], [("ft",)], "paper", v, res.cov, weights_at=at, bounds=bounds)
    swapped = line_profile([rec], [("ft",)], "paper", v, res.cov, weights_at=at, bounds=bounds,
                           basins=[(dict(v, T1=v["T2"], T2=v["T1"]), res.noise["line_criterion"])])
    for k in res.names:
        assert swapped[k] == pytest.approx(alone[k], rel=1e-9), (k, swapped[k], alone[k])
