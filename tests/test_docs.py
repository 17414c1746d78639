"""README.md agrees with the code (issue 15, item 7).

The config table (section "## Config format") names every key of every config model in
pipeline/config/__init__.py, nested keys included, and no key that does not exist. Its rules, which the
parser holds the table to:

* a row is a section in backticks, optionally followed by "(toy)" or "(arm)" (other words in those
  parentheses are free); a row without a pipeline is a section both pipelines have;
* its keys are the code spans outside parentheses; text in parentheses is a value, a default or a
  description, never a key;
* a key that is a section of its own is named with its keys: `fields: {khatib: {eta, rho0}, ...}`;
* `kind: X` names the kind of the row's model, and picks it where the kind chooses the model
  (demos in the arm: one row per kind);
* a number right after a key, `dpi` (120), is its default, and must be the model's.

Besides: every config key the README names elsewhere (`demos.path`, --set obstacle.position.0=...)
exists; the commands table names every command `lamic --help` lists, and no other; every option of
a `lamic COMMAND ...` the README quotes exists; every `make TARGET` it names is in the Makefile.
"""

from __future__ import annotations

import inspect
import math
import re
import types
import typing
from pathlib import Path

import pytest
import typer
from pydantic import BaseModel
from typer.testing import CliRunner

from cli.main import app
from pipeline.config import MODELS

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")
PIPELINES = {model.kind: model for model in MODELS.values()}  # {"toy": ToyConfig, "arm": ArmConfig}
NAME = r"[a-z_][a-z0-9_]*"
FILE_SUFFIXES = {"md", "html", "h5", "json", "csv", "png", "yaml", "py", "txt", "lock"}


# --------------------------------------------------------------------------------------------
# The models


def _models(annotation) -> list[type[BaseModel]]:
    """The pydantic models a field's annotation holds (through Annotated, Optional and unions)."""
    if inspect.isclass(annotation) and issubclass(annotation, BaseModel):
        return [annotation]
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _models(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        return [m for arg in typing.get_args(annotation) for m in _models(arg)]
    if origin is list:  # a list of sections (obstacles, control_points): its items' keys are the section's
        return _models(typing.get_args(annotation)[0])
    inner = [m for arg in typing.get_args(annotation) for m in _models(arg)]
    assert not inner, f"{annotation}: a model inside a container; teach tests/test_docs.py to read it"
    return []


def _keys(model: type[BaseModel]) -> dict:
    """A model's keys as the README names them: {key: None for a value, {...} for a section}."""
    out = {}
    for name, field in model.model_fields.items():
        inner = _models(field.annotation)
        assert len(inner) <= 1, f"{model.__name__}.{name}: a union of sections below the top level"
        out[name] = _keys(inner[0]) if inner else None
    return out


def _kind(model: type[BaseModel]) -> str | None:
    field = model.model_fields.get("kind")
    if field is None:
        return None
    (value,) = typing.get_args(field.annotation)
    return value


# --------------------------------------------------------------------------------------------
# The README's config table


def _section(title: str) -> str:
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, re.M | re.S)
    assert match, f"README.md has no section '## {title}'"
    return match.group(1)


def _cells(line: str) -> list[str]:
    """A table row's cells, split at every '|' but an escaped one (GitHub's ``\\|``, a '|' in a cell)."""
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]


def _table(text: str, first: str) -> list[list[str]]:
    """The rows (cells stripped) of the first Markdown table in ``text`` whose first header cell
    is ``first``."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        cells = _cells(line)
        if line.startswith("|") and cells[0] == first:
            assert re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", lines[i + 1].strip()), f"README.md: no separator under {line}"
            rows = []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                rows.append(_cells(row))
            return rows
    raise AssertionError(f"README.md: no table whose first column is '{first}'")


def _spans(cell: str) -> list[tuple[str, int, str]]:
    """The code spans of a table cell: (text, parenthesis depth outside code, the text right after
    the span up to the end of the parenthesis that opens there, if one does)."""
    out, depth, i = [], 0, 0
    while i < len(cell):
        c = cell[i]
        if c == "`":
            end = cell.index("`", i + 1)
            rest = cell[end + 1:].lstrip()
            after = ""
            if rest.startswith("("):
                level = 0
                for k, ch in enumerate(rest):
                    level += {"(": 1, ")": -1}.get(ch, 0)
                    if level == 0:
                        after = rest[1:k]
                        break
            out.append((cell[i + 1:end], depth, after))
            i = end + 1
            continue
        depth += {"(": 1, ")": -1}.get(c, 0)
        assert depth >= 0, f"README.md config table: unbalanced ')' in {cell!r}"
        i += 1
    assert depth == 0, f"README.md config table: unbalanced '(' in {cell!r}"
    return out


def _parse_key(text: str, where: str) -> tuple[dict, str | None]:
    """A code span of key names: ``name``, ``name: value`` (only ``kind: X``), or ``name: {a, b:
    {c}}``. Returns ({key: None or {...}}, the kind it names or None)."""
    pos = 0

    def items() -> dict:
        nonlocal pos
        out = {}
        while True:
            m = re.compile(rf"\s*({NAME})\s*").match(text, pos)
            assert m, f"{where}: `{text}` is not a key (a name, or name: {{keys}})"
            name, pos = m.group(1), m.end()
            assert name not in out, f"{where}: `{text}` names {name} twice"
            out[name] = None
            if text.startswith(":", pos):
                m = re.compile(r":\s*\{").match(text, pos)
                assert m, f"{where}: `{text}`: after '{name}:' only {{keys}} may follow"
                pos = m.end()
                out[name] = items()
                assert text.startswith("}", pos), f"{where}: `{text}`: '{{' without '}}'"
                pos += 1
            m = re.compile(r"\s*,").match(text, pos)
            if not m:
                return out
            pos = m.end()

    kind = re.fullmatch(rf"kind:\s*({NAME})", text)
    if kind:
        return {"kind": None}, kind.group(1)
    keys = items()
    assert text[pos:].strip() == "", f"{where}: `{text}`: unexpected {text[pos:]!r}"
    return keys, None


def _merge(into: dict, keys: dict, where: str) -> None:
    for name, sub in keys.items():
        assert name not in into, f"{where}: {name} named twice"
        into[name] = sub


def _flat(keys: dict, prefix: str = "") -> set[str]:
    out = set()
    for name, sub in keys.items():
        out.add(prefix + name + ("" if sub is None else ".{}"))
        if sub is not None:
            out |= _flat(sub, f"{prefix}{name}.")
    return out


NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _rows() -> list[dict]:
    """The config table's rows: section, pipelines, the keys named, the kind, the defaults."""
    rows = []
    for cells in _table(_section("Config format"), "section"):
        assert len(cells) == 2, f"README.md config table: a row of {len(cells)} cells: {cells}"
        head, body = cells
        m = re.fullmatch(rf"`({NAME})`(?:\s*\(([^)]*)\))?", head)
        assert m, f"README.md config table: {head!r} is not `section` or `section` (toy|arm, ...)"
        section, qualifier = m.group(1), m.group(2)
        where = f"README.md config table, row {head}"
        if qualifier is None:
            pipelines = sorted(PIPELINES)
        else:
            pipelines = [w for w in re.split(r"[,\s]+", qualifier) if w in PIPELINES]
            assert pipelines, f"{where}: the parentheses name no pipeline ({', '.join(PIPELINES)})"
        keys, kind, defaults = {}, None, {}
        for text, depth, after in _spans(body):
            if depth:  # a value or a description
                continue
            named, named_kind = _parse_key(text, where)
            if named_kind is not None:
                assert kind is None, f"{where}: two kinds named"
                kind = named_kind
            _merge(keys, named, where)
            number = re.match(rf"({NUMBER})(?=$|[\s,;:])", after)
            if number and len(named) == 1 and next(iter(named.values())) is None:
                defaults[next(iter(named))] = float(number.group(1))
        rows.append({"section": section, "pipelines": pipelines, "keys": keys, "kind": kind,
                     "defaults": defaults, "where": where})
    return rows


def _row_model(row: dict, pipeline: str) -> type[BaseModel]:
    """The model a row documents in one pipeline: the section's, or of a section whose kind picks
    its model (demos in the arm), the one of the kind the row names."""
    config = PIPELINES[pipeline]
    where = row["where"]
    assert row["section"] in config.model_fields, f"{where}: the {pipeline} config has no section {row['section']}"
    models = _models(config.model_fields[row["section"]].annotation)
    assert len(models) >= 1, f"{where}: {row['section']} is not a section"
    if len(models) == 1:
        model = models[0]
        if row["kind"] is not None:
            assert row["kind"] == _kind(model), f"{where}: kind: {row['kind']}, but {model.__name__} is kind {_kind(model)}"
        return model
    assert row["kind"] is not None, f"{where}: {row['section']} has kinds {[_kind(m) for m in models]}; name the row's: `kind: ...`"
    chosen = [m for m in models if _kind(m) == row["kind"]]
    assert chosen, f"{where}: kind: {row['kind']} is none of {row['section']}'s kinds {[_kind(m) for m in models]}"
    return chosen[0]


def test_the_config_table_names_every_key_of_every_model_and_no_other():
    rows = _rows()
    documented: dict[tuple[str, str], list[str]] = {}
    problems = []
    for row in rows:
        for pipeline in row["pipelines"]:
            model = _row_model(row, pipeline)
            documented.setdefault((pipeline, row["section"], model.__name__), []).append(row["where"])
            want, got = _flat(_keys(model)), _flat(row["keys"])
            for key in sorted(got - want):
                if key + ".{}" in want:
                    problems.append(f"{row['where']}: `{key}` is a section of {model.__name__}: name its keys, `{key}: {{...}}`")
                elif key.endswith(".{}") and key[:-3] in want:
                    problems.append(f"{row['where']}: `{key[:-3]}` of {model.__name__} is a value, not a section of keys")
                else:
                    problems.append(f"{row['where']}: `{key}` is not a key of {model.__name__} ({pipeline}): remove or fix it")
            for key in sorted(want - got):
                problems.append(f"{row['where']}: {model.__name__} ({pipeline}) has `{key}`, which the row does not name")
    for pipeline, config in PIPELINES.items():
        for section, field in config.model_fields.items():
            for model in _models(field.annotation):
                if (pipeline, section, model.__name__) not in documented:
                    problems.append(f"README.md config table: no row for section `{section}` ({pipeline}"
                                    f"{', kind: ' + _kind(model) if len(_models(field.annotation)) > 1 else ''}), "
                                    f"model {model.__name__}")
    for (pipeline, _, model), wheres in documented.items():
        if len(wheres) > 1:
            problems.append(f"README.md config table: {model} ({pipeline}) has {len(wheres)} rows: {'; '.join(wheres)}")
    assert not problems, "\n".join(problems)


def test_the_config_tables_defaults_are_the_models():
    problems = []
    for row in _rows():
        for pipeline in row["pipelines"]:
            model = _row_model(row, pipeline)
            for key, stated in row["defaults"].items():
                field = model.model_fields[key]
                default = field.default
                if field.is_required():
                    problems.append(f"{row['where']}: `{key}` ({stated:g}) has no default in {model.__name__}: "
                                    "say what the number is, or drop it")
                elif isinstance(default, (int, float)) and not isinstance(default, bool):
                    if not math.isclose(stated, default, rel_tol=1e-9, abs_tol=0.0):
                        problems.append(f"{row['where']}: `{key}` ({stated:g}), but {model.__name__} ({pipeline}) "
                                        f"defaults to {default!r}")
    assert not problems, "\n".join(problems)


def test_the_table_parser_is_strict():
    """The rules above, on made-up cells."""
    assert _parse_key("fields: {khatib: {eta, rho0}, fajen: {gamma}}", "t") == (
        {"fields": {"khatib": {"eta": None, "rho0": None}, "fajen": {"gamma": None}}}, None)
    assert _parse_key("kind: file", "t") == ({"kind": None}, "file")
    for bad in ("iCubGazeboV2_5", "kmeans++", "full: 1", "fields: {eta", "a b", "1e-3"):
        with pytest.raises(AssertionError):
            _parse_key(bad, "t")
    spans = _spans("`a` (1e-3 s, `x`), `b: {c}` (2), `d` (`e` or `f`)")
    assert [(t, d) for t, d, _ in spans] == [("a", 0), ("x", 1), ("b: {c}", 0), ("d", 0), ("e", 1), ("f", 1)]
    assert spans[0][2] == "1e-3 s, `x`"
    assert _flat({"a": None, "b": {"c": None}}) == {"a", "b.{}", "b.c"}


# --------------------------------------------------------------------------------------------
# Config keys named elsewhere in the README


def _resolves(path: list[str]) -> bool:
    """Whether ``section.key...`` names a config key (or a list element) of some pipeline."""

    def walk(annotation, parts: list[str]) -> bool:
        if not parts:
            return True
        models = _models(annotation)
        if models:
            return any(parts[0] in m.model_fields and walk(m.model_fields[parts[0]].annotation, parts[1:]) for m in models)
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            return walk(typing.get_args(annotation)[0], parts)
        if origin in (typing.Union, types.UnionType):
            return any(walk(a, parts) for a in typing.get_args(annotation) if a is not type(None))
        if origin is list:
            return parts[0].isdigit() and walk(typing.get_args(annotation)[0], parts[1:])
        if origin is dict:
            return walk(typing.get_args(annotation)[1], parts[1:])
        return False

    return any(path[0] in config.model_fields and walk(config.model_fields[path[0]].annotation, path[1:])
               for config in PIPELINES.values())


def _config_references() -> list[str]:
    """Dotted config keys the README names: in code spans (```demos.path```, ```report.seeds: [0,
    1]```) and after every --set."""
    sections = {s for config in PIPELINES.values() for s in config.model_fields}
    found = [m.group(1) for m in re.finditer(r"--set\s+'?([\w.]+)=", README)
             if m.group(1) != "section.key"]  # the form itself: `--set section.key=value`
    for span in re.findall(r"`([^`\n]+)`", README):
        m = re.fullmatch(r"([a-z_]+(?:\.[a-z0-9_]+)+)(?:\s*[:=].*)?", span.strip())
        if m and m.group(1).split(".")[0] in sections and m.group(1).rsplit(".", 1)[1] not in FILE_SUFFIXES:
            found.append(m.group(1))
    return found


def test_every_config_key_the_readme_names_exists():
    found = _config_references()
    assert len(found) > 10  # the parser sees them
    missing = sorted({key for key in found if not _resolves(key.split("."))})
    assert not missing, f"README.md names config keys no model has: {', '.join(missing)}"


# --------------------------------------------------------------------------------------------
# Commands


def _help_commands() -> list[str]:
    result = CliRunner().invoke(app, ["--help"])
    assert result.exit_code == 0, result.output
    block = result.output.split("Commands:", 1)[1]
    return [m.group(1) for m in re.finditer(r"^  (\S+)  ", block, re.M)]


def _table_commands() -> list[tuple[str, str]]:
    """(command, the code span naming it) of each row of the README's commands table."""
    out = []
    for cells in _table(_section("The pipelines"), "command"):
        m = re.match(r"`lamic ([a-z][a-z-]*)\b([^`]*)`", cells[0])
        assert m, f"README.md commands table: {cells[0]!r} does not start with `lamic COMMAND ...`"
        out.append((m.group(1), m.group(0).strip("`")))
    return out


def test_the_commands_table_names_every_command_of_lamic_help_and_no_other():
    listed = set(_help_commands())
    assert {"run", "status", "demos"} <= listed  # the parser sees them
    table = {name for name, _ in _table_commands()}
    problems = [f"`lamic {name}` is in lamic --help but not in README.md's commands table" for name in sorted(listed - table)]
    problems += [f"README.md's commands table names `lamic {name}`, which lamic --help does not list" for name in sorted(table - listed)]
    assert not problems, "\n".join(problems)


def _options(command) -> set[str]:
    return {opt for param in command.params for opt in (*param.opts, *param.secondary_opts)} | {"--help"}


def _quoted_commands() -> list[str]:
    """Every `lamic ...` command line the README quotes: in code spans and in shell code blocks (a
    comment after # left out)."""
    texts = re.findall(r"`([^`\n]+)`", README)
    for block in re.findall(r"^```(?:sh|shell|bash|console)\n(.*?)^```", README, re.M | re.S):
        texts += [line.split(" #", 1)[0] for line in block.splitlines() if not line.lstrip().startswith("#")]
    return [m.group(0) for text in texts for m in re.finditer(r"(?<![\w/.-])lamic (?:\S.*)", text)]


def test_every_quoted_lamic_command_and_option_exists():
    group = typer.main.get_command(app)
    quoted = _quoted_commands()
    assert len(quoted) > 10  # the parser sees them
    problems = []
    for line in quoted:
        words = line.split()
        name = words[1]
        if name.startswith("-"):  # an option of lamic itself: lamic --install-completion
            command, rest = group, words[1:]
        elif name.isupper():  # a placeholder: lamic COMMAND --help
            continue
        elif name not in group.commands:
            problems.append(f"README.md quotes `{line}`: lamic has no command {name}")
            continue
        else:
            command, rest = group.commands[name], words[2:]
        for option in re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", " ".join(rest)):
            if option not in _options(command):
                problems.append(f"README.md quotes `{line}`: lamic {name} has no option {option}")
    assert not problems, "\n".join(problems)


def test_every_make_target_the_readme_names_exists():
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    targets = set(re.findall(r"^([a-z][\w-]*)\s*:(?!=)", makefile, re.M))
    named = set(re.findall(r"`make ([a-z][\w-]*)", README))
    assert {"reproduce", "test"} <= named
    assert not named - targets, f"README.md names make targets the Makefile lacks: {sorted(named - targets)}"
