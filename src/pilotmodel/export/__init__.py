"""Digital realizations of the model: C code, an FMI co-simulation FMU, a MATLAB/Octave script.

Each target runs the one exact discretization of :mod:`pilotmodel.simulation` (first- or
zero-order hold, the delay as whole samples plus an exact fractional part) as a causal
one-sample recursion, :class:`DiscreteFilter`, and each is verified by running it
(:func:`check_export`): the C module compiled with the system compiler, the FMU in fmpy,
the script in GNU Octave.
"""

from ._discrete import DiscreteFilter, discretize
from .c_code import CModule, Precision, c_module
from .fixed import FixedDesign, design_fixed
from .fmu import FmuBuild, build_fmu
from .octave import integrator_synthesis, octave_script
from .targets import TARGETS, Check, Export, Target, check_export, check_rate, export_files, write_export

__all__ = [
    "TARGETS",
    "CModule",
    "Check",
    "DiscreteFilter",
    "Export",
    "FixedDesign",
    "FmuBuild",
    "Precision",
    "Target",
    "build_fmu",
    "c_module",
    "check_export",
    "check_rate",
    "design_fixed",
    "discretize",
    "export_files",
    "integrator_synthesis",
    "octave_script",
    "write_export",
]
