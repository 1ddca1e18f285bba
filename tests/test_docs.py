"""The documentation's own machinery: every public name gets an API entry, the build stays offline.

The site itself is built by ``make docs`` (warnings are errors, the gallery examples run);
these checks are the cheap part that can fail without a build.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EXAMPLES = ROOT / "examples"


def _apigen():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("_apigen", DOCS / "_apigen.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["_apigen"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def api_pages(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    out = tmp_path_factory.mktemp("docs")
    paths = _apigen().write_api(out)
    return {p.stem: p.read_text(encoding="utf-8") for p in paths}


def test_every_public_name_has_an_entry(api_pages: dict[str, str]) -> None:
    apigen = _apigen()
    namespaces = [name for name, _ in apigen.namespaces()]
    # The curated API and the subpackages that the issue of the reference names are all there.
    for required in ("pilotmodel", "pilotmodel.model", "pilotmodel.identify", "pilotmodel.circuits",
                     "pilotmodel.report", "pilotmodel.studies", "pilotmodel.simulation", "pilotmodel.io",
                     "pilotmodel.flightsim"):
        assert required in namespaces
    for ns in namespaces:
        page = api_pages[ns.replace(".", "_")]
        entries = set(re.findall(r"^   (\w+)$", page, flags=re.M))          # autosummary rows
        entries |= set(re.findall(r"^\.\. py:data:: (\w+)$", page, flags=re.M))
        entries |= set(re.findall(rf"``{re.escape(ns)}\.(\w+)``", page))    # linked to their home
        module = importlib.import_module(ns)
        missing = [n for n in module.__all__ if not n.startswith("__") and n not in entries]
        assert not missing, f"{ns}: no API entry for {missing}"
        assert page.splitlines()[0].startswith(f"``{ns}``: ")


def test_reexported_objects_link_to_one_home(api_pages: dict[str, str]) -> None:
    # pilotmodel.fit is identify's fit: described under pilotmodel.identify, linked from the top.
    top = api_pages["pilotmodel"]
    assert "   * - ``pilotmodel.fit``\n     - :py:obj:`pilotmodel.identify.fit`" in top
    aliases = _apigen().top_level_aliases()
    assert aliases["pilotmodel.FitResult"] == "pilotmodel.identify.FitResult"
    assert aliases["pilotmodel.realize_circuit"] == "pilotmodel.circuits.realize"
    assert "   fit\n" in api_pages["pilotmodel_identify"]


def test_build_is_offline() -> None:
    conf = (DOCS / "conf.py").read_text(encoding="utf-8")
    tree = ast.parse(conf)
    names = {t.id: node.value for node in tree.body if isinstance(node, ast.Assign)
             for t in node.targets if isinstance(t, ast.Name)}
    extensions = ast.literal_eval(names["extensions"])
    assert "sphinx.ext.intersphinx" not in extensions       # no inventories fetched
    assert "sphinx-mathjax-offline" in extensions            # MathJax from _static, not a CDN
    gallery = names["sphinx_gallery_conf"]
    keys = {k.value: v for k, v in zip(gallery.keys, gallery.values, strict=True)}  # type: ignore[attr-defined]
    assert ast.literal_eval(keys["write_computation_times"]) is False  # its tables load a CDN


def test_gallery_has_the_four_examples() -> None:
    scripts = sorted(p.name for p in EXAMPLES.glob("plot_*.py"))
    for name in ("plot_paper_model.py", "plot_fit_recording.py", "plot_circuit_ngspice.py",
                 "plot_batch_study.py"):
        assert name in scripts
    for name in scripts:
        text = (EXAMPLES / name).read_text(encoding="utf-8")
        doc = ast.get_docstring(ast.parse(text))
        assert doc, f"{name}: a gallery script starts with a docstring (its title)"
        title, underline = doc.splitlines()[:2]
        assert set(underline) == {"="} and len(underline) >= len(title), name
        assert "plt.show()" not in text and "matplotlib.use(" not in text, name


def test_guide_pages_are_in_the_toctree() -> None:
    index = (DOCS / "guide" / "index.rst").read_text(encoding="utf-8")
    pages = {p.stem for p in (DOCS / "guide").glob("*.rst")} - {"index"}
    listed = set(re.findall(r"^   (\w+)$", index, flags=re.M))
    assert pages == listed
    assert {"model", "simulation", "identification", "circuits", "flighttests", "reports",
            "studies"} <= pages


def test_bar_escaping_keeps_code_and_math() -> None:
    spec = importlib.util.spec_from_file_location("docs_conf_bars", DOCS / "conf.py")
    assert spec is not None
    source = (DOCS / "conf.py").read_text(encoding="utf-8")
    fn_src = source[source.index("_CODE = re.compile"):source.index("#: ``pilotmodel.<name>``")]
    namespace: dict[str, object] = {"re": re, "Any": object}
    exec(compile(fn_src, "conf.py", "exec"), namespace)
    escape = namespace["_escape_bars"]
    lines = ["all-pass (|P(j w)| = 1)", "code ``|x|`` and :math:`|y|` stay", "| a table row |",
             "Example::", "", "    |literal|", "after"]
    escape(None, "function", "f", None, None, lines)  # type: ignore[operator]
    assert lines == ["all-pass (\\|P(j w)\\| = 1)", "code ``|x|`` and :math:`|y|` stay", "| a table row |",
                     "Example::", "", "    |literal|", "after"]
