"""
Fitting a recording and reading its intervals
=============================================

A recording of a pilot answering altitude steps is written to CSV, read back as any
recording would be, and fitted.  The fit needs no starting guess; it reports standard
errors, 95 % intervals and fit metrics, and its residuals show what the model leaves out.
"""

# %%
# A recording
# -----------
# Here the "pilot" is the paper's model with coloured remnant added to its output, sampled
# at 50 Hz for 40 s.  A real recording would come from a simulator log instead.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import pilotmodel as pm

truth = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
rng = np.random.default_rng(1)
t = np.arange(0.0, 40.0, 0.02)
u = -1.0 * (t >= 2.0) + 1.5 * (t >= 14.0) - 0.8 * (t >= 27.0) + 0.2 * np.sin(0.9 * t)
remnant = np.convolve(rng.standard_normal(t.size), np.ones(15) / 15, mode="same")
y = pm.simulate(truth, t, u).y + 0.02 * remnant

folder = Path(tempfile.mkdtemp())
pm.write_csv(folder / "trial01.csv", pm.Recording(t=t, u=u, y=y))
recording = pm.read_recording(folder / "trial01.csv")
print(recording.n_samples, "samples at", recording.rate_hz, "Hz")

# %%
# The fit
# -------
# :func:`pilotmodel.fit` searches the lags and the delay on a grid (the numerator enters
# linearly and is eliminated exactly), then refines jointly.  ``summary()`` prints the
# estimates with standard errors and 95 % intervals.
result = pm.fit(recording)
print(result.summary())

# %%
# Reading the intervals
# ---------------------
# ``ci95`` holds the 95 % intervals; :meth:`~pilotmodel.identify.FitResult.conf_int` gives
# Wald intervals at any level.  Each interval should hold the true value about 95 % of the
# time: here we can check it, since we know the truth.
for name in ("K", "T1", "T2", "T3", "tau"):
    lo, hi = result.ci95[name]
    true = getattr(truth, name)
    print(f"{name:4s} {getattr(result.params, name):8.4f}  [{lo:.4f}, {hi:.4f}]  "
          f"true {true:.4f} {'inside' if lo <= true <= hi else 'OUTSIDE'}")
print("90 % intervals:", {k: tuple(round(x, 4) for x in v) for k, v in result.conf_int(0.10).items()})
print(f"fit {result.fit_percent:.2f} %, VAF {result.vaf:.2f} %, AIC {result.aic:.1f}, BIC {result.bic:.1f}")

# %%
# Measured against modelled, and the residuals
# --------------------------------------------
# The residuals are the remnant: coloured (smoothed) noise, which is why the default
# intervals come from an autoregressive model of the residuals rather than assuming white
# noise.
fit_rec = result.recordings[0]
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, layout="constrained",
                               height_ratios=(3, 1.4))
ax1.plot(t, recording.y, color="0.55", linewidth=1.0, label="measured y")
ax1.plot(t, fit_rec.y_model, label=f"model, fit {result.fit_percent:.1f} %")
ax1.plot(t, recording.u, color="0.8", linewidth=0.8, label="input u")
ax1.legend(loc="lower right")
ax2.plot(t, fit_rec.residuals, linewidth=0.8)
ax2.set_ylabel("residual")
ax2.set_xlabel("t (s)")
