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
from ikbench.bench.report.method_kinds import METHOD_KINDS, attach_method_kinds
from ikbench.bench.report.styles import METHOD_STYLES, attach_declared_styles
from ikbench.bench.report.summary import with_family_labels, write_summary
from ikbench.bench.results import (
    ENV_COLUMN,
    environment_id,
    legacy_environments,
    missing_column,
    parse_versions,
    read_checked_results,
)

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


EVERY_METHOD = "every method"
PROVENANCE_KEYS = ("versions", "environments")
# run.json keys the metadata table leaves out: shown in their own tables, or in the figures.
NOT_FACTS = (*PROVENANCE_KEYS, METHOD_STYLES, METHOD_KINDS)


def known_environments(
    results: pd.DataFrame, metadata: dict[str, Any] | None
) -> dict[str, dict[str, str]]:
    """``{env_id: {name: version}}`` from run.json's ``environments``, an older run.json's
    ``versions`` text, and an older CSV's ``versions`` column."""
    known = legacy_environments(results)
    recorded = (metadata or {}).get("environments")
    if isinstance(recorded, dict):
        known |= {str(k): dict(v) for k, v in recorded.items() if isinstance(v, dict)}
    older = (metadata or {}).get("versions")
    if isinstance(older, str) and parse_versions(older):
        known.setdefault(environment_id(parse_versions(older)), parse_versions(older))
    return known


def _methods_by_environment(results: pd.DataFrame) -> dict[str, list[str]]:
    """The methods of the rows of each ``env_id``, in first-seen order."""
    if ENV_COLUMN not in results or "method" not in results:
        return {}
    envs, methods = results[ENV_COLUMN].astype(str), results["method"].astype(str)
    pairs = dict.fromkeys(zip(envs, methods, strict=True))
    found: dict[str, list[str]] = {}
    for env, method in pairs:
        found.setdefault(env, []).append(method)
    return found


def _methods_text(methods: list[str], every: list[str]) -> str:
    unique = list(dict.fromkeys(methods))
    if every and set(unique) == set(every):
        return EVERY_METHOD
    return ", ".join(unique) or "–"


def _versions(results: pd.DataFrame, metadata: dict[str, Any] | None) -> pd.DataFrame:
    """One line per library and version: the methods whose rows it produced."""
    users = _methods_by_environment(results)
    every = list(dict.fromkeys(m for methods in users.values() for m in methods))
    cells: dict[tuple[str, str], list[str]] = {}
    for env, versions in known_environments(results, metadata).items():
        for library, version in versions.items():
            cells.setdefault((library, version), []).extend(users.get(env, []))
    lines = [
        (library, version, _methods_text(cells[(library, version)], every) if users else "–")
        for library, version in sorted(cells)
    ]
    return pd.DataFrame(lines, columns=["library", "version", "rows of"])


def _environment_table(results: pd.DataFrame, metadata: dict[str, Any] | None) -> pd.DataFrame:
    """One line per ``env_id`` of the rows: its methods, rows and libraries."""
    if ENV_COLUMN not in results:
        return pd.DataFrame()
    known = known_environments(results, metadata)
    counts = results[ENV_COLUMN].astype(str).value_counts(sort=False)
    users = _methods_by_environment(results)
    lines = [
        (env, ", ".join(users.get(env, [])), int(count), len(known[env]) if env in known else "?")
        for env, count in counts.items()
    ]
    return pd.DataFrame(lines, columns=["env_id", "methods", "rows", "libraries"])


def _provenance_blocks(results: pd.DataFrame, metadata: dict[str, Any] | None) -> list:
    blocks = []
    versions = _versions(results, metadata)
    if not versions.empty:
        caption = "Library versions that produced the numbers, and the methods whose rows each"
        blocks.append(table_block(versions, caption + " produced"))
    environments = _environment_table(results, metadata)
    if not environments.empty:
        unknown = (environments["libraries"] == "?").any()
        caption = (
            "Environments: the env_id cells of the rows, the methods and rows of each and how "
            "many libraries it names"
            + ("; '?' = not in run.json (not found or older), versions unknown" if unknown else "")
        )
        blocks.append(table_block(environments, caption))
    return blocks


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
        facts = {k: v for k, v in metadata.items() if k not in NOT_FACTS}
    facts = {**{k: _format_fact(v) for k, v in facts.items()}, **_csv_facts(results, source)}
    table = pd.DataFrame({"field": list(facts), "value": list(facts.values())})
    section.blocks.append(
        table_block(table, "Run: when, where, how (from run.json) and what (from the CSV)")
    )
    section.blocks.extend(_provenance_blocks(results, metadata))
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
    """The report as one HTML string (no external resource); the figures draw each method in
    the style run.json declares for it (``metadata``; :mod:`ikbench.bench.report.styles`)."""
    date = (metadata or {}).get("date_utc", "date unknown")
    subtitle = f"{len(results)} solves from {source}; run of {date}"
    results = with_family_labels(results)
    results = attach_method_kinds(attach_declared_styles(results, metadata), metadata)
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
    results = with_family_labels(results)
    summary = write_summary(results, out_dir)
    html = out_dir / "report.html"
    html.write_text(render_report(results, metadata, source, workers), encoding="utf-8")
    return summary, html


def rebuild_report(csv_path: Path, out_dir: Path, workers: int = 1) -> tuple[Path, Path]:
    """Rebuild summary.csv and report.html from a results.csv alone (and run.json beside it)."""
    results = read_checked_results(csv_path)
    try:
        return write_report(results, out_dir, load_metadata(csv_path), Path(csv_path).name, workers)
    except KeyError as exc:
        error = missing_column(exc, results, csv_path)
        if error is None:
            raise
        raise error from None
