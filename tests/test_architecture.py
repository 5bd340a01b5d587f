"""The package's shape: no import runs back up the layers, the record's module stays on the ground
floor, and formats plug in through their tables."""

from __future__ import annotations

import ast
from pathlib import Path

import gaitexport

PACKAGE = Path(gaitexport.__file__).parent

LAYERS = [
    {"gaitexport", "errors", "units", "resources", "poulaine", "speed", "capture.trial", "rotations"},
    {"files", "writing", "schema", "columns", "skeleton", "landmarks", "vtp", "gltf_read", "executors", "sandbox"},
    {"walks", "osim_model"},
    {"archive", "capture", "capture.labels"},
    {"capture.joints", "capture.c3d", "capture.bvh", "capture.opensim", "capture.asf", "capture.cycles", "capture.feet"},
    {"database", "descriptor"},
    {"measure", "osim_target", "character", "retarget", "ik"},
    {"targets", "validate", "motion", "plausibility", "feet"},
    {"export", "export.rig", "export.usd", "export.gltf", "export.tables", "export.plots", "export.character",
     "export.events", "export.osim", "export.c3d", "export.html"},
    {"pipeline"},
    {"sweep", "sweep_figure"},
    {"commands"},
    {"cli"},
    {"__main__"},
]
"""The modules, ground floor first; a module imports only from its own floor or those below."""
GROUND_FLOOR = {"gaitexport", "errors", "files", "units", "schema", "resources"}


def _module(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    parts = parts[:-1] if parts[-1] == "__init__" else parts
    return ".".join(parts) or "gaitexport"


def _imports(path: Path) -> set[str]:
    """The package's modules a file imports (at module level, deferred or for type checking alike)."""
    module = _module(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = [part for part in package.split(".") if part and part != "gaitexport"]
            base = base[: len(base) - node.level + 1]
            name = ".".join([*base, *([node.module] if node.module else [])])
            candidates = [f"{name}.{alias.name}".strip(".") for alias in node.names] if not node.module else [name]
            for candidate in candidates:
                while candidate and candidate not in _ALL:
                    candidate = candidate.rpartition(".")[0]
                found.add(candidate or "gaitexport")
    return found - {module}


_ALL = {_module(path) for path in PACKAGE.rglob("*.py")}


def _floor(module: str) -> int:
    return next(index for index, floor in enumerate(LAYERS) if module in floor)


def test_every_module_has_a_floor():
    assert _ALL == set().union(*LAYERS), "add new modules to LAYERS"


def test_no_import_runs_back_up_the_layers():
    upward = [f"{_module(path)} (floor {_floor(_module(path))}) imports {name} (floor {_floor(name)})"
              for path in sorted(PACKAGE.rglob("*.py")) for name in _imports(path)
              if _floor(name) > _floor(_module(path))]
    assert not upward, "\n".join(upward)


def test_the_record_module_imports_only_the_ground_floor():
    assert _imports(PACKAGE / "archive.py") <= GROUND_FLOOR


def test_formats_plug_in_through_their_tables():
    from gaitexport.capture import READERS
    from gaitexport.export import FORMATS
    from gaitexport.targets import TARGET_READERS

    for module, _ in READERS.values():
        assert (PACKAGE / "capture" / f"{module}.py").is_file()
        assert "def read_trial(" in (PACKAGE / "capture" / f"{module}.py").read_text()
    for name, row in FORMATS.items():
        assert row.description and callable(row.write), name
    assert {".json", ".osim", ".glb", ".stl", ".vtp"} <= set(TARGET_READERS)
