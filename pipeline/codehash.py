"""The code a stage runs, as hashes of its parsed modules: the freshness of code (issue 15).

A stage runs its module (pipeline/stages/<module>.py) and every lamic module that module imports,
transitively: at the top, inside functions (the lazy imports of a fast start) and through the
packages that hold them (importing pipeline.core.fields runs pipeline/core/__init__.py too).
Imports under ``if TYPE_CHECKING:`` never run and do not count.

Each module's hash is taken over its syntax tree with the docstrings removed (``ast.dump`` leaves
out line numbers and columns), so a comment, a docstring, blank lines or a reformatting change
nothing, while any change to what the code does changes the hash. This is the rule DVC and
Snakemake apply to a step's code, made blind to what cannot change a result.

Parsing the ~50 files takes 0.15 s, half of `lamic status`'s budget, so each file's result is kept
in pipeline/__pycache__/lamic-code.json under the sha256 of its bytes (content, never a time,
decides), written atomically; where that folder cannot be written, nothing is cached. Within one
process, a file whose inode, size and modification time are those it had when it was read is not
read again (`lamic runs` asks for every stage of every run).
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
from pathlib import Path

PACKAGE = "pipeline"
# The folder that holds the `pipeline` package; tests point it at an edited copy of the code.
ROOT = Path(__file__).resolve().parents[1]
MAX_ENTRIES = 1000  # cached file versions before the unused ones are dropped


def stage_code(module: str, root: Path | None = None) -> dict[str, str]:
    """The code stage module ``pipeline.stages.<module>`` runs: {file relative to the root, e.g.
    "pipeline/core/fields.py": sha256 of its docstring-free syntax tree}, sorted by file."""
    return module_code(f"{PACKAGE}.stages.{module}", root)


def module_code(dotted: str, root: Path | None = None) -> dict[str, str]:
    """The code lamic module ``dotted`` (e.g. "pipeline.core.rollout_kernel") runs: itself and
    every lamic module it imports, transitively, as ``stage_code`` gives it."""
    root = ROOT if root is None else root
    cache = _Cache(root / PACKAGE / "__pycache__" / "lamic-code.json")
    seen: dict[str, str] = {}
    looked_up: set[str] = set()  # dotted names already resolved: most imports name a known module
    todo = [dotted]
    while todo:
        name = todo.pop()
        for dotted in _with_packages(name):
            if dotted in looked_up:
                continue
            looked_up.add(dotted)
            path = _module_file(root, dotted)
            rel = path.relative_to(root).as_posix() if path else None
            if rel is None or rel in seen:
                continue
            digest, imports = cache.parsed(path)
            seen[rel] = digest
            todo += [m for m in imports if m == PACKAGE or m.startswith(PACKAGE + ".")]
    cache.save()
    return dict(sorted(seen.items()))


def changed(recorded: dict[str, str], current: dict[str, str]) -> list[str]:
    """The files whose code differs between two ``stage_code`` maps (added, removed or edited)."""
    return sorted(f for f in set(recorded) | set(current) if recorded.get(f) != current.get(f))


def _with_packages(dotted: str) -> list[str]:
    """A module and the packages above it: importing a.b.c runs a, a.b and a.b.c."""
    parts = dotted.split(".")
    return [".".join(parts[: i + 1]) for i in range(len(parts))]


def _module_file(root: Path, dotted: str) -> Path | None:
    """The source file of a lamic module or package, or None if there is none (a name imported
    from a module, such as pipeline.config.Config, is not a module)."""
    base = root.joinpath(*dotted.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


# In this process, each file's result by its (inode, size, mtime): `lamic runs` asks for the code of
# every stage of every run, and a file unchanged since it was last read needs no reading.
_STAT_MEMO: dict[Path, tuple[tuple[int, int, int], tuple[str, list[str]]]] = {}


class _Cache:
    """Each file's (code hash, imports) by the sha256 of its bytes, in one JSON file (read only
    when a file is not in this process's memo)."""

    def __init__(self, path: Path):
        self.path = path
        self.dirty = False
        self.used: set[str] = set()
        self._entries: dict | None = None

    @property
    def entries(self) -> dict:
        if self._entries is None:
            try:
                self._entries = json.loads(self.path.read_text())
            except (OSError, ValueError):
                self._entries = {}
            if not isinstance(self._entries, dict):
                self._entries = {}
        return self._entries

    def parsed(self, path: Path) -> tuple[str, list[str]]:
        info = path.stat()
        stamp = (info.st_ino, info.st_size, info.st_mtime_ns)
        memo = _STAT_MEMO.get(path)
        if memo is not None and memo[0] == stamp:
            return memo[1]
        result = self._parsed(path)
        _STAT_MEMO[path] = (stamp, result)
        return result

    def _parsed(self, path: Path) -> tuple[str, list[str]]:
        source = path.read_bytes()
        key = hashlib.sha256(source).hexdigest()
        self.used.add(key)
        entry = self.entries.get(key)
        if not (isinstance(entry, list) and len(entry) == 2):
            entry = list(_parse(source, path))
            self.entries[key] = entry
            self.dirty = True
        return entry[0], list(entry[1])

    def save(self) -> None:
        if not self.dirty:
            return
        if len(self.entries) > MAX_ENTRIES:  # old versions of edited files: keep what is in use
            self._entries = {k: v for k, v in self.entries.items() if k in self.used}
        tmp = self.path.with_name(f"{self.path.name}.{os.getpid()}.tmp")
        try:
            self.path.parent.mkdir(exist_ok=True)
            tmp.write_text(json.dumps(self.entries))
            os.replace(tmp, self.path)
        except OSError:  # a read-only install: parse again next time
            tmp.unlink(missing_ok=True)


def _parse(source: bytes, path: Path) -> tuple[str, list[str]]:
    """A file's code hash and the modules it imports."""
    tree = ast.parse(source, filename=str(path))
    imports = _imports(tree, _package_of(path))
    _strip_docstrings(tree)
    return hashlib.sha256(ast.dump(tree).encode()).hexdigest(), imports


def _package_of(path: Path) -> str:
    """The dotted package a file belongs to (for its relative imports), from the folders that hold
    an __init__.py above it."""
    parts = []
    folder = path.parent
    while (folder / "__init__.py").is_file():
        parts.append(folder.name)
        folder = folder.parent
    return ".".join(reversed(parts))


def _imports(tree: ast.Module, package: str) -> list[str]:
    """Every module an ``import`` or ``from ... import`` may load, outside TYPE_CHECKING blocks;
    for ``from m import n`` both m and m.n (n may be a submodule)."""
    skipped = {id(node) for block in ast.walk(tree) if _is_type_checking(block) for node in ast.walk(block)}
    out = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            out.append(base)
            out += [f"{base}.{alias.name}" for alias in node.names if alias.name != "*"]
    return out


def _is_type_checking(node: ast.AST) -> bool:
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _strip_docstrings(tree: ast.Module) -> None:
    """Remove the docstring of the module and of every class and function (they change no result)."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
