"""The documentation site builds with warnings as errors, lists every public name and
shows a figure for every example (the build runs the examples)."""

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("sphinx_gallery")
pytest.importorskip("pydata_sphinx_theme")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html",
                          str(ROOT / "docs"), str(out)], capture_output=True, text=True,
                         timeout=900, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    return out


def test_the_site_builds_with_warnings_as_errors(site):
    for page in ("index", "getting_started", "method", "results", "api",
                 "user_guide/scenarios", "user_guide/batches", "auto_examples/index"):
        assert (site / f"{page}.html").is_file(), page


def test_the_api_reference_lists_every_public_name(site):
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        conf = importlib.import_module("conf")
    finally:
        sys.path.remove(str(ROOT / "docs"))
    assert set(conf.PUBLIC) <= set(conf.MODULES)
    for name in conf.MODULES:
        page = (site / "generated" / f"{name}.html").read_text()
        mod = importlib.import_module(name)
        for item in mod.__all__:
            # documented there (an anchor with its full name) or linked to its home page
            assert f'id="{name}.{item}"' in page or f">{item}<" in page, (name, item)


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_has_a_gallery_page_with_a_figure(site, script):
    page = (site / "auto_examples" / f"{script.stem}.html").read_text()
    assert f"sphx_glr_{script.stem}_001.png" in page
    assert (site / "_images" / f"sphx_glr_{script.stem}_001.png").stat().st_size > 10_000
