"""The static HTML report: plain tables and PNG figures, opens from disk with no network."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from html import escape
from typing import Any

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1300px; color: #222; }
table { border-collapse: collapse; margin: 0.6em 0 1.4em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.55em; text-align: right; }
th { background: #f0f0f0; } td.l, th.l { text-align: left; }
td.good { background: #e6f4ea; } td.bad { background: #fde7e7; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.4em 0; }
.note { color: #555; font-size: 0.9em; max-width: 60em; }
h2 { border-bottom: 2px solid #ddd; padding-bottom: 0.2em; margin-top: 2em; }
"""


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


def figure(src: str, alt: str) -> str:
    return f'<img src="{escape(src)}" alt="{escape(alt)}">'


def page(title: str, sections: Mapping[str, str], intro: str = "") -> str:
    nav = " · ".join(f'<a href="#s{i}">{escape(name)}</a>' for i, name in enumerate(sections))
    parts = [f'<h2 id="s{i}">{escape(name)}</h2>\n{body}'
             for i, (name, body) in enumerate(sections.items())]
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{escape(title)}</title><style>{STYLE}</style></head><body>"
        f"<h1>{escape(title)}</h1>{intro}<p>{nav}</p>" + "\n".join(parts) + "</body></html>\n"
    )
