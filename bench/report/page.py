"""``report.html``: one self-contained page (inline CSS and SVG) built from results.csv."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd

from ikbench.bench.processes import process_pool
from ikbench.bench.report import (
    family_sections,
    paper_sections,
    protocol_sections,
    speed_sections,
    verdict,
)
from ikbench.bench.report.blocks import Section, SectionSpec, note_block, table_block
from ikbench.bench.report.summary import write_summary
from ikbench.bench.results import read_results

TEMPLATE = "report.html.j2"
REPORT_TITLE = "ikbench: prioritized inverse kinematics benchmark"
METADATA_TITLE = "Run metadata"
# The first section, above the table of contents: what the run says.
VERDICT = verdict.VERDICT
# Sections that depend on the results alone, in page order (after the metadata section);
# each appears even when its data is absent, saying so.
RESULT_SECTIONS: tuple[SectionSpec, ...] = (
    paper_sections.TABLE2,
    paper_sections.ALPHA,
    paper_sections.CONVERGENCE,
    paper_sections.POSTURES,
    family_sections.SUMMARY,
    protocol_sections.PROTOCOL,
    family_sections.PROFILES,
    speed_sections.SPEED,
    family_sections.TOLERANCE,
    family_sections.GAP,
)
SECTION_TITLES = (VERDICT.title, METADATA_TITLE, *(spec.title for spec in RESULT_SECTIONS))


def load_metadata(csv_path: Path) -> dict[str, Any] | None:
    """``run.json`` beside ``csv_path``, or None when it is missing or unreadable."""
    path = Path(csv_path).parent / "run.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _csv_facts(results: pd.DataFrame, source: str) -> dict[str, str]:
    def values(column: str) -> str:
        return ", ".join(map(str, dict.fromkeys(results[column]))) if column in results else "–"

    return {
        "results file": source,
        "solves (rows)": str(len(results)),
        "problems": str(results["problem_id"].nunique()) if "problem_id" in results else "–",
        "method variants": str(results["method_label"].nunique()) if len(results) else "0",
        "suites": values("suite"),
        "families": values("family"),
        "robots": values("robot"),
    }


def _versions(results: pd.DataFrame, metadata: dict[str, Any] | None) -> pd.DataFrame:
    text = (metadata or {}).get("versions")
    if not text and "versions" in results:
        text = next((v for v in results["versions"] if v), "")
    pairs = [item.split("=", 1) for item in str(text or "").split(";") if "=" in item]
    return pd.DataFrame(pairs, columns=["library", "version"])


def metadata_section(
    results: pd.DataFrame, metadata: dict[str, Any] | None, source: str
) -> Section:
    """Date, commit, machine, command line, seed and library versions of the run."""
    section = Section(METADATA_TITLE.lower().replace(" ", "-"), METADATA_TITLE)
    if metadata is None:
        section.blocks.append(
            note_block(
                "run.json was not found beside the CSV: date, commit, machine, seed and "
                "command line of the run are unknown; the facts below come from the CSV."
            )
        )
        facts: dict[str, Any] = {}
    else:
        facts = {k: v for k, v in metadata.items() if k != "versions"}
    facts = {**{k: _format_fact(v) for k, v in facts.items()}, **_csv_facts(results, source)}
    table = pd.DataFrame({"field": list(facts), "value": list(facts.values())})
    section.blocks.append(
        table_block(table, "Run: when, where, how (from run.json) and what (from the CSV)")
    )
    versions = _versions(results, metadata)
    if not versions.empty:
        section.blocks.append(table_block(versions, "Library versions that produced the numbers"))
    return section


def _format_fact(value: Any) -> str:
    if value is None:
        return "default"
    if isinstance(value, list | tuple):
        return ", ".join(map(str, value))
    return str(value)


def build_sections(
    results: pd.DataFrame, metadata: dict[str, Any] | None, source: str, workers: int = 1
) -> list[Section]:
    """Every section of the report, in page order: the verdict, the metadata, the rest.

    Args:
        workers: Processes that render the sections (their figures are independent); the
            page is the same for any number, as every figure's markup is deterministic.
    """
    head = metadata_section(results, metadata, source)
    if workers <= 1:
        return [VERDICT.build(results), head, *(spec.build(results) for spec in RESULT_SECTIONS)]
    with process_pool(workers) as pool:
        futures = [pool.submit(spec.build, results) for spec in (VERDICT, *RESULT_SECTIONS)]
        built = [future.result() for future in futures]
        return [built[0], head, *built[1:]]


def render_page(title: str, subtitle: str, sections: list[Section], source: str) -> str:
    """A self-contained page of ``sections`` (the first above the table of contents)."""
    environment = jinja2.Environment(
        loader=jinja2.FileSystemLoader(Path(__file__).parent),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return environment.get_template(TEMPLATE).render(
        title=title, subtitle=subtitle, sections=sections, source=source
    )


def render_report(
    results: pd.DataFrame,
    metadata: dict[str, Any] | None = None,
    source: str = "results.csv",
    workers: int = 1,
) -> str:
    """The report as one HTML string (no external resource)."""
    date = (metadata or {}).get("date_utc", "date unknown")
    subtitle = f"{len(results)} solves from {source}; run of {date}"
    sections = build_sections(results, metadata, source, workers)
    return render_page(REPORT_TITLE, subtitle, sections, source)


def write_report(
    results: pd.DataFrame,
    out_dir: Path,
    metadata: dict[str, Any] | None = None,
    source: str = "results.csv",
    workers: int = 1,
) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``report.html`` into ``out_dir``; returns both paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = write_summary(results, out_dir)
    html = out_dir / "report.html"
    html.write_text(render_report(results, metadata, source, workers), encoding="utf-8")
    return summary, html


def rebuild_report(csv_path: Path, out_dir: Path, workers: int = 1) -> tuple[Path, Path]:
    """Rebuild summary.csv and report.html from a results.csv alone (and run.json beside it)."""
    results = read_results(csv_path)
    return write_report(results, out_dir, load_metadata(csv_path), Path(csv_path).name, workers)
