"""Fuzz of the documents gaitexport reads: skeleton descriptors, walk databases and the record in
an asset. Seeded mutations of real files (Lucy's descriptor, a database built from the walker's
captures, assets written by the main command); each case ends in success or a one-line error (exit
2) within its time bound, without a traceback or a Python warning.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitexport.database.build import build_database
from gaitexport.database.document import database_bytes
from gaitexport.io.writing import atomic_write_bytes

import walker
from fuzzing import BYTE_MUTATIONS, json_text, mutate_json, run_cli
from paths import DATA, FIXTURES

CASES = 60
"""Cases per source and kind of mutation."""


@pytest.fixture(scope="module")
def sources(tmp_path_factory) -> dict[str, Path]:
    """A descriptor, a small database and Lucy's assets in every format that carries the record."""
    root = tmp_path_factory.mktemp("sources")
    w = walker.walk()
    walker.write_c3d(root / "walker.c3d", walker.markers(w, "anatomical"), subject="S1")
    document, _ = build_database([root / "walker.c3d"], name="walker")
    database = atomic_write_bytes(root / "walker_db.json", database_bytes(document))
    assets = root / "lucy"
    assert run_cli([str(FIXTURES / "lucy.json"), "--format", "usda,usdc,usdz,glb,gltf", "-o", str(assets), "-q"],
                   seconds=60).code == 0
    return {"descriptor": FIXTURES / "lucy.json", "database": database,
            **{suffix: root / f"lucy.{suffix}" for suffix in ("usda", "usdc", "usdz", "glb", "gltf")}}


def _command(kind: str, path: Path) -> list[str]:
    if kind == "descriptor":
        return ["measure", str(path)]
    if kind == "database":
        return ["db", "info", str(path)]
    return ["inspect", str(path)]


def _check(cases: list[tuple[str, list[str]]]) -> int:
    """Run the cases; the number that succeeded (a fuzz that refuses everything tests little)."""
    failures, succeeded = [], 0
    for name, argv in cases:
        outcome = run_cli(argv)
        problem = outcome.problem()
        if problem:
            failures.append(f"{name}: {problem}")
        succeeded += outcome.code == 0
    assert not failures, "\n".join(failures[:10])
    return succeeded


@pytest.mark.parametrize("kind", ["descriptor", "database", "usda", "usdc", "usdz", "glb", "gltf"])
def test_byte_mutations_end_in_success_or_one_line(sources, tmp_path, kind):
    data = sources[kind].read_bytes()
    cases = []
    for seed in range(CASES):
        mutation = BYTE_MUTATIONS[seed % len(BYTE_MUTATIONS)]
        case = tmp_path / f"{seed}{sources[kind].suffix}"
        case.write_bytes(mutation(data, np.random.default_rng(seed)))
        cases.append((f"{kind} {mutation.__name__} seed {seed}", _command(kind, case)))
    _check(cases)


@pytest.mark.parametrize("kind", ["descriptor", "database"])
def test_json_mutations_end_in_success_or_one_line(sources, tmp_path, kind):
    document = json.loads(sources[kind].read_text())
    cases = []
    for seed in range(CASES):
        mutated = mutate_json(document, np.random.default_rng(seed))
        case = tmp_path / f"{seed}.json"
        if kind == "database" and seed % 2:  # with its hash recomputed, so that only the schema can refuse it
            try:
                case.write_bytes(database_bytes(mutated))
            except (ValueError, TypeError, RecursionError):  # values the canonical writer cannot write
                case.write_text(json_text(mutated))
        else:
            case.write_text(json_text(mutated))
        cases.append((f"{kind} json seed {seed}", _command(kind, case)))
    assert _check(cases) >= (4 if kind == "descriptor" else 0)  # 4 of 60: seed 38's femur of 1e-300 cm is refused


def _with_record(source: Path, target: Path, record_text: str) -> Path:
    document = json.loads(source.read_text())
    document["nodes"][0]["extras"]["gaitexport:record"] = record_text
    target.write_text(json.dumps(document))
    return target


def test_record_mutations_end_in_success_or_one_line(sources, tmp_path):
    """The record inside a glTF asset, mutated member by member: inspect checks it against its schema."""
    asset = sources["gltf"]
    record = json.loads(json.loads(asset.read_text())["nodes"][0]["extras"]["gaitexport:record"])
    cases = []
    for seed in range(CASES):
        case = _with_record(asset, tmp_path / f"{seed}.gltf", json_text(mutate_json(record, np.random.default_rng(seed))))
        cases.append((f"record seed {seed}", ["inspect", str(case)]))
    _check(cases)


@pytest.mark.parametrize("change, message", [
    ({"solver": {"colour": 1}}, "/solver: Additional properties are not allowed ('colour' was unexpected)"),
    ({"solver": {"tolerance": 0}}, "/solver/tolerance: 0 is less than 1e-09"),
    ({"solver": {"tolerance": "abc"}}, '/solver/tolerance: "abc" is not of type "number"'),
    ({"timing": {"cycles": 1000000}}, "/timing/cycles: 1000000 is more than 100"),
    ({"timing": {"fps": 1e7}}, "/timing/fps: 10000000.0 is more than 1000"),
])
def test_reproduce_refuses_records_out_of_bounds_before_running(sources, tmp_path, change, message):
    asset = sources["gltf"]
    record = json.loads(json.loads(asset.read_text())["nodes"][0]["extras"]["gaitexport:record"])
    for section, values in change.items():
        record[section].update(values)
    case = _with_record(asset, tmp_path / "edited.gltf", json.dumps(record))
    outcome = run_cli(["reproduce", str(case), "-o", str(tmp_path / "again")], seconds=10)
    assert outcome.problem() is None and outcome.code == 2 and message in outcome.err, outcome.err
    assert not list(tmp_path.glob("again*"))


def test_an_asset_whose_usd_names_other_layers_reads_none_of_them(sources, tmp_path):
    """A .usda that sublayers /dev/zero and references a FIFO: only its own layer is read."""
    import os

    fifo = tmp_path / "pipe.usda"
    os.mkfifo(fifo)
    text = sources["usda"].read_text()
    head, rest = text.split("(\n", 1)
    edited = f'{head}(\n    subLayers = [@/dev/zero@, @{fifo}@]\n{rest}'
    case = tmp_path / "hostile.usda"
    case.write_text(edited)
    outcome = run_cli(["inspect", str(case)], seconds=10)
    assert outcome.problem() is None and outcome.code == 0 and '"gaitexport-hypothesis"' in outcome.out


RAJAGOPAL = DATA / "opensim-models" / "rajagopal"


@pytest.mark.skipif(not RAJAGOPAL.is_dir(), reason=f"the Rajagopal model is not at {RAJAGOPAL}")
@pytest.mark.parametrize("kind", ["osim", "vtp"])
def test_model_and_bone_mutations_end_in_success_or_one_line(tmp_path, kind):
    """An OpenSim model read as a target, and an OpenSim bone mesh, mutated byte by byte."""
    source = RAJAGOPAL / ("Rajagopal2016.osim" if kind == "osim" else "Geometry/r_femur.vtp")
    data = source.read_bytes()
    cases = []
    for seed in range(CASES // 2):
        mutation = BYTE_MUTATIONS[seed % len(BYTE_MUTATIONS)]
        folder = tmp_path / str(seed)
        folder.mkdir()
        case = folder / ("model.osim" if kind == "osim" else "femur_r.vtp")
        case.write_bytes(mutation(data, np.random.default_rng(seed)))
        cases.append((f"{kind} {mutation.__name__} seed {seed}", ["measure", str(case)]))
    _check(cases)
