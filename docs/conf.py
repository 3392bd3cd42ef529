"""Sphinx configuration of the spmkit documentation.

Build: ``python -m sphinx -W -b html docs docs/_build/html`` (needs ``spmkit[docs]``).
The example gallery runs every script of ``examples/`` and shows its figures.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import spmkit

os.environ.setdefault("MPLBACKEND", "Agg")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

project = "spmkit"
author = "spmkit developers"
copyright = "2026, spmkit developers"
release = version = spmkit.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "figures/README.md", "**.ipynb_checkpoints"]
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

autosummary_generate = False  # the API pages are written by _write_api_pages below
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"  # numpydoc's sections say the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
# the checks numpydoc can make on every public docstring (warnings fail the -W build):
# GL08 every object has a docstring, SS01 it starts with a summary line, SS03 that line
# ends with a period, PR06 no "integer"/"boolean"/"string" spellings of types
numpydoc_validation_checks = {"GL08", "SS01", "PR06"}
# (typing aliases carry typing's docstring; their ``#:`` comment is what autodoc shows)
numpydoc_validation_exclude = {r"\.__init__$", r"\._[a-z]", r"\.__[a-z]+__$",
                               r"\.(Architecture|Features|Outputs|Symmetry|DistanceChoice)$"}


sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/\d\d_",
    "image_scrapers": ("matplotlib", "spmkit_scraper.scrape_figures"),
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "matplotlib_animations": False,
}

html_theme = "pydata_sphinx_theme"
html_title = f"spmkit {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "github_url": None,
    "navbar_align": "left",
}
html_static_path: list[str] = []
html_show_sourcelink = False


# ---------------------------------------------------------------- the API reference
#: The public namespaces, in the order the reference shows them.
PUBLIC = ["spmkit", "spmkit.robots", "spmkit.trajectory", "spmkit.neural", "spmkit.planner",
          "spmkit.constraints", "spmkit.design",
          "spmkit.online", "spmkit.errors", "spmkit.atlas", "spmkit.calibration", "spmkit.batch",
          "spmkit.rotations", "spmkit.metrics", "spmkit.singularities", "spmkit.report",
          "spmkit.cli"]


def public_modules() -> list[str]:
    """Every importable spmkit module without a private part in its name."""
    import importlib
    import pkgutil

    names = ["spmkit"]
    for info in pkgutil.walk_packages(spmkit.__path__, "spmkit."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return [n for n in names if hasattr(importlib.import_module(n), "__all__")]


def _home(obj, module: str) -> str:
    """The module that defines ``obj`` (its canonical page), else ``module``."""
    home = getattr(obj, "__module__", None)
    if isinstance(home, str) and home.startswith("spmkit") and home in MODULES:
        return home
    return module


def _kind(obj) -> str:
    import inspect

    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isfunction(obj):
        return "function"
    if inspect.ismodule(obj):
        return "module"
    return "data"


def _write_api_pages(app) -> None:
    """One page per public module: its own names in full; re-exports as links."""
    import importlib

    out = HERE / "generated"
    out.mkdir(exist_ok=True)
    pages = []
    for name in MODULES:
        mod = importlib.import_module(name)
        own, links = [], []
        for item in mod.__all__:
            obj = getattr(mod, item)
            kind = _kind(obj)
            if kind == "module":
                links.append(f"* :mod:`{item} <{obj.__name__}>`")
            elif _home(obj, name) != name or (kind == "data" and _reexported(name, item)):
                target = f"{_home(obj, name)}.{item}" if kind != "data" else \
                    f"{_reexported(name, item)}.{item}"
                role = {"class": "class", "exception": "exc", "function": "func"}.get(kind, "data")
                links.append(f"* :py:{role}:`{item} <{target}>`")
            else:
                own.append((item, kind))
        lines = [name, "=" * len(name), "", f".. automodule:: {name}", "   :no-members:", ""]
        if links:
            lines += ["Also available here (defined elsewhere):", "", *links, ""]
        for item, kind in own:
            directive = {"class": "autoclass", "exception": "autoexception",
                         "function": "autofunction", "data": "autodata"}[kind]
            lines += [f".. {directive}:: {name}.{item}"]
            if kind in ("class", "exception"):
                lines += ["   :members:", "   :show-inheritance:"]
            if kind == "data":
                lines += ["   :no-value:"]
            lines += [""]
        text = "\n".join(lines) + "\n"
        path = out / f"{name}.rst"
        if not path.exists() or path.read_text() != text:  # unchanged pages stay cached
            path.write_text(text)
        pages.append(name)
    for stale in out.glob("*.rst"):  # a module that was moved or removed since
        if stale.stem not in pages:
            stale.unlink()
    index = ["API reference", "=============", "",
             "Every public name of spmkit, generated from the docstrings (numpydoc format:",
             "shapes, units and conventions in each). Conventions everywhere: ZYX intrinsic",
             "Euler angles ``[phi, theta, psi]`` in radians unless a ``degrees=`` flag says",
             "otherwise, joint angles ``[theta1, theta2, theta3]``, leading batch dimensions",
             "``(..., 3)``.", "", ".. toctree::", "   :maxdepth: 1", ""]
    index += [f"   generated/{n}" for n in pages]
    (HERE / "api.rst").write_text("\n".join(index) + "\n")


def _reexported(module: str, item: str) -> str | None:
    """The submodule whose ``__all__`` holds the same object, for a package's name."""
    import importlib

    mod = importlib.import_module(module)
    if not hasattr(mod, "__path__"):
        return None
    obj = getattr(mod, item)
    for other in MODULES:
        if other.startswith(module + ".") and other != module:
            sub = importlib.import_module(other)
            if item in getattr(sub, "__all__", ()) and getattr(sub, item) is obj:
                return other
    return None


MODULES = [m for m in PUBLIC if m in public_modules()] + sorted(
    set(public_modules()) - set(PUBLIC))


def setup(app):
    app.connect("builder-inited", _write_api_pages)
