"""HTML building blocks of the report site: plain tables, figures, folded sections.

Everything here returns HTML fragments (strings) with every value escaped; the page layout
(navigation, footer) lives in ``pipeline/viz/site/layout.py``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from html import escape
from typing import Any


def table(header: Sequence[str], rows: Iterable[Sequence[Any]], left: int = 1,
          classes: Iterable[Sequence[str]] | None = None) -> str:
    """An HTML table; the first ``left`` columns left-aligned; cells are escaped."""
    head = "".join(f'<th class="{"l" if i < left else ""}">{escape(str(h))}</th>'
                   for i, h in enumerate(header))
    body = []
    class_rows = list(classes) if classes is not None else None
    for r, row in enumerate(rows):
        cells = []
        for i, value in enumerate(row):
            css = ["l"] if i < left else []
            if class_rows is not None and class_rows[r][i]:
                css.append(class_rows[r][i])
            cells.append(f'<td class="{" ".join(css)}">{escape(fmt(value))}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4f}" if abs(value) < 10 else f"{value:,.0f}"
    return str(value)


def pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.1f} %"


def figure(src: str, alt: str, css: str = "") -> str:
    """An image, ``src`` relative to the site root (pages carry ``<base href>`` to it)."""
    style = f' class="{escape(css)}"' if css else ""
    return f'<img src="{escape(src)}" alt="{escape(alt)}"{style}>'


def details(title: str, body: str, open_: bool = False) -> str:
    """A section folded under its title: one click away, readable without JavaScript."""
    flag = " open" if open_ else ""
    return f"<details{flag}><summary>{escape(title)}</summary>\n{body}\n</details>"


def note(text: str) -> str:
    return f'<p class="note">{text}</p>'
