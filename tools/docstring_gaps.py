"""List the public functions, methods and classes whose docstrings lack numpydoc sections.

Run: ``python tools/docstring_gaps.py`` (needs ``spmkit[docs]``). The public
names are those of the API reference (``docs/conf.py``: every public module's
``__all__``); a row per object with the numpydoc checks it fails among PR01
(a parameter not documented) and RT01 (no Returns section). The documentation
build enforces GL08, SS01 and PR06 on all of them, and
``tests/test_docs.py`` PR01 and RT01 on the core names.
"""

from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path

from numpydoc.validate import validate

CHECKS = {"PR01", "RT01"}


def public_objects() -> list[str]:
    """Full names of the public functions, classes and their public methods."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs"))
    conf = importlib.import_module("conf")
    names = []
    for module in conf.MODULES:
        mod = importlib.import_module(module)
        for item in mod.__all__:
            obj = getattr(mod, item)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or obj.__module__ != module:
                continue
            names.append(f"{module}.{item}")
            if inspect.isclass(obj):
                names += [f"{module}.{item}.{m}" for m, v in vars(obj).items()
                          if not m.startswith("_")
                          and (inspect.isfunction(v) or isinstance(v, classmethod | staticmethod))]
    return names


def main() -> None:
    gaps = []
    for name in public_objects():
        try:
            codes = sorted({c for c, _ in validate(name)["errors"]} & CHECKS)
        except Exception:  # objects numpydoc cannot inspect are skipped
            continue
        if codes:
            gaps.append((name, codes))
    for name, codes in gaps:
        print(f"{name}: {', '.join(codes)}")
    print(f"{len(gaps)} public objects lack a numpydoc section ({', '.join(sorted(CHECKS))})")


if __name__ == "__main__":
    main()
