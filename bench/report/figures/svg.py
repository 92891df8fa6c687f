"""Figures with the report's defaults, and their inline SVG markup (text drawn as paths,
no metadata, element ids unique in the page)."""

from __future__ import annotations

import hashlib
import io
import re
from typing import Any

import matplotlib as mpl
from matplotlib.figure import Figure
from matplotlib.typing import RcKeyType

_SVG_RC: dict[RcKeyType, Any] = {"svg.fonttype": "path", "svg.hashsalt": "ikbench", "font.size": 9}


def figure(
    width_in: float,
    height_in: float,
    *,
    left_in: float = 0.65,
    right: float = 0.78,
    bottom_in: float = 0.5,
    top_in: float = 0.3,
    wspace: float = 0.35,
    hspace: float = 0.3,
) -> Figure:
    """A Figure with the report's defaults (no pyplot, no global state).

    Margins are fixed (in inches, or a fraction for ``right``, where a legend may go) rather
    than computed by a layout engine, which would cost a full extra draw per figure.
    """
    with mpl.rc_context(_SVG_RC):
        fig = Figure(figsize=(width_in, height_in))
    fig.subplots_adjust(
        left=left_in / width_in,
        right=right,
        bottom=bottom_in / height_in,
        top=1.0 - top_in / height_in,
        wspace=wspace,
        hspace=hspace,
    )
    return fig


def to_svg(fig: Figure, key: str = "") -> str:
    """Inline SVG markup of ``fig``: no XML prolog, no metadata, ids unique in the page.

    Args:
        fig: The figure (closed afterwards by dropping it; no pyplot state is involved).
        key: Text unique to this figure in the page (e.g. its caption); element ids get a
            prefix hashed from it and the SVG, so that a page's figures never share an id
            and the same input gives the same markup.
    """
    buffer = io.StringIO()
    with mpl.rc_context(_SVG_RC):
        fig.savefig(buffer, format="svg", metadata={"Date": None})
    text = buffer.getvalue()
    text = text[text.index("<svg") :]
    text = re.sub(r"<metadata>.*?</metadata>\s*", "", text, flags=re.DOTALL)
    prefix = "f" + hashlib.sha1((key + text).encode()).hexdigest()[:10] + "-"
    text = re.sub(r'\bid="([^"]+)"', rf'id="{prefix}\1"', text)
    text = re.sub(r'href="#([^"]+)"', rf'href="#{prefix}\1"', text)
    text = re.sub(r"url\(#([^)]+)\)", rf"url(#{prefix}\1)", text)
    return text
