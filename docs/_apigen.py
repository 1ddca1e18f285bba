"""Write the API reference pages from the packages' ``__all__`` lists (run by conf.py).

The reference is generated, not hand-listed, so a name added to or removed from an ``__all__``
shows up (or disappears) on the next build without anyone editing the docs.
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

#: The documented namespaces, in reading order: the top-level curated API, then each
#: subpackage and public module that declares its own ``__all__``.
NAMESPACES: tuple[tuple[str, str], ...] = (
    ("pilotmodel", "The curated top-level API"),
    ("pilotmodel.model", "Model forms and responses"),
    ("pilotmodel.signals", "Recordings and time responses"),
    ("pilotmodel.errors", "Errors and warnings"),
    ("pilotmodel.delay", "Rational delay approximations"),
    ("pilotmodel.simulation", "Simulation and state-space realizations"),
    ("pilotmodel.io", "Reading and writing files"),
    ("pilotmodel.identify", "Identification"),
    ("pilotmodel.circuits", "Analog circuits"),
    ("pilotmodel.flightsim", "Flight tests"),
    ("pilotmodel.report", "Reports"),
    ("pilotmodel.studies", "Studies"),
)


def public_names(module_name: str) -> list[str]:
    """The names a namespace exports (its ``__all__``), sorted, dunders left out."""
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None)
    if names is None:
        raise RuntimeError(f"{module_name} has no __all__")
    return sorted(n for n in names if not (n.startswith("__") and n.endswith("__")))


def _kind(obj: object) -> str:
    if inspect.isclass(obj):
        return "classes"
    if callable(obj) and not hasattr(obj, "__origin__"):
        return "functions"
    return "data"


def namespace_page(module_name: str, title: str) -> str:
    """The reST of one namespace's reference page."""
    module = importlib.import_module(module_name)
    groups: dict[str, list[str]] = {"classes": [], "functions": [], "data": []}
    for name in public_names(module_name):
        groups[_kind(getattr(module, name))].append(name)
    heading = f"``{module_name}``: {title}"
    lines = [heading, "=" * len(heading), "", f".. automodule:: {module_name}", "   :no-members:",
             "   :no-index:", "", f".. currentmodule:: {module_name}", ""]
    for group, names in groups.items():
        if not names:
            continue
        lines += [group.capitalize(), "-" * len(group), "", ".. autosummary::", "   :toctree: generated/",
                  ""]
        lines += [f"   {n}" for n in names] + [""]
    return "\n".join(lines)


def home_of(name: str) -> str | None:
    """The subpackage namespace that also exports ``pilotmodel.<name>`` (the same object), if any."""
    obj = getattr(importlib.import_module("pilotmodel"), name)
    for module_name, _ in NAMESPACES[1:]:
        module = importlib.import_module(module_name)
        for other in public_names(module_name):
            if getattr(module, other) is obj:
                return f"{module_name}.{other}"
    return None


def top_level_page() -> str:
    """The top-level page: each name links to its entry under the subpackage that holds it.

    Documenting an object once, under its subpackage, keeps one description per object (Sphinx
    refuses two).  A name that no subpackage exports gets its own entry here.
    """
    heading = "``pilotmodel``: the curated top-level API"
    lines = [heading, "=" * len(heading), "", ".. automodule:: pilotmodel", "   :no-members:",
             "   :no-index:", "", ".. currentmodule:: pilotmodel", "",
             "Everything below is importable as ``pilotmodel.<name>``; the heavier layers",
             "(identification, circuits, flight tests, reports, studies) load on first use.", "",
             ".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
             "   * - name", "     - documented as"]
    own = []
    for name in public_names("pilotmodel"):
        home = home_of(name)
        if home is None:
            own.append(name)
            continue
        lines += [f"   * - ``pilotmodel.{name}``", f"     - :py:obj:`{home}`"]
    lines.append("")
    if own:
        lines += ["Defined here", "------------", "", ".. autosummary::", "   :toctree: generated/", ""]
        lines += [f"   {n}" for n in own] + [""]
    return "\n".join(lines)


def write_api(docs_dir: Path) -> list[Path]:
    """Write ``api/index.rst`` and one page per namespace under ``docs_dir``; return the paths."""
    api = docs_dir / "api"
    api.mkdir(exist_ok=True)
    written = []
    toc = []
    for module_name, title in NAMESPACES:
        stem = module_name.replace(".", "_")
        path = api / f"{stem}.rst"
        text = top_level_page() if module_name == "pilotmodel" else namespace_page(module_name, title)
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        written.append(path)
        toc.append(f"   {stem}")
    index = api / "index.rst"
    text = "\n".join(["API reference", "=============", "",
                      "Every public object: the names in ``pilotmodel.__all__`` and in each",
                      "subpackage's ``__all__``.  The same object may be listed under the top level",
                      "and under its subpackage.", "", ".. toctree::", "   :maxdepth: 1", "", *toc, ""])
    if not index.exists() or index.read_text(encoding="utf-8") != text:
        index.write_text(text, encoding="utf-8")
    written.append(index)
    return written
