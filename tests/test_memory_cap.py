"""Every command under a 4 GB address-space cap (``ulimit -v 4000000``, as clusters and shared servers
set): the main command, ``db info`` and ``reproduce`` of an asset, each in a new process."""

from __future__ import annotations

import resource
import subprocess
import sys

import pytest

from paths import FIXTURES, ROOT

CAP_BYTES = 4_000_000 * 1024
"""``ulimit -v 4000000`` (KiB)."""


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CAP_BYTES, CAP_BYTES))


def _run(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gaitexport", *arguments], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, preexec_fn=_capped)


@pytest.fixture(scope="module")
def asset(tmp_path_factory):
    """Lucy's walk written under the cap: the main command."""
    folder = tmp_path_factory.mktemp("capped")
    done = _run(str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "-q", "-o", str(folder / "lucy"))
    assert (done.returncode, done.stderr) == (0, "")
    return folder / "lucy.glb"


def test_the_main_command_runs_under_the_cap(asset):
    assert asset.stat().st_size > 10_000 and asset.with_suffix(".usda").is_file()


def test_db_info_runs_under_the_cap():
    done = _run("db", "info")
    assert (done.returncode, done.stderr) == (0, "")
    assert "125 walks from" in done.stdout


def test_reproduce_runs_under_the_cap(asset, tmp_path):
    done = _run("reproduce", str(asset), "-o", str(tmp_path) + "/")
    assert (done.returncode, done.stderr) == (0, "")
    assert done.stdout.startswith(f"reproduced {asset}") and (tmp_path / "lucy.glb").is_file()
