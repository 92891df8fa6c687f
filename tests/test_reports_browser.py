"""The HTML report in headless Chromium, driven by Playwright: loads offline, no console
error, no request but the file itself, every figure drawn, the verdict in the first
viewport, no table wider than its box at 1280 px; screenshots of the first three viewports
are saved beside each report (``screenshots/viewport{1,2,3}.png``) for review.

Playwright drives the system Chromium (Debian's ``chromium``, which ``.ci/run`` installs);
the test is skipped only where it is absent. Nothing is downloaded.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from _report_data import run_paper, synthetic_results
from playwright.sync_api import sync_playwright

from ikbench.bench.report.page import rebuild_report

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Offline and quiet: without these, Chromium tries to reach Google's services.
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
FIGURE_SIZES = """() => Array.from(document.querySelectorAll('figure.plot')).map(f => {
  const box = f.querySelector('svg').getBoundingClientRect();
  return {caption: f.querySelector('figcaption').textContent, width: box.width, height: box.height};
})"""
OVERFLOWING_TABLES = """() => Array.from(document.querySelectorAll('div.scroll'))
  .filter(d => d.scrollWidth > d.clientWidth + 1)
  .map(d => d.parentElement.querySelector('figcaption').textContent)"""
VERDICT_TOP = "() => document.querySelector('section#verdict').getBoundingClientRect().top"
VIEWPORT = {"width": 1280, "height": 1000}
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="chromium is not installed (apt-get install chromium; .ci/run installs it)",
)


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> list[Path]:
    """report.html of a real paper run and of a synthetic multi-family CSV."""
    paper = run_paper(tmp_path_factory.mktemp("paper-browser")).parent / "report.html"
    synthetic = tmp_path_factory.mktemp("synthetic-browser")
    synthetic_results().to_csv(synthetic / "results.csv", index=False)
    _, html = rebuild_report(synthetic / "results.csv", synthetic)
    return [paper, html]


def _load(browser, report: Path) -> tuple[object, list[str], list[str]]:
    """Open ``report`` in a new 1280 x 1000 page; the page, its console errors, its requests."""
    page = browser.new_page(viewport=VIEWPORT)
    errors: list[str] = []
    requests: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.on("request", lambda request: requests.append(request.url))
    page.goto(report.resolve().as_uri(), wait_until="load")
    return page, errors, requests


def test_report_renders_in_chromium(reports):
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        for report in reports:
            page, errors, requests = _load(browser, report)
            assert errors == [], report
            assert [url for url in requests if not url.startswith("file:")] == [], report
            figures = page.evaluate(FIGURE_SIZES)
            assert len(figures) == report.read_text().count('<figure class="plot">') > 0
            empty = [f["caption"] for f in figures if not (f["width"] > 0 and f["height"] > 0)]
            assert empty == [], f"{report}: figures with no rendered size"
        browser.close()


def test_verdict_first_and_tables_fit_at_1280_px(reports):
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        for report in reports:
            page, _, _ = _load(browser, report)
            assert 0 <= page.evaluate(VERDICT_TOP) < VIEWPORT["height"] / 2, report
            first = page.evaluate("() => document.querySelector('main section').id")
            assert first == "verdict", report
            assert page.evaluate(OVERFLOWING_TABLES) == [], f"{report}: tables scroll"
            shots = report.parent / "screenshots"
            shots.mkdir(exist_ok=True)
            for i in range(3):
                page.evaluate(f"window.scrollTo(0, {i * VIEWPORT['height']})")
                page.screenshot(path=str(shots / f"viewport{i + 1}.png"))
            assert all((shots / f"viewport{i + 1}.png").stat().st_size > 0 for i in range(3))
        browser.close()
