"""The package's import graph has no circles (issue 10, "Shape"): every module of glphong/ is read
as source (imports at any depth: top level, inside functions, under TYPE_CHECKING) and the graph
of its imports of other glphong modules must be free of cycles. The package's own __init__
(the aggregator every submodule import runs first) is left out as a target."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "glphong"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def resolve(name: str) -> str:
    """`name` if it is a module of the package, else the package that holds it (an attribute
    imported from a package's __init__)."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def imports_of(module: str) -> set[str]:
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            names = [stem] + [f"{stem}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name == "glphong" or name.startswith("glphong."):
                target = resolve(name)
                if target != "glphong" and target != module:
                    found.add(target)
    return found


GRAPH = {m: imports_of(m) for m in MODULES}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_is_read_from_the_sources():
    # The reader sees imports at every depth (the circles it guards against were lazy ones).
    assert (
        "glphong.scene" in GRAPH["glphong.mesh_files"] and "glphong.mesh_files" in GRAPH["glphong.scenefile"]
    )
    assert "glphong.scenefile" in GRAPH["glphong.loader"]  # imported inside load_scene
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_circles():
    assert cycles(GRAPH) == []


def test_the_oracle_and_the_scene_model_import_nothing_of_the_gpu_package():
    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for w in GRAPH[todo.pop()]:
                if w not in seen:
                    seen.add(w)
                    todo.append(w)
        return seen

    for module in (
        "glphong.scene",
        "glphong.cpu",
        "glphong.cpu.render",
        "glphong.mesh_files",
        "glphong.framing",
        "glphong.images",
        "glphong.course_files",
        "glphong.readers.gltf",
        "glphong.readers.obj",
        "glphong.scenefile",
    ):
        assert not {m for m in reach(module) if m.startswith("glphong.gpu")}, module


def test_faces_talk_to_the_entry_layer_not_to_gpu():
    faces = [
        m
        for m in MODULES
        if m in ("glphong.cli", "glphong.compare_cli", "glphong.demo", "glphong.cli_options")
        or m.startswith("glphong.tweak")
    ]
    for module in faces:
        assert not {m for m in GRAPH[module] if m.startswith("glphong.gpu")}, module


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "glphong.__main__"))
def test_each_module_imports_on_its_own(module):
    importlib.import_module(module)
