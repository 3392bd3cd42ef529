"""The reports (spmkit.report): hostile names, many balls."""

import json
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from conftest import FREE

from spmkit import Scenario, plan

HOSTILE = ["<!--<script>", "</script><script>document.title='pwned'</script>", "a & b > c",
           "line\u2028sep\u2029", "quote\" ' `"]


ROOT = Path(__file__).resolve().parents[1]


PAPER = ROOT / "examples" / "paper_scenario.toml"


def test_names_cannot_break_the_report_scripts(tmp_path):
    from spmkit.report.outputs import write_plan_outputs

    balls = "".join(f'\n[[obstacles]]\nname = {json.dumps(n)}\ncenter = [0.0, 0.0, {k}.0]\n'
                    f'radius = 0.01\n' for k, n in enumerate(HOSTILE))
    s = Scenario.from_dict(__import__("tomllib").loads(
        f'name = {json.dumps(HOSTILE[1])}\n' + FREE + balls))
    write_plan_outputs(plan(s), tmp_path / "o", figures=False)
    page = (tmp_path / "o" / "report.html").read_text()
    scripts = re.findall(r"<script>(.*?)</script>", page, re.S)
    # the data, three.js and the viewer: no script was opened by a name
    assert len(scripts) == 3 and scripts[1].startswith("/* three.js")
    data = re.fullmatch(r"window\.SPMKIT_DATA = (.*);", scripts[0], re.S).group(1)
    assert not set(data) & {"<", ">", "&", "\u2028", "\u2029"}
    assert sorted(b["name"] for b in json.loads(data)["balls"]) == sorted(HOSTILE)
    assert "<script>document" not in page and "<!--<script>" not in page


def test_outputs_of_many_balls_cost_little(tmp_path):
    # 3 x 10^4 far balls (the tester's 10^5 took 5.9 GB in the report's samples; the
    # benchmarks measure 10^5): bounded memory, and the outputs cost little beside planning
    rng = np.random.default_rng(5)
    far = rng.uniform([-3, -1.5, -3], [3, -1.45, 3], (30_000, 3))
    lines = [PAPER.read_text().replace('fk = "neural"', 'fk = "exact"')]
    lines += [f"[[obstacles]]\ncenter = [{a:.6f}, {b:.6f}, {c:.6f}]\nradius = 0.001\n"
              for a, b, c in far]
    p = tmp_path / "many.toml"
    p.write_text("\n".join(lines))

    def limit():  # 2.5 GB of address space (the tester's limit was 3.5 GB)
        resource.setrlimit(resource.RLIMIT_AS, (2_500_000_000, 2_500_000_000))

    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "spmkit", "plan", str(p), "--out",
                          str(tmp_path / "o"), "--quiet", "--rate", "50"],
                         capture_output=True, text=True, timeout=600, preexec_fn=limit,
                         env=os.environ | {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
    wall = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert doc["success"] and len(doc["stats"]["clearance"]) == 30_010
    assert (tmp_path / "o" / "report.html").stat().st_size < 5_000_000
    assert wall < 120, wall


def test_a_name_with_matplotlib_markup_plans_and_draws(tmp_path):
    from spmkit.report.figures import plot_kci, plot_path_3d, save_figure

    # the tester's name, as TOML writes it: "$\\frac{a}{$ mount"
    text = PAPER.read_text().replace('name = "obstacle 1"', r'name = "$\\frac{a}{$ mount"')
    p = tmp_path / "math.toml"
    p.write_text(text)
    r = plan(Scenario.from_file(p), fk="exact")
    assert r.success and r.scenario.balls[0].name == "$\\frac{a}{$ mount"
    for fig in (plot_kci(r), plot_path_3d(r)):  # drawing parses no mathtext of a name
        paths = save_figure(fig, tmp_path / "f", formats=("png",))
        assert paths[0].stat().st_size > 10_000
