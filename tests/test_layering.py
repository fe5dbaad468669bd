"""The package layers of docs/design.md §12: every import in `gnp/` and `flows/` goes to the same
layer or a lower one, and no two units import each other, directly or round a cycle.

The imports are read with `ast` (module level, inside functions and under `TYPE_CHECKING`,
absolute and relative), so nothing of the code is imported and the test takes well under a second.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gnp", "flows")
"""The top-level packages whose files are checked."""
LAYERS: tuple[tuple[str, ...], ...] = (
    ("gnp", "gnp.atomic", "gnp.caching", "gnp.config", "gnp.model_config", "gnp.runtime",
     "gnp.tracking"),
    ("gnp.objects",),
    ("gnp.sim",),
    ("gnp.data",),
    ("gnp.models",),
    ("gnp.inference",),
    ("gnp.acquisition",),
    ("gnp.planning",),
    ("gnp.evaluation",),
    ("gnp.training",),
    ("gnp.analysis",),
    ("gnp.bench",),
    ("flows", "flows.generate", "flows.generate_bench", "flows.pipeline", "flows.serve",
     "flows.sweep", "flows.sweep_cache", "flows.train"),
    ("gnp.cli",),
)
"""Low to high. Each entry is a unit: a module, or a package with everything under it. The
first layer is the foundation every other one uses: the package `gnp` itself (its `__init__`),
atomic writes, cache policies, the config schema, the process environment and MLflow's names;
its modules import one another, but not round a cycle."""
CONTAINERS = {"gnp", "flows"}
"""Units that are packages holding other units: they stand for their `__init__` alone."""


@dataclass(frozen=True)
class Import:
    """One imported gnp or flows module, where in which module."""

    source: str
    target: str
    path: Path
    line: int
    text: str

    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}: {self.text}"


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    """Every module of `PACKAGES` by dotted name."""
    return {module_name(p): p for package in PACKAGES for p in sorted((ROOT / package).rglob("*.py"))}


def imports(name: str, path: Path, known: set[str]) -> Iterator[Import]:
    """The gnp and flows modules that `path` (module `name`) imports: `from P import N` is module
    `P.N` when that is a module, else `P`."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                parent = ".".join(base + ([node.module] if node.module else []))
            else:
                parent = node.module or ""
            targets = [f"{parent}.{a.name}" if f"{parent}.{a.name}" in known else parent
                       for a in node.names]
        else:
            continue
        for target in dict.fromkeys(targets):
            if target.split(".")[0] in PACKAGES:
                yield Import(name, target, path, node.lineno, ast.unparse(node))


def unit_of(name: str) -> str | None:
    """The unit of `LAYERS` that module `name` belongs to, None if none."""
    for unit in sorted((u for layer in LAYERS for u in layer), key=len, reverse=True):
        if name == unit or (name.startswith(unit + ".") and unit not in CONTAINERS):
            return unit
    return None


LAYER = {unit: i for i, layer in enumerate(LAYERS) for unit in layer}


def all_imports() -> list[Import]:
    found = modules()
    return [imp for name, path in found.items() for imp in imports(name, path, set(found))]


def test_every_module_has_a_layer():
    loose = [str(path.relative_to(ROOT)) for name, path in modules().items() if unit_of(name) is None]
    assert not loose, f"modules in no unit of LAYERS (add them, docs/design.md §12): {loose}"


def test_no_import_goes_up_a_layer():
    upward = [f"{imp.where()}  ({unit_of(imp.source)} imports {unit_of(imp.target)}, a higher layer)"
              for imp in all_imports()
              if unit_of(imp.target) is not None and LAYER[unit_of(imp.target)] > LAYER[unit_of(imp.source)]]
    assert not upward, "imports from a lower layer to a higher one:\n" + "\n".join(upward)


def cycle_through(start: str, edges: dict[str, dict[str, Import]]) -> list[str] | None:
    """A shortest cycle of units from `start` back to it, as the units in order, None if none."""
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        following = []
        for unit in frontier:
            for target in sorted(edges.get(unit, {})):
                if target == start:
                    return paths[unit]
                if target not in paths:
                    paths[target] = paths[unit] + [target]
                    following.append(target)
        frontier = following
    return None


def test_no_units_import_each_other():
    edges: dict[str, dict[str, Import]] = {}
    for imp in all_imports():
        source, target = unit_of(imp.source), unit_of(imp.target)
        if source is not None and target is not None and source != target:
            edges.setdefault(source, {}).setdefault(target, imp)
    found, seen = [], set()
    for unit in sorted(edges):
        if unit not in seen and (cycle := cycle_through(unit, edges)) is not None:
            seen |= set(cycle)
            steps = zip(cycle, cycle[1:] + cycle[:1])
            found.append(" -> ".join(cycle + cycle[:1]) + "".join(
                f"\n  {edges[a][b].where()}" for a, b in steps))
    assert not found, "units that import each other:\n" + "\n".join(found)


def test_the_parser_sees_relative_and_function_level_imports(tmp_path: Path):
    """`from . import x` and an import inside a function are found and resolved to modules."""
    path = tmp_path / "example.py"
    path.write_text("from . import names\n\ndef f():\n    from ..analysis import figures, save_all\n")
    known = {"gnp.evaluation.names", "gnp.analysis.figures"}
    found = [(i.target, i.line) for i in imports("gnp.evaluation.example", path, known)]
    assert found == [("gnp.evaluation.names", 1), ("gnp.analysis.figures", 4), ("gnp.analysis", 4)]
    assert unit_of("gnp.evaluation.example") == "gnp.evaluation" and unit_of("gnp.cli") == "gnp.cli"
    assert unit_of("gnp") == "gnp" and unit_of("gnp.unknown") is None


def test_a_cycle_is_found_with_the_imports_that_make_it():
    a = Import("gnp.x", "gnp.y", ROOT / "gnp" / "x.py", 3, "import gnp.y")
    b = Import("gnp.y", "gnp.x", ROOT / "gnp" / "y.py", 5, "import gnp.x")
    assert cycle_through("gnp.x", {"gnp.x": {"gnp.y": a}, "gnp.y": {"gnp.x": b}}) == ["gnp.x", "gnp.y"]
    assert cycle_through("gnp.x", {"gnp.x": {"gnp.y": a}}) is None
    assert a.where() == "gnp/x.py:3: import gnp.y"
