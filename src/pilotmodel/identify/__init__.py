"""Identification of the pilot model from recordings (output error, global, with uncertainty).

``fit(recordings, spec) -> FitResult``: a global search over the lags and the delay with the
numerator eliminated exactly, then a joint refinement; standard errors and 95 % intervals from
the Jacobian (sandwich covariance under an AR residual model) or a block bootstrap; fit
percent, VAF, RMSE, AIC, BIC; identifiability warnings.  ``fit_trials`` fits each recording
on its own.
"""

from .fit import fit, fit_local, fit_trials
from .result import FitResult, RecordingFit
from .spec import DEFAULT_BOUNDS, PARAM_NAMES, FitSpec

__all__ = ["DEFAULT_BOUNDS", "PARAM_NAMES", "FitResult", "FitSpec", "RecordingFit", "fit", "fit_local",
           "fit_trials"]
