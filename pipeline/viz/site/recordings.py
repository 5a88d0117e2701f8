"""The recordings-and-logs page, built from a small index of files.

``build_index`` lists the ``.rrd`` and ``.mcap`` files of the artifact folders by name and size
(the bytes are never read: ``.rrd`` files differ on every write, so no stage hashes them). A
future ``record`` stage (issue 8) owns the index instead: it writes the same list of entries
as JSON, and the report stage passes that list to ``recordings_html`` in place of
``build_index(...)`` — one change.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from html import escape
from pathlib import Path

from pipeline.viz.report import note

KINDS = {".rrd": "rerun recording", ".mcap": "ROS 2 MCAP log"}


@dataclass(frozen=True)
class Folder:
    """A folder of recordings or logs, and what its files show (``{stem}`` is the file's
    name without extension)."""

    path: Path
    what: str
    details: Mapping[str, str] | None = None  # file stem -> what that file shows, if known


def _relative(path: Path, root: Path) -> str:
    try:
        return path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def open_command(rel_path: str) -> str:
    if rel_path.endswith(".rrd"):
        # Recordings open only in the viewer of the same rerun version: the project's own.
        return f".venv/bin/rerun {rel_path}"
    return f".venv/bin/python -m pipeline inspect {rel_path}"


def build_index(folders: Sequence[Folder], root: Path) -> list[dict]:
    """Entries ``{path, kind, what, bytes, open}``, ``path`` relative to the project root."""
    entries = []
    for folder in folders:
        if not folder.path.is_dir():
            continue
        for file in sorted(folder.path.iterdir()):
            if file.suffix not in KINDS or not file.is_file():
                continue
            rel = _relative(file, root)
            what = (folder.details or {}).get(file.stem) or folder.what.format(stem=file.stem)
            entries.append({"path": rel, "kind": KINDS[file.suffix], "what": what,
                            "bytes": file.stat().st_size, "open": open_command(rel)})
    return entries


def size_text(n: int) -> str:
    for unit, scale in (("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} B"


def recordings_html(entries: Sequence[Mapping], site_prefix: str) -> str:
    """A table of the entries. Files inside the site folder (``site_prefix``, e.g.
    ``reports/``) are links; files elsewhere are project-relative paths, not links."""
    if not entries:
        return note("No recordings or logs were found.")
    rows = []
    for e in entries:
        rel = e["path"]
        if rel.startswith(site_prefix):
            name = f'<a href="{escape(rel[len(site_prefix):])}">{escape(rel)}</a>'
        else:
            name = f"<code>{escape(rel)}</code>"
        rows.append(f'<tr><td class="l">{name}</td><td class="l nw">{escape(e["kind"])}</td>'
                    f'<td class="l">{escape(e["what"])}</td>'
                    f'<td class="nw">{size_text(int(e["bytes"]))}</td>'
                    f'<td class="l"><code>{escape(e["open"])}</code></td></tr>')
    total = sum(int(e["bytes"]) for e in entries)
    return (note(f"{len(entries)} files, {size_text(total)} in all. Commands run from the "
                 "project folder; rerun recordings open only in the viewer of the same rerun "
                 "version (the project's <code>.venv/bin/rerun</code>); MCAP logs also open in "
                 "Foxglove or any MCAP reader.")
            + '<table><tr><th class="l">file</th><th class="l">kind</th><th class="l">what it '
              'shows</th><th>size</th><th class="l">open with</th></tr>'
            + "".join(rows) + "</table>")

