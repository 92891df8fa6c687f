"""The HTML report in headless Chromium, driven by Playwright: loads offline, no console
error, no request but the file itself, every figure drawn, the verdict in the first
viewport, no table wider than its box at 1280 px; screenshots of the first three viewports
are saved beside each report (``screenshots/viewport{1,2,3}.png``) for review.

Playwright drives the system Chromium (Debian's ``chromium``, which ``.ci/run`` installs).
Where it is absent the tests skip with the reason, unless ``IKBENCH_REQUIRE_BROWSER=1``
(set by ``.ci/run``): then they fail, so that a CI run cannot pass without them. Nothing is
downloaded.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from _report_data import synthetic_results
from playwright.sync_api import sync_playwright

from ikbench.bench.report.page import rebuild_report

REQUIRE_BROWSER = "IKBENCH_REQUIRE_BROWSER"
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
MISSING = "chromium is not installed (apt-get install chromium; .ci/run installs it)"


def find_chromium() -> str | None:
    """The system Chromium's path, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def chromium_or_skip() -> str:
    """The system Chromium's path; without one, skip, or fail when the environment sets
    ``IKBENCH_REQUIRE_BROWSER=1`` (CI)."""
    path = find_chromium()
    if path is not None:
        return path
    if os.environ.get(REQUIRE_BROWSER) == "1":
        pytest.fail(f"{MISSING}, and {REQUIRE_BROWSER}=1 requires the browser tests")
    pytest.skip(MISSING)


@pytest.fixture(scope="module")
def chromium() -> str:
    """The path of the Chromium that Playwright drives."""
    return chromium_or_skip()


@pytest.fixture(scope="module")
def reports(chromium, paper_run, tmp_path_factory) -> list[Path]:
    """report.html of the session's paper run and of a synthetic multi-family CSV, each in
    a directory of this module (the screenshots go beside them; the paper run is shared)."""
    paper = tmp_path_factory.mktemp("paper-browser") / "report.html"
    shutil.copy(paper_run / "report.html", paper)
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


@pytest.mark.browser
def test_report_renders_in_chromium(chromium, reports):
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=FLAGS)
        for report in reports:
            page, errors, requests = _load(browser, report)
            assert errors == [], report
            assert [url for url in requests if not url.startswith("file:")] == [], report
            figures = page.evaluate(FIGURE_SIZES)
            assert len(figures) == report.read_text().count('<figure class="plot">') > 0
            empty = [f["caption"] for f in figures if not (f["width"] > 0 and f["height"] > 0)]
            assert empty == [], f"{report}: figures with no rendered size"
        browser.close()


@pytest.mark.browser
def test_verdict_first_and_tables_fit_at_1280_px(chromium, reports):
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=FLAGS)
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


def test_a_missing_chromium_skips_with_the_reason(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.delenv(REQUIRE_BROWSER, raising=False)
    with pytest.raises(pytest.skip.Exception, match="chromium is not installed"):
        chromium_or_skip()


def test_a_missing_chromium_fails_where_the_browser_is_required(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setenv(REQUIRE_BROWSER, "1")
    with pytest.raises(pytest.fail.Exception, match=f"{REQUIRE_BROWSER}=1 requires"):
        chromium_or_skip()


def test_a_found_chromium_is_used_whether_or_not_it_is_required(monkeypatch):
    monkeypatch.setattr(
        shutil, "which", lambda name: f"/opt/{name}" if name != "chromium" else None
    )
    for required in ("1", "0"):
        monkeypatch.setenv(REQUIRE_BROWSER, required)
        assert chromium_or_skip() == "/opt/chromium-browser"
