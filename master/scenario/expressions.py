"""The scenario files' expression language and ``--set`` values.

A string value that starts with ``=`` is an expression over the parameters
(numbers, strings, + - * / ** % on numbers, comparisons, ``and``/``or``/``not``,
``x if c else y``, and abs, min, max, sqrt, sin, cos, radians, degrees): no
attribute access, no imports, no huge values.
"""
from __future__ import annotations

import ast
import math
import operator
import tomllib
from typing import Any, Iterable, Mapping

from master.errors import nearest
from master.scenario.schema import MAX_EXPRESSION_LENGTH, ScenarioError

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: math.pow, ast.Mod: operator.mod}
_CMPOPS = {ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
           ast.Gt: operator.gt, ast.GtE: operator.ge}
_FUNCS = {"abs": abs, "min": min, "max": max, "sqrt": math.sqrt, "sin": math.sin, "cos": math.cos,
          "radians": math.radians, "degrees": math.degrees}


def evaluate(expr: str, names: Mapping[str, Any], where: str = "expression") -> Any:
    """Evaluate a scenario expression (no attribute access, no imports).  Arithmetic
    is on numbers only (``**`` in floating point), so no expression can build a huge
    value or run for long."""
    if len(expr) > MAX_EXPRESSION_LENGTH:
        raise ScenarioError(f"{where}: expression of {len(expr)} characters; allowed: at most "
                            f"{MAX_EXPRESSION_LENGTH}")
    try:
        tree = ast.parse(expr.strip(), mode="eval")
    except SyntaxError as exc:
        raise ScenarioError(f"{where}: cannot parse expression {expr!r}: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ScenarioError(f"{where}: cannot parse expression {expr!r}: nested too deeply") from None

    def number(v):
        if not isinstance(v, (int, float)):
            raise TypeError(f"arithmetic needs numbers, got {v!r}")
        return v

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str, bool)):
            return node.value
        if isinstance(node, ast.Name):
            if node.id in names:
                return names[node.id]
            if node.id in ("true", "True"):
                return True
            if node.id in ("false", "False"):
                return False
            raise ScenarioError(f"{where}: unknown name {node.id!r} in {expr!r}" + nearest(node.id, names))
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](number(ev(node.left)), number(ev(node.right)))
        if isinstance(node, ast.UnaryOp):
            v = ev(node.operand)
            if isinstance(node.op, ast.USub):
                return -number(v)
            if isinstance(node.op, ast.UAdd):
                return +number(v)
            if isinstance(node.op, ast.Not):
                return not v
        if isinstance(node, ast.BoolOp):
            vals = [ev(v) for v in node.values]
            return all(vals) if isinstance(node.op, ast.And) else any(vals)
        if isinstance(node, ast.Compare):
            left = ev(node.left)
            for op, comp in zip(node.ops, node.comparators):
                right = ev(comp)
                if type(op) not in _CMPOPS or not _CMPOPS[type(op)](left, right):
                    return False
                left = right
            return True
        if isinstance(node, ast.IfExp):
            return ev(node.body) if ev(node.test) else ev(node.orelse)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCS \
                and not node.keywords:
            return _FUNCS[node.func.id](*[ev(a) for a in node.args])
        raise ScenarioError(f"{where}: {type(node).__name__} is not allowed in expression {expr!r}")

    try:
        return ev(tree)
    except ScenarioError:
        raise
    except (TypeError, ValueError, ZeroDivisionError, OverflowError) as exc:
        raise ScenarioError(f"{where}: cannot evaluate {expr!r}: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: cannot evaluate {expr!r}: nested too deeply") from None


def resolve(value: Any, names: Mapping[str, Any], where: str) -> Any:
    """Resolve ``"= expr"`` strings, recursively in lists and tables."""
    if isinstance(value, str) and value.startswith("="):
        return evaluate(value[1:], names, where)
    if isinstance(value, list):
        return [resolve(v, names, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {k: resolve(v, names, f"{where}.{k}") for k, v in value.items()}
    return value


def names_in(expr: str) -> set[str]:
    """The parameter names an expression refers to (not its functions, not
    true/false); none if it does not parse (:func:`evaluate` says why)."""
    try:
        tree = ast.parse(expr.strip(), mode="eval")
    except (SyntaxError, RecursionError, MemoryError, ValueError):
        return set()
    called = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and id(n) not in called
            and n.id not in ("true", "True", "false", "False")}


def references(tables: Mapping[str, Any]) -> dict[str, list[str]]:
    """name -> where each ``"= expr"`` of ``tables`` refers to it, in file order:
    ``[units.plant.parameters] command_speed_kn``."""
    found: dict[str, list[str]] = {}

    def key(k) -> str:
        k = str(k)
        return k if k.replace("_", "").replace("-", "").isalnum() else f'"{k}"'

    def walk(value, path):
        if isinstance(value, str) and value.startswith("="):
            label = f"[{'.'.join(path[:-1])}] {path[-1]}" if len(path) > 1 else f"[{path[0]}]"
            for name in sorted(names_in(value[1:])):
                found.setdefault(name, []).append(label)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                walk(v, path[:-1] + [f"{path[-1]}[{i}]"])
        elif isinstance(value, Mapping):
            for k, v in value.items():
                walk(v, path + [key(k)])

    for name, table in tables.items():
        walk(table, [name])
    return found


def misspelt_definition(name: str, defined: Iterable[str], used: Iterable[str],
                        known: Iterable[str] = ()) -> str | None:
    """For ``name``, referred to (or given to ``--set``) but not defined: the
    defined name that is probably its misspelling, so that the hint points from
    that one to ``name``: the closest defined name (as :func:`nearest` finds it)
    when no expression uses it, unless it is a ``known`` name (of the envelope)
    and ``name`` is not.  None: ``name`` itself is the wrong one."""
    import difflib
    match = difflib.get_close_matches(str(name), [str(d) for d in defined], n=1, cutoff=0.5)
    if not match or match[0] in set(used):
        return None
    known = set(known)
    if match[0] in known and name not in known:
        return None
    return match[0]


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value (1.5, true, "x", [1, 2]) or a bare word."""
    text = text.strip()
    low = text.lower()
    if low in ("nan", "+nan", "-nan", "inf", "+inf", "-inf"):
        return float(low)
    try:
        doc = tomllib.loads(f"v = {text}")
    except (tomllib.TOMLDecodeError, RecursionError, MemoryError):
        return text
    return doc["v"] if list(doc) == ["v"] else text  # "1\nx = 2" is not one value


def parse_overrides(items: Iterable[str] | Mapping[str, Any] | None) -> dict[str, Any]:
    """``["K=V", ...]`` (or a mapping) -> {K: value}."""
    if items is None:
        return {}
    if isinstance(items, Mapping):
        return dict(items)
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected NAME=VALUE or instance.variable=VALUE")
        out[key] = parse_value(text)
    return out
