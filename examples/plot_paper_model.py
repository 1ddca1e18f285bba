"""
The paper's pilot model, end to end
===================================

The pilot model of Boril, Zaplatilek and Jalovecky in both of its forms, its band-pass plus
low-pass split, its exact step response with the transport delay, its frequency response,
a rational approximation of the delay and a state-space realization checked against the
exact response.
"""

# %%
# The two forms
# -------------
# Time constants (paper eq. 1) and coefficients (eq. 2) describe the same model:
#
# .. math::
#
#    F(s) = K \frac{T_3 s + 1}{(T_1 s + 1)(T_2 s + 1)} e^{-\tau s}
#         = \frac{A_3 s + A_4}{s^2 + A_1 s + A_2} e^{-\tau s}
import matplotlib.pyplot as plt
import numpy as np

import pilotmodel as pm

params = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
coeffs = params.to_coeffs()
print(params)
print(coeffs)
print("poles (rad/s):", params.poles(), " zero:", params.zero(), " DC gain:", params.dc_gain)

# %%
# Band-pass plus low-pass
# -----------------------
# The analog realization builds F as a band-pass and a low-pass section that share the
# denominator (paper eq. 7-8).  For real poles the quality factor is at most 0.5.
dec = coeffs.decomposition()
print(dec)
w = np.logspace(-2, 2, 400)
assert np.allclose(dec.bandpass(w) + dec.lowpass(w), coeffs.freqresp(w, delay=False))

# %%
# Step response with the exact delay
# ----------------------------------
# :func:`pilotmodel.simulate` discretizes exactly (first-order hold) and delays by exactly
# ``tau``, including the fraction of a sample.  The pilot answers a one-unit altitude drop at
# t = 1 s.
t = np.arange(0.0, 15.0, 0.01)
u = np.where(t >= 1.0, -1.0, 0.0)
response = pm.simulate(params, t, u)
print(f"final value {response.y[-1]:.4f} (K times the step: {-params.K:.4f})")

fig, ax = plt.subplots(figsize=(8, 3.5), layout="constrained")
ax.plot(t, u, color="0.5", label="input u (altitude deviation)")
ax.plot(t, response.y, label="output y (yoke), exact delay")
ax.axvline(1.0 + params.tau, color="0.7", linestyle=":", label="step + τ")
ax.set_xlabel("t (s)")
ax.legend(loc="lower right")

# %%
# Frequency response, and the delay as a rational function
# --------------------------------------------------------
# A circuit cannot delay exactly; a Padé approximant of ``e^(-tau s)`` of order n is an
# all-pass filter whose phase follows the delay's up to a frequency that grows with n.
# :func:`pilotmodel.choose_delay` picks the lowest order whose step-response error is under
# a target.
choice = pm.choose_delay(params, target=0.02)
print(choice.reason)

h_exact = params.freqresp(w)
h_rational = params.freqresp(w, delay=False)
fig, (ax_mag, ax_ph) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, layout="constrained")
ax_mag.semilogx(w, 20 * np.log10(np.abs(h_exact)))
ax_mag.set_ylabel("|F(jω)| (dB)")
ax_ph.semilogx(w, np.degrees(np.unwrap(np.angle(h_rational))), ":", label="no delay")
ax_ph.semilogx(w, np.degrees(np.unwrap(np.angle(h_exact))), label="exact delay")
for order in (1, 2, 4):
    approx = pm.pade_approximation(params.tau, order)
    s = 1j * w
    h = h_rational * np.polyval(approx.num, s) / np.polyval(approx.den, s)
    ax_ph.semilogx(w, np.degrees(np.unwrap(np.angle(h))), "--", label=f"Padé order {order}")
ax_ph.set_ylim(-720, 30)
ax_ph.set_xlabel("ω (rad/s)")
ax_ph.set_ylabel("phase (deg)")
ax_ph.legend(loc="lower left")

# %%
# A state-space realization, checked
# ----------------------------------
# The paper's integrator form (its Fig. 4) stepped through its own state equations agrees
# with the exact transfer-function route to rounding.
ss = pm.realize_state_space(params, form="integrator")
print("A =", ss.A.tolist())
check = pm.verify(params, t, u, form="integrator")
print(f"largest difference {check.max_abs_diff:.2e} (relative {check.relative_diff:.2e})")
