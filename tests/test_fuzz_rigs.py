"""Fuzz of the user's rigged characters: seeded byte mutations of Blender's own exports of the
Rigify meta-rig (../shared/data/rigs: the glb, the usda, and a usdc written from the usda by USD),
each read by ``gaitexport measure``; every case ends in success or a one-line error (exit 2) within
its time bound, without a traceback or a Python warning. A USD layer is read whole in a bounded
child process before it is opened in-process (:mod:`gaitexport.io.sandbox`): tested by bounds too
small to read an intact one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitexport.io import sandbox

from fuzzing import BYTE_MUTATIONS, run_cli
from paths import DATA

RIGS = DATA / "rigs"
pytestmark = pytest.mark.skipif(not RIGS.is_dir(), reason=f"the rigged characters are not at {RIGS}")
CASES = 24
"""Cases per file."""


@pytest.fixture(scope="module")
def rigs(tmp_path_factory) -> dict[str, Path]:
    from pxr import Sdf

    root = tmp_path_factory.mktemp("rigs")
    usdc = root / "blender_human_metarig.usdc"
    assert Sdf.Layer.FindOrOpen(str(RIGS / "blender_human_metarig.usda")).Export(str(usdc))
    return {"glb": RIGS / "blender_human_metarig.glb", "usda": RIGS / "blender_human_metarig.usda", "usdc": usdc}


@pytest.mark.parametrize("kind", ["glb", "usda", "usdc"])
def test_byte_mutations_of_a_rig_end_in_success_or_one_line(rigs, tmp_path, kind):
    data = rigs[kind].read_bytes()
    failures, refused = [], 0
    for seed in range(CASES):
        mutation = BYTE_MUTATIONS[seed % len(BYTE_MUTATIONS)]
        case = tmp_path / f"{seed}.{kind}"
        case.write_bytes(mutation(data, np.random.default_rng(seed)))
        outcome = run_cli(["measure", str(case)], seconds=20)
        if outcome.problem():
            failures.append(f"{kind} {mutation.__name__} seed {seed}: {outcome.problem()}")
        refused += outcome.code == 2
    assert not failures, "\n".join(failures[:10])
    assert refused >= CASES // 4, f"only {refused} of {CASES} mutations refused: the fuzz tests little"


def test_an_intact_usd_rig_is_read_after_its_child_process(rigs):
    outcome = run_cli(["measure", str(rigs["usdc"])], seconds=20)
    assert outcome.code == 0 and "femur" in outcome.out and "53.6" in outcome.out, outcome.err


def test_a_usd_rig_beyond_the_child_memory_is_refused_in_one_line(rigs, monkeypatch):
    monkeypatch.setattr(sandbox, "CHILD_MEMORY_BYTES", 64 << 20)  # too little to start USD's reader
    outcome = run_cli(["measure", str(rigs["usdc"])], seconds=20)
    assert outcome.problem() is None and outcome.code == 2, outcome.err
    assert "blender_human_metarig.usdc: not a readable USD layer" in outcome.err


def test_a_usd_rig_beyond_the_child_time_is_refused_in_one_line(rigs, monkeypatch):
    monkeypatch.setattr(sandbox, "CHILD_SECONDS", 0.01)
    outcome = run_cli(["measure", str(rigs["usda"])], seconds=20)
    assert outcome.problem() is None and outcome.code == 2, outcome.err
    assert "USD's reader did not finish within" in outcome.err
