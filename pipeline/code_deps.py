"""Which project files a module's code depends on, read from the source, never imported.

A stage re-runs when its code changes, and its code is the stage module plus every project
module it imports, transitively: ``import`` and ``from ... import`` statements anywhere in the
file (inside functions too, where heavy libraries are imported lazily), the packages on each
module's path (their ``__init__.py`` runs on import), and the data files a module reads, which it
names in a module-level ``DATA_FILES`` tuple of glob patterns relative to its own folder::

    DATA_FILES = ("scenarios/*.toml",)

Imports under ``if __name__ == "__main__":`` are left out: that block is the module's command
line (e.g. a stage's ``--full`` entry, which drives the runner), not code its ``run`` uses, and
counting it would re-run every such stage whenever the runner changed.

Only modules under the code root (``pipeline/``, ``stages/``) count; third-party libraries are
pinned in ``pyproject.toml``. Dynamic imports (``importlib.import_module(name)``) are not seen:
the runner's own discovery of stages is the one place that uses them.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pipeline.file_cache import FileCache

#: The file cache's key for a file's imports; a new rule for reading them needs a new key, so
#: imports cached under the old rule are read again.
IMPORTS_KEY = "imports-v2"

#: Top-level packages whose modules are project code.
PROJECT_PACKAGES = ("pipeline", "stages")


class CodeIndex:
    """Resolves module names to files under ``root`` and caches each file's direct deps."""

    def __init__(self, root: str | Path, packages: tuple[str, ...] = PROJECT_PACKAGES,
                 cache: FileCache | None = None):
        self.root = Path(root).resolve()
        self.cache = cache
        self.packages = packages
        self._direct: dict[Path, tuple[Path, ...]] = {}

    def module_file(self, name: str) -> Path | None:
        """The file that ``import name`` runs, or None if it is not project code."""
        if name.split(".")[0] not in self.packages:
            return None
        base = self.root.joinpath(*name.split("."))
        for candidate in (base.with_suffix(".py"), base / "__init__.py"):
            if candidate.is_file():
                return candidate
        return None

    def _package_inits(self, name: str) -> list[Path]:
        parts = name.split(".")
        found = []
        for i in range(1, len(parts)):
            init = self.root.joinpath(*parts[:i], "__init__.py")
            if init.is_file():
                found.append(init)
        return found

    def _module_name(self, file: Path) -> str:
        rel = file.relative_to(self.root).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts.pop()
        return ".".join(parts)

    def _imports(self, file: Path) -> tuple[list[str], list[str]]:
        """(module names imported anywhere in the file, its DATA_FILES patterns)."""
        if self.cache is not None:
            known = self.cache.get(file, IMPORTS_KEY)
            if known is not None:
                return known["names"], known["data"]
        tree = ast.parse(file.read_bytes(), filename=str(file))
        here = self._module_name(file)
        package = here if file.name == "__init__.py" else here.rpartition(".")[0]
        names: list[str] = []
        for node in _walk_outside_main(tree):
            if isinstance(node, ast.Import):
                names.extend(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")
                    anchor = anchor[: len(anchor) - (node.level - 1)]
                    base = ".".join([*anchor, base] if base else anchor)
                names.append(base)
                # ``from pkg import sub`` imports the submodule when one of that name exists.
                names.extend(f"{base}.{alias.name}" for alias in node.names)
        names = [n for n in dict.fromkeys(names) if n.split(".")[0] in self.packages]
        patterns = data_patterns(tree, file)
        if self.cache is not None:
            self.cache.put(file, IMPORTS_KEY, {"names": names, "data": patterns})
        return names, patterns

    def direct(self, file: Path) -> tuple[Path, ...]:
        """Project files one file imports or reads (not transitively)."""
        file = file.resolve()
        if file in self._direct:
            return self._direct[file]
        names, patterns = self._imports(file)
        deps: list[Path] = []
        for name in names:
            target = self.module_file(name)
            if target is not None:
                deps.append(target.resolve())
                deps.extend(p.resolve() for p in self._package_inits(name))
        deps.extend(sorted(p.resolve() for pattern in patterns for p in file.parent.glob(pattern)
                           if p.is_file()))
        result = tuple(dict.fromkeys(d for d in deps if d != file))
        self._direct[file] = result
        return result

    def closure(self, file: str | Path) -> list[Path]:
        """The file, the project files it imports transitively, and the data they read."""
        start = Path(file).resolve()
        seen: dict[Path, None] = {}
        stack = [start, *(p.resolve() for p in self._package_inits(self._module_name(start)))]
        while stack:
            current = stack.pop()
            if current in seen:
                continue
            seen[current] = None
            if current.suffix == ".py":
                stack.extend(self.direct(current))
        return sorted(seen)


def _is_main_guard(node: ast.AST) -> bool:
    """``if __name__ == "__main__":``"""
    if not isinstance(node, ast.If) or not isinstance(node.test, ast.Compare):
        return False
    test = node.test
    sides = [test.left, *test.comparators]
    return (len(test.ops) == 1 and isinstance(test.ops[0], ast.Eq)
            and any(isinstance(s, ast.Name) and s.id == "__name__" for s in sides)
            and any(isinstance(s, ast.Constant) and s.value == "__main__" for s in sides))


def _walk_outside_main(tree: ast.AST):
    """Every node of ``tree`` except the body of a module-level ``__main__`` guard (its
    ``else`` branch still runs on import, so it counts)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        if isinstance(node, ast.Module):
            for child in node.body:
                todo.extend(child.orelse if _is_main_guard(child) else [child])
        else:
            todo.extend(ast.iter_child_nodes(node))


def data_patterns(tree: ast.Module, file: Path) -> list[str]:
    """The module's top-level ``DATA_FILES`` glob patterns."""
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name) and node.targets[0].id == "DATA_FILES"):
            try:
                patterns = ast.literal_eval(node.value)
            except ValueError:
                raise ValueError(f"{file}: DATA_FILES must be a literal tuple of glob "
                                 "patterns") from None
            if not all(isinstance(p, str) for p in patterns):
                raise ValueError(f"{file}: DATA_FILES must be a tuple of strings")
            return list(patterns)
    return []
