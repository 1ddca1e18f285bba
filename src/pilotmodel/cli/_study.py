"""``pilotmodel study``: population statistics of a batch's results, as an HTML page and JSON."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import print_json

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``study`` subcommand."""
    p = sub.add_parser(
        "study", help="population statistics of batch results (trends, spread, outliers)",
        description="Per-pilot summaries, between- and within-pilot spread of each parameter (variance "
                    "components), trends across trials or sessions with significance tests (learning: "
                    "falling tau, or T1 for the paper structure; fatigue: rising tau), flagged outliers "
                    "and plots. The parameters are those of the structure the batch fitted (its "
                    "--structure), with their units. A table of several structures' fits (batch "
                    "--structure auto) is refused unless --structure picks the one to analyse: a trend "
                    "follows one parameter across a pilot's trials, and different structures' "
                    "parameters are different quantities. Writes study.html, study.json, pilots.csv, "
                    "trends.csv and the figures into --out.",
    )
    p.add_argument("results", metavar="RESULTS",
                   help="results table from 'pilotmodel batch' (.csv or .parquet)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--alpha", type=float, default=0.05,
                   help="significance level of the trend tests, family-wise over the pilots (default 0.05)")
    p.add_argument("--by", choices=("auto", "trial", "session", "order"), default="auto",
                   help="trend axis: trial number, session number, or order of the recordings "
                        "(default auto: trial number, or order when pilots have several sessions)")
    p.add_argument("--outlier-z", type=float, default=3.5,
                   help="robust z-score above which a trial is flagged (default 3.5)")
    p.add_argument("--structure", default=None, metavar="NAME",
                   help="with a table from 'batch --structure auto' whose rows hold several structures: "
                        "analyse the fits of this one (paper, coeffs, precision, gain-nm, lead-nm); the "
                        "others are counted and left out (default: the table's one structure)")
    p.add_argument("--title", default="Pilot study", help="page title")
    p.add_argument("--no-plots", action="store_true", help="no figures (no matplotlib needed)")
    p.add_argument("--format", dest="fmt", choices=("csv", "parquet"), default=None,
                   help="results format (default: from the extension)")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Analyse and write the study."""
    from ..progress import TerminalProgress
    from ..studies.page import write_study
    from ..studies.store import read_results

    table = read_results(args.results, fmt=args.fmt)
    prog = TerminalProgress("study", force=True, quiet=args.quiet)  # forced: lines in logs too
    prog(0, None, f"{table.n_rows} rows read; statistics" + ("" if args.no_plots else " and figures"))
    out = write_study(table, args.out, alpha=args.alpha, by=args.by, outlier_z=args.outlier_z,
                      title=args.title, plots=not args.no_plots, structure=args.structure)
    prog(1, None, f"wrote {out.html}")
    st = out.stats
    if args.json:
        print_json(st.to_dict() | {"html": out.html, "json": out.json})
        return 0
    print(f"{st.n_ok} fits of {len(st.pilots)} pilot(s) ({st.n_error} error row(s) left out); "
          f"trend axis: {st.x}, alpha {st.alpha:g}")
    if st.structure != "paper" or st.n_other:
        print(f"  structure {st.structure}: {', '.join(st.params)}"
              + (f"; {st.n_other} fit(s) of other structures left out" if st.n_other else ""))
    if st.findings:
        for f in st.findings:
            print(f"  {f.text}")
    else:
        print("  no significant learning or fatigue trend")
    for pt in st.population:
        if pt.param in ("tau", "T1") and pt.heterogeneity_p < st.alpha:  # the findings' parameters
            print(f"  the pilots' {pt.param} trends differ (F-test p = {pt.heterogeneity_p:.2g})")
    if st.outliers:
        print(f"  {len(st.outliers)} outlier(s) flagged (see the page)")
    print(f"page: {out.html}\ndata: {out.json}")
    return 0
