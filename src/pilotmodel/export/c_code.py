"""The exact discrete filter as a dependency-free C99 module: ``pilot_filter.h`` and ``pilot_filter.c``.

The module has a state struct whose size the caller knows (no heap), ``pilot_filter_init``
(at rest, zero input before the first sample), ``pilot_filter_reset`` and
``double pilot_filter_step(pilot_filter *f, double u)`` (one sample in, the output at that
sample out; the input read as piecewise linear between samples, or held, as chosen at
export).  The step uses no libm.  Precisions:

- ``double`` and ``float``: the delta-form recursion of :mod:`pilotmodel.export._discrete`
  (``float`` also has ``float pilot_filter_step_float(pilot_filter *, float)``);
- ``q15`` and ``q31``: 16- or 32-bit states, input and output with a 32- or 64-bit
  accumulator, scaled by :func:`~pilotmodel.export.fixed.design_fixed` (no overflow for the
  stated input range); native ``int16_t pilot_filter_step_q15(pilot_filter *, int16_t)`` /
  ``int32_t pilot_filter_step_q31(...)``, and the ``double`` step converting at the edges.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._version import __version__
from ..errors import ParameterError
from ._discrete import DiscreteFilter
from .fixed import FixedDesign, design_fixed

__all__ = ["CModule", "Precision", "c_module"]

Precision = Literal["double", "float", "q15", "q31"]
PRECISIONS: tuple[str, ...] = ("double", "float", "q15", "q31")


@dataclass(frozen=True, kw_only=True, slots=True)
class CModule:
    """The generated C sources and what they guarantee.

    Attributes
    ----------
    header, source : str
        Text of ``pilot_filter.h`` and ``pilot_filter.c``.
    precision : str
    filter : DiscreteFilter
    fixed : FixedDesign or None
        The fixed-point design (scales, error bound) for q15/q31.
    """

    header: str
    source: str
    precision: Precision
    filter: DiscreteFilter
    fixed: FixedDesign | None

    def files(self) -> dict[str, str]:
        """File name -> text."""
        return {"pilot_filter.h": self.header, "pilot_filter.c": self.source}


def _lit(x: float, precision: str) -> str:
    if precision == "float":
        return f"{float(np.float32(x))!r}f"
    r = repr(float(x))
    return r if ("e" in r or "." in r or "inf" in r or "nan" in r) else r + ".0"


def _sum(terms: list[tuple[float, str]], precision: str, zero: str) -> str:
    parts = [f"{_lit(c, precision)} * {v}" for c, v in terms if c != 0.0]
    return " + ".join(parts) if parts else zero


def _describe(f: DiscreteFilter) -> list[str]:
    num = ", ".join(f"{c:.17g}" for c in f.num)
    den = ", ".join(f"{c:.17g}" for c in f.den)
    return [f" * Model: num(s)/den(s) e^(-tau s), num = [{num}], den = [{den}],",
            f" *        tau = {f.tau:.17g} s.",
            f" * Sampling: {f.rate_hz:.17g} Hz (dt = {f.dt:.17g} s); input read "
            + ("piecewise linear between samples (first-order hold)." if f.hold == "linear"
               else "as held between samples (zero-order hold)."),
            f" * Delay: {f.delay_samples} whole samples"
            + (" plus an exact fractional part (one partial step)." if f.lag else "."),
            " * At rest with zero input before the first sample; exact (to rounding) for that",
            " * reading, as pilotmodel.simulate computes it."]


def _step_body_float(f: DiscreteFilter, T: str, precision: str) -> list[str]:
    n, d = f.order, f.delay_samples
    zero = "0.0f" if precision == "float" else "0.0"
    L: list[str] = []
    decl = [f"    {T} v;"]
    if n:
        decl.append(f"    {T} " + ", ".join(f"i{k}" for k in range(n)) + ";")
    decl.append(f"    {T} y;")
    L += decl
    if d:
        L += ["    v = f->line[f->pos];", "    f->line[f->pos] = u;",
              f"    if (++f->pos == {d}UL) f->pos = 0;",
              f"    if (f->count < {d}UL) {{ f->count++; return {zero}; }}"]
    else:
        L += ["    v = u;"]
    first = zero if f.lag else (f"{_lit(f.g0, precision)} * v" if f.g0 else zero)
    L += [f"    if (f->count == {d}UL) {{ f->count++; f->prev = v; return {first}; }}"]
    outs = [(float(f.C[j]), f"f->x[{j}]") for j in range(n)]
    if f.lag:
        L.append("    y = " + _sum([*outs, (f.g0, "f->prev"), (f.g1, "v")], precision, zero) + ";")
    for k in range(n):
        terms = [(float(f.D[k, j]), f"f->x[{j}]") for j in range(n)]
        terms += [(float(f.Ga[k]), "f->prev"), (float(f.Gb[k]), "v")]
        L.append(f"    i{k} = " + _sum(terms, precision, zero) + ";")
    for k in range(n):
        L.append(f"    f->x[{k}] += i{k};")
    if not f.lag:
        L.append("    y = " + _sum([*outs, (f.g0, "v")], precision, zero) + ";")
    L += ["    f->prev = v;", "    return y;"]
    return L


def _struct(f: DiscreteFilter, T: str, extra: list[str]) -> list[str]:
    n, d = f.order, f.delay_samples
    return ["typedef struct pilot_filter {",
            f"    {T} x[{max(n, 1)}];        /* states ({n}; real Schur coordinates) */",
            f"    {T} line[{max(d, 1)}];     /* delay line: the last {d} input samples */",
            f"    {T} prev;        /* the previous delayed input sample */",
            "    unsigned long pos;   /* next slot of the delay line */",
            f"    unsigned long count; /* samples seen, counted up to {d + 1} */",
            *extra,
            "} pilot_filter;"]


def _common_defs(f: DiscreteFilter, precision: str) -> list[str]:
    return [f"#define PILOT_FILTER_ORDER {f.order}",
            f"#define PILOT_FILTER_DELAY_SAMPLES {f.delay_samples}UL",
            f"#define PILOT_FILTER_RATE_HZ {f.rate_hz!r}",
            f'#define PILOT_FILTER_PRECISION "{precision}"']


def _init_source(T_zero: str, extra: tuple[str, ...] = ()) -> list[str]:
    return ["void pilot_filter_init(pilot_filter *f)", "{",
            "    unsigned long k;",
            "    for (k = 0; k < sizeof f->x / sizeof f->x[0]; ++k) f->x[k] = " + T_zero + ";",
            "    for (k = 0; k < sizeof f->line / sizeof f->line[0]; ++k) f->line[k] = "
            + T_zero + ";",
            "    f->prev = " + T_zero + ";", "    f->pos = 0;", "    f->count = 0;", *extra,
            "}", "",
            "void pilot_filter_reset(pilot_filter *f)", "{", "    pilot_filter_init(f);", "}", ""]


def _float_module(f: DiscreteFilter, precision: Precision) -> tuple[str, str]:
    T = "float" if precision == "float" else "double"
    zero = "0.0f" if precision == "float" else "0.0"
    doc = ["/* pilot_filter.h: the pilot model as an exact discrete filter, in "
           f"{T} (generated by pilotmodel {__version__}).", " *", *_describe(f), " */"]
    protos = ["/* Zero the state: at rest, zero input before the first sample. */",
              "void pilot_filter_init(pilot_filter *f);",
              "/* The same as init (start again from rest). */",
              "void pilot_filter_reset(pilot_filter *f);",
              "/* One input sample in, the output at that sample out. */",
              "double pilot_filter_step(pilot_filter *f, double u);"]
    if precision == "float":
        protos += ["/* The same in float arithmetic throughout. */",
                   "float pilot_filter_step_float(pilot_filter *f, float u);"]
    header = "\n".join([*doc, "#ifndef PILOT_FILTER_H", "#define PILOT_FILTER_H", "",
                        *_common_defs(f, precision), "", *_struct(f, T, []), "", *protos, "",
                        "#endif /* PILOT_FILTER_H */", ""])
    name = "pilot_filter_step_float" if precision == "float" else "pilot_filter_step"
    body = _step_body_float(f, T, precision)
    src = ["/* pilot_filter.c: generated by pilotmodel " + __version__ + "; see pilot_filter.h.",
           " * Delta form x += (Phi - I) x + Ga p + Gb v, v the delayed input, p the previous one. */",
           '#include "pilot_filter.h"', "", *_init_source(zero),
           f"{T} {name}(pilot_filter *f, {T} u)", "{", *body, "}", ""]
    if precision == "float":
        src += ["double pilot_filter_step(pilot_filter *f, double u)", "{",
                "    return (double)pilot_filter_step_float(f, (float)u);", "}", ""]
    return header, "\n".join(src)


def _fixed_module(f: DiscreteFilter, fd: FixedDesign) -> tuple[str, str]:
    B = fd.bits
    W = fd.full_scale
    T, A = ("int16_t", "int32_t") if B == 16 else ("int32_t", "int64_t")
    TMAX, TMIN = ("INT16_MAX", "INT16_MIN") if B == 16 else ("INT32_MAX", "INT32_MIN")
    q = fd.precision
    n, d = f.order, f.delay_samples
    lo, hi = fd.input_range
    parts = fd.error_parts
    doc = ["/* pilot_filter.h: the pilot model as an exact discrete filter in "
           f"{q.upper()} fixed point (generated by pilotmodel {__version__}).", " *",
           *_describe(f), " *",
           f" * Fixed point: {B}-bit states, input and output, {2 * B}-bit accumulator.",
           f" * Input range [{lo!r}, {hi!r}]; an integer input q stands for "
           f"q / {W} * {fd.input_scale!r}.",
           f" * Output: an integer q stands for q / {W} * {fd.output_scale!r}.",
           " * Scaling (L1 norm of each state's impulse response, margin "
           f"{fd.margin:g}): no overflow",
           " * can occur for inputs in the range; peak fractions of full scale reached at worst:",
           " *   states " + ", ".join(f"{b:.4f}" for b in fd.state_bound)
           + f"; output {fd.output_bound:.4f}.",
           f" * Error bound against the exact response: {fd.error_bound:.6g} (integer input),",
           f" *   {fd.error_bound_double:.6g} through pilot_filter_step (double, input rounded);",
           f" *   terms: coefficients {parts['coefficients']:.3g}, state rounding "
           f"{parts['state_rounding']:.3g},",
           f" *   output rounding {parts['output_rounding']:.3g}, input rounding "
           f"{parts['input_rounding']:.3g}.",
           " * Right shifts of negative values are written without relying on their",
           " * implementation-defined behaviour; saturations are counted in f->saturations",
           " * (the scaling guarantees 0). */"]
    protos = ["/* Zero the state: at rest, zero input before the first sample. */",
              "void pilot_filter_init(pilot_filter *f);",
              "/* The same as init (start again from rest). */",
              "void pilot_filter_reset(pilot_filter *f);",
              f"/* One {q.upper()} input sample in, the {q.upper()} output out. */",
              f"{T} pilot_filter_step_{q}(pilot_filter *f, {T} u);",
              "/* The same with the conversions: u clamped to the input range and rounded. */",
              "double pilot_filter_step(pilot_filter *f, double u);"]
    defs = [*_common_defs(f, q),
            f"#define PILOT_FILTER_INPUT_LO {lo!r}", f"#define PILOT_FILTER_INPUT_HI {hi!r}",
            f"#define PILOT_FILTER_INPUT_SCALE {fd.input_scale!r}",
            f"#define PILOT_FILTER_OUTPUT_SCALE {fd.output_scale!r}",
            f"#define PILOT_FILTER_FULL_SCALE {W}.0",
            f"#define PILOT_FILTER_ERROR_BOUND {fd.error_bound_double!r}"]
    header = "\n".join([*doc, "#ifndef PILOT_FILTER_H", "#define PILOT_FILTER_H", "",
                        "#include <stdint.h>", "", *defs, "",
                        *_struct(f, T, ["    unsigned long saturations; /* should stay 0 */"]),
                        "", *protos, "", "#endif /* PILOT_FILTER_H */", ""])

    def row(coefs: np.ndarray, names: list[str]) -> str:
        terms = [f"({A}){int(c)} * {v}" for c, v in zip(coefs, names, strict=True) if int(c) != 0]
        return " + ".join(terms) if terms else f"({A})0"

    names = [f"f->x[{j}]" for j in range(n)] + ["f->prev", "v"]
    body = [f"    {T} v;", f"    {A} acc;"]
    if n:
        body.append(f"    {A} " + ", ".join(f"i{k}" for k in range(n)) + ";")
    body.append(f"    {T} y;")
    if d:
        body += ["    v = f->line[f->pos];", "    f->line[f->pos] = u;",
                 f"    if (++f->pos == {d}UL) f->pos = 0;",
                 f"    if (f->count < {d}UL) {{ f->count++; return 0; }}"]
    else:
        body += ["    v = u;"]
    oc = fd.out_coef
    if f.lag:
        body.append(f"    if (f->count == {d}UL) {{ f->count++; f->prev = v; return 0; }}")
        body.append("    acc = " + row(oc, names) + ";")
        body.append(f"    y = sat(shr({fd.out_shift}, acc), &f->saturations);")
    else:
        first = [0] * n + [0, int(oc[n + 1])]
        body.append(f"    if (f->count == {d}UL) {{ f->count++; f->prev = v; "
                    f"acc = {row(np.array(first), names)}; "
                    f"return sat(shr({fd.out_shift}, acc), &f->saturations); }}")
    for k in range(n):
        body.append("    acc = " + row(fd.coef[k], names) + ";")
        body.append(f"    i{k} = shr({int(fd.shift[k])}, acc);")
    for k in range(n):
        body.append(f"    f->x[{k}] = sat(({A})f->x[{k}] + i{k}, &f->saturations);")
    if not f.lag:
        body.append("    acc = " + row(oc, names) + ";")
        body.append(f"    y = sat(shr({fd.out_shift}, acc), &f->saturations);")
    body += ["    f->prev = v;", "    return y;"]
    src = ["/* pilot_filter.c: generated by pilotmodel " + __version__ + "; see pilot_filter.h.",
           " * Delta form s += round((c s + a p + b v) / 2^F) per state, v the delayed input. */",
           '#include "pilot_filter.h"', "",
           "/* a / 2^F rounded half away from zero, without shifting a negative value. */",
           f"static {A} shr(int F, {A} a)", "{",
           f"    {A} half = F > 0 ? (({A})1 << (F - 1)) : 0;",
           "    return a >= 0 ? (a + half) >> F : -((-a + half) >> F);", "}", "",
           f"static {T} sat({A} a, unsigned long *count)", "{",
           f"    if (a > {TMAX}) {{ ++*count; return {TMAX}; }}",
           f"    if (a < {TMIN}) {{ ++*count; return {TMIN}; }}",
           f"    return ({T})a;", "}", "",
           *_init_source("0", ("    f->saturations = 0;",)),
           f"{T} pilot_filter_step_{q}(pilot_filter *f, {T} u)", "{", *body, "}", "",
           "double pilot_filter_step(pilot_filter *f, double u)", "{",
           "    double s;", "    int64_t r;",
           "    if (u != u) u = 0.0; /* NaN */",
           "    if (u < PILOT_FILTER_INPUT_LO) u = PILOT_FILTER_INPUT_LO;",
           "    if (u > PILOT_FILTER_INPUT_HI) u = PILOT_FILTER_INPUT_HI;",
           "    s = u * (PILOT_FILTER_FULL_SCALE / PILOT_FILTER_INPUT_SCALE);",
           "    r = (int64_t)(s >= 0.0 ? s + 0.5 : s - 0.5);",
           f"    if (r > {TMAX}) r = {TMAX};", f"    if (r < {TMIN}) r = {TMIN};",
           f"    return (double)pilot_filter_step_{q}(f, ({T})r)"
           " * (PILOT_FILTER_OUTPUT_SCALE / PILOT_FILTER_FULL_SCALE);", "}", ""]
    return header, "\n".join(src)


def c_module(f: DiscreteFilter, *, precision: Precision = "double",
             input_range: tuple[float, float] = (-1.0, 1.0)) -> CModule:
    """Generate ``pilot_filter.h``/``.c`` for a discrete filter.

    Parameters
    ----------
    f : DiscreteFilter
        From :func:`~pilotmodel.export.discretize`.
    precision : {"double", "float", "q15", "q31"}
    input_range : (lo, hi)
        For fixed point: the inputs the scaling guarantees (no overflow).

    Returns
    -------
    CModule

    Examples
    --------
    >>> from pilotmodel.export import discretize
    >>> f = discretize([1.0], [1.0, 1.0], 0.25, rate_hz=10.0)
    >>> m = c_module(f)
    >>> "double pilot_filter_step(pilot_filter *f, double u);" in m.header
    True
    """
    if precision not in PRECISIONS:
        raise ParameterError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision in ("double", "float"):
        h, s = _float_module(f, precision)
        return CModule(header=h, source=s, precision=precision, filter=f, fixed=None)
    fd = design_fixed(f, precision=precision, input_range=input_range)  # type: ignore[arg-type]
    h, s = _fixed_module(f, fd)
    return CModule(header=h, source=s, precision=precision, filter=f, fixed=fd)
