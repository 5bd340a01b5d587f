"""Same inputs, same bytes on another processor: the main command run with OpenBLAS's kernels of
two other CPU generations (``OPENBLAS_CORETYPE``: Nehalem's SSE4 and Haswell's AVX2, where this
machine may have AVX-512) writes every output byte-identical to the run with this machine's own
kernels. Kernels of another
generation sum in another order, so their results differ in the last bits: whatever the method
decides from a rounded value (a grid step of the feet, a donor's order) must not follow them.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from paths import DATA, FIXTURES

FORMATS = "usda,usdc,usdz,glb,gltf,csv,cycle,osim,c3d,html,png"


def _openblas() -> bool:
    config = np.show_config(mode="dicts")
    return "openblas" in str(config.get("Build Dependencies", {}).get("blas", {})).lower()


pytestmark = pytest.mark.skipif(not _openblas(), reason="numpy is not linked to OpenBLAS (OPENBLAS_CORETYPE)")


def _run(folder: Path, environment: dict[str, str], argv: list[str]) -> dict[str, bytes]:
    env = {key: value for key, value in os.environ.items() if not key.startswith(("OPENBLAS_", "NPY_"))}
    env.update(environment, OPENBLAS_VERBOSE="2")
    done = subprocess.run([sys.executable, "-m", "gaitexport", *argv, "-o", str(folder / "out"), "-q"],
                          env=env, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    core = environment.get("OPENBLAS_CORETYPE")
    if core is not None and f"Core: {core}" not in done.stdout + done.stderr:
        pytest.skip(f"OpenBLAS did not take the {core} kernels here")
    return {path.relative_to(folder).as_posix(): path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file()}


KERNELS = (("native", {}), ("nehalem", {"OPENBLAS_CORETYPE": "Nehalem"}), ("haswell", {"OPENBLAS_CORETYPE": "Haswell"}))
"""This machine's own kernels, and two other generations' (SSE4.2; AVX2 with FMA)."""
RIG = DATA / "rigs" / "blender_human_metarig.glb"


@pytest.mark.parametrize("argv, least", [
    ([str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "--format", FORMATS], 12 + 9),  # the .osim's 9 meshes
    (["sweep", str(FIXTURES / "lucy.glb"), "--step", "30:40:5", "--spacing", "2,4", "--top", "1", "--jobs", "1"], 3),
    pytest.param([str(RIG), "--step", "60", "--spacing", "10", "--format", "glb,usda,csv"], 3,
                 marks=pytest.mark.skipif(not RIG.exists(), reason=f"the rigged character is not at {RIG}")),
], ids=["main command, every format", "sweep", "a rigged character"])
def test_every_output_is_the_same_with_another_cpus_kernels(tmp_path, argv, least):
    runs = {}
    for name, environment in KERNELS:
        (tmp_path / name).mkdir()
        runs[name] = _run(tmp_path / name, environment, argv)
    native = runs.pop("native")
    assert len(native) >= least, sorted(native)
    for name, outputs in runs.items():
        assert outputs.keys() == native.keys()
        differing = [file for file in native if outputs[file] != native[file]]
        assert not differing, f"{name}'s kernels change {differing}"
