"""The report's 3D viewer in a real headless Chromium (Debian chromium + chromedriver)."""

import shutil
import time

import pytest

from spmkit.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER),
                                reason="needs Debian's chromium and chromium-driver (.ci/run "
                                       "installs them)")


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    # WebGL without a GPU: SwiftShader, Chromium's software renderer
    for flag in ("--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--window-size=1200,1400"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield drv
    drv.quit()


def _canvas_image(browser):
    """The WebGL canvas's pixels (H, W, 4) in [0, 1], read back from the page."""
    import base64
    import io

    from matplotlib.image import imread

    url = browser.execute_script(
        "return document.getElementById('spmkit-robot').toDataURL('image/png')")
    return imread(io.BytesIO(base64.b64decode(url.split(",", 1)[1])), format="png")


def _severe(browser):
    return [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]


def test_viewer_draws_the_mechanism_in_webgl_and_animates(tmp_path, browser):
    import numpy as np
    from matplotlib.image import imread
    from selenium.webdriver.common.by import By

    out = tmp_path / "plan"
    assert main(["plan", "--out", str(out), "--no-figures", "--quiet", "--fk", "exact"]) == 0
    page = (out / "report.html").read_text()
    assert "http://" not in page.replace("http://www.w3.org/", "") and "https://" not in page
    browser.get((out / "report.html").resolve().as_uri())
    assert browser.execute_script("return typeof window.spmkitViewer") == "object"
    # a real WebGL context on the canvas with the id the API promises
    assert browser.execute_script("return window.spmkitViewer.state.webgl") is True
    assert browser.execute_script(
        "const c = document.getElementById('spmkit-robot');"
        "return c.tagName === 'CANVAS' && !!window.spmkitViewer.renderer.getContext()"
        " && window.spmkitViewer.renderer.getContext() instanceof WebGL2RenderingContext")
    frames = browser.execute_script("return window.spmkitViewer.frames")
    assert frames > 50
    assert browser.execute_script("return window.spmkitViewer.state.frame") == 0
    first = _canvas_image(browser)
    # not blank: the mechanism covers part of the white background
    assert first[..., :3].std() > 0.05 and (first[..., :3].mean(axis=-1) < 0.5).mean() > 0.002
    browser.find_element(By.ID, "spmkit-play").click()
    time.sleep(1.0)
    assert browser.execute_script("return window.spmkitViewer.state.frame") > 5
    browser.find_element(By.ID, "spmkit-play").click()  # pause
    browser.execute_script("window.spmkitViewer.setFrame(Math.floor(window.spmkitViewer.frames/2))")
    middle = _canvas_image(browser)
    # two frames differ: the legs and the platform moved
    assert np.abs(middle - first).max() > 0.5 and (np.abs(middle - first) > 0.1).mean() > 1e-3
    browser.execute_script("window.spmkitViewer.setFrame(0)")
    np.testing.assert_array_equal(_canvas_image(browser), first)  # a frame is a pure function
    shot = tmp_path / "page.png"
    shot.write_bytes(browser.get_screenshot_as_png())
    assert imread(shot).std() > 0.05
    assert not _severe(browser), _severe(browser)


def test_viewer_of_a_general_spm_shows_its_robot(tmp_path, browser):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "spm"
    assert main(["plan", str(root / "examples" / "general_spm_scenario.toml"), "--out", str(out),
                 "--no-figures", "--quiet"]) == 0
    browser.get((out / "report.html").resolve().as_uri())
    label = browser.execute_script("return window.SPMKIT_DATA.robot_label")
    assert label == "SPM (60, 80, 40, 50) deg"
    browser.execute_script("window.spmkitViewer.setFrame(10)")
    assert browser.execute_script("return window.spmkitViewer.state.frame") == 10
    assert browser.execute_script("return window.spmkitViewer.state.webgl") is True
    assert not _severe(browser), _severe(browser)


def test_viewer_draws_the_body_and_names_the_closest_links(tmp_path, browser):
    import numpy as np

    text = (
        "[robot]\nmodel = \"spm\"\nalpha1 = 1.5707963267948966\nalpha2 = 1.5707963267948966\n"
        "beta = 0.9553166181245093\ngamma = 0.9553166181245093\njoint_min = -3.0\n"
        "joint_max = 3.0\n[robot.body]\nproximal_sphere = [0.6, 0.8, 1.0]\n"
        "distal_sphere = [1.2, 1.4, 1.6]\nlink_radius = 0.04\nunit = \"m\"\n"
        "[motion]\nstart_pose = [-0.214, 0.433, -0.568]\ngoal_pose = [0.51, -0.577, 0.509]\n"
        "duration = 4.0\navoidance_duration = 1.0\n[planner]\nfk = \"exact\"\n")
    src = tmp_path / "body.toml"
    src.write_text(text)
    out = tmp_path / "body"
    assert main(["plan", str(src), "--out", str(out), "--no-figures", "--quiet"]) == 0
    browser.get((out / "report.html").resolve().as_uri())
    body = browser.execute_script("return window.SPMKIT_DATA.body")
    # drawn to scale: the spheres' ratios and the tube radius are the body's
    np.testing.assert_allclose(np.array(body["distal"]) / body["distal"][2],
                               [1.2 / 1.6, 1.4 / 1.6, 1], atol=1e-4)
    assert body["tube"] == pytest.approx(0.04 * 1.3 / 1.6, abs=1e-5)
    browser.execute_script("window.spmkitViewer.setFrame(7)")
    label = browser.find_element("id", "spmkit-time").text
    k = int(body["pair"][7])
    assert body["labels"][k] in label and "interference" in label and "joint margin" in label
    # the highlighted links are exactly the closest pair's
    lit = browser.execute_script("return window.spmkitViewer.highlighted()")
    assert sorted(map(tuple, lit)) == sorted(map(tuple, body["pairs"][k]))
    assert not _severe(browser), _severe(browser)
