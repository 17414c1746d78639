"""From a config file to a validated model: ``--set`` overrides, paths, the model its robot.kind
chooses, pydantic's first error as one line, and the sections an artifact stores."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from pipeline.config.arm import ArmConfig, FileDemos, SyntheticDemos
from pipeline.config.limits import MAX_DEPTH, MAX_ECHO, clip, echo
from pipeline.config.toy import LasaDemos, ToyConfig, ToyDemos, lasa_shape_refusal
from pipeline.config.yaml_loader import parse_yaml, read_config
from pipeline.errors import LamicError

# robot.kind chooses the pipeline, and so the model that validates the whole config.
Config = ToyConfig | ArmConfig
MODELS = {"point": ToyConfig, "urdf": ArmConfig}


# Sections whose ``kind`` chooses their model: an override that switches the kind drops the keys
# the new kind does not have (`--set demos.kind=file --set demos.path=F` on a synthetic config),
# keeping those both kinds share (dt, margin) and those set by an override.
KINDS = {"demos": {"synthetic": SyntheticDemos, "file": FileDemos, "toy": ToyDemos, "lasa": LasaDemos}}


def apply_overrides(raw: dict, overrides: list[str], source: str) -> dict:
    """Apply ``section.key=value`` overrides to a raw config; values are parsed as YAML. A key may
    index into a list (``obstacle.position.2=0.3``). An
    override of a KINDS section's kind to another kind keeps of the section only the keys that
    kind has, and those set by an earlier override."""
    set_by_user: set[tuple[str, ...]] = set()
    for item in overrides:
        key, sep, text = item.partition("=")
        path = key.strip().split(".")
        if not sep or not all(path):
            raise LamicError(f"--set {echo(item)}: expected section.key=value")
        if len(path) > MAX_DEPTH:
            raise LamicError(f"--set {clip(key)}: a key of {len(path)} parts; at most {MAX_DEPTH} allowed")
        node = raw
        for i, part in enumerate(path[:-1]):
            child = _element(node, part, item, path[:i]) if isinstance(node, list) else node.setdefault(part, {})
            if not isinstance(child, (dict, list)):
                raise LamicError(f"--set {echo(item)}: {clip('.'.join(path[: i + 1]))} is not a section")
            node = child
        value = parse_yaml(text, f"--set {clip(key)}")
        if isinstance(node, list):  # one element of a list: obstacle.position.0=0.3
            _element(node, path[-1], item, path[:-1])
            node[int(path[-1])] = value
            continue
        if len(path) == 2 and path[1] == "kind" and path[0] in KINDS and node.get("kind") != value:
            model = KINDS[path[0]].get(value) if isinstance(value, str) else None
            if model is not None:
                for name in [k for k in node if k not in model.model_fields and (path[0], k) not in set_by_user]:
                    del node[name]
        node[path[-1]] = value
        set_by_user.add(tuple(path))
    return raw


def _element(items: list, part: str, item: str, where: list[str]):
    """Element ``part`` (a 0-based index) of a list an override reaches into."""
    if not (part.isdigit() and int(part) < len(items)):
        raise LamicError(f"--set {echo(item)}: {clip('.'.join(where))} is a list of {len(items)}; "
                         f"index it by 0 to {len(items) - 1}")
    return items[int(part)]


def _key(part: Any) -> str:
    """A key of a location (a name, an index or a YAML key of any type) for a message."""
    return clip(part if isinstance(part, str) else echo(part), MAX_ECHO // 2)


def _describe(err: ValidationError, source: str, model=None) -> str:
    """The first of pydantic's errors as one line, every key and value in it cut to MAX_ECHO. In the
    sections ``model.UNTAGGED`` names, the kind pydantic puts in the key path is left out."""
    errors = err.errors()
    first = errors[0]
    parts = list(first["loc"])
    if len(parts) > 1 and parts[0] in getattr(model, "UNTAGGED", ()) and parts[1] in KINDS.get(parts[0], {}):
        del parts[1]
    loc = clip(".".join(_key(p) for p in parts))
    message = clip(first["msg"].removeprefix("Value error, "), 2 * MAX_ECHO)
    value = first.get("input")
    got = "" if first["type"] == "missing" or isinstance(value, dict) else f" (got {echo(value)})"
    more = len(errors) - 1
    tail = f"; and {more} more problem{'s' * (more > 1)}" if more else ""
    return f"{source}: {loc + ': ' if loc else ''}{message}{got}{tail}"


def load_config(path: str | Path, overrides: list[str] | None = None) -> Config:
    """Read, override and validate a config file.

    Raises
    ------
    LamicError
        One line naming the file, the key path and what would be valid.
    """
    path = Path(path)
    raw = parse_yaml(read_config(path), str(path))
    if raw is None:
        raise LamicError(f"{path}: the config is empty; it needs at least run, robot, obstacle, demos and train_cdmp")
    if not isinstance(raw, dict):
        raise LamicError(f"{path}: the config must be a mapping of sections, got {type(raw).__name__}")
    raw = apply_overrides(raw, overrides or [], str(path))
    kind = raw.get("robot", {}).get("kind") if isinstance(raw.get("robot"), dict) else None
    if not isinstance(kind, str) or kind not in MODELS:  # a list or mapping is no kind (and unhashable)
        raise LamicError(f"{path}: robot.kind: expected one of {', '.join(map(repr, MODELS))} (got {echo(kind)})")
    if "obstacle" not in raw and "obstacles" not in raw:  # where pydantic would name it, after robot
        raise LamicError(f"{path}: obstacle: Field required (one obstacle; or obstacles, a list of them)")
    demos = raw.get("demos")
    if kind == "point" and isinstance(demos, dict) and demos.get("kind") == "lasa" and "shape" in demos:
        refusal = lasa_shape_refusal(demos["shape"])  # every valid name, which pydantic's message would cut
        if refusal:
            raise LamicError(f"{path}: {refusal}")
    _resolve_paths(raw, path.parent)
    try:
        config = MODELS[kind].model_validate(raw)
    except ValidationError as err:
        raise LamicError(_describe(err, str(path), MODELS[kind])) from None
    config._source = str(path)
    config._overrides = tuple(overrides or [])
    return config


# Config keys naming files; relative ones are resolved against the config file's folder.
PATH_KEYS = (("robot", "urdf"), ("demos", "path"))


def _resolve_paths(raw: dict, folder: Path) -> None:
    for section, key in PATH_KEYS:
        node = raw.get(section)
        if isinstance(node, dict) and isinstance(node.get(key), str):
            node[key] = str((folder / node[key]).resolve())


def section_dump(config: Config, names: tuple[str, ...]) -> dict:
    """The validated sections ``names`` as plain JSON-ready data, defaults included; a section the
    config leaves out and that has no default (``obstacles`` beside ``obstacle``) is left out."""
    data = config.model_dump(mode="json")
    return {name: data[name] for name in names if data[name] is not None}
