"""The package layers: ``controllers`` never imports ``cosim``, and ``cosim``'s modules import
each other without cycles (imports inside functions count too)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules(package: str) -> dict[str, Path]:
    return {_module_name(p): p for p in sorted((ROOT / package).rglob("*.py"))}


def _imports(path: Path, name: str) -> set[tuple[str, str | None]]:
    """Every ``(module, name)`` that ``path`` imports, at top level or inside a function, with
    absolute module names (``name`` None for ``import module``)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {(alias.name, None) for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            found |= {(base, alias.name) for alias in node.names}
    return found


def _graph(package: str) -> dict[str, set[str]]:
    """Import edges between the modules of ``package``: ``import a.b`` and ``from a.b import
    x`` are edges to ``a.b``, ``from a import b`` with ``a.b`` a module is an edge to ``a.b``
    alone (``a`` is initialised before any of its modules, whoever imports them)."""
    modules = _modules(package)
    graph = {}
    for name, path in modules.items():
        edges = set()
        for module, member in _imports(path, name):
            target = f"{module}.{member}" if f"{module}.{member}" in modules else module
            if target in modules:
                edges.add(target)
        graph[name] = edges - {name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []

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
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return components


def test_the_cycle_finder_finds_a_cycle_and_only_cycles():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set(), "c": {"a", "b"}}) == []


def test_relative_and_lazy_imports_are_found(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("from . import x\nfrom .y import z\ndef f():\n    import cosim.run\n")
    assert _imports(source, "cosim.analysis.m") == {
        ("cosim.analysis", "x"),
        ("cosim.analysis.y", "z"),
        ("cosim.run", None),
    }


def test_controllers_import_nothing_from_cosim():
    offenders = {
        name: sorted(m for m, _ in _imports(path, name) if m.split(".")[0] == "cosim")
        for name, path in _modules("controllers").items()
    }
    assert {name: found for name, found in offenders.items() if found} == {}


def test_cosim_modules_import_each_other_without_cycles():
    assert _cycles(_graph("cosim")) == []


#: the layers of ``cosim``, bottom first: a module imports from its own layer or those below
LAYERS = {
    "base": ("cosim.errors", "cosim.paths", "cosim.signals"),
    "data": (
        "cosim.params", "cosim.scenario", "cosim.roads", "cosim.measured_roads",
        "cosim.road_builder", "cosim.comfort", "cosim.outputs", "cosim.recording",
    ),
    "models": (
        "cosim.twin", "cosim.mjcf", "cosim.mujoco_fields", "cosim.vehicle", "cosim.air_spring",
        "cosim.actuators",
        "cosim.metrics", "cosim.analysis.modes", "cosim.analysis.linearization",
    ),
    "plants": ("cosim.plants",),
    "master": ("cosim.loop",),
    # what building a controller may need: the plant's linearisation (LQR designed on it)
    "controller design": (
        "cosim.analysis.linearize", "cosim.analysis.lqr_design", "cosim.controller_registry",
    ),
    "runs": (
        "cosim.run", "cosim.compiled_exchange", "cosim.run_recording", "cosim.display_rate",
        "cosim.force_loop",
        "cosim.batch", "cosim.fmu_slave",
    ),
    "analysis and sweeps": (
        "cosim.analysis", "cosim.compare", "cosim.kinematics", "cosim.compliance", "cosim.sweep",
        "cosim.tuning", "cosim.reproduce", "cosim.reproduce_road", "cosim.bench", "cosim.replay",
        "cosim.live", "cosim.fmu_export",
    ),
    "API and CLI": ("cosim.api", "cosim.cli", "cosim"),
}  # fmt: skip


def _layer(module: str) -> int:
    """The index in ``LAYERS`` of ``module``: its longest matching prefix decides."""
    matches = [
        (len(prefix), i)
        for i, prefixes in enumerate(LAYERS.values())
        for prefix in prefixes
        if module == prefix or module.startswith(prefix + ".")
    ]
    assert matches, f"{module} is in no layer"
    return max(matches)[1]


def test_every_import_goes_down_the_layers():
    names = list(LAYERS)
    upward = [
        f"{a} ({names[_layer(a)]}) imports {b} ({names[_layer(b)]})"
        for a, edges in _graph("cosim").items()
        for b in edges
        if _layer(b) > _layer(a)
    ]
    assert upward == []
