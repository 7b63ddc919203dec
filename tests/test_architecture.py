"""The layout rules of docs/architecture.md, checked on the source: module sizes, no import
cycles (static imports anywhere in a module, those inside functions included), torch only in
the model package, and a thin CLI."""

from __future__ import annotations

import ast
import fnmatch
import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "bearing_data"
MAX_MODULE_LINES = 500
MAX_CLI_LINES = 300
MAX_TEST_LINES = 800


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(name: str, path: Path) -> Iterator[str]:
    """Every bearing_data module that ``name`` imports, wherever the import statement stands.

    ``from a import b`` counts as importing ``a.b`` when that is a module, else ``a``."""
    is_package = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in MODULES:
                    yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base if is_package else base[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in MODULES:
                    yield sub
                elif target in MODULES:
                    yield target


def _graph() -> dict[str, set[str]]:
    return {name: set(_imports(name, path)) - {name} for name, path in MODULES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_finds_a_planted_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_import_graph_sees_function_level_and_relative_imports() -> None:
    graph = _graph()
    assert "bearing_data.errors" in graph["bearing_data.io.staging"]
    assert len(graph) == len(MODULES) > 50


def test_no_import_cycles() -> None:
    assert _cycles(_graph()) == []


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines())


@pytest.mark.parametrize(
    ("folder", "limit"),
    [
        (PACKAGE, MAX_MODULE_LINES),
        (PACKAGE / "cli", MAX_CLI_LINES),
        (ROOT / "tests", MAX_TEST_LINES),
    ],
    ids=["modules", "cli", "tests"],
)
def test_file_sizes(folder: Path, limit: int) -> None:
    too_long = {
        str(p.relative_to(ROOT)): _lines(p) for p in folder.rglob("*.py") if _lines(p) > limit
    }
    assert too_long == {}


def test_torch_only_in_the_model_package() -> None:
    users = sorted(
        name
        for name, path in MODULES.items()
        if not name.startswith("bearing_data.model")
        for node in ast.walk(ast.parse(path.read_text()))
        if (
            isinstance(node, ast.Import)
            and any(a.name.split(".")[0] == "torch" for a in node.names)
        )
        or (isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "torch")
    )
    assert users == []


def test_test_file_names_are_unique() -> None:
    names = [p.name for p in (ROOT / "tests").rglob("test_*.py")]
    assert sorted({n for n in names if names.count(n) > 1}) == []


#: pytest's own ``norecursedirs`` when a project sets none (it skips folders named ``build``).
PYTEST_DEFAULT_NORECURSE = ["*.egg", ".*", "_darcs", "build", "CVS", "dist", "node_modules",
                            "venv", "{arch}"]  # fmt: skip


def test_every_test_folder_is_collected() -> None:
    """No folder under tests/ matches a ``norecursedirs`` pattern, so ``python -m pytest`` (the
    README's and CI's command) runs every test module: tests/build mirrors bearing_data/build."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]
    patterns = config["ini_options"].get("norecursedirs", PYTEST_DEFAULT_NORECURSE)
    folders = [p for p in (ROOT / "tests").rglob("*") if p.is_dir() and p.name != "__pycache__"]
    skipped = [
        str(p.relative_to(ROOT))
        for p in folders
        if any(fnmatch.fnmatch(p.name, pat) for pat in patterns) and any(p.glob("test_*.py"))
    ]
    assert skipped == []
    assert (ROOT / "tests" / "build") in folders
