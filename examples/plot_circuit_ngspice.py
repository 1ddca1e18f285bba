"""
Realizing the model as a circuit, verified in ngspice
=====================================================

The paper's model becomes an op-amp (active RC) circuit with standard part values: a
band-pass and a low-pass section summed, and an all-pass cascade for the delay.  The
circuit's SPICE deck runs in ngspice, and its step response is compared with the exact
model and with the rational (Padé-delay) model it was built from.
"""

# %%
# Synthesis
# ---------
# :func:`pilotmodel.realize_circuit` chooses the delay approximation, synthesizes the stages,
# snaps every part to the E-series, writes the SPICE decks and, by default, runs them in
# ngspice (transient, AC sweep, and the paper's Laplace-source deck).
import matplotlib.pyplot as plt
import numpy as np

import pilotmodel as pm
from pilotmodel.circuits import SynthesisSpec

model = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
realization = pm.realize_circuit(model, SynthesisSpec(delay_order=4), opamp="TL072")
design = realization.design
print(f"{design.topology}: {design.n_opamps} op-amps, {len(design.parts)} parts")
for stage in design.stages:
    print(f"  {stage.label}: {stage.kind} ({stage.purpose})")

# %%
# Bill of materials
# -----------------
# Every resistor and capacitor is a standard value; the realized coefficients differ from
# the target by the snapping.
for row in realization.bom_rows()[:8]:
    print(f"  {row['reference']:5s} {row['value']:>8s}  {row['stage']}")
print("  ...")
rz = realization.analysis.realized
print("coefficient deviation:", {k: f"{v:+.2%}" for k, v in rz.coefficient_errors.items()})

# %%
# The circuit against the model
# -----------------------------
# ``checks.spice`` holds the ngspice transient beside the exact model (true delay) and the rational
# model (Padé delay); the NRMSE is a fraction of the output's range.
v = realization.checks.spice
print(f"NRMSE vs rational model {v.nrmse_vs_rational:.4%}, vs exact model {v.nrmse_vs_exact:.3%}")
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, layout="constrained",
                               height_ratios=(3, 1.4))
ax1.plot(v.t, v.u, color="0.75", label="input step")
ax1.plot(v.t, v.y_exact, linewidth=2.5, label="exact model")
ax1.plot(v.t, v.y_rational, "--", label="rational model (Padé 4)")
ax1.plot(v.t, v.y_spice, ":", color="k", label="ngspice circuit")
ax1.legend(loc="lower right")
ax2.plot(v.t, v.y_spice - v.y_rational, label="circuit − rational")
ax2.plot(v.t, v.y_spice - v.y_exact, label="circuit − exact")
ax2.set_xlabel("t (s)")
ax2.legend(loc="upper right")
print(f"largest difference from the rational model: {np.max(np.abs(v.y_spice - v.y_rational)):.2e} V")
