"""Sphinx configuration: the API reference from the numpydoc docstrings, and the guides.

Build: ``sphinx-build -W --keep-going -b html docs docs/_build/html`` (warnings are errors;
``.ci/run`` builds it). The API pages are generated at build time from the package layout
(:func:`_write_api_pages`), so a new module appears without editing anything here.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

import poise

project = "poise"
author = "poise developers"
release = poise.__version__
version = poise.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
myst_heading_anchors = 3
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_preprocess_types = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc sections carry types, units and shapes
html_theme = "alabaster"
html_static_path: list[str] = []
# guide.md links to firmware/PROTOCOL.md, outside the docs tree (a working link on GitHub)
# ref.python: a name in a numpydoc type ("shape (n, 3)") that matches several attributes
suppress_warnings = ["myst.header", "myst.xref_missing", "ref.python"]

_HERE = Path(__file__).parent


def _public_modules(package: str) -> list[str]:
    """Modules of ``package`` whose name does not start with ``_`` (sorted)."""
    pkg = importlib.import_module(package)
    names = []
    for info in pkgutil.iter_modules(pkg.__path__):
        if not info.name.startswith("_"):
            names.append(f"{package}.{info.name}")
    return sorted(names)


def _write_api_pages() -> None:
    """One page per subpackage: its docstring, then every public module's members."""
    out = _HERE / "api"
    out.mkdir(exist_ok=True)
    top = [m for m in _public_modules("poise") if m != "poise.cli"]
    pages = []
    for mod in top:
        is_pkg = hasattr(importlib.import_module(mod), "__path__")
        lines = [mod, "=" * len(mod), "", f".. automodule:: {mod}"]
        if is_pkg:
            lines += ["   :no-members:", ""]
            for sub in _public_modules(mod):
                lines += [sub, "-" * len(sub), "", f".. automodule:: {sub}", ""]
        else:
            lines += [""]
        name = mod.removeprefix("poise.")
        text = "\n".join(lines) + "\n"
        page = out / f"{name}.rst"
        if not page.is_file() or page.read_text() != text:
            page.write_text(text)
        pages.append(f"api/{name}")
    index = ["API reference", "=============", "", ".. toctree::", "   :maxdepth: 1", ""]
    index += [f"   {p}" for p in pages]
    (_HERE / "api.rst").write_text("\n".join(index) + "\n")


_write_api_pages()
