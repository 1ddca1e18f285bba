"""Sphinx configuration of the pilotmodel documentation (``make docs``).

The build is offline: no intersphinx inventories are fetched, the gallery examples run on this
machine, and the API pages are generated from the packages' ``__all__`` lists.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("MPLBACKEND", "Agg")
# The fits and simulations run on small matrices: one BLAS thread each is fastest.
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

from _apigen import top_level_aliases, write_api  # noqa: E402

import pilotmodel  # noqa: E402

# The API pages are written before the build reads anything, and their stubs generated
# from this explicit list (a cached environment would not know a page that is new).
API_PAGES = [str(p.relative_to(HERE)) for p in write_api(HERE)]

_CODE = re.compile(r"(``.*?``|`[^`]*`)")


def _escape_bars(app: Any, what: str, name: str, obj: object, options: object,
                 lines: list[str]) -> None:
    """Let prose write ``|x|`` for an absolute value: escape bars outside code and tables.

    reST reads ``|word|`` as a substitution; the docstrings use it for magnitudes
    (``|P(j w)| = 1``).  Code spans, roles, literal blocks, doctest lines and table rows are
    left as they are.
    """
    literal_indent: int | None = None
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if literal_indent is not None:
            if stripped and indent <= literal_indent:
                literal_indent = None
            else:
                continue
        if "|" in line and not stripped.startswith(("|", "+", ">>>", "...")):
            parts = _CODE.split(line)
            lines[i] = "".join(p if k % 2 else p.replace("|", "\\|") for k, p in enumerate(parts))
        if stripped.endswith("::"):
            literal_indent = indent


#: ``pilotmodel.<name>`` -> where the object is described (its subpackage), so that a
#: reference to the curated name (``:func:`pilotmodel.fit```) links to the description.
ALIASES = top_level_aliases()


def _resolve_alias(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve an unresolved ``pilotmodel.X`` reference through :data:`ALIASES`."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    for alias, home in ALIASES.items():
        if target == alias or target.startswith(alias + "."):
            new = home + target[len(alias):]
            return env.get_domain("py").resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                                     new, node, contnode)
    return None


def setup(app: Any) -> None:
    app.connect("autodoc-process-docstring", _escape_bars)
    app.connect("missing-reference", _resolve_alias)


project = "pilotmodel"
author = "pilotmodel developers"
copyright = "pilotmodel developers"
release = pilotmodel.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax served from _static: the pages load nothing from the network
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
templates_path = ["_templates"]
root_doc = "index"

# No network at build time: intersphinx is not loaded at all.

autosummary_generate = API_PAGES
autosummary_imported_members = True
autodoc_typehints = "none"          # numpydoc's Parameters section says the types
autodoc_member_order = "bysource"
autodoc_default_options = {"inherited-members": False}
numpydoc_show_class_members = False  # dataclass fields are listed in Attributes
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
    "image_scrapers": ("matplotlib",),
    "capture_repr": (),  # the examples print what they show; a cell's last value is not echoed
    "reset_modules": ("matplotlib",),
    "within_subsection_order": "FileNameSortKey",
    # The execution-time tables load jQuery and DataTables from a CDN: not written.
    "write_computation_times": False,
}

html_theme = "alabaster"
html_title = f"pilotmodel {release}"
html_theme_options = {
    "description": "The human-pilot model, from flight tests to an analog circuit",
    "fixed_sidebar": True,
    "page_width": "1100px",
    "sidebar_width": "230px",
}
html_static_path: list[str] = []
html_show_sourcelink = False
html_show_sphinx = False
