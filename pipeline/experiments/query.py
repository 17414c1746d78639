"""`lamic runs --where EXPR`: a small query over a run's metrics and parameters, such as

    min_obstacle_distance < 0.05 and learn_hyper.weights == 'reward'

The expression is tokenized and parsed here, by a recursive-descent parser of the grammar below,
into a tree of this module's own nodes, which ``Query.matches`` walks. Nothing of it is ever
handed to Python's eval, exec, compile or ast: there is no call, attribute, subscript, lambda or
name lookup outside the row a run gives, so a query can read a run's values and nothing else.

    expr    := and ('or' and)*
    and     := not ('and' not)*
    not     := 'not' not | compare
    compare := value (OP value)*              OP: < <= > >= == !=  (a < b < c is a < b and b < c)
    value   := number | -number | 'text' | "text" | true | false | null
             | [literal, ...] | name | ( expr )

A name is a metric (reports/<run>/metrics.json, as `lamic runs --csv` lists them), a parameter
as `lamic show RUN` lists it (``section.key``, ``train_cdmp.fields.fajen.gamma``), or a column of
the table (run, pipeline, config, overrides, states). A name that no listed run has is refused,
with the names nearest it. A run that lacks a name (an arm metric on a toy run) or whose value is
null or NaN where a comparison orders it is *unknown* there, not false: the comparison, and
``not`` of it, do not match that run (SQL's three-valued logic), so `not x < 1` never lists the
runs that have no x. A bad expression is one line naming its position (1 for the first character).
"""

from __future__ import annotations

import difflib
import math
import operator
import re
from collections.abc import Mapping
from dataclasses import dataclass

from pipeline.errors import LamicError

MAX_LENGTH = 2000  # characters of an expression: a query is a line, not a program
MAX_DEPTH = 50  # nested parentheses and nots: the parser recurses once per level
COLUMNS = ("run", "pipeline", "config", "overrides", "states")  # the table's own columns, also names

ORDER = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}
EQUALITY = {"==": operator.eq, "!=": operator.ne}
KEYWORDS = {"and", "or", "not"}
LITERALS = {"true": True, "false": False, "null": None, "True": True, "False": False, "None": None}

_TOKEN = re.compile(r"""
    (?P<space>\s+)
  | (?P<number>(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?(?![\w.]))
  | (?P<name>[A-Za-z_]\w*(?:\.\w+)*)
  | (?P<op><=|>=|==|!=|<|>)
  | (?P<punct>[()\[\],-])
  | (?P<string>'(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")
""", re.VERBOSE)


@dataclass(frozen=True)
class Token:
    kind: str  # number, name, op, punct, string, end
    text: str
    pos: int  # 1-based column in the expression


# --- the tree ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Literal:
    value: object
    pos: int


@dataclass(frozen=True)
class Name:
    name: str
    pos: int


@dataclass(frozen=True)
class Compare:
    operands: tuple
    ops: tuple[str, ...]
    pos: tuple[int, ...]  # each operator's position


@dataclass(frozen=True)
class Logic:
    op: str  # "and", "or"
    items: tuple


@dataclass(frozen=True)
class Not:
    item: object
    pos: int


CONDITIONS = (Compare, Logic, Not)


class QueryError(LamicError):
    """A --where expression that cannot be parsed or checked: one line naming its position."""

    def __init__(self, pos: int, message: str):
        super().__init__(f"--where: position {pos}: {message}")
        self.pos = pos


# --- parsing -------------------------------------------------------------------------------------


def tokens(text: str):
    """The expression's tokens, one at a time, ending with an ``end`` token; a character no token
    starts with is a QueryError at its position (met in reading order, so the first problem of an
    expression is the one named)."""
    at = 0
    while at < len(text):
        found = _TOKEN.match(text, at)
        if found is None:
            char = text[at]
            if char in "'\"":
                raise QueryError(at + 1, f"the string that starts here has no closing {char}")
            if char == "=":
                raise QueryError(at + 1, "a single '=': compare with '=='")
            raise QueryError(at + 1, f"unexpected character {char!r}; a query has names, numbers, 'strings', "
                                     "comparisons (< <= > >= == !=), and, or, not and parentheses")
        if found.lastgroup != "space":
            yield Token(found.lastgroup, found.group(), at + 1)
        at = found.end()
    yield Token("end", "", len(text) + 1)


class _Parser:
    def __init__(self, text: str):
        self.stream = tokens(text)
        self.ahead = next(self.stream)
        self.depth = 0

    @property
    def next(self) -> Token:
        return self.ahead

    def take(self) -> Token:
        token = self.ahead
        if token.kind != "end":
            self.ahead = next(self.stream)
        return token

    def word(self, word: str) -> bool:
        if self.next.kind == "name" and self.next.text == word:
            self.take()
            return True
        return False

    def deeper(self, pos: int) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise QueryError(pos, f"nested more than {MAX_DEPTH} deep")

    def expr(self):
        items = [self.conjunction()]
        while self.word("or"):
            items.append(self.conjunction())
        return items[0] if len(items) == 1 else Logic("or", tuple(items))

    def conjunction(self):
        items = [self.negation()]
        while self.word("and"):
            items.append(self.negation())
        return items[0] if len(items) == 1 else Logic("and", tuple(items))

    def negation(self):
        pos = self.next.pos
        if self.word("not"):
            self.deeper(pos)
            item = Not(self.negation(), pos)
            self.depth -= 1
            return item
        return self.compare()

    def compare(self):
        operands, ops, where = [self.value()], [], []
        while self.next.kind == "op":
            token = self.take()
            ops.append(token.text)
            where.append(token.pos)
            operands.append(self.value())
        return operands[0] if not ops else Compare(tuple(operands), tuple(ops), tuple(where))

    def value(self):
        token = self.next
        if token.kind == "punct" and token.text == "(":
            self.take()
            self.deeper(token.pos)
            inner = self.expr()
            self.depth -= 1
            self.expect(")", f"the '(' at position {token.pos} is not closed")
            return inner
        if token.kind == "punct" and token.text == "[":
            self.take()
            items = []
            if not (self.next.kind == "punct" and self.next.text == "]"):
                items.append(self.literal().value)
                while self.next.kind == "punct" and self.next.text == ",":
                    self.take()
                    items.append(self.literal().value)
            self.expect("]", f"the '[' at position {token.pos} is not closed (a list holds numbers, strings, true, false or null)")
            return Literal(items, token.pos)
        if token.kind == "name" and token.text not in KEYWORDS and token.text not in LITERALS:
            self.take()
            return Name(token.text, token.pos)
        return self.literal()

    def literal(self) -> Literal:
        token = self.take()
        if token.kind == "number":
            return Literal(_number(token), token.pos)
        if token.kind == "punct" and token.text == "-" and self.next.kind == "number":
            return Literal(-_number(self.take()), token.pos)
        if token.kind == "string":
            return Literal(_unquote(token.text), token.pos)
        if token.kind == "name" and token.text in LITERALS:
            return Literal(LITERALS[token.text], token.pos)
        raise QueryError(token.pos, f"expected a value (a number, a 'string', true, false, null, a list or a name), {_found(token)}")

    def expect(self, text: str, problem: str) -> None:
        if self.next.kind == "punct" and self.next.text == text:
            self.take()
            return
        raise QueryError(self.next.pos, f"{problem}; {_found(self.next)}")


def _number(token: Token) -> float | int:
    text = token.text
    value = int(text) if text.isdigit() else float(text)
    if isinstance(value, float) and not math.isfinite(value):
        raise QueryError(token.pos, f"{text} is beyond the float range")
    return value


def _unquote(text: str) -> str:
    """A quoted string's text: a backslash keeps the character after it (\\' \\" \\\\)."""
    return re.sub(r"\\(.)", r"\1", text[1:-1])


def _found(token: Token) -> str:
    if token.kind == "end":
        return "found the end of the expression"
    if token.kind == "punct" and token.text == "(":
        return "found '(': a query has no calls"
    if token.kind == "punct" and token.text == "[":
        return "found '[': a query has no subscripts"
    return f"found {token.text!r}"


def _condition(node, what: str) -> None:
    """Refuse a value where a condition belongs: the whole query, and each side of and/or/not."""
    if isinstance(node, Logic):
        for item in node.items:
            _condition(item, f"each side of '{node.op}'")
    elif isinstance(node, Not):
        _condition(node.item, "what 'not' negates")
    elif isinstance(node, Literal) and isinstance(node.value, bool):
        pass
    elif not isinstance(node, CONDITIONS):
        shown = node.name if isinstance(node, Name) else repr(node.value)
        example = f"{node.name} > 0" if isinstance(node, Name) else "ratio_rmse > 1"
        raise QueryError(node.pos, f"{what} must be a condition, and {shown} is a value; compare it, e.g. {example}")


# --- the query -----------------------------------------------------------------------------------


MISSING = object()  # a name a run lacks


class Query:
    """A parsed --where expression: ``names`` it reads (with the position of each's first use),
    ``check`` against the names the runs have, ``matches`` one run's values."""

    def __init__(self, text: str):
        if len(text) > MAX_LENGTH:
            raise QueryError(MAX_LENGTH + 1, f"longer than {MAX_LENGTH} characters")
        if not text.strip():
            raise QueryError(1, "empty; give a condition, e.g. ratio_rmse > 1")
        parser = _Parser(text)
        self.tree = parser.expr()
        if parser.next.kind != "end":
            token = parser.next
            hint = ""
            if token.kind == "name":
                hint = " (names hold letters, digits, '_' and '.'; join conditions with and/or)"
            raise QueryError(token.pos, f"expected and, or, a comparison or the end, {_found(token)}{hint}")
        _condition(self.tree, "the query")
        self.text = text
        self.names: dict[str, int] = {}
        _names(self.tree, self.names)

    def check(self, known) -> None:
        """Refuse a name none of the runs has, naming the nearest ones."""
        known = sorted(set(known))
        for name, pos in self.names.items():
            if name in known:
                continue
            near = difflib.get_close_matches(name, known, n=4, cutoff=0.6)
            near += [k for k in known if k.startswith(name) and k not in near][: max(0, 4 - len(near))]
            if near:
                hint = f"did you mean {', '.join(near)}?"
            elif known:
                shown = ", ".join(known[:12]) + (f" and {len(known) - 12} more" if len(known) > 12 else "")
                hint = f"the names are {shown}"
            else:
                hint = "there are no runs to query"
            raise QueryError(pos, f"no listed run has {name!r}; {hint} (the metrics of `lamic runs --csv`, the "
                                  "parameters of `lamic show RUN`, and run, pipeline, config, overrides, states)")

    def matches(self, values: Mapping[str, object], run: str = "") -> bool:
        """Whether a run whose metrics, parameters and columns are ``values`` matches: the
        expression is true there (unknown is no match). ``run`` names it in a refusal."""
        return _truth(self.tree, values, run) is True


def _names(node, out: dict[str, int]) -> None:
    if isinstance(node, Name):
        out.setdefault(node.name, node.pos)
    elif isinstance(node, Compare):
        for item in node.operands:
            _names(item, out)
    elif isinstance(node, Logic):
        for item in node.items:
            _names(item, out)
    elif isinstance(node, Not):
        _names(node.item, out)


def _truth(node, values: Mapping[str, object], run: str):
    """True, False or None (unknown) of a condition."""
    if isinstance(node, Logic):
        results = [_truth(item, values, run) for item in node.items]
        if node.op == "and":
            return False if False in results else (None if None in results else True)
        return True if True in results else (None if None in results else False)
    if isinstance(node, Not):
        result = _truth(node.item, values, run)
        return None if result is None else not result
    if isinstance(node, Compare):
        sides = [_value(item, values, run) for item in node.operands]
        result = True
        for (left, right), op, pos in zip(zip(sides, sides[1:]), node.ops, node.pos):
            step = _compare(left, op, right, pos, node, run)
            if step is False:
                return False
            if step is None:
                result = None
        return result
    return node.value  # a true or false literal (_condition allows no other value here)


def _value(node, values: Mapping[str, object], run: str):
    if isinstance(node, Name):
        return values.get(node.name, MISSING)
    if isinstance(node, Literal):
        return node.value
    result = _truth(node, values, run)  # a parenthesized condition, as a comparison's side
    return MISSING if result is None else result


def _kind(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    return "null"


def _compare(left, op: str, right, pos: int, node: Compare, run: str):
    if left is MISSING or right is MISSING:
        return None
    if op in EQUALITY:
        if _kind(left) != _kind(right):
            return op == "!="
        if any(isinstance(v, float) and math.isnan(v) for v in (left, right)):
            return None
        return EQUALITY[op](left, right)
    if left is None or right is None or any(isinstance(v, float) and math.isnan(v) for v in (left, right)):
        return None  # null or NaN has no order: unknown
    if _kind(left) != _kind(right) or _kind(left) not in ("a number", "a string"):
        raise QueryError(pos, f"'{op}' orders {_kind(left)} ({_show(left)}) against {_kind(right)} ({_show(right)})"
                              f"{f' in run {run}' if run else ''}; only numbers with numbers or strings with strings")
    return ORDER[op](left, right)


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:39] + "…"
