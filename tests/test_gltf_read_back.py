"""The joints' positions read back from a written glTF asset (the feet's figures): the JSON read
with gaitexport's checked reader, the same numbers as pygltflib's loader gives."""

import numpy as np
import pytest

from gaitexport.cli.main import main
from gaitexport.errors import InputError

from paths import FIXTURES


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("readback")
    assert main([str(FIXTURES / "man1.json"), "-q", "-o", str(folder / "man"), "--format", "glb,gltf"]) == 0
    return folder


def test_read_back_equals_pygltflibs_decoding_of_the_same_file(written):
    """The .glb and the .gltf, read by gaitexport.io.gltf, give exactly what pygltflib's loader
    (the outside reference, 0.1 s slower) gives for the same files."""
    import pygltflib

    from gaitexport.export.gltf import animated_positions, joint_positions

    for name, blob in (("man.glb", lambda g: g.binary_blob()),
                       ("man.gltf", lambda g: g.decode_data_uri(g.buffers[0].uri))):
        times, positions = joint_positions(written / name)
        reference = pygltflib.GLTF2().load(str(written / name))
        reference_times, reference_positions = animated_positions(reference, blob(reference))
        assert np.array_equal(times, reference_times) and len(times) > 10
        assert positions.keys() == reference_positions.keys() and "ToeR" in positions
        assert all(np.array_equal(positions[k], reference_positions[k]) for k in positions)


def test_a_truncated_glb_is_a_one_line_error(written, tmp_path):
    from gaitexport.export.gltf import joint_positions

    data = (written / "man.glb").read_bytes()
    cut = tmp_path / "cut.glb"
    cut.write_bytes(data[:len(data) // 2])
    with pytest.raises(InputError):
        joint_positions(cut)


def test_sorted_distinct_is_numpys_unique():
    from gaitexport.export.gltf import _sorted_distinct

    rng = np.random.default_rng(22)
    values = rng.integers(0, 50, 300).astype(np.float32) / np.float32(7.0)
    assert np.array_equal(_sorted_distinct(values), np.unique(values)) and len(np.unique(values)) == 50
    assert np.array_equal(_sorted_distinct(np.array([2.0], np.float32)), [2.0])
