"""The page frame shared by every page of the site: style, navigation bar, provenance footer.

Pages under ``pages/`` carry ``<base href="../">`` so every link and image is written relative
to the site root, whichever page it is on. No script, no external resource: it opens from disk.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from html import escape

STYLE = """
body { font-family: system-ui, sans-serif; margin: 0 auto 2em; max-width: 1360px; color: #222;
       padding: 0 12px; }
nav { position: sticky; top: 0; background: #fafafa; border-bottom: 1px solid #ddd;
      padding: 6px 0; font-size: 0.9em; z-index: 1; }
nav a { margin-right: 1.1em; text-decoration: none; color: #1a55a0; }
nav a.here { font-weight: bold; color: #222; }
h1 { font-size: 1.35em; margin: 0.5em 0 0.2em; }
table { border-collapse: collapse; margin: 0.4em 0 1.2em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }
th { background: #f0f0f0; } td.l, th.l { text-align: left; }
td.good { background: #e6f4ea; } td.bad { background: #fde7e7; } td.none { color: #777; }
table.summary { font-size: 0.8em; } table.summary td { padding: 0.1em 0.45em; }
table.summary td.fam { background: #f7f7f7; font-weight: bold; vertical-align: top;
                       white-space: normal; width: 9em; }
table.one-line td { white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
table.one-line td.what { max-width: 26em; } table.one-line td.pub { max-width: 24em; }
table.one-line td.proto { max-width: 17em; }
small.src { color: #666; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.4em 0; } img.half { max-width: 48%; }
.note { color: #555; font-size: 0.9em; max-width: 70em; margin: 0.3em 0; }
details { margin: 0.5em 0; border: 1px solid #e4e4e4; padding: 0.3em 0.6em; }
summary { cursor: pointer; font-weight: bold; }
footer { margin-top: 2em; border-top: 1px solid #ddd; color: #666; font-size: 0.78em; }
td.nw { white-space: nowrap; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def nav(items: Sequence[tuple[str, str]], current: str) -> str:
    """Links (label, path from the site root); the current page is marked, not linked away."""
    here = ' class="here"'
    links = [f'<a href="{escape(href)}"{here if href == current else ""}>{escape(label)}</a>'
             for label, href in items]
    return "<nav>" + "".join(links) + "</nav>"


def footer(provenance: Mapping[str, object]) -> str:
    versions = provenance.get("libraries", {})
    libs = ", ".join(f"{escape(k)} {escape(str(v))}" for k, v in dict(versions).items())
    return (
        "<footer><p>"
        f"Built {escape(str(provenance.get('date', '–')))} from commit "
        f"<code>{escape(str(provenance.get('commit', 'unknown')))}</code>; params.toml sha256 "
        f"<code>{escape(str(provenance.get('params_sha256', 'unknown'))[:16])}</code>; "
        f"machine: {escape(str(provenance.get('machine', '–')))}; "
        f"Python {escape(str(provenance.get('python', '–')))}.</p>"
        f"<p>Libraries: {libs or '–'}.</p></footer>"
    )


def page(title: str, body: str, nav_items: Sequence[tuple[str, str]], current: str,
         provenance: Mapping[str, object]) -> str:
    """A whole HTML page; ``current`` is its path from the site root (e.g. ``pages/uci.html``)."""
    depth = current.count("/")
    base = f'<base href="{"../" * depth}">' if depth else ""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">{base}'
        f"<title>{escape(title)}</title><style>{STYLE}</style></head><body>"
        f"{nav(nav_items, current)}<h1>{escape(title)}</h1>\n{body}\n{footer(provenance)}"
        "</body></html>\n"
    )
