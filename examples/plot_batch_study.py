"""
A batch study: many recordings, one table, population statistics
================================================================

A synthetic study of three pilots with five trials each, where one pilot learns (their delay
falls from trial to trial), is fitted in one batch into a results table; the analysis then
finds the learning trend and its significance.
"""

# %%
# The recordings
# --------------
# :func:`pilotmodel.studies.make_study` writes CSV recordings named ``p01_trial01.csv`` …
# and keeps the true parameters of each.  The planted trend: pilot p01's delay falls by
# 0.04 s per trial.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from pilotmodel.studies import analyze, make_study, read_results, run_batch

work = Path(tempfile.mkdtemp())
study = make_study(work / "recordings", n_pilots=3, n_trials=5, duration_s=20.0, rate_hz=25.0,
                   trends={"p01": {"tau": -0.04}}, seed=3)
print(len(study.trials), "recordings in", Path(study.folder).name)

# %%
# The batch
# ---------
# :func:`pilotmodel.studies.run_batch` finds the recordings, reads pilot and trial from the
# file names, fits each one and appends its row to the table atomically, so an interrupted
# batch resumes where it stopped.  ``workers=1`` fits in this process; more workers use a
# process pool, and a Dask scheduler address spreads the fits over a cluster.
batch = run_batch(study.folder, out=work / "results.csv", pattern="p{pilot}_trial{trial}",
                  workers=1, handle_signals=False)
print(f"{batch.n_ok} fitted, {batch.n_error} errors, {batch.wall_s:.1f} s")
table = read_results(batch.path)
for row in table.rows[:3]:
    print(f"  {row['pilot']} trial {row['trial']}: tau = {row['tau']:.3f} s, fit {row['fit_percent']:.1f} %")

# %%
# Statistics
# ----------
# :func:`pilotmodel.studies.analyze` computes per-pilot summaries, the between- and
# within-pilot variance of each parameter, and each pilot's trend over the trials with a
# t-test (Holm-adjusted over the pilots).
stats = analyze(table)
for finding in stats.findings:
    print(finding.text)
trend = stats.trend("01", "tau")
print(f"pilot {trend.pilot}: tau slope {trend.slope:+.4f} s per {trend.x} "
      f"[{trend.slope_lo:+.4f}, {trend.slope_hi:+.4f}], p = {trend.p_adjusted:.2g}")

# %%
# Each pilot's delay over the trials
# ----------------------------------
# The fitted delay of every trial against the truth the study was made with.
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
for i, pilot in enumerate(sorted({str(r["pilot"]) for r in table.rows})):
    rows = sorted((r for r in table.rows if r["pilot"] == pilot), key=lambda r: float(r["trial"]))
    trials = np.array([float(r["trial"]) for r in rows])
    ax.errorbar(trials + 0.05 * i, [r["tau"] for r in rows], yerr=[1.96 * r["tau_std"] for r in rows],
                fmt="o-", capsize=3, label=f"pilot {pilot} (fitted, 95 %)")
truth = [(int(t.trial), t.params.tau) for t in study.trials if t.pilot == "p01"]
ax.plot(*zip(*truth, strict=True), "k--", label="p01 truth")
ax.set_xlabel("trial")
ax.set_ylabel("τ (s)")
ax.legend()
