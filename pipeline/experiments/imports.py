"""A command's config, with the run's recorded import of demonstrations (`lamic demos --from`).

A run whose demonstrations were imported (`lamic demos --from FILE`, see ``remember_import``)
keeps them: its runs/<run>/import.json holds the overrides that import applied, and every later
command on that run applies them before its own ``--set`` (``load``), so `lamic status` and
`lamic run` see the import as the run's demos section, not as a change to undo.
"""

from __future__ import annotations

import json
from pathlib import Path

from pipeline import store
from pipeline.config import Config, load_config
from pipeline.errors import LamicError
from pipeline.experiments.inputs import file_hash
from pipeline.experiments.layout import Paths
from pipeline.experiments.locks import locked

IMPORT = "import.json"  # runs/<run>/import.json: the demonstrations `lamic demos --from` imported


def load(config_file: Path, sets: list[str], root: Path = Path(".")) -> tuple[Config, Paths]:
    """The config of a command (the file, then the run's import, then ``sets``) and its paths."""
    config = load_config(config_file, sets)
    paths = Paths(root=root, name=config.run.name)
    imported = imported_overrides(paths)
    if imported:
        config = load_config(config_file, [*imported, *sets])
    return config, paths


def imported_overrides(paths: Paths) -> list[str]:
    """The overrides of the run's recorded import, or [] if it has none."""
    from pipeline.userfile import read_bounded

    path = paths.runs / IMPORT
    if not path.exists():
        return []
    data = read_bounded(path, 64 * 1024, refusal="cannot read the run's import record", missing="missing")
    try:
        overrides = json.loads(data)["overrides"]
    except (ValueError, KeyError, TypeError):
        overrides = None
    if not (isinstance(overrides, list) and all(isinstance(o, str) and o.startswith("demos.") for o in overrides)):
        raise LamicError(f"{path}: not an import record of lamic (expected {{\"overrides\": [\"demos.kind=file\", ...]}}); "
                         f"remove it, or rerun `lamic demos --from FILE`")
    return overrides


def remember_import(paths: Paths, overrides: list[str], file: Path) -> None:
    """Record that the run's demos are imported from ``file`` by ``overrides`` (under ``locked``)."""
    record = {"overrides": overrides, "file": str(file.resolve()), "sha256": file_hash(file)}
    store.write_file_atomic(paths.runs / IMPORT, (json.dumps(record, indent=2) + "\n").encode())


def forget_import(paths: Paths) -> bool:
    """Drop the run's import record (under ``locked``); whether there was one."""
    path = paths.runs / IMPORT
    existed = path.exists()
    path.unlink(missing_ok=True)
    return existed


def drop_import(config_file: Path, sets: list[str], root: Path = Path(".")) -> Paths | None:
    """`lamic demos --no-import`: forget the run's import, holding its lock; the run's paths if it
    had one, else None."""
    _, paths = load(config_file, sets, root)
    with locked(paths):
        return paths if forget_import(paths) else None


def from_overrides(config_file: Path, from_: Path, sets: list[str]) -> list[str]:
    """The overrides of `lamic demos --from FILE`: demos.kind=file, then demos.path=FILE (the kind
    switch keeps the config's dt and margin, pipeline.config.KINDS). A --set that replaces what
    --from sets (demos, demos.kind, demos.path) is a conflict, refused. The toy takes recorded
    demonstrations in its point's coordinates x, y(, z), as the arm takes its joints'."""
    for item in sets:
        key = [part.strip() for part in item.partition("=")[0].split(".")]
        if key[0] == "demos" and (len(key) == 1 or key[1] in ("kind", "path")):
            raise LamicError(
                f"--set {item!r} conflicts with --from {from_}: --from sets demos.kind=file and demos.path; "
                f"give one or the other (other demos keys, e.g. demos.dt or demos.margin, may be set with --from)"
            )
    return ["demos.kind=file", f"demos.path={json.dumps(str(from_.resolve()))}"]
