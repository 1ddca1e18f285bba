"""Fuzz every command of the command line with random and extreme option values.

The argument lists are drawn from the parser itself (every subcommand, every option: numbers
from the edges of the float range, non-finite values, odd names, hostile files and output
targets), so a new option is fuzzed the day it is added.  Each run must end within its bound
with exit 0 and finite output, or exit 2 with one line (see ``_harness``).

CI runs a fixed, small sequence (``CI=true``: derandomized, ``FUZZ_EXAMPLES`` per command);
``make fuzz`` runs many more, randomly.
"""

from __future__ import annotations

import argparse
import os

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from pilotmodel.cli import build_parser

from . import _pool
from ._harness import assert_clean, run

#: Examples per command: small in the test suite, large under `make fuzz` (PILOTMODEL_FUZZ_SCALE).
SCALE = float(os.environ.get("PILOTMODEL_FUZZ_SCALE", "1"))

#: Per command: examples at scale 1 and the time bound of one run, s.  Commands that fly JSBSim,
#: run ngspice or the whole chain are given fewer examples and a longer bound.
COMMANDS: dict[str, tuple[int, float]] = {
    "model": (40, 10), "simulate": (25, 20), "fit": (12, 60), "stability": (4, 60),
    "experiment": (5, 90), "realize": (5, 120), "report": (3, 150), "study": (6, 60),
    "batch": (4, 90), "demo": (2, 300), "examples": (2, 60), "export": (6, 120),
    "compare": (1, 150), "frf": (8, 30),
}
#: Commands whose every valid run takes minutes: at scale 1 their options get only hostile values
#: (non-finite, negative, huge), which must be refused quickly; `make fuzz` draws any value.
HOSTILE_ONLY = {"demo"} if SCALE <= 1 else set()
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)
#: Exit statuses besides 0 that mean "ran to the end" (batch: some recordings could not be fitted).
FINISHED = {"batch": (0, 1)}
#: Not fuzzed here: network commands (UDP sockets) need a peer; their parsing is tested in xplane's tests.
SKIPPED = {"xplane"}


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


PARSERS = _subparsers()


def test_every_command_is_fuzzed_or_named() -> None:
    assert set(PARSERS) == set(COMMANDS) | SKIPPED, set(PARSERS) ^ (set(COMMANDS) | SKIPPED)


def _kind(action: argparse.Action) -> str:
    """What an option takes: a model, a recording, an output, a number..."""
    dest, meta = action.dest, str(action.metavar or "")
    tname = getattr(action.type, "__name__", "")
    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        return "flag"
    if dest == "out":
        return "out"
    if dest in ("model", "pilot") or meta.endswith(".json"):
        return "model"
    if dest in ("recordings", "input") or meta.startswith("REC"):
        return "recording"
    if dest == "results":
        return "results"
    if dest == "source":
        return "folder"
    if dest == "manifest":
        return "results"
    if dest == "fix":
        return "fix"
    if dest == "bound":
        return "bound"
    if dest == "event":
        return "event"
    if dest == "input_range":
        return "range"
    if action.choices is not None:
        return "choice"
    if tname in ("float", "_positive"):
        return "float"
    if tname in ("int", "_count"):
        return "int"
    return "name"


def _value(data: st.DataObject, action: argparse.Action, kind: str, pool: _pool.Pool, *,
           hostile: bool = False) -> list[str]:
    draw = data.draw
    if hostile and kind in ("out", "name", "choice"):
        kind = {"out": "out", "name": "choice", "choice": "choice"}[kind]
    if kind == "model":
        return [draw(st.sampled_from(pool.models))]
    if kind == "recording":
        return [draw(st.sampled_from(pool.recordings))]
    if kind == "results":
        return [draw(st.sampled_from(pool.results))]
    if kind == "folder":
        return [draw(st.sampled_from(pool.folders))]
    if kind == "out":
        if draw(st.integers(0, 4)) == 0:
            return [draw(st.sampled_from(pool.odd_targets))]
        return [str(pool.fresh(draw(st.sampled_from(["out", "out.csv", "model.json", "res"]))))]
    if kind == "fix":
        return [draw(st.sampled_from(_pool.FIXES))]
    if kind == "bound":
        return [draw(st.sampled_from(_pool.BOUNDS))]
    if kind == "event":
        return [draw(st.sampled_from(_pool.EVENTS))]
    if kind == "range":
        return [draw(st.sampled_from(_pool.RANGES))]
    if kind == "choice":
        choices = [str(c) for c in (action.choices or [])]
        return [draw(st.sampled_from([*choices, "bogus"]))]
    if kind == "float":
        if hostile:
            return [draw(st.sampled_from(_pool.HOSTILE_FLOATS))]
        return [draw(st.one_of(st.sampled_from(_pool.FLOATS),
                               st.floats(allow_nan=False, width=64).map(repr)))]
    if kind == "int":
        return [draw(st.sampled_from(_pool.HOSTILE_INTS if hostile else _pool.INTS))]
    return [draw(st.sampled_from(_pool.NAMES))]


def _nargs(action: argparse.Action) -> int:
    n = action.nargs
    return n if isinstance(n, int) else 1


#: A valid run of each command (``{pool}`` is filled in); the fuzzer changes a few of its options.
BASE: dict[str, list[str]] = {
    "model": ["--params", "0.7333", "0.7", "0.2", "1.3667", "0.66667"],
    "simulate": ["--model", "{models}/paper.json", "--input", "{recordings}/step.csv", "--out", "{out}"],
    "fit": ["{recordings}/step.csv", "--quiet", "--out", "{out}"],
    "stability": ["{models}/paper.json"],
    "experiment": ["--trials", "1", "--duration", "8", "--rate", "20", "--quiet", "--out", "{out}"],
    "realize": ["{models}/paper.json", "--quiet", "--out", "{out}"],
    "report": ["{recordings}/step.csv", "--no-trials", "--quiet", "--out", "{out}"],
    "study": ["{root}/results.csv", "--no-plots", "--quiet", "--out", "{out}"],
    "batch": ["{recordings}", "--workers", "1", "--quiet", "--out", "{out}.csv"],
    "demo": ["--quick", "--quiet", "--out", "{out}"],
    "examples": ["--out", "{out}"],
    "export": ["{models}/paper.json", "--to", "octave", "--rate", "50", "--quiet", "--out", "{out}"],
    "compare": ["{recordings}/track.csv", "--time-col", "t", "--input-col", "e", "--output-col", "u",
                "--structures", "paper,precision", "--quiet", "--out", "{out}.json"],
    "frf": ["{recordings}/track.csv", "--time-col", "t", "--input-col", "e", "--output-col", "u",
            "--out", "{out}.json"],
}
#: Commands whose base run is too long for the suite: every example changes at least one option.
MUST_MUTATE = {"demo", "report", "realize", "experiment", "batch"}


def _base(name: str, pool: _pool.Pool) -> tuple[list[str], list[str]]:
    out = str(pool.fresh("out.csv" if name == "simulate" else "out.json" if name == "fit" else "out"))
    argv = [a.format(models=pool.root / "models", recordings=pool.root / "recordings", root=pool.root,
                     out=out) for a in BASE[name]]
    return argv, [out]


def _argv(data: st.DataObject, name: str, pool: _pool.Pool) -> tuple[list[str], list[str]]:
    """Draw one argument list for command ``name``: its base run with 0-3 options changed
    (a hostile or extreme value, or the option left out); return it and the output paths."""
    parser = PARSERS[name]
    base, outs = _base(name, pool)
    actions = all_actions = [a for a in parser._actions if not isinstance(a, argparse._HelpAction)]
    lo = 1 if name in MUST_MUTATE else 0
    if name in HOSTILE_ONLY:  # only numbers change, to values that must be refused
        actions = [a for a in actions if _kind(a) in ("float", "int")]
    chosen = data.draw(st.lists(st.sampled_from(actions), min_size=lo, max_size=3, unique_by=id))
    # the base as (action, values) pairs
    pairs: list[tuple[argparse.Action | None, list[str]]] = []
    by_opt = {o: a for a in all_actions for o in a.option_strings}
    positional = [a for a in all_actions if not a.option_strings]
    i = 0
    pos_i = 0
    while i < len(base):
        tok = base[i]
        if tok in by_opt:
            act = by_opt[tok]
            n = 0 if _kind(act) == "flag" else _nargs(act)
            pairs.append((act, base[i:i + 1 + n]))
            i += 1 + n
        else:
            act = positional[min(pos_i, len(positional) - 1)] if positional else None
            pairs.append((act, [tok]))
            pos_i += 1
            i += 1
    for action in chosen:
        kind = _kind(action)
        in_base = any(a is action for a, _ in pairs)
        pairs = [(a, v) for a, v in pairs if a is not action]
        if in_base and not action.required and data.draw(st.integers(0, 3)) == 0:
            continue  # left out
        if kind == "flag":
            pairs.append((action, [action.option_strings[0]]))
            continue
        count = data.draw(st.integers(1, 2)) if action.nargs in ("+", "*") else 1
        for _ in range(count):
            values = [v for _ in range(_nargs(action))
                      for v in _value(data, action, kind, pool, hostile=name in HOSTILE_ONLY)]
            if kind == "out":
                outs += values
            if action.option_strings:
                opt = action.option_strings[-1]
                pairs.append((action, [f"{opt}={values[0]}"] if len(values) == 1 else [opt, *values]))
            else:
                pairs.append((action, [v if not v.startswith("-") else f"./{v}" for v in values]))
    # positionals first (argparse takes `+` positionals greedily), then options
    ordered = [v for a, v in pairs if a is None or not a.option_strings]
    ordered += [v for a, v in pairs if a is not None and a.option_strings]
    return [name, *[t for vals in ordered for t in vals]], outs


def _case(name: str):  # type: ignore[no-untyped-def]
    examples, bound = COMMANDS[name]

    # no shrinking: each failure prints its whole command line already, and shrinking would
    # rerun slow commands many times
    @settings(max_examples=max(1, int(examples * SCALE)), deadline=None,
              suppress_health_check=list(HealthCheck), phases=NO_SHRINK)
    @given(data=st.data())
    def case(data: st.DataObject) -> None:
        pool = _pool.pool()
        argv, outs = _argv(data, name, pool)
        from pathlib import Path

        verdict = run(argv, bound_s=bound, outputs=[Path(o) for o in outs if o.startswith(str(pool.root))],
                      finished=FINISHED.get(name, (0,)))
        assert_clean(verdict)

    case.__name__ = f"test_fuzz_{name}"
    return case


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_fuzz_command(name: str) -> None:
    """Random and extreme option values for one command."""
    _case(name)()
