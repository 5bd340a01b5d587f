"""Reading untrusted files (gaitexport/io/files.py): bounded without reserving the bound."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import gaitexport.io.files as files
from gaitexport.errors import InputError


def test_a_bound_far_beyond_memory_reserves_nothing(tmp_path):
    """A 1 PiB bound on a 3-byte file: read(bound + 1) would reserve it and fail (MemoryError)."""
    path = tmp_path / "small.bin"
    path.write_bytes(b"abc")
    assert files.read_regular_bytes(path, "a file", max_bytes=1 << 50) == b"abc"


@pytest.mark.parametrize("size, limit", [(0, 10), (5, 5), (25, 100), (25, 24), (70, 64)])
def test_blocks_past_the_stated_size_up_to_the_limit(tmp_path, monkeypatch, size, limit):
    """A file longer than its stated size (as one that grows while it is read, or a /proc file whose size
    says 0) is read in blocks, 8 bytes at a time here, up to the bound and no further."""
    monkeypatch.setattr(files, "_BLOCK_BYTES", 8)
    path = tmp_path / "data.bin"
    data = bytes(range(size))
    path.write_bytes(data)
    with path.open("rb") as handle:
        assert files._read_at_most(handle, 0, limit + 1) == data[: limit + 1]
    if size > limit:
        with pytest.raises(InputError, match=f"holds {size} bytes, more than the {limit} read"):
            files.read_regular_bytes(path, "a file", max_bytes=limit)
        assert files.read_regular_bytes(path, "a file", max_bytes=limit, longer_ok=True) == data[:limit]
    else:
        assert files.read_regular_bytes(path, "a file", max_bytes=limit) == data


def test_a_proc_file_whose_size_says_zero_is_read_whole():
    status = files.read_regular_text("/proc/self/status", "a file", max_bytes=1 << 20)
    assert status.startswith("Name:") and "VmSize" in status


def _nested(depth: int) -> str:
    return "<model>" + "<a>" * (depth - 1) + "</a>" * (depth - 1) + "</model>"


@pytest.mark.parametrize("depth", [files.MAX_XML_DEPTH + 1, 100_000])
def test_xml_nested_too_deep_is_refused_as_it_is_parsed(tmp_path, depth):
    """100,000 nested elements parsed whole, then a RecursionError in the writer of a copied .osim."""
    path = tmp_path / "deep.osim"
    path.write_text(_nested(depth))
    with pytest.raises(InputError, match=f"deep.osim: a: elements nested more than {files.MAX_XML_DEPTH} deep"):
        files.read_xml(path, "an OpenSim model")


def test_xml_nested_to_the_bound_is_read(tmp_path):
    path = tmp_path / "deep.osim"
    path.write_text(_nested(files.MAX_XML_DEPTH))
    root = files.read_xml(path, "an OpenSim model")
    assert root.tag == "model" and len(list(root.iter("a"))) == files.MAX_XML_DEPTH - 1


@pytest.mark.parametrize("namespace", files.XINCLUDE_NAMESPACES)
def test_xinclude_elements_are_refused(tmp_path, namespace):
    path = tmp_path / "model.osim"
    path.write_text(f'<Model xmlns:xi="{namespace}"><xi:include href="/etc/passwd" parse="text"/></Model>')
    with pytest.raises(InputError, match="model.osim: XInclude: an XInclude element names another file"):
        files.read_xml(path, "an OpenSim model")


@pytest.mark.parametrize("text, problem", [("", "no element found"), ("<a><b></a>", "mismatched tag"),
                                           ("<a></a><b/>", "junk after document element")])
def test_xml_that_does_not_parse_is_one_error(tmp_path, text, problem):
    path = tmp_path / "bad.vtp"
    path.write_text(text)
    with pytest.raises(InputError, match=f"bad.vtp: not valid XML \\({problem}"):
        files.read_xml(path, "a VTK file")


def _depth_in_one_block(text: bytes) -> int:
    """The reference: every escape removed, then brackets outside strings counted over the whole text."""
    depth = deepest = 0
    inside = False
    for byte in re.sub(rb"\\.", b"", text, flags=re.DOTALL):
        if byte == ord('"'):
            inside = not inside
        elif not inside and byte in b"[{":
            depth += 1
            deepest = max(deepest, depth)
        elif not inside and byte in b"]}":
            depth -= 1
    return deepest


@pytest.mark.parametrize("text", [b'{"a": [[1], {"b": "[[[\\"]]"}], "c": "\\\\"}', b'[' * 30 + b']' * 30,
                                  b'{"u": "\\\\\\"[[[[", "v": [[[[["\\\\"]]]]]}', b'"\\\\\\\\"[{}]'])
def test_json_depth_is_the_same_in_blocks_of_any_size(monkeypatch, text):
    """Blocks of 1 to 7 bytes (never cut after a backslash): escapes and strings across their edges."""
    import gaitexport.io.gltf as gltf

    expected = _depth_in_one_block(text)
    for block in range(1, 8):
        monkeypatch.setattr(gltf, "_BLOCK", block)
        assert gltf._json_depth(text) == expected, block


@pytest.mark.parametrize("payload, length, problem", [
    (b"hello world, decoded in blocks", 30, None), (b"hello world, decoded in blocks", 12, None),
    (b"short", 9, "holds fewer than the 9 bytes"), ("abc$efgh", 6, "not valid base64"),
    ("QUJD\nREVG", 6, "not valid base64"), ("QQ==QUJD", 4, "not valid base64")])
def test_a_data_uri_is_decoded_in_blocks_and_checked_whole(monkeypatch, payload, length, problem):
    import base64

    import gaitexport.io.gltf as gltf
    from gaitexport.errors import SkeletonError

    monkeypatch.setattr(gltf, "_BASE64_BLOCK", 8)
    text = base64.b64encode(payload).decode() if isinstance(payload, bytes) else payload
    uri = "data:application/octet-stream;base64," + text
    if problem is None:
        assert gltf._data_uri(Path("s.gltf"), uri, "/buffers/0/uri", length, 10_000) == payload[:length]
    else:
        with pytest.raises(SkeletonError, match=problem):
            gltf._data_uri(Path("s.gltf"), uri, "/buffers/0/uri", length, 10_000)


def test_a_gltf_with_a_large_data_uri_takes_memory_in_proportion_to_it(tmp_path):
    """Lucy's bones as a .gltf whose buffer is a data: URI of 20 MB (15 MB decoded): read in under 3.5 times
    the file's size (10 times before: the payload copied four times, the depth scan's int64 copy)."""
    import base64
    import json
    import tracemalloc

    from gaitexport.io.gltf import scene_meshes

    from fuzz_meshes_cases import glb_parts
    from paths import FIXTURES

    document, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    padded = binary + bytes(15_000_000 - len(binary))
    document["buffers"][0] = {"byteLength": len(padded),
                              "uri": "data:application/octet-stream;base64," + base64.b64encode(padded).decode()}
    path = tmp_path / "lucy.gltf"
    path.write_text(json.dumps(document))
    size = path.stat().st_size
    tracemalloc.start()
    meshes = scene_meshes(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(meshes) == 5 and peak < 3.5 * size, (peak, size)
