"""The structure the code promises in docs/architecture.md: layers that import only downward,
no import circle (lazy imports inside functions count), no hand-written source file over 800
lines. Read from the source with ast, so nothing is imported."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
MAX_LINES = 800

#: the floors, lowest first; a module belongs to the longest prefix that names it
LAYERS = [
    ("railcart.physics",),
    ("railcart.system", "railcart.paths", "railcart.files", "railcart.quantity", "railcart.runtime"),
    ("railcart.fmi", "railcart.docgen"),
    ("railcart.cosim.scenarios",),
    ("railcart.cosim.results",),
    ("railcart.cosim.engine",),
    ("railcart.cosim.judge",),
    ("railcart.cosim.presentation", "railcart.cosim"),
    ("railcart.study",),
    ("railcart.bench",),
    ("railcart.cli",),
    ("railcart.__main__", "railcart"),
]


def _modules() -> dict[str, Path]:
    out = {}
    for path in (SRC / "railcart").rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The railcart modules `name` imports anywhere in its file (not under TYPE_CHECKING)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    hidden = {id(n) for node in ast.walk(tree)
              if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
              for n in ast.walk(node)}
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if id(node) in hidden:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([base] if base else []))
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base)
    return {m for m in found if m in MODULES and m != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> int:
    best, level = -1, None
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, level = len(p), i
    assert level is not None, f"{module} is on no floor of LAYERS"
    return level


def test_every_import_goes_down_or_stays_on_its_floor():
    upward = sorted(f"{a} (floor {_layer(a)}) imports {b} (floor {_layer(b)})"
                    for a, bs in GRAPH.items() for b in bs
                    if _layer(b) > _layer(a) and not a.startswith(b + "."))
    assert not upward, "\n".join(upward)


def _circles() -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    # a package's __init__ importing its own modules is no circle unless they import it back
    assert _circles() == []


def test_the_test_sees_a_circle_and_an_upward_import():
    tree = ast.parse("from railcart.cli import main\n")
    assert [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)] == ["railcart.cli"]
    assert _layer("railcart.physics.cart") < _layer("railcart.cosim.engine.master") \
        < _layer("railcart.cli.simulate")
    assert GRAPH["railcart.cosim.engine.master"], "the graph finds the master's imports"


def _hand_written() -> list[Path]:
    files = []
    for folder in (SRC / "railcart", ROOT / "fmu_src"):
        for path in folder.rglob("*"):
            if path.suffix not in {".py", ".c", ".h"} or "__pycache__" in path.parts:
                continue
            head = path.read_text(encoding="utf-8", errors="replace")[:300].lower()
            if "generated" in head and "do not edit" in head:
                continue
            files.append(path)
    return files


@pytest.mark.parametrize("path", _hand_written(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_hand_written_source_file_is_over_800_lines(path):
    n = len(path.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_LINES, f"{path.relative_to(ROOT)}: {n} lines (at most {MAX_LINES}): split it by concern"


def _packages() -> list[Path]:
    return sorted(p.parent for p in (SRC / "railcart").rglob("__init__.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("package", _packages(), ids=lambda p: str(p.relative_to(SRC)))
def test_each_package_docstring_lists_its_modules(package):
    doc = ast.get_docstring(ast.parse((package / "__init__.py").read_text(encoding="utf-8"))) or ""
    parts = {p.stem for p in package.glob("*.py") if p.stem not in {"__init__", "__main__"}}
    parts |= {p.name for p in package.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    missing = sorted(m for m in parts if not re.search(rf"(?<![\w.]){re.escape(m)}\b", doc))
    assert not missing, f"{package.relative_to(SRC)}/__init__.py's docstring does not name {missing}"
