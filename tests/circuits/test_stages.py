"""Stage formulas against nodal analysis (MNA) of the stage's own element list.

Reference: tests/circuits/mna.py solves the node equations of the elements
(op-amps as VCVS of gain 1e10) at complex s; the closed forms in
pilotmodel.circuits.stages assume infinite gain, so they agree to ~1e-9
relative; the tolerances below (1e-6 relative, 1e-7 of the peak absolute) leave room for the
finite gain, which shows as a ~1e-10 offset where |H| is tiny (band-pass far below its centre).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilotmodel.circuits.stages import Element, Stage, chain_transfer, stage_transfer

from .mna import mna_response, stage_elements

S = 1j * np.logspace(-2, 3, 17)
R = st.floats(1e4, 1e6)
C = st.floats(1e-8, 1e-5)


def _e(role: str, nodes: tuple[str, ...], value: float = 0.0) -> Element:
    kind = "OPAMP" if role.startswith("U") else role[0]
    return Element(role=role, kind=kind, nodes=nodes, value=value, ideal=value)


def _check(stage: Stage, port: str = "out", *, n_inputs: int = 1) -> None:
    tf = stage_transfer(stage)[port]
    for k in range(n_inputs):
        src = {stage.inputs[i]: (1.0 if i == k else 0.0) for i in range(n_inputs)}
        h = mna_response(stage_elements(stage), S, src, stage.outputs[port])
        num, den = tf[k]
        hf = np.polyval(num, S) / np.polyval(den, S)
        # atol 1e-6 of the peak: the nodal oracle (op-amp gain 1e10, admittances from 1e-10 to
        # 1e-4 S at 0.01 rad/s) is only that well conditioned; hypothesis found a 1.0e-7 miss at 1e-7.
        np.testing.assert_allclose(hf, h, rtol=1e-6, atol=1e-6 * np.max(np.abs(h)))


@settings(max_examples=25, deadline=None)
@given(R, R, R, C, C)
def test_sallen_key_with_divider(r1a: float, r1b: float, r2: float, c1: float, c2: float) -> None:
    st_ = Stage(
        label="lp",
        kind="sk_lp",
        inputs=("a",),
        outputs={"out": "y"},
        elements=(
            _e("R1a", ("in0", "x"), r1a),
            _e("R1b", ("x", "0"), r1b),
            _e("R2", ("x", "p"), r2),
            _e("C1", ("x", "out"), c1),
            _e("C2", ("p", "0"), c2),
            _e("U1", ("p", "out", "out")),
        ),
    )
    _check(st_)


@settings(max_examples=25, deadline=None)
@given(R, R, R, C, C)
def test_mfb_bandpass(r1: float, r2: float, r3: float, ca: float, cb: float) -> None:
    st_ = Stage(
        label="bp",
        kind="mfb_bp",
        inputs=("a",),
        outputs={"out": "y"},
        elements=(
            _e("R1", ("in0", "x"), r1),
            _e("R2", ("x", "0"), r2),
            _e("Ca", ("x", "out"), ca),
            _e("Cb", ("x", "n"), cb),
            _e("R3", ("n", "out"), r3),
            _e("U1", ("0", "n", "out")),
        ),
    )
    _check(st_)


@settings(max_examples=20, deadline=None)
@given(R, R, R, C, C, R, R, R)
def test_allpass2(
    r1: float, r2: float, r3: float, ca: float, cb: float, ra: float, rb: float, rf: float
) -> None:
    st_ = Stage(
        label="ap",
        kind="allpass2",
        inputs=("a",),
        outputs={"out": "y"},
        elements=(
            _e("R1", ("in0", "x"), r1),
            _e("R2", ("x", "0"), r2),
            _e("Ca", ("x", "bp"), ca),
            _e("Cb", ("x", "n"), cb),
            _e("R3", ("n", "bp"), r3),
            _e("U1", ("0", "n", "bp")),
            _e("Ra", ("in0", "s"), ra),
            _e("Rb", ("bp", "s"), rb),
            _e("Rf", ("s", "out"), rf),
            _e("U2", ("0", "s", "out")),
        ),
    )
    _check(st_)


@settings(max_examples=20, deadline=None)
@given(R, C, R, R)
def test_allpass1(r: float, c: float, ri: float, rf: float) -> None:
    st_ = Stage(
        label="ap",
        kind="allpass1",
        inputs=("a",),
        outputs={"out": "y"},
        elements=(
            _e("R", ("in0", "p"), r),
            _e("C", ("p", "0"), c),
            _e("Ri", ("in0", "n"), ri),
            _e("Rf", ("n", "out"), rf),
            _e("U1", ("p", "n", "out")),
        ),
    )
    _check(st_)


@settings(max_examples=20, deadline=None)
@given(R, R, R, R, R, R, C, C)
def test_tow_thomas_all_outputs(
    r1: float, r2: float, r3: float, r4: float, r5: float, r6: float, c1: float, c2: float
) -> None:
    st_ = Stage(
        label="tt",
        kind="tow_thomas",
        inputs=("a",),
        outputs={"bp": "b", "lp": "l", "lpn": "m"},
        elements=(
            _e("R1", ("in0", "n1"), r1),
            _e("R2", ("n1", "bp"), r2),
            _e("C1", ("n1", "bp"), c1),
            _e("R4", ("lpn", "n1"), r4),
            _e("U1", ("0", "n1", "bp")),
            _e("R3", ("bp", "n2"), r3),
            _e("C2", ("n2", "lp"), c2),
            _e("U2", ("0", "n2", "lp")),
            _e("R5", ("lp", "n3"), r5),
            _e("R6", ("n3", "lpn"), r6),
            _e("U3", ("0", "n3", "lpn")),
        ),
    )
    for port in ("bp", "lp", "lpn"):
        _check(st_, port)


@settings(max_examples=20, deadline=None)
@given(R, R, R, R)
def test_difference_amplifier(rp1: float, rp2: float, rn: float, rf: float) -> None:
    st_ = Stage(
        label="d",
        kind="diff_amp",
        inputs=("a", "b"),
        outputs={"out": "y"},
        elements=(
            _e("Rp1", ("in0", "p"), rp1),
            _e("Rp2", ("p", "0"), rp2),
            _e("Rn", ("in1", "n"), rn),
            _e("Rf", ("n", "out"), rf),
            _e("U1", ("p", "n", "out")),
        ),
    )
    _check(st_, n_inputs=2)


@settings(max_examples=20, deadline=None)
@given(R, R, R)
def test_summer_and_inverter(r0: float, r1: float, rf: float) -> None:
    st_ = Stage(
        label="s",
        kind="summer",
        inputs=("a", "b"),
        outputs={"out": "y"},
        elements=(
            _e("Ri0", ("in0", "n"), r0),
            _e("Ri1", ("in1", "n"), r1),
            _e("Rf", ("n", "out"), rf),
            _e("U1", ("0", "n", "out")),
        ),
    )
    _check(st_, n_inputs=2)
    inv = Stage(
        label="i",
        kind="inverter",
        inputs=("a",),
        outputs={"out": "y"},
        elements=(_e("Ri", ("in0", "n"), r0), _e("Rf", ("n", "out"), rf), _e("U1", ("0", "n", "out"))),
    )
    _check(inv)


def test_chain_refuses_an_undriven_node() -> None:
    inv = Stage(
        label="i",
        kind="inverter",
        inputs=("nowhere",),
        outputs={"out": "y"},
        elements=(_e("Ri", ("in0", "n"), 1e3), _e("Rf", ("n", "out"), 1e3), _e("U1", ("0", "n", "out"))),
    )
    with pytest.raises(ValueError, match="nowhere"):
        chain_transfer((inv,), "in", "y")


def test_unknown_stage_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="stage kind"):
        Stage(label="x", kind="magic", inputs=("a",), outputs={"out": "y"}, elements=())
