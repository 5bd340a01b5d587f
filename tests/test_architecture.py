"""The package's shape: one package per stage, floors that no import runs back up, no import cycle,
no private name used outside its module, and formats that plug in through their tables.

Every import counts: relative and absolute, at module level, deferred inside a function or under
``TYPE_CHECKING`` alike.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import gaitexport

PACKAGE = Path(gaitexport.__file__).parent

FLOORS = [
    {"gaitexport", "errors", "units", "resources"},
    {"model"},
    {"io", "executors"},
    {"capture", "targets"},
    {"database"},
    {"method"},
    {"export"},
    {"pipeline"},
    {"studies"},
    {"cli"},
    {"__main__"},
]
"""The stages, ground floor first: a module imports only from its own floor or those below. A name is
a top-level module or a subpackage (all its modules share its floor)."""

RECORD_MAY_IMPORT = {"gaitexport", "errors", "units", "resources", "io.schema"}
"""The record's module (read back by every asset reader) stands on the ground floor and the schemas."""


def _module(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    parts = parts[:-1] if parts[-1] == "__init__" else parts
    return ".".join(parts) or "gaitexport"


_ALL = {_module(path) for path in PACKAGE.rglob("*.py")}


def _known(name: str) -> str:
    """The package's module that ``name`` (a module or a name inside one) belongs to."""
    while name and name not in _ALL:
        name = name.rpartition(".")[0]
    return name or "gaitexport"


def _imported(path: Path) -> list[tuple[str, str | None]]:
    """(module, name) pairs of everything a file imports from the package: name None for a module."""
    module = _module(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(_known(alias.name.removeprefix("gaitexport.")), None) for alias in node.names
                      if alias.name == "gaitexport" or alias.name.startswith("gaitexport.")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = [part for part in package.split(".") if part and part != "gaitexport"]
                base = base[: len(base) - node.level + 1]
                name = ".".join([*base, *([node.module] if node.module else [])])
            elif node.module and (node.module == "gaitexport" or node.module.startswith("gaitexport.")):
                name = node.module.removeprefix("gaitexport").removeprefix(".")
            else:
                continue
            for alias in node.names:
                candidate = f"{name}.{alias.name}".strip(".")
                if candidate in _ALL:
                    found.append((candidate, None))
                else:
                    found.append((_known(name), alias.name))
    return [(target, name) for target, name in found if target != module]


def _graph() -> dict[str, set[str]]:
    return {_module(path): {target for target, _ in _imported(path)} for path in PACKAGE.rglob("*.py")}


def _room(module: str) -> str:
    return module.split(".")[0] if module != "gaitexport" else module


def _floor(module: str) -> int:
    return next(index for index, floor in enumerate(FLOORS) if _room(module) in floor)


def test_every_stage_has_a_floor():
    assert {_room(module) for module in _ALL} == set().union(*FLOORS), "add new packages to FLOORS"


def test_a_handful_of_modules_at_the_top_and_a_package_per_stage():
    top = sorted(path.name for path in PACKAGE.glob("*.py"))
    packages = sorted(path.parent.name for path in PACKAGE.glob("*/__init__.py"))
    assert len(top) <= 8, top
    assert len(packages) >= 6, packages


def test_no_import_runs_back_up_the_floors():
    upward = [f"{module} (floor {_floor(module)}) imports {name} (floor {_floor(name)})"
              for module, names in sorted(_graph().items()) for name in sorted(names) if _floor(name) > _floor(module)]
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    graph = _graph()
    cycles, index, low, stack, on_stack = [], {}, {}, [], set()

    def connect(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in graph.get(node, ()):
            if other not in index:
                connect(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            connect(node)
    assert not cycles, cycles


def test_no_private_name_is_imported_from_another_module():
    private = [f"{_module(path)} imports {target}.{name}" for path in sorted(PACKAGE.rglob("*.py"))
               for target, name in _imported(path) if name and name.startswith("_") and not name.startswith("__")]
    assert not private, "\n".join(private)


def test_the_record_module_stands_on_the_ground_floor():
    assert _graph()["method.record"] <= RECORD_MAY_IMPORT


def test_no_design_notes_outside_the_repository_are_cited():
    citing = [str(path.relative_to(PACKAGE)) for path in PACKAGE.rglob("*.py") if "DESIGN.md" in path.read_text()]
    assert not citing, citing


def test_formats_plug_in_through_their_tables():
    """Every row of the four tables names what it is and a module of its package that does it, with the
    function the table calls; none is imported before it is used."""
    from gaitexport.capture import READERS
    from gaitexport.database import CONTAINERS
    from gaitexport.export import FORMATS
    from gaitexport.targets import TARGET_READERS

    for row in READERS.values():
        assert row.description and "def read_trial(" in (PACKAGE / "capture" / f"{row.module}.py").read_text()
    for row in TARGET_READERS.values():
        assert row.description and f"def {row.function}(" in (PACKAGE / "targets" / f"{row.module}.py").read_text()
    for row in CONTAINERS.values():
        text = (PACKAGE / "database" / f"{row.module}.py").read_text()
        assert row.description and "def file_bytes(" in text and "def read_file(" in text
    for name, row in FORMATS.items():
        assert row.description and callable(row.write), name
    assert {".json", ".osim", ".glb", ".stl", ".vtp"} <= set(TARGET_READERS)


def test_importing_the_tables_imports_none_of_their_modules():
    code = ("import sys\n"
            "from gaitexport.capture import READERS\nfrom gaitexport.database import CONTAINERS\n"
            "from gaitexport.export import FORMATS\nfrom gaitexport.targets import TARGET_READERS\n"
            "rows = {f'gaitexport.capture.{r.module}' for r in READERS.values()}\n"
            "rows |= {f'gaitexport.targets.{r.module}' for r in TARGET_READERS.values()}\n"
            "rows |= {f'gaitexport.database.{r.module}' for r in CONTAINERS.values()}\n"
            "rows |= {f'gaitexport.export.{name}' for name in ('usd', 'gltf', 'mot', 'csv', 'plots', 'osim', 'c3d', 'html')}\n"
            "print(sorted(rows & set(sys.modules)), len(rows))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert loaded[0] == "[]" and int(loaded[1]) >= 14, loaded
