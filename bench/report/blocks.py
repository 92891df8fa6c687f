"""The building blocks of the HTML report: sections of captioned figures and tables."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import pandas as pd
from markupsafe import Markup

from ikbench.bench.report.applicable import applicable, not_applicable_note
from ikbench.bench.report.figures import to_svg

NO_DATA = "No data in this run"
BlockKind = Literal["figure", "table", "note", "nodata"]


@dataclass(frozen=True)
class Block:
    """One captioned item of a section.

    Attributes:
        kind: ``figure`` (inline SVG), ``table`` (pandas HTML), ``note`` or ``nodata``.
        caption: One line saying what the item shows and its units.
        html: The item's markup (empty for notes).
        heading: Optional sub-heading shown above the item (e.g. the family).
    """

    kind: BlockKind
    caption: str
    html: Markup = field(default_factory=Markup)
    heading: str = ""


@dataclass
class Section:
    """A titled section of the report."""

    key: str
    title: str
    intro: str = ""
    blocks: list[Block] = field(default_factory=list)

    def nodata(self, why: str) -> Section:
        """Mark the section empty, saying why (e.g. which rows would feed it)."""
        self.blocks.append(Block("nodata", f"{NO_DATA}: {why}."))
        return self


@dataclass(frozen=True)
class SectionSpec:
    """A section of the report: its anchor, title and first sentence, and how to fill it.

    Attributes:
        key: HTML id of the section.
        title: Its heading (the only place the title is written).
        fill: ``fill(section, results) -> section`` adds the blocks from the typed results
            (:func:`ikbench.bench.results.read_results`), or marks the section empty.
        intro: One or two sentences under the title.
        families: The families the section shows (empty: every family); the note on the
            ``not_applicable`` rows left out names only theirs.
        all_rows: Whether ``fill`` gets the ``not_applicable`` rows too (a section that
            counts them); otherwise it gets :func:`applicable` rows only.
    """

    key: str
    title: str
    fill: Callable[[Section, pd.DataFrame], Section]
    intro: str = ""
    families: tuple[str, ...] = ()
    all_rows: bool = False

    def build(self, results: pd.DataFrame) -> Section:
        """The filled section; unless ``all_rows``, from the applicable rows, with a note
        naming the ``not_applicable`` rows of its families when it shows any data."""
        section = Section(self.key, self.title, self.intro)
        if self.all_rows:
            return self.fill(section, results)
        section = self.fill(section, applicable(results))
        note = not_applicable_note(self._scope(results))
        if note and any(block.kind != "nodata" for block in section.blocks):
            section.blocks.append(note_block(note[0].upper() + note[1:] + "."))
        return section

    def _scope(self, results: pd.DataFrame) -> pd.DataFrame:
        if not self.families or "family" not in results:
            return results
        return results[results["family"].isin(self.families)]


def figure_block(fig, caption: str, heading: str = "") -> Block:
    """A figure block from a matplotlib Figure (rendered to inline SVG now)."""
    return Block("figure", caption, Markup(to_svg(fig, heading + caption)), heading)


def _cell(value: object) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        if math.isinf(value):
            return "∞"
        return f"{value:.6g}" if abs(value) >= 100 else f"{value:.4g}"
    return str(value)


def table_block(table: pd.DataFrame, caption: str, heading: str = "", index: bool = False) -> Block:
    """A table block rendered by pandas' Styler: values escaped, text columns left-aligned.

    Floats show 4 significant digits (6 from 100 up, so that no exponent hides digits).
    """
    text_columns = [c for c in table.columns if not pd.api.types.is_numeric_dtype(table[c])]
    styler = table.style.format(_cell, escape="html").format_index(escape="html", axis=1)
    uuid = hashlib.sha1((heading + caption + table.to_csv()).encode()).hexdigest()[:10]
    styler = styler.set_table_attributes('class="data"').set_uuid(uuid)
    if text_columns:
        styler = styler.set_properties(subset=text_columns, **{"text-align": "left"})
        long_text = [c for c in text_columns if table[c].astype(str).str.len().max() > 32]
        if long_text:  # sentences wrap instead of widening the table
            styler = styler.set_properties(
                subset=long_text, **{"white-space": "normal", "min-width": "14em"}
            )
    if not index:
        styler = styler.hide(axis="index")
    return Block("table", caption, Markup(styler.to_html()), heading)


def note_block(text: str, heading: str = "") -> Block:
    """A plain sentence (e.g. how to read the section)."""
    return Block("note", text, Markup(), heading)
