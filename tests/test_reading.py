"""Reading untrusted files (gaitexport/io/files.py): bounded without reserving the bound."""

from __future__ import annotations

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
