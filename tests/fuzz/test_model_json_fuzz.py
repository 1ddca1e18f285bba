"""Fuzz model JSON: its structure (any JSON value, nested forms, odd keys) and its numbers
(the edges of the float range, huge integers, non-finite literals, booleans, strings).

Each file goes through the API (``read_model``, ``read_transfer_model``: a model or the
project's error, never another exception) and through ``pilotmodel model --model`` (exit 0
with finite output, or exit 2 with one line).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pilotmodel.errors import PilotModelError
from pilotmodel.io import read_model, read_transfer_model

from ._harness import assert_clean, run

SCALE = float(os.environ.get("PILOTMODEL_FUZZ_SCALE", "1"))
SETTINGS = settings(max_examples=max(1, int(60 * SCALE)), deadline=None,
                    suppress_health_check=list(HealthCheck))

EDGE = [0.0, -0.0, 1.0, -1.0, 0.5, 0.7, 1e-300, -1e-300, 5e-324, 1e300, -1e300, 1.7976931348623157e308,
        2.2250738585072014e-308, 1e-9, 1e9, 0.66667]
NUMBERS = st.one_of(
    st.sampled_from(EDGE),
    st.floats(allow_nan=False, allow_infinity=False),
    st.integers(min_value=-(10 ** 30), max_value=10 ** 30),
    st.sampled_from([10 ** 400, -(10 ** 400), True, False, None, "1", "x", "nan", [], {}]),
)
KEYSETS = [("K", "T1", "T2", "T3", "tau"), ("A1", "A2", "A3", "A4", "tau"), ("k", "t1", "t2", "t3", "TAU"),
           ("K", "T1", "T2", "T3"), ("structure", "params")]


@st.composite
def model_documents(draw: st.DrawFn) -> object:
    keys = draw(st.sampled_from(KEYSETS))
    doc: dict[str, object] = {k: draw(NUMBERS) for k in keys if k not in ("structure", "params")}
    if "structure" in keys:
        doc["structure"] = draw(st.sampled_from(["paper", "coeffs", "precision", "gain-nm", "lead-nm",
                                                 "bogus", "", 3]))
        doc["params"] = {k: draw(NUMBERS) for k in draw(st.sampled_from(KEYSETS[:3]))}
    if draw(st.booleans()):
        doc[draw(st.sampled_from(["std", "ci95", "params", "coefficients", "num", "den", "x"]))] = \
            draw(st.one_of(NUMBERS, st.lists(NUMBERS, max_size=4), st.dictionaries(
                st.sampled_from(["K", "T1", "A1", "tau"]), NUMBERS, max_size=3)))
    wrap = draw(st.sampled_from(["plain", "plain", "list", "nested_params", "nested_coefficients"]))
    if wrap == "list":
        return [doc]
    if wrap.startswith("nested"):
        return {wrap.split("_")[1]: doc}
    return doc


def _text(doc: object, literal: str) -> str:
    text = json.dumps(doc, default=str)
    # a non-finite JSON literal or a deep nesting, spliced in where a number stood
    if literal and '"K": ' in text:
        text = text.replace('"K": ', f'"K": {literal}, "_": ', 1)
    return text


@SETTINGS
@given(doc=model_documents(), literal=st.sampled_from(["", "", "NaN", "Infinity", "-Infinity", "1e999",
                                                       "[" * 3000 + "]" * 3000, "1" + "0" * 5000]))
def test_model_json_api_and_cli(doc: object, literal: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.json"
        p.write_text(_text(doc, literal))
        for reader in (read_model, read_transfer_model):
            try:
                model = reader(p)
            except PilotModelError as exc:
                assert "\n" not in str(exc).strip()
            else:
                assert float(model.tau) >= 0.0
        assert_clean(run(["model", "--model", str(p), "--json"]))
