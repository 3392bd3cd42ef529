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
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--window-size=1200,1400"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield drv
    drv.quit()


def test_viewer_loads_animates_and_draws(tmp_path, browser):
    from matplotlib.image import imread
    from selenium.webdriver.common.by import By

    out = tmp_path / "plan"
    assert main(["plan", "--out", str(out), "--no-figures", "--quiet", "--fk", "exact"]) == 0
    browser.get((out / "report.html").resolve().as_uri())
    assert browser.execute_script("return typeof window.spmkitViewer") == "object"
    frames = browser.execute_script("return window.spmkitViewer.frames")
    assert frames > 50
    assert browser.execute_script("return window.spmkitViewer.state.frame") == 0
    # the robot drawing changes as the animation advances
    shot0 = browser.find_element(By.ID, "spmkit-robot").screenshot_as_png
    browser.find_element(By.ID, "spmkit-play").click()
    time.sleep(1.0)
    frame = browser.execute_script("return window.spmkitViewer.state.frame")
    assert frame > 5
    browser.find_element(By.ID, "spmkit-play").click()  # pause
    browser.execute_script("window.spmkitViewer.setFrame(Math.floor(window.spmkitViewer.frames/2))")
    shot1 = browser.find_element(By.ID, "spmkit-robot").screenshot_as_png
    assert shot0 != shot1
    page = tmp_path / "page.png"
    page.write_bytes(browser.get_screenshot_as_png())
    img = imread(page)
    assert img.std() > 0.05  # not blank
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors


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
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
