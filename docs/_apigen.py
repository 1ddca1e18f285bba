"""Write the API reference pages from the packages' ``__all__`` lists (run by conf.py).

The reference is generated, not hand-listed, so a name added to or removed from an ``__all__``
shows up (or disappears) on the next build without anyone editing the docs.
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

#: Titles of the documented namespaces, in reading order.  Every public top-level module or
#: subpackage with an ``__all__`` is documented (see :func:`namespaces`); one missing here
#: comes after these, titled by the first line of its docstring.
TITLES: dict[str, str] = {
    "pilotmodel": "The curated top-level API",
    "pilotmodel.model": "Model forms, structures and responses",
    "pilotmodel.signals": "Recordings and time responses",
    "pilotmodel.errors": "Errors and warnings",
    "pilotmodel.allpass": "Rational approximations of the delay",
    "pilotmodel.delay": "Choosing a delay approximation",
    "pilotmodel.simulation": "Simulation and state-space realizations",
    "pilotmodel.io": "Reading and writing files",
    "pilotmodel.identify": "Identification",
    "pilotmodel.circuits": "Analog circuits",
    "pilotmodel.flightsim": "Flight tests",
    "pilotmodel.report": "Reports",
    "pilotmodel.studies": "Studies",
    "pilotmodel.export": "Export",
    "pilotmodel.xplane": "X-Plane",
    "pilotmodel.demo": "The whole chain in one call",
    "pilotmodel.progress": "Progress reporting",
}

#: Not part of the library's API: the command line is documented by ``pilotmodel --help``.
SKIP = frozenset({"pilotmodel.cli", "pilotmodel.__main__"})


def namespaces() -> tuple[tuple[str, str], ...]:
    """(module, title) of every documented namespace: the top level, then each public module or
    subpackage of ``pilotmodel`` (no leading underscore) that declares ``__all__``."""
    import pkgutil

    import pilotmodel

    found = []
    for info in pkgutil.iter_modules(pilotmodel.__path__, prefix="pilotmodel."):
        short = info.name.rsplit(".", 1)[1]
        if short.startswith("_") or info.name in SKIP:
            continue
        module = importlib.import_module(info.name)
        if getattr(module, "__all__", None):
            found.append(info.name)
    order = list(TITLES)
    found.sort(key=lambda n: (order.index(n) if n in order else len(order), n))
    out = [("pilotmodel", TITLES["pilotmodel"])]
    for name in found:
        doc = (importlib.import_module(name).__doc__ or name).strip().splitlines()[0].rstrip(".")
        out.append((name, TITLES.get(name, doc)))
    return tuple(out)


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


def homes() -> dict[int, str]:
    """Where each class or function exported by a subpackage or module is documented.

    Sphinx keeps one description per object, so an object exported by several namespaces is
    described once: in the namespace that defines it (the longest one that prefixes its
    ``__module__``), or else the first that exports it; the others link there.
    """
    best: dict[int, tuple[int, str]] = {}
    for module_name, _ in namespaces()[1:]:
        module = importlib.import_module(module_name)
        for name in public_names(module_name):
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            owner = getattr(obj, "__module__", "") or ""
            score = len(module_name) if owner == module_name or owner.startswith(module_name + ".") else 0
            if id(obj) not in best or score > best[id(obj)][0]:
                best[id(obj)] = (score, f"{module_name}.{name}")
    return {k: v for k, (_, v) in best.items()}


def namespace_page(module_name: str, title: str, home: dict[int, str]) -> str:
    """The reST of one namespace's reference page."""
    module = importlib.import_module(module_name)
    groups: dict[str, list[str]] = {"classes": [], "functions": [], "data": []}
    elsewhere: list[tuple[str, str]] = []
    for name in public_names(module_name):
        obj = getattr(module, name)
        where = home.get(id(obj))
        if where is not None and where != f"{module_name}.{name}":
            elsewhere.append((name, where))
            continue
        groups[_kind(obj)].append(name)
    heading = f"``{module_name}``: {title}"
    lines = [heading, "=" * len(heading), "", f".. automodule:: {module_name}", "   :no-members:",
             "", f".. currentmodule:: {module_name}", ""]
    for group, names in groups.items():
        if not names:
            continue
        lines += [group.capitalize(), "-" * len(group), ""]
        if group == "data":
            for n in names:
                lines += _data_entry(module_name, n)
            continue
        lines += [".. autosummary::", "   :toctree: generated/", ""]
        lines += [f"   {n}" for n in names] + [""]
    if elsewhere:
        lines += ["Also exported here", "------------------", ""]
        lines += [f"* ``{module_name}.{n}``: :py:obj:`{w}`" for n, w in elsewhere] + [""]
    return "\n".join(lines)


def _attr_doc(module_name: str, name: str) -> list[str]:
    """The ``#:`` comment above ``name``'s assignment in the module or a submodule that holds the
    same object (a constant re-exported by a package is commented where it is defined)."""
    import pkgutil

    from sphinx.pycode import ModuleAnalyzer

    module = importlib.import_module(module_name)
    obj = getattr(module, name)
    candidates = [module_name]
    if hasattr(module, "__path__"):
        candidates += [m.name for m in pkgutil.walk_packages(module.__path__, prefix=module_name + ".")]
    for cand in candidates:
        try:
            sub = importlib.import_module(cand)
            docs = ModuleAnalyzer.for_module(cand).find_attr_docs()
        except Exception:  # a module without source (or that fails to import): skip it
            continue
        lines = docs.get(("", name))
        if lines and getattr(sub, name, None) is obj:
            return [ln for ln in lines if ln.strip()]
    return []


def _data_entry(module_name: str, name: str) -> list[str]:
    """A ``py:data`` entry: the value (shortened) and the constant's ``#:`` comment."""
    value = repr(getattr(importlib.import_module(module_name), name))
    value = " ".join(value.split())
    if len(value) > 160:
        value = value[:157] + "..."
    out = [f".. py:data:: {name}", f"   :value: {value}", ""]
    out += [f"   {ln}" for ln in _attr_doc(module_name, name)]
    return [*out, ""]


def home_of(name: str, home: dict[int, str]) -> str | None:
    """Where ``pilotmodel.<name>`` is documented: its object's home, or the first namespace
    that exports the same object; None when no subpackage or module exports it."""
    obj = getattr(importlib.import_module("pilotmodel"), name)
    if id(obj) in home:
        return home[id(obj)]
    for module_name, _ in namespaces()[1:]:
        module = importlib.import_module(module_name)
        for other in public_names(module_name):
            if getattr(module, other) is obj:
                return f"{module_name}.{other}"
    return None


def top_level_page(home: dict[int, str]) -> str:
    """The top-level page: each name links to its entry under the subpackage that holds it.

    A name that no subpackage exports gets its own entry here.
    """
    heading = f"``pilotmodel``: {TITLES['pilotmodel'][0].lower()}{TITLES['pilotmodel'][1:]}"
    lines = [heading, "=" * len(heading), "", ".. automodule:: pilotmodel", "   :no-members:",
             "", ".. currentmodule:: pilotmodel", "",
             "Everything below is importable as ``pilotmodel.<name>``; the heavier layers",
             "(identification, circuits, flight tests, reports, studies) load on first use.", "",
             ".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
             "   * - name", "     - documented as"]
    own = []
    for name in public_names("pilotmodel"):
        where = home_of(name, home)
        if where is None:
            own.append(name)
            continue
        lines += [f"   * - ``pilotmodel.{name}``", f"     - :py:obj:`{where}`"]
    lines.append("")
    if own:
        lines += ["Defined here", "------------", "", ".. autosummary::", "   :toctree: generated/", ""]
        lines += [f"   {n}" for n in own] + [""]
    return "\n".join(lines)


def top_level_aliases() -> dict[str, str]:
    """``pilotmodel.<name>`` -> the qualified name it is documented under, for every name of
    ``pilotmodel.__all__`` that a subpackage or module also exports."""
    home = homes()
    out = {}
    for name in public_names("pilotmodel"):
        where = home_of(name, home)
        if where is not None:
            out[f"pilotmodel.{name}"] = where
    return out


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def write_api(docs_dir: Path) -> list[Path]:
    """Write ``api/index.rst`` and one page per namespace under ``docs_dir``; return the paths."""
    api = docs_dir / "api"
    api.mkdir(exist_ok=True)
    home = homes()
    written = []
    toc = []
    for module_name, title in namespaces():
        stem = module_name.replace(".", "_")
        path = api / f"{stem}.rst"
        _write(path, top_level_page(home) if module_name == "pilotmodel"
               else namespace_page(module_name, title, home))
        written.append(path)
        toc.append(f"   {stem}")
    # Stubs of names no longer listed (renamed, moved, now linked to another home) would be
    # pages outside every toctree: remove them.
    listed = set()
    for path in written:
        block = False
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.startswith(".. currentmodule:: "):
                current = line.split()[-1]
            if line.startswith(".. autosummary::"):
                block = True
            elif block and line.startswith("   ") and not line.strip().startswith(":"):
                listed.add(f"{current}.{line.strip()}")
            elif block and line and not line.startswith(" "):
                block = False
    generated = api / "generated"
    if generated.is_dir():
        for stub in generated.glob("*.rst"):
            if stub.stem not in listed:
                stub.unlink()
    index = api / "index.rst"
    _write(index, "\n".join(["API reference", "=============", "",
                             "Every public object: the names in ``pilotmodel.__all__`` and in the",
                             "``__all__`` of each subpackage and public module.  An object that several",
                             "namespaces export is described once and linked from the others.", "",
                             ".. toctree::", "   :maxdepth: 1", "", *toc, ""]))
    written.append(index)
    return written
