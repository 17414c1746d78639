"""The config file as safe YAML: bounded reading, no object-constructing tags, no duplicate keys.

YAML 1.2's floats (1e-3), merge keys as their spec says, and the document's size, nesting and
aliases bounded (pipeline.config.limits) while it is composed; every refusal is one LamicError line.
"""

from __future__ import annotations

import copy
import functools
import re
from pathlib import Path
from typing import Any

import yaml

from pipeline.config.limits import MAX_CONFIG_BYTES, MAX_DEPTH, MAX_ECHO, MAX_NODES, clip, echo
from pipeline.errors import LamicError

MERGE_TAG = "tag:yaml.org,2002:merge"


class _Loader(yaml.SafeLoader):
    """SafeLoader (no object-constructing tags) that reads 1e-3 as a float and refuses duplicates.

    PyYAML follows YAML 1.1, where a float needs a dot, so ``1e-3`` would load as the string
    "1e-3". The extra resolver accepts the YAML 1.2 forms. Merge keys (``<<: *defaults``) work as
    in yaml.safe_load; an explicit key overrides a merged one, as the merge key's spec says.

    While composing, it bounds the nesting to MAX_DEPTH levels and the document to MAX_NODES
    values, both counted with every alias expanded, as pydantic and every message would see them:
    a deeply nested value cannot exhaust the stack, nor a small file of nested aliases ("billion
    laughs") the memory. An alias inside its own anchor (a cycle) is refused.
    """

    def compose_document(self):
        self._depth = 0  # levels of the nodes being composed
        self._deepest = 0  # deepest level reached, aliases expanded, within the current node
        self._nodes = 0  # values so far, aliases expanded
        self._shapes: dict[str, tuple[int, int]] = {}  # anchor -> (values, levels) of its node
        self._flat: set[int] = set()  # mapping nodes whose merge keys are resolved (and keys checked)
        return super().compose_document()

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            shape = self._shapes.get(event.anchor)
            if shape is None and event.anchor in self.anchors:
                raise yaml.composer.ComposerError(
                    None, None, f"alias *{clip(event.anchor)} lies inside its own anchor (a cycle)", event.start_mark
                )
            if shape is not None:
                self._grow(shape[0], self._depth + shape[1], event.start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        nodes, outer = self._nodes, self._deepest
        self._deepest = 0
        self._grow(1, self._depth, event.start_mark)
        node = super().compose_node(parent, index)
        if event.anchor is not None:
            self._shapes[event.anchor] = (self._nodes - nodes, self._deepest - self._depth + 1)
        self._depth -= 1
        self._deepest = max(self._deepest, outer)
        return node

    def flatten_mapping(self, node: yaml.MappingNode) -> None:
        """Resolve merge keys as the merge key's spec says: the mapping's own keys override merged
        ones, and of a list of merged mappings the earlier override the later. (PyYAML 6.0.4's own
        lets the later win unless the key's string happens to be interned.)"""
        if id(node) in self._flat:
            return
        self._flat.add(id(node))
        merged, own = [], []
        for key_node, value_node in node.value:
            if key_node.tag == MERGE_TAG:
                for source in value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node]:
                    if not isinstance(source, yaml.MappingNode):
                        raise yaml.constructor.ConstructorError(
                            "while constructing a mapping", node.start_mark,
                            f"expected a mapping or list of mappings for merging, but found {source.id}", source.start_mark,
                        )
                    self.flatten_mapping(source)
                    merged.append(source.value)
            else:
                if key_node.tag == "tag:yaml.org,2002:value":
                    key_node.tag = "tag:yaml.org,2002:str"
                own.append((key_node, value_node))
        if merged:  # construct_mapping lets a later pair win
            node.value = [pair for pairs in reversed(merged) for pair in pairs] + own

    def _grow(self, nodes: int, depth: int, mark) -> None:
        self._nodes += nodes
        self._deepest = max(self._deepest, depth)
        if depth > MAX_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"values nested more than {MAX_DEPTH} levels deep (aliases expanded)", mark
            )
        if self._nodes > MAX_NODES:
            raise yaml.composer.ComposerError(
                None, None, f"more than {MAX_NODES:,} values (aliases expanded); a config holds a few hundred", mark
            )


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


def _scalar_or_refusal(construct):
    """A scalar constructor whose ValueError (an integer of more than Python's 4300 digits, a date
    such as 2001-13-45) is a YAML error at the scalar's line."""

    def constructor(loader: _Loader, node: yaml.ScalarNode):
        try:
            return construct(loader, node)
        except (ValueError, OverflowError) as err:
            problem = " ".join(str(err).split(":")[0].split(";")[0].split())
            raise yaml.constructor.ConstructorError(None, None, f"{node.tag.rsplit(':', 1)[-1]} {echo(node.value)}: {problem}", node.start_mark) from None

    return constructor


for _tag, _construct in (("int", yaml.constructor.SafeConstructor.construct_yaml_int),
                         ("float", yaml.constructor.SafeConstructor.construct_yaml_float),
                         ("timestamp", yaml.constructor.SafeConstructor.construct_yaml_timestamp)):
    _Loader.add_constructor(f"tag:yaml.org,2002:{_tag}", _scalar_or_refusal(_construct))
# YAML 1.1's "=" (the value key) is a plain string here, as a key (where SafeLoader makes it one
# too) and as a value.
_Loader.add_constructor("tag:yaml.org,2002:value", yaml.constructor.SafeConstructor.construct_yaml_str)


def _check_keys(loader: _Loader, node: yaml.MappingNode) -> None:
    """Refuse a mapping's duplicate or non-scalar keys, in it and in the mappings it merges."""
    if id(node) in loader._flat:  # checked before its merge keys were resolved
        return
    seen = set()
    for key_node, value_node in node.value:
        if key_node.tag == MERGE_TAG:  # merged keys may be overridden; construct_mapping merges
            for merged in value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node]:
                if isinstance(merged, yaml.MappingNode):
                    _check_keys(loader, merged)
            continue
        if not isinstance(key_node, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a plain name, not a {key_node.id}", key_node.start_mark
            )
        key = loader.construct_object(key_node)
        try:
            duplicate = key in seen
            seen.add(key)
        except TypeError:  # an unhashable scalar, such as a !!binary key
            raise yaml.constructor.ConstructorError(None, None, f"key {echo(key)} is not a name", key_node.start_mark) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {echo(key)}", key_node.start_mark)


def _mapping_without_duplicates(loader: _Loader, node: yaml.MappingNode) -> dict:
    _check_keys(loader, node)
    return loader.construct_mapping(node)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text safely; a syntax error, a forbidden tag or a bound exceeded is a one-line LamicError."""
    if len(text) > MAX_CONFIG_BYTES:
        raise LamicError(f"{source}: {len(text):,} characters of YAML; at most {MAX_CONFIG_BYTES:,} allowed")
    # A config's companion runs (runner.companions) load the same file again, once per seed; the
    # pure-Python parse is ~10 ms of `lamic status` each time. A copy, as callers edit the result.
    return copy.deepcopy(_parse_yaml(text, source))


@functools.lru_cache(maxsize=64)
def _parse_yaml(text: str, source: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
        where = f" line {mark.line + 1} column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise LamicError(f"{source}:{where}: not valid YAML: {clip(' '.join(str(problem).split()), 2 * MAX_ECHO)}") from None
    except (ValueError, OverflowError) as err:  # a scalar its constructor cannot make: 2001-13-45, a 5000-digit int
        raise LamicError(f"{source}: not valid YAML: {clip(' '.join(str(err).split()), 2 * MAX_ECHO)}") from None
    except RecursionError:  # not reached within MAX_DEPTH; kept so that no input can give a traceback
        raise LamicError(f"{source}: not valid YAML: nested too deeply") from None


def read_config(path: Path) -> str:
    """The text of a config file: a regular file of at most MAX_CONFIG_BYTES of UTF-8.

    It is opened without blocking and checked before a byte is read, so that a FIFO, a device or
    a directory is refused at once instead of hanging or reading without end.
    """
    from pipeline.userfile import read_bounded

    data = read_bounded(path, MAX_CONFIG_BYTES, refusal="cannot read config", missing="config file not found")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise LamicError(
            f"{path}: cannot read config: not UTF-8 text (byte {data[err.start]:#04x} on line {line}); save it as UTF-8"
        ) from None
