"""Deck text: sanitizing, structure, fake runner, writer (no ngspice needed)."""

from __future__ import annotations

import csv
import json
from xml.etree import ElementTree

import numpy as np
import pytest

from pilotmodel.circuits import (
    BOM_COLUMNS,
    Deck,
    FakeSpiceRunner,
    OpAmpModel,
    SynthesisSpec,
    TranSettings,
    VerificationSpec,
    design_deck,
    error_lines,
    in_series,
    ltspice_netlist,
    realize,
    sanitize_name,
    sanitize_title,
    synthesize,
    write_realization,
)
from pilotmodel.circuits.schematic import draw_schematic
from pilotmodel.circuits.target import RationalModel
from pilotmodel.circuits.verify import model_outputs
from pilotmodel.errors import ExternalToolError, ParameterError
from tests.conftest import PAPER_COEFFS as PAPER


def test_titles_cannot_inject_lines_or_commands() -> None:
    evil = 'x\n.control\nshell rm -rf ~\n.endc\r\n* `$(reboot)`; "quote"'
    s = sanitize_title(evil)
    assert "\n" not in s and "\r" not in s and "`" not in s and "$" not in s and '"' not in s
    d = synthesize(PAPER, SynthesisSpec(delay_order=2))
    t = np.array([0.0, 1.0, 2.0])
    deck = design_deck(
        d,
        opamp=OpAmpModel.named("TL072"),
        t=t,
        u=np.array([0.0, 1.0, 1.0]),
        tran=TranSettings(tstep=1e-2, tstop=2.0),
        title=evil,
    )
    lines = deck.text.splitlines()
    assert lines[0].startswith("* ")
    assert sum(ln.strip().lower() == ".control" for ln in lines) == 1
    assert not any(ln.lower().startswith("shell") for ln in lines)


@pytest.mark.parametrize("bad", ["a b", "x\n.tran", "../etc", "n-1", ""])
def test_node_names_are_checked(bad: str) -> None:
    with pytest.raises(ParameterError):
        sanitize_name(bad)


@pytest.mark.parametrize("bad", ["../x.txt", "/tmp/x", ".hidden", "-rf", "a b.txt", 'q".txt'])
def test_deck_file_names_are_checked(bad: str) -> None:
    with pytest.raises(ParameterError, match="file name"):
        Deck(text="* x\n.end\n", files={bad: ""})


def test_deck_structure() -> None:
    d = synthesize(PAPER, SynthesisSpec(delay_order=2))
    t = np.linspace(0, 5, 251)
    deck = design_deck(
        d, opamp=OpAmpModel.named("TL072"), t=t, u=np.ones_like(t), tran=TranSettings(tstep=2e-3, tstop=5.0)
    )
    text = deck.text
    assert text.endswith(".end\n")
    assert ".global vcc vee" in text and ".subckt pilot_arc in out" in text and ".include input.pwl" in text
    assert "quit 0\n.endc" in text
    assert set(deck.files) == {"input.pwl"} and deck.outputs == ("tran.txt", "ac.txt")
    assert deck.files["input.pwl"].count("\n+ ") == t.size + 1  # one line per sample and "+ )"
    assert "Meg" not in text and " 1M" not in text  # values are plain numbers (SPICE 'M' is milli)


def test_error_lines_are_found() -> None:
    log = "Circuit: x\nError: unknown subckt: foo\nwarning: something\nNote: all fine\n"
    assert error_lines(log) == ["Error: unknown subckt: foo"]
    assert error_lines("doAnalyses: TRAN:  Timestep too small\n")


def _perfect_circuit(deck: Deck) -> dict[str, str]:
    """A fake ngspice that answers as a perfect circuit would: the exact rational model.

    Everything it needs comes from the deck's values (its design, input samples and analyses),
    as a mock transport's handler reads a parsed request.
    """
    spec = deck.spec
    assert spec is not None and spec.kind == "circuit"
    out: dict[str, str] = {}
    if spec.tran is not None:
        g = spec.grid()
        ug = np.interp(g, spec.t, spec.u)
        y = model_outputs(spec.design, g, ug)["rational"]
        rows = (f"{a} {b} {c}" for a, b, c in zip(g, ug, y, strict=True))
        out["tran.txt"] = "time v(in) v(out)\n" + "\n".join(rows)
    if spec.ac is not None:
        f = np.logspace(np.log10(spec.ac[0]), np.log10(spec.ac[1]), 201)
        num, den = spec.design.target_transfer()
        hh = np.polyval(num, 2j * np.pi * f) / np.polyval(den, 2j * np.pi * f)
        out["ac.txt"] = "frequency hre him\n" + "\n".join(
            f"{a} {b.real} {b.imag}" for a, b in zip(f, hh, strict=True)
        )
    return out


def test_decks_carry_what_they_simulate_as_values() -> None:
    d = synthesize(PAPER, SynthesisSpec(delay_order=2))
    t = np.linspace(2.0, 7.0, 251)  # any start: the deck's input starts at 0
    u = np.where(t >= 3.0, 1.0, 0.0)
    tran = TranSettings(tstep=1e-2, tstop=5.0)
    deck = design_deck(d, opamp=OpAmpModel.named("LM358", kind="single-pole"), t=t, u=u, tran=tran, ac=None)
    spec = deck.spec
    assert spec is not None and spec.kind == "circuit" and spec.design is d and spec.ac is None
    assert spec.opamp is not None and (spec.opamp.name, spec.opamp.kind) == ("LM358", "single-pole")
    np.testing.assert_array_equal(spec.t, t - 2.0)
    np.testing.assert_array_equal(spec.u, u)
    assert spec.grid()[-1] == pytest.approx(5.0) and spec.grid().size == 501
    # the same samples as the PWL file the deck reads
    lines = deck.files["input.pwl"].splitlines()
    rows = [ln.split() for ln in lines if ln.startswith("+ ") and len(ln.split()) == 3]
    np.testing.assert_allclose([float(r[1]) for r in rows], spec.t, atol=1e-11)
    np.testing.assert_allclose([float(r[2]) for r in rows], spec.u, atol=1e-11)


def test_realize_with_a_fake_runner_and_the_writer(tmp_path) -> None:  # type: ignore[no-untyped-def]
    fake = FakeSpiceRunner(respond=_perfect_circuit)
    spec = SynthesisSpec(delay_order=2)
    r = realize(PAPER, spec, runner=fake, verification=VerificationSpec(laplace=False))
    assert len(fake.calls) == 1 and fake.calls[0].spec is not None and fake.calls[0].spec.design is r.design
    s = r.summary()
    assert s["spice"]["nrmse_vs_rational"] < 1e-3  # the fake is the rational model itself
    assert 0.01 < s["spice"]["nrmse_vs_exact"] < 0.1
    assert s["spice"]["ac"]["max_rel_dev_vs_rational"] < 1e-9
    files = write_realization(tmp_path, r)
    assert {"circuit.cir", "input.pwl", "bom.csv", "summary.json"} <= set(files)
    with open(tmp_path / "bom.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0].keys()) == BOM_COLUMNS
    for row in rows:
        if row["reference"].startswith(("R", "C")):
            v = row["value"]
            mult = {"k": 1e3, "M": 1e6, "n": 1e-9, "u": 1e-6, "p": 1e-12, "m": 1e-3}
            x = float(v[:-1]) * mult[v[-1]] if v[-1] in mult else float(v)
            assert in_series(x, row["series"], rel=0.005), row
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "nrmse_vs_rational" in summary["spice"] and "nrmse_vs_exact" in summary["spice"]
    assert not list(tmp_path.glob(".*.tmp"))


def test_fake_runner_reports_missing_outputs() -> None:
    fake = FakeSpiceRunner(respond=lambda deck: {})
    with pytest.raises(ExternalToolError, match=r"tran\.txt"):
        fake.run(Deck(text="* x\n.end\n", outputs=("tran.txt",)))


def _netlist_parts(deck_text: str) -> dict[str, tuple[str, ...]]:
    """Part reference -> nodes, from the pilot_arc subcircuit of a deck (R, C lines and X<ref> op-amps)."""
    body = deck_text.split(".subckt pilot_arc", 1)[1].split(".ends pilot_arc", 1)[0]
    parts = {}
    for line in body.splitlines()[1:]:
        tok = line.split()
        if not tok or tok[0].startswith("*"):
            continue
        ref = tok[0][1:] if tok[0].startswith("X") else tok[0]
        parts[ref] = tuple(tok[1:4] if tok[0].startswith("X") else tok[1:3])
    return parts


@pytest.mark.parametrize("topology", ["paper", "state-variable", "cascade"])
def test_schematic_draws_every_part_of_the_netlist_with_its_value(topology: str) -> None:
    from pilotmodel.circuits.eseries import format_value

    model = PAPER if topology != "cascade" else RationalModel(
        num=np.polymul([0.5, 1.0], [1.0, 2.0, 50.0]), den=np.polymul([1.0, 1.0], [1.0, 3.6, 144.0]), tau=0.15)
    d = synthesize(model, SynthesisSpec(topology=topology, delay_order=2))
    t = np.linspace(0.0, 2.0, 11)
    deck = design_deck(d, opamp=OpAmpModel.named("TL072"), t=t, u=np.ones_like(t),
                       tran=TranSettings(tstep=1e-2, tstop=2.0), ac=None)
    netlist = _netlist_parts(deck.text)
    assert len(netlist) == len(d.parts)
    svg = draw_schematic(d, opamp_name="TL072")
    root = ElementTree.fromstring(svg)  # well-formed XML whose root is an <svg> element
    assert root.tag.rsplit("}", 1)[-1] == "svg"
    texts = ["".join(el.itertext()).strip() for el in root.iter() if el.tag.rsplit("}", 1)[-1] == "text"]
    labelled = [x.split()[0] for x in texts if x.split() and x.split()[0] in netlist]
    # one labelled element per part of the netlist, no part twice, nothing that is not in the netlist
    assert sorted(labelled) == sorted(netlist)
    by_ref = {x.split()[0]: x for x in texts if x.split() and x.split()[0] in netlist}
    for p in d.parts:
        want = "TL072" if p.kind == "OPAMP" else format_value(p.value) + ("Ω" if p.kind == "R" else "F")
        assert by_ref[p.ref] == f"{p.ref} {want}", p.ref
    # every node of the netlist is a labelled bus (the wiring is drawn node by node)
    nodes = {n for ns in netlist.values() for n in ns}
    assert nodes <= set(texts)


def test_ltspice_netlist_carries_its_input_file() -> None:
    d = synthesize(PAPER, SynthesisSpec(delay_order=2))
    t = np.linspace(0.0, 2.0, 11)
    deck = ltspice_netlist(d, opamp=OpAmpModel.named("TL072"), t=t, u=np.ones_like(t),
                           tran=TranSettings(tstep=1e-2, tstop=2.0))
    assert deck.name == "circuit_ltspice.net"  # not *.cir: ngspice batch runs of *.cir skip it
    assert "PWL file=input_ltspice.txt" in deck.text and ".control" not in deck.text
    assert deck.files["input_ltspice.txt"].count("\n") == t.size
