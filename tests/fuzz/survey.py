"""A long fuzzing run that keeps going: every distinct problem, not only the first.

``python -m tests.fuzz.survey [--examples N] [--commands a,b] [--out FILE]`` draws N argument
lists per command (the strategies of ``test_cli_fuzz``), N model files and N recordings,
runs each under the fuzzing rules and prints one block per distinct problem (its first
line, how often, the shortest command line that showed it).  Exit status 1 when anything
was found.  ``make fuzz`` runs it with many examples.
"""

from __future__ import annotations

import argparse
import collections
import re
import sys
import time
from pathlib import Path

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from . import _pool, test_cli_fuzz
from ._harness import Verdict, run


def _key(v: Verdict) -> str:
    first = v.problem.splitlines()[0]
    first = re.sub(r"/tmp/\S+", "PATH", first)
    first = re.sub(r"\d+(\.\d+)?(e[-+]?\d+)?", "N", first)
    return f"{v.argv[0]}: {first[:160]}"


def _runner(name: str, bound: float, finished: tuple[int, ...], examples: int,
            found: dict[str, list[Verdict]]):  # type: ignore[no-untyped-def]
    @settings(max_examples=examples, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def go(data: st.DataObject) -> None:
        pool = _pool.pool()
        argv, outs = test_cli_fuzz._argv(data, name, pool)
        v = run(argv, bound_s=bound, outputs=[Path(o) for o in outs if o.startswith(str(pool.root))],
                finished=finished)
        if v.problem:
            found[_key(v)].append(v)

    return go


def survey(examples: int, commands: list[str]) -> dict[str, list[Verdict]]:
    found: dict[str, list[Verdict]] = collections.defaultdict(list)
    for name in commands:
        _, bound = test_cli_fuzz.COMMANDS[name]
        finished = test_cli_fuzz.FINISHED.get(name, (0,))
        t0 = time.monotonic()

        go = _runner(name, bound, finished, examples, found)
        go()
        print(f"{name}: {examples} runs in {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
    return found


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.fuzz.survey")
    ap.add_argument("--examples", type=int, default=100, help="argument lists per command (default 100)")
    ap.add_argument("--commands", default=",".join(sorted(test_cli_fuzz.COMMANDS)))
    ap.add_argument("--out", default=None, help="also write the findings to this file")
    args = ap.parse_args(argv)
    found = survey(args.examples, [c for c in args.commands.split(",") if c])
    lines = []
    for key, vs in sorted(found.items(), key=lambda kv: -len(kv[1])):
        best = min(vs, key=lambda v: len(" ".join(v.argv)))
        lines.append(f"## {key}  ({len(vs)} run(s))\n{best.describe()}\n")
    text = "\n".join(lines) if lines else "no problems found\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
