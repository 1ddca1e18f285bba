"""SPICE deck text for a synthesized design (ngspice by default, LTspice as an option).

A deck is built only from our own numbers and from names that pass
:func:`sanitize_name` / :func:`sanitize_title`: nothing a user types (a title,
a file name) can start a new SPICE line, a control command or a shell
command.  The circuit is one subcircuit ``pilot_arc in out``; the supplies
``vcc``/``vee`` are declared global; the input is an inline PWL source kept
in a file beside the deck (``input.pwl``, read with ``.include``; ngspice 39
rejects LTspice's ``PWL file=``) or an XSPICE ``filesource``; the transient
is resampled on a uniform grid (``linearize``) and written with ``wrdata``,
the AC sweep as real and imaginary parts.  Every ``.control`` block ends
with ``quit 0`` (ngspice -b returns 1 otherwise, even on success).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError
from .design import Design
from .eseries import format_spice
from .opamps import OpAmpModel

__all__ = [
    "Deck",
    "DeckKind",
    "DeckSpec",
    "TranSettings",
    "design_deck",
    "laplace_deck",
    "ltspice_netlist",
    "opamp_probes",
    "sanitize_name",
    "sanitize_title",
    "subckt_text",
]

_NAME = re.compile(r"[A-Za-z0-9_]+")
_FILE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def sanitize_title(title: str, *, max_len: int = 80) -> str:
    """A one-line, printable title safe to put after ``*`` on the first deck line.

    Newlines, control characters and anything outside letters, digits and
    ``space _ - . , : ( ) + = /`` are replaced by ``_``.

    Examples
    --------
    >>> sanitize_title("pilot\\n.control\\nshell rm -rf /")
    'pilot_.control_shell rm -rf /'
    """
    s = re.sub(r"[^A-Za-z0-9 _\-.,:()+=/]", "_", str(title))
    return s[:max_len] or "pilotmodel circuit"


def sanitize_name(name: str, *, what: str = "name") -> str:
    """Check a node/element name (letters, digits, underscore only); raise otherwise.

    Examples
    --------
    >>> sanitize_name("lp_x")
    'lp_x'
    >>> sanitize_name("x\\n.tran")
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: name must hold only letters, digits and '_', got 'x\\n.tran'
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ParameterError(f"{what} must hold only letters, digits and '_', got {name!r}")
    return name


def sanitize_file_name(name: str) -> str:
    """Check a file name written beside a deck: no folders, no leading dot or dash, no quotes."""
    if not isinstance(name, str) or not _FILE.fullmatch(name) or ".." in name:
        raise ParameterError(
            f"file name must be a plain name of letters, digits, '_', '-', '.', got {name!r}"
        )
    return name


@dataclass(frozen=True, kw_only=True, slots=True)
class TranSettings:
    """Transient settings: ``tstep`` (output grid and max step, s) and ``tstop`` (s).

    Examples
    --------
    >>> TranSettings(tstep=2e-3, tstop=10.0).tstop
    10.0
    >>> TranSettings(tstep=1.0, tstop=0.5)
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: transient needs 0 < tstep < tstop, got 1.0, 0.5
    """

    tstep: float
    tstop: float

    def __post_init__(self) -> None:
        if not (self.tstep > 0 and self.tstop > self.tstep and math.isfinite(self.tstop)):
            raise ParameterError(f"transient needs 0 < tstep < tstop, got {self.tstep!r}, {self.tstop!r}")


#: What a deck simulates: the circuit, the Laplace-source model, the LTspice netlist, the
#: Monte Carlo runs.
DeckKind = Literal["circuit", "laplace", "ltspice", "montecarlo"]


@dataclass(frozen=True, kw_only=True, slots=True)
class DeckSpec:
    """What a deck simulates, as values: a runner's fake (or a report) reads these, not the text.

    Attributes
    ----------
    kind : {"circuit", "laplace", "ltspice", "montecarlo"}
    design : Design
    t, u : ndarray
        The input samples (t from 0, s), read-only.
    tran : TranSettings or None
        Output grid step and stop time of the transient.
    ac : (f_min_hz, f_max_hz) or None
        AC sweep range (40 points per decade).
    opamp : OpAmpModel or None
        The op-amp model in the deck (None for the Laplace-source deck).
    samples : Mapping[str, ndarray]
        Monte Carlo draws, part reference -> one value per run (empty otherwise).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> import numpy as np
    >>> from pilotmodel.circuits import OpAmpModel, design_deck, synthesize
    >>> from pilotmodel.circuits.verify import tran_settings
    >>> t = np.arange(0.0, 10.0, 0.01)
    >>> deck = design_deck(synthesize(p, SynthesisSpec(delay_order=2)), opamp=OpAmpModel.named("TL072"),
    ...                    t=t, u=(t >= 0.5).astype(float), tran=tran_settings(t))
    >>> isinstance(deck.spec, DeckSpec), deck.spec.kind, deck.spec.opamp.name
    (True, 'circuit', 'TL072')
    """

    kind: DeckKind
    design: Design
    t: NDArray[np.float64]
    u: NDArray[np.float64]
    tran: TranSettings | None = None
    ac: tuple[float, float] | None = None
    opamp: OpAmpModel | None = None
    samples: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        tt = np.array(self.t, dtype=np.float64)
        tt -= tt[0]
        uu = np.array(self.u, dtype=np.float64)
        for a in (tt, uu):
            a.setflags(write=False)
        object.__setattr__(self, "t", tt)
        object.__setattr__(self, "u", uu)
        object.__setattr__(self, "samples", dict(self.samples))

    def grid(self) -> NDArray[np.float64]:
        """The uniform output grid of the transient, ``0, tstep, ..., tstop`` (s)."""
        if self.tran is None:
            raise ParameterError(f"the {self.kind} deck has no transient")
        n = round(self.tran.tstop / self.tran.tstep) + 1
        return np.asarray(np.arange(n) * self.tran.tstep, dtype=np.float64)


@dataclass(frozen=True, kw_only=True, slots=True)
class Deck:
    r"""A SPICE deck and the files it reads.

    Attributes
    ----------
    text : str
        The deck (ends with a newline after ``.end``).
    files : Mapping[str, str]
        Files to write beside it (relative names) before running it.
    outputs : tuple of str
        Files the deck writes (``tran.txt``, ``ac.txt``).
    name : str
        File name of the deck (``circuit.cir``).
    spec : DeckSpec or None
        What the deck simulates, as values (set by the deck builders of this module).

    Examples
    --------
    >>> Deck(text="* x\n.end\n", outputs=("tran.txt",)).name
    'circuit.cir'
    """

    text: str
    files: Mapping[str, str] = field(default_factory=dict)
    outputs: tuple[str, ...] = ()
    name: str = "circuit.cir"
    spec: DeckSpec | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        sanitize_file_name(self.name)
        for f in (*self.files, *self.outputs):
            sanitize_file_name(f)
        object.__setattr__(self, "files", dict(self.files))


def _v(x: float) -> str:
    return format_spice(float(x))


def subckt_text(
    design: Design,
    *,
    name: str = "pilot_arc",
    opamp: str = "opamp",
    values: Mapping[str, float] | None = None,
) -> str:
    """The circuit as ``.subckt pilot_arc in out`` (op-amps as ``X<ref> inp inn out opamp``).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> from pilotmodel.circuits import synthesize
    >>> text = subckt_text(synthesize(p, SynthesisSpec(delay_order=2)))
    >>> text.splitlines()[0], text.splitlines()[-1]
    ('.subckt pilot_arc in out', '.ends pilot_arc')
    """
    sanitize_name(name, what="subcircuit name")
    lines = [f".subckt {name} {design.input_node} {design.output_node}"]
    current = ""
    for p in design.parts:
        for n in p.nodes:
            sanitize_name(n, what="node name")
        if p.stage != current:
            st = next(s for s in design.stages if s.label == p.stage)
            lines.append(f"* {st.label}: {sanitize_title(st.purpose)}")
            current = p.stage
        if p.kind == "OPAMP":
            lines.append(f"X{p.ref} {' '.join(p.nodes)} {opamp}")
        else:
            v = values.get(p.ref, p.value) if values else p.value
            lines.append(f"{p.ref} {p.nodes[0]} {p.nodes[1]} {_v(v)}")
    lines.append(f".ends {name}")
    return "\n".join(lines) + "\n"


def pwl_text(t: ArrayLike, u: ArrayLike, *, source: str = "Vin", node: str = "in", ac: bool = True) -> str:
    """An inline PWL voltage source, one point per continuation line."""
    tt = np.asarray(t, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    if tt.ndim != 1 or tt.shape != uu.shape or tt.size < 2:
        raise ParameterError(
            f"PWL input needs matching 1-D t and u with >= 2 points, got {tt.shape}, {uu.shape}"
        )
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(uu))) or np.any(np.diff(tt) <= 0):
        raise ParameterError("PWL input needs finite values and strictly increasing times")
    head = f"{sanitize_name(source)} {sanitize_name(node)} 0 DC 0{' AC 1' if ac else ''} PWL("
    body = [f"+ {ti:.12g} {ui:.12g}" for ti, ui in zip(tt - tt[0], uu, strict=True)]
    return "\n".join([head, *body, "+ )"]) + "\n"


def filesource_text(t: ArrayLike, u: ArrayLike) -> tuple[str, str]:
    """XSPICE ``filesource`` lines driving node ``in`` and the data file (``input.txt``)."""
    tt = np.asarray(t, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    data = "\n".join(f"{ti:.12g} {ui:.12g}" for ti, ui in zip(tt - tt[0], uu, strict=True)) + "\n"
    lines = (
        "Ain %v([in]) insrc\n"
        '.model insrc filesource(file="input.txt" amploffset=[0] amplscale=[1] '
        "timeoffset=0 timescale=1 timerelative=false amplstep=false)\n"
        "Rin_load in 0 1e9\n"
    )
    return lines, data


def _supplies(opamp: OpAmpModel) -> str:
    v = opamp.part.supply if opamp.part is not None else 15.0
    return f".global vcc vee\nVcc vcc 0 DC {_v(v)}\nVee vee 0 DC {_v(-v)}\n"


def opamp_probes(design: Design) -> tuple[str, ...]:
    """The ngspice vector names of the op-amp outputs inside the circuit (``xdut.<node>``), part order.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> opamp_probes(synthesize(p, SynthesisSpec(delay_order=2)))[:3]
    ('xdut.buf', 'xdut.lp', 'xdut.bpn')
    """
    nodes = [p.nodes[2] for p in design.parts if p.kind == "OPAMP"]
    return tuple(f"xdut.{sanitize_name(n, what='node name')}" for n in nodes if n != design.output_node)


def _control(tran: TranSettings | None, ac: tuple[float, float] | None, probes: tuple[str, ...]) -> str:
    lines = [".control", "set wr_singlescale", "set wr_vecnames", "option numdgt=12"]
    if tran is not None:
        lines += [
            f"tran {_v(tran.tstep)} {_v(tran.tstop)} 0 {_v(tran.tstep)}",
            "linearize " + " ".join(f"v({p})" for p in probes),
            "wrdata tran.txt " + " ".join(f"v({p})" for p in probes),
        ]
    if ac is not None:
        lines += [
            f"ac dec 40 {_v(ac[0])} {_v(ac[1])}",
            "let hre = real(v(out))",
            "let him = imag(v(out))",
            "wrdata ac.txt hre him",
        ]
    lines += ["quit 0", ".endc"]
    return "\n".join(lines) + "\n"


def design_deck(
    design: Design,
    *,
    opamp: OpAmpModel,
    t: ArrayLike,
    u: ArrayLike,
    tran: TranSettings,
    ac: tuple[float, float] | None = (1e-3, 100.0),
    source: str = "pwl",
    title: str = "pilotmodel ARC realization",
    values: Mapping[str, float] | None = None,
    name: str = "circuit.cir",
    load: float = 10e3,
    probe_opamps: bool = False,
) -> Deck:
    """The ngspice deck of ``design`` driven by the samples ``u(t)``.

    Parameters
    ----------
    design : Design
    opamp : OpAmpModel
        The part's datasheet figures and how they are modelled (ideal, single-pole, Boyle).
    t, u : array_like
        The input, s and input units (read piecewise linear, as the model).
    tran : TranSettings
    ac : (f_min_hz, f_max_hz) or None
        AC sweep range, Hz (40 points per decade); None for none.
    source : {"pwl", "filesource"}
        Inline PWL in ``input.pwl`` (default) or XSPICE filesource reading ``input.txt``.
    title : str
        Sanitized before use.
    values : Mapping[str, float], optional
        Part values overriding the design's (by reference).
    name : str
        File name of the deck.
    load : float
        Load resistor on the output, Ω.
    probe_opamps : bool
        Also write every op-amp's output (``v(xdut.<node>)``, after v(out)) into ``tran.txt``:
        the levels on the input, measured.

    Returns
    -------
    Deck
        Writes ``tran.txt`` (time, v(in), v(out) [, op-amp outputs]) and, with ``ac``, ``ac.txt``.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import OpAmpModel, SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> t = np.linspace(0.0, 5.0, 501)
    >>> deck = design_deck(d, opamp=OpAmpModel.named("TL072"), t=t, u=np.ones_like(t),
    ...                    tran=TranSettings(tstep=1e-2, tstop=5.0))
    >>> deck.name, deck.outputs, sorted(deck.files)
    ('circuit.cir', ('tran.txt', 'ac.txt'), ['input.pwl'])
    """
    files: dict[str, str] = {}
    if source == "pwl":
        files["input.pwl"] = pwl_text(t, u, ac=ac is not None)
        drive = ".include input.pwl\n"
    elif source == "filesource":
        drive, files["input.txt"] = filesource_text(t, u)
        if ac is not None:
            raise ParameterError("the XSPICE filesource input has no AC stimulus: use source='pwl' for AC")
    else:
        raise ParameterError(f"source must be 'pwl' or 'filesource', got {source!r}")
    outputs = ("tran.txt",) + (("ac.txt",) if ac is not None else ())
    text = (
        f"* {sanitize_title(title)}\n"
        f"* generated by pilotmodel: {design.topology} topology, {design.n_opamps} op-amps, "
        f"delay {design.delay.kind} order {design.delay.order}, op-amp model {opamp.kind}"
        f"{' ' + opamp.part.name if opamp.part is not None else ''}\n"
        + _supplies(opamp)
        + opamp.subckt()
        + subckt_text(design, values=values)
        + drive
        + f"Xdut in out pilot_arc\nRload out 0 {_v(load)}\n"
        + _control(tran, ac, ("in", "out", *(opamp_probes(design) if probe_opamps else ())))
        + ".end\n"
    )
    spec = DeckSpec(kind="circuit", design=design, t=np.asarray(t, float), u=np.asarray(u, float), tran=tran,
                    ac=ac, opamp=opamp)
    return Deck(text=text, files=files, outputs=outputs, name=name, spec=spec)


def laplace_deck(
    design: Design,
    *,
    t: ArrayLike,
    u: ArrayLike,
    tran: TranSettings,
    name: str = "laplace.cir",
    title: str = "pilotmodel Laplace-source realization",
) -> Deck:
    """The paper's "realization using Laplace sources": XSPICE ``s_xfer`` for F(s), then an
    exact delay (lossless transmission line, matched) and, beside it, the rational delay
    (``s_xfer`` of P(s)) for comparison.  Writes ``laplace.txt`` (in, exact, rational).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> t = np.linspace(0.0, 5.0, 501)
    >>> deck = laplace_deck(d, t=t, u=np.ones_like(t), tran=TranSettings(tstep=1e-2, tstop=5.0))
    >>> deck.outputs, "TD=0.66667" in deck.text, "s_xfer" in deck.text
    (('laplace.txt',), True, True)
    """
    c = design.target
    p = design.delay

    def vec(a: ArrayLike) -> str:
        return "[" + " ".join(_v(x) for x in np.asarray(a, dtype=np.float64)) + "]"

    lines = [
        f"* {sanitize_title(title)}",
        ".include input_laplace.pwl",
        "Rdum in 0 1e6",
        "aF in f fmod",
        f".model fmod s_xfer(num_coeff={vec(c.num)} den_coeff={vec(c.den)} "
        f"int_ic=[{' '.join('0' for _ in range(len(c.den) - 1))}])",
    ]
    if c.tau > 0:
        lines += [f"Tdel f 0 fd 0 Z0=1k TD={_v(c.tau)}", "Rterm fd 0 1k"]
    else:
        lines += ["Efd fd 0 f 0 1"]
    if p.order > 0:
        lines += [
            "aP f fp pmod",
            f".model pmod s_xfer(num_coeff={vec(p.num)} den_coeff={vec(p.den)} "
            f"int_ic=[{' '.join('0' for _ in range(p.order))}])",
            "Rl2 fp 0 1e6",
        ]
    else:
        lines += ["Efp fp 0 f 0 1"]
    ctrl = [
        ".control",
        "set wr_singlescale",
        "set wr_vecnames",
        "option numdgt=12",
        f"tran {_v(tran.tstep)} {_v(tran.tstop)} 0 {_v(tran.tstep / 10)}",
        "linearize v(in) v(fd) v(fp)",
        "wrdata laplace.txt v(in) v(fd) v(fp)",
        "quit 0",
        ".endc",
        ".end",
    ]
    files = {"input_laplace.pwl": pwl_text(t, u, ac=False)}
    spec = DeckSpec(kind="laplace", design=design, t=np.asarray(t, float), u=np.asarray(u, float), tran=tran)
    text = "\n".join(lines + ctrl) + "\n"
    return Deck(text=text, files=files, outputs=("laplace.txt",), name=name, spec=spec)


def ltspice_netlist(
    design: Design,
    *,
    opamp: OpAmpModel,
    t: ArrayLike,
    u: ArrayLike,
    tran: TranSettings,
    title: str = "pilotmodel ARC realization",
) -> Deck:
    """An LTspice-compatible netlist (``.tran``/``.ac`` lines, ``PWL file=input_ltspice.txt``).

    LTspice has no ``.control`` block; the input file holds ``time value`` pairs.
    Named ``circuit_ltspice.net`` so that ngspice batch runs of ``*.cir`` skip it.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import OpAmpModel, SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> t = np.linspace(0.0, 2.0, 11)
    >>> net = ltspice_netlist(d, opamp=OpAmpModel.named("TL072"), t=t, u=np.ones_like(t),
    ...                       tran=TranSettings(tstep=1e-2, tstop=2.0))
    >>> net.name, sorted(net.files)
    ('circuit_ltspice.net', ['input_ltspice.txt'])
    """
    text = (
        f"* {sanitize_title(title)} (LTspice)\n"
        + _supplies(opamp)
        + opamp.subckt()
        + subckt_text(design)
        + "Vin in 0 PWL file=input_ltspice.txt\nXdut in out pilot_arc\nRload out 0 10k\n"
        + f".tran 0 {_v(tran.tstop)} 0 {_v(tran.tstep)}\n.end\n"
    )
    tt = np.asarray(t, dtype=np.float64)
    data = (
        "\n".join(f"{a:.12g} {b:.12g}" for a, b in zip(tt - tt[0], np.asarray(u, float), strict=True)) + "\n"
    )
    spec = DeckSpec(kind="ltspice", design=design, t=tt, u=np.asarray(u, float), tran=tran, opamp=opamp)
    files = {"input_ltspice.txt": data}
    return Deck(text=text, files=files, outputs=(), name="circuit_ltspice.net", spec=spec)
