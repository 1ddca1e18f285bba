"""The system C compiler: finding it, compiling the exported code, running it on a recording."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ExternalToolError

__all__ = ["STRICT_FLAGS", "CRun", "compile_c", "find_compiler", "run_c_filter"]

#: The warnings the exported code must pass without a diagnostic.
STRICT_FLAGS: tuple[str, ...] = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
SANITIZE_FLAGS: tuple[str, ...] = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                                   "-fno-omit-frame-pointer")

_HARNESS = r"""/* Test harness: reads input samples (text) on stdin, writes outputs; times the step. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "pilot_filter.h"

int main(int argc, char **argv)
{
    long n = 0, cap = 4096, k, r, reps = argc > 1 ? atol(argv[1]) : 0;
    double *u = malloc((size_t)cap * sizeof *u), x, sink = 0.0;
    pilot_filter f;
    struct timespec t0, t1;
    if (!u) return 3;
    while (scanf("%lf", &x) == 1) {
        if (n == cap) {
            double *w = realloc(u, (size_t)(cap *= 2) * sizeof *u);
            if (!w) { free(u); return 3; }
            u = w;
        }
        u[n++] = x;
    }
    pilot_filter_init(&f);
    for (k = 0; k < n; ++k) printf("%.17g\n", pilot_filter_step(&f, u[k]));
#ifdef PILOT_FILTER_FULL_SCALE
    fprintf(stderr, "saturations %lu\n", f.saturations);
#endif
    if (reps > 0 && n > 0) {
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (r = 0; r < reps; ++r) {
            pilot_filter_reset(&f);
            for (k = 0; k < n; ++k) sink += pilot_filter_step(&f, u[k]);
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        fprintf(stderr, "ns_per_step %.6g\n", ((double)(t1.tv_sec - t0.tv_sec) * 1e9
                + (double)(t1.tv_nsec - t0.tv_nsec)) / ((double)reps * (double)n));
        fprintf(stderr, "sink %g\n", sink);
    }
    free(u);
    return 0;
}
"""


def find_compiler() -> str:
    """The system C compiler (``$CC``, else cc, gcc or clang on PATH).

    Raises
    ------
    ExternalToolError
        When there is none.
    """
    for name in ([os.environ["CC"]] if os.environ.get("CC") else []) + ["cc", "gcc", "clang"]:
        path = shutil.which(name)
        if path:
            return path
    raise ExternalToolError("no C compiler found (looked for $CC, cc, gcc and clang on PATH); "
                            "install one, e.g. apt-get install gcc")


def compile_c(sources: Sequence[str | os.PathLike[str]], output: str | os.PathLike[str], *,
              include: Sequence[str | os.PathLike[str]] = (), flags: Sequence[str] = STRICT_FLAGS,
              extra: Sequence[str] = (), timeout: float = 120.0) -> None:
    """Compile C sources into ``output`` with the system compiler.

    Raises
    ------
    ExternalToolError
        When the compiler is missing, fails (its first diagnostic is quoted) or times out.
    """
    cc = find_compiler()
    argv = [cc, *flags, *[f"-I{p}" for p in include], *map(str, sources), "-o", str(output),
            *extra]
    try:
        p = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        raise ExternalToolError(f"{cc} timed out after {timeout:g} s") from None
    if p.returncode != 0:
        first = next((ln for ln in p.stderr.splitlines() if "error" in ln),
                     p.stderr.strip().splitlines()[0] if p.stderr.strip() else f"exit {p.returncode}")
        raise ExternalToolError(f"{Path(cc).name} failed on the exported code: {first.strip()}")


@dataclass(frozen=True, kw_only=True, slots=True)
class CRun:
    """Outputs of the compiled filter on an input, and its cost.

    Attributes
    ----------
    y : ndarray
        One output per input sample.
    ns_per_step : float or None
        Mean wall time of one step (ns), when timed.
    saturations : int or None
        Saturation events (fixed point; 0 when the scaling holds).
    """

    y: NDArray[np.float64]
    ns_per_step: float | None
    saturations: int | None


def run_c_filter(files: dict[str, str], u: ArrayLike, *, sanitize: bool = False,
                 timing_reps: int = 0, optimize: str = "-O2", timeout: float = 120.0) -> CRun:
    """Compile ``files`` (``pilot_filter.h``/``.c``) with a harness and run it on ``u``.

    Parameters
    ----------
    files : dict
        File name -> text, as :meth:`CModule.files` gives.
    u : array_like
        Input samples.
    sanitize : bool
        Build with ``-fsanitize=address,undefined`` (any report fails the run).
    timing_reps : int
        Run the whole input this many more times and report the mean ns per step.

    Raises
    ------
    ExternalToolError
        When compiling or running fails.
    """
    uu = np.asarray(u, dtype=float).ravel()
    with tempfile.TemporaryDirectory(prefix="pilotmodel-c-") as tmp:
        d = Path(tmp)
        for name, text in files.items():
            (d / name).write_text(text, encoding="utf-8")
        (d / "harness.c").write_text(_HARNESS, encoding="utf-8")
        flags = [*STRICT_FLAGS, optimize] + (list(SANITIZE_FLAGS) if sanitize else [])
        exe = d / "harness"
        compile_c([d / "harness.c", d / "pilot_filter.c"], exe, include=[d], flags=flags,
                  timeout=timeout)
        text_in = "\n".join(repr(float(x)) for x in uu) + "\n"
        env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0",
                   UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
        try:
            p = subprocess.run([str(exe), str(int(timing_reps))], input=text_in, capture_output=True,
                               text=True, timeout=timeout, env=env, check=False)
        except subprocess.TimeoutExpired:
            raise ExternalToolError(f"the compiled filter timed out after {timeout:g} s") from None
        if p.returncode != 0 or "runtime error" in p.stderr or "Sanitizer" in p.stderr:
            first = p.stderr.strip().splitlines()[0] if p.stderr.strip() else f"exit {p.returncode}"
            raise ExternalToolError(f"the compiled filter failed: {first}")
    y = np.array([float(s) for s in p.stdout.split()])
    if y.size != uu.size:
        raise ExternalToolError(f"the compiled filter gave {y.size} outputs for {uu.size} inputs")
    info = dict(line.split(None, 1) for line in p.stderr.splitlines() if " " in line)
    ns = float(info["ns_per_step"]) if "ns_per_step" in info else None
    sat = int(info["saturations"]) if "saturations" in info else None
    return CRun(y=y, ns_per_step=ns, saturations=sat)
