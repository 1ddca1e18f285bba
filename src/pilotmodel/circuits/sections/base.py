"""The :class:`Section` protocol and what a section build returns (see the package docstring)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from ..spec import SynthesisSpec
from ..stages import Stage, StageKind

__all__ = ["Section", "SectionBuild", "Sign", "sign_of", "times"]

#: +1: a stage realizes its factor as it is; -1: the factor with its sign inverted.
Sign = Literal[1, -1]


def sign_of(x: float) -> Sign:
    """+1 for x > 0, -1 otherwise.

    Examples
    --------
    >>> sign_of(2.5), sign_of(-0.1)
    (1, -1)
    """
    return 1 if x > 0 else -1


def times(*signs: Sign) -> Sign:
    """The product of signs.

    Examples
    --------
    >>> times(-1, -1, 1), times(1, -1)
    (1, -1)
    """
    neg = sum(1 for s in signs if s < 0)
    return -1 if neg % 2 else 1


@dataclass(frozen=True, kw_only=True, slots=True)
class SectionBuild:
    """A section built for one factor.

    Attributes
    ----------
    stage : Stage
        The stage with its standard part values.
    sign : {1, -1}
        The stage's output is ``sign * num/den`` times its input (ideal op-amps).
    in_range : bool
        False when no values inside the resistor range were found (the closest are used).
    more : tuple of Stage
        Further stages of a section built from more than one (a biquad and its summer); the
        last one drives the section's output.
    notes : tuple of str
        Remarks of the design (values outside the resistor range).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.sections import MfbBandPass
    >>> b = MfbBandPass().build(SynthesisSpec(), np.array([7.16, 0.0]), np.array([1.0, 6.43, 7.14]),
    ...                         label="bp", src="buf", dst="bp")
    >>> isinstance(b, SectionBuild), b.sign, b.stage.kind, b.in_range      # the MFB band-pass inverts
    (True, -1, 'mfb_bp', True)
    """

    stage: Stage
    sign: Sign
    in_range: bool = True
    more: tuple[Stage, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def stages(self) -> tuple[Stage, ...]:
        """The section's stages in signal order: :attr:`stage`, then :attr:`more` (a biquad's summer)."""
        return (self.stage, *self.more)


class Section(Protocol):
    """One kind of op-amp section: builds the stage for a factor ``num/den``."""

    #: The stage kind it builds.
    kind: ClassVar[StageKind]

    def build(
        self,
        spec: SynthesisSpec,
        num: NDArray[np.float64],
        den: NDArray[np.float64],
        *,
        label: str,
        src: str,
        dst: str,
    ) -> SectionBuild:
        """The stage ``label`` reading node ``src`` and driving ``dst``, realizing ``±num/den``.

        Raises
        ------
        RealizabilityError
            The factor is not of the section's form, or no part values realize it.
        """
        ...
