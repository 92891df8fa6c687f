"""The HTML report in headless Chromium: loads offline, no console error, figures drawn.

Needs Debian's ``chromium`` (``.ci/run`` installs it); skipped only where it is absent.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _chromium import Browser, find_chromium
from _report_data import run_paper, synthetic_results

from bench.report import rebuild_report

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="chromium is not installed (apt-get install chromium; .ci/run installs it)",
)

FIGURE_SIZES = """
Array.from(document.querySelectorAll('figure.plot')).map(f => {
  const svg = f.querySelector('svg');
  const box = svg ? svg.getBoundingClientRect() : {width: 0, height: 0};
  return {caption: f.querySelector('figcaption').textContent, width: box.width,
          height: box.height};
})
"""


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> list[Path]:
    """report.html of a real paper run and of a synthetic multi-family CSV."""
    paper = run_paper(tmp_path_factory.mktemp("paper-browser")).parent / "report.html"
    synthetic = tmp_path_factory.mktemp("synthetic-browser")
    synthetic_results().to_csv(synthetic / "results.csv", index=False)
    _, html = rebuild_report(synthetic / "results.csv", synthetic)
    return [paper, html]


def test_report_renders_in_chromium(reports):
    with Browser(CHROMIUM) as browser:
        for report in reports:
            browser.events.clear()
            browser.open(report.resolve().as_uri())
            assert browser.console_errors() == [], report
            external = [u for u in browser.requested_urls() if not u.startswith("file:")]
            assert external == [], report
            figures = browser.evaluate(FIGURE_SIZES)
            assert figures, f"{report}: no figure"
            empty = [f["caption"] for f in figures if not (f["width"] > 0 and f["height"] > 0)]
            assert empty == [], f"{report}: figures with no rendered size"
            expected = report.read_text().count('<figure class="plot">')
            assert len(figures) == expected
