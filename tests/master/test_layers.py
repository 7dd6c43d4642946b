"""The master's layers: ``errors`` <- ``cosim`` <- ``scenario`` <- ``outputs`` <-
``studies`` <- ``cli``.  Each layer imports alone, none imports one above it, the
modules form no import cycle, only ``master/__main__.py`` imports the command
line, and no function of ``master/`` is longer than :data:`MAX_FUNCTION_LINES`."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MASTER = ROOT / "master"
LAYERS = ("errors", "cosim", "scenario", "outputs", "studies", "cli")
MAX_FUNCTION_LINES = 80


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def master_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(MASTER.rglob("*.py")) if "testfmus" not in p.parts}


def top_level_imports(path: Path, name: str) -> set[str]:
    """The master modules a module imports at its top level (``from master.x import y``
    counts ``master.x.y`` when that is a module, else ``master.x``)."""
    modules = master_modules()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("master"))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if not base.startswith("master"):
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.add(sub if sub in modules else base)
    return {m for m in out if m in modules and m != name}


def import_graph() -> dict[str, set[str]]:
    return {name: top_level_imports(path, name) for name, path in master_modules().items()}


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def test_no_module_imports_a_layer_above_its_own():
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    upward = [(m, d) for m, deps in import_graph().items() if layer_of(m)
              for d in deps if layer_of(d) and rank[layer_of(d)] > rank[layer_of(m)]]
    assert upward == []


def test_there_is_no_import_cycle_among_master_modules():
    graph = import_graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, stack + [dep])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert cycles == []


def test_only_main_imports_the_command_line():
    importers = [m for m, deps in import_graph().items() if "master.cli" in deps]
    assert importers == ["master.__main__"]


@pytest.mark.parametrize("layer", LAYERS[:-1])
def test_each_layer_imports_alone_without_the_layers_above(layer):
    below = LAYERS[:LAYERS.index(layer) + 1]
    modules = [m for m in master_modules() if layer_of(m) == layer]
    code = (f"import importlib, json, sys\nfor m in {modules!r}: importlib.import_module(m)\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('master.'))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    loaded = json.loads(out.stdout)
    above = [m for m in loaded if layer_of(m) and layer_of(m) not in below]
    assert above == [], f"importing master.{layer} loads {above}"


def function_lengths() -> dict[str, int]:
    out = {}
    for name, path in master_modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out[f"{name}.{node.name}:{node.lineno}"] = node.end_lineno - node.lineno + 1
    return out


def longest_functions(n: int = 10) -> list[tuple[str, int]]:
    return sorted(function_lengths().items(), key=lambda kv: -kv[1])[:n]


def test_no_function_of_master_is_longer_than_the_limit():
    too_long = [(f, n) for f, n in longest_functions(50) if n > MAX_FUNCTION_LINES]
    assert too_long == []


@pytest.mark.parametrize("package", ["master.cosim", "master.scenario"])
def test_no_function_of_cosim_or_scenario_is_longer_than_the_limit(package):
    too_long = [(f, n) for f, n in function_lengths().items() if f.startswith(package + ".")
                and n > MAX_FUNCTION_LINES]
    assert too_long == []


if __name__ == "__main__":  # python tests/test_layers.py: the longest functions
    for f, n in longest_functions(15):
        print(f"{n:5d}  {f}")
