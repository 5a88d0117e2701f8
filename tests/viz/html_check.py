"""A strict reading of the site's HTML with the standard library's parser: tags must nest and
close, and every link, image and summary value is collected."""

from __future__ import annotations

from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

VOID = {"meta", "link", "img", "br", "hr", "input", "base", "wbr", "source", "col"}


@dataclass
class Parsed:
    links: list[str] = field(default_factory=list)  # href and src, resolved against <base>
    values: dict[str, str | None] = field(default_factory=dict)  # data-key -> data-value
    cell_text: dict[str, str] = field(default_factory=dict)  # data-key -> shown text
    text: str = ""


class _Strict(HTMLParser):
    def __init__(self, where: str):
        super().__init__(convert_charrefs=True)
        self.where, self.stack, self.out = where, [], Parsed()
        self.base = ""
        self.key: str | None = None
        self.chunks: list[str] = []

    def error(self, message: str) -> None:
        raise AssertionError(f"{self.where}:{self.getpos()[0]}: {message}")

    def handle_starttag(self, tag, attrs):
        names = [a for a, _ in attrs]
        if len(names) != len(set(names)):
            self.error(f"<{tag}> repeats an attribute: {names}")
        a = dict(attrs)
        if tag == "base":
            self.base = a.get("href") or ""
            return
        for name in ("href", "src"):
            if a.get(name):
                self.out.links.append(self.base + a[name])
        if tag == "td" and "data-key" in a:
            self.key = a["data-key"]
            self.out.values[self.key] = a.get("data-value")
            self.out.cell_text[self.key] = ""
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.error(f"</{tag}> closes <{self.stack[-1] if self.stack else 'nothing'}>")
        self.stack.pop()
        if tag == "td":
            self.key = None

    def handle_data(self, data):
        self.chunks.append(data)
        if self.key is not None:
            self.out.cell_text[self.key] += data


def parse(path: Path) -> Parsed:
    parser = _Strict(str(path))
    parser.feed(path.read_text(encoding="utf-8"))
    parser.close()
    if parser.stack:
        raise AssertionError(f"{path}: unclosed tags at the end: {parser.stack}")
    parser.out.text = "".join(parser.chunks)
    return parser.out


def unresolved(site: Path, page: Path, links: list[str]) -> list[str]:
    """Links that do not lead to a file inside the site folder (or that leave the machine)."""
    bad = []
    for link in links:
        url = urlparse(link)
        if url.scheme or url.netloc:
            bad.append(f"{link} (external)")
            continue
        target = (page.parent / unquote(url.path)).resolve()
        if not target.is_file() or not target.is_relative_to(site.resolve()):
            bad.append(link)
    return bad
