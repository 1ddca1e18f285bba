"""Writing a realization's output folder atomically.

Files: ``circuit.cir`` (runs as it is with ``ngspice -b circuit.cir`` in the
folder) with ``input.pwl`` beside it, ``laplace.cir`` (s_xfer + exact delay),
``bom.csv``, ``summary.json``, ``schematic.svg`` (when schemdraw is
installed), ``spice_tran.csv`` / ``spice_ac.csv`` (circuit beside the models)
when simulated, ``montecarlo.csv`` when run, and the LTspice netlist on request.
Every file goes through :func:`pilotmodel._files.atomic_write_text`: a crash
never leaves half a file.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

from .._files import atomic_write_text
from .._json import dumps
from ..errors import MissingDependencyError
from .realize import Realization
from .schematic import draw_schematic

__all__ = ["BOM_COLUMNS", "write_realization"]

BOM_COLUMNS = ("reference", "value", "series", "tolerance", "dielectric", "stage", "role")


def _csv(header: list[str], rows: list[list[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def write_realization(
    out_dir: str | os.PathLike[str], realization: Realization, *, schematic: bool = True
) -> list[str]:
    """Write the realization's files into ``out_dir`` (created if needed); return their names.

    Parameters
    ----------
    out_dir : path
    realization : Realization
    schematic : bool
        Draw ``schematic.svg`` when schemdraw is installed (skipped, with a note
        in the returned list, when it is not).

    Returns
    -------
    list of str
        The file names written.

    Examples
    --------
    >>> import tempfile
    >>> from pilotmodel.circuits import SynthesisSpec, VerificationSpec, realize
    >>> from pilotmodel.model import PilotCoeffs
    >>> r = realize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...             SynthesisSpec(delay_order=2), verification=VerificationSpec(spice=False))
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     names = write_realization(folder, r, schematic=False)
    >>> sorted(names)
    ['bom.csv', 'circuit.cir', 'input.pwl', 'input_laplace.pwl', 'laplace.cir', 'summary.json']
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[str] = []

    def put(name: str, text: str) -> None:
        atomic_write_text(out / name, text)
        written.append(name)

    r = realization
    for deck in r.decks.all:
        for fname, text in deck.files.items():
            put(fname, text)
        put(deck.name, deck.text)
    bom = r.bom_rows()
    put("bom.csv", _csv(list(BOM_COLUMNS), [[row[c] for c in BOM_COLUMNS] for row in bom]))
    if r.checks.spice is not None:
        v = r.checks.spice
        put(
            "spice_tran.csv",
            _csv(
                ["time", "input", "spice", "rational", "exact"],
                [
                    [f"{a:.9g}" for a in row]
                    for row in zip(v.t, v.u, v.y_spice, v.y_rational, v.y_exact, strict=True)
                ],
            ),
        )
        if v.ac is not None:
            a = v.ac
            put(
                "spice_ac.csv",
                _csv(
                    ["f_hz", "spice_re", "spice_im", "rational_re", "rational_im", "exact_re", "exact_im"],
                    [
                        [f"{x:.9g}" for x in (f, hs.real, hs.imag, hr.real, hr.imag, he.real, he.imag)]
                        for f, hs, hr, he in zip(a.f_hz, a.h_spice, a.h_rational, a.h_exact, strict=True)
                    ],
                ),
            )
    if r.checks.monte_carlo is not None:
        m = r.checks.monte_carlo
        rows = [
            [i, f"{m.errors[i]:.6g}" if m.errors.size else "", f"{m.errors_analytic[i]:.6g}"]
            for i in range(m.n_runs)
        ]
        put("montecarlo.csv", _csv(["run", "nrmse_spice", "nrmse_analytic"], rows))
    summary = r.summary()
    if schematic:
        try:
            put("schematic.svg", draw_schematic(r.design, opamp_name=r.opamp.name))
        except MissingDependencyError as exc:
            notes = summary.get("notes")
            summary["notes"] = [
                *(notes if isinstance(notes, list) else []),
                f"schematic.svg not drawn: {exc}",
            ]
    summary["files"] = sorted({*written, "summary.json"})
    put("summary.json", dumps(summary, indent=2) + "\n")
    return written
