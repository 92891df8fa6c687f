"""The HTML report in headless Chromium, driven by Playwright: loads offline, no console
error, no request but the file itself, every figure drawn.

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
    """Open ``report`` in a new 1280 x 900 page; the page, its console errors, its requests."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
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
