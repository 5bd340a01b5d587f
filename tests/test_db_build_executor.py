"""``db build`` on an executor: the same database, byte for byte, read in this process, by two local
processes or by a two-worker Dask cluster; a bad file reported the same way on each; a worker's
warning shown once and its unexpected exception raised (not a hang).

On six files of the default database's sources (one of each collection and format: the full
rebuild is tests/test_real_data.py's); skipped, with the reason, when ../shared/data is absent.
"""

from __future__ import annotations

import multiprocessing
import threading
import warnings

import pytest

import gaitexport.database.build as database
from gaitexport.cli.main import main
from gaitexport.database.build import IN_PROCESS_BELOW, build_database, capture_files
from gaitexport.database.document import database_bytes
from gaitexport.executors import DaskExecutor, ProcessExecutor
from gaitexport.resources import DATA_DIR

from paths import DATA

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"the real captures are not at {DATA}")

SUBSET = (
    "biomechzoo/HC002D/Straight/HC002D06.c3d",
    "gaitalytics/test_small.c3d",
    "hdm05-sneak/HDM_bk_sneak2StepsLStart_006_120.AMC",
    "opensim-core/walking2.c3d",
    "opensim-models/crouch2.mot",
    "predictcpgait/cycles_gait2392/cp_child1_l_cycle1.mot",
)
"""Six of the default database's sources: every reader, kept and rejected cycles, licences found
in folders and by a collection's published name."""
MODEL = DATA / "opensim-models" / "gait2392_millard2012muscle.osim"


def _dask(jobs: int = 2) -> DaskExecutor:
    pytest.importorskip("distributed", reason="dask is an optional extra: pip install 'gaitexport[dask]'")
    return DaskExecutor(jobs=jobs)


EXECUTORS = {"processes": lambda: ProcessExecutor(2), "dask": _dask}


def _files() -> list[str]:
    return [str(DATA / name) for name in SUBSET]


def _build(paths: list[str], executor=None):
    document, reports = build_database(paths, name="subset", osim=MODEL, executor=executor)
    return database_bytes(document), reports


@pytest.fixture(scope="module")
def broken(tmp_path_factory):
    """The subset and two bad files: bytes that are no C3D, and an empty BVH (read first: files are sorted)."""
    folder = tmp_path_factory.mktemp("bad")
    (folder / "noise.c3d").write_bytes(bytes(range(256)) * 8)
    (folder / "empty.bvh").write_bytes(b"")
    return [*_files(), str(folder / "noise.c3d"), str(folder / "empty.bvh")]


@pytest.fixture(scope="module")
def serial(broken):
    return _build(broken)


def test_the_subset_is_of_the_default_sources_and_builds_walks(serial):
    sources = [line for line in (DATA_DIR / "default_database.sources").read_text().splitlines()
               if line and not line.startswith("#")]
    default_files = {str(path) for path in capture_files([str(DATA / line) for line in sources])}
    assert set(_files()) <= default_files
    _, reports = serial
    good = [report for report in reports if report.error is None]
    assert len(good) == len(SUBSET) and all(report.source.endswith(name) for report, name in zip(good, SUBSET))
    assert sum(report.walks for report in good) >= 6 and sum(report.rejected for report in good) >= 1
    failed = [report for report in reports if report.error]
    assert [report.source.rsplit("/", 1)[-1] for report in failed] == ["empty.bvh", "noise.c3d"]
    assert all("\n" not in report.error and report.source in report.error for report in failed)


@pytest.mark.parametrize("name", EXECUTORS)
def test_the_same_bytes_and_reports_on_every_executor(serial, broken, name):
    assert _build(broken, EXECUTORS[name]()) == serial


def test_the_command_line_on_two_processes_writes_the_bytes_of_one(broken, tmp_path, capsys):
    arguments = ["db", "build", *broken, "--osim", str(MODEL), "--name", "subset", "-q"]
    assert main([*arguments, "-o", str(tmp_path / "one.json"), "--jobs", "1"]) == 0
    one_process = capsys.readouterr().err
    assert main([*arguments, "-o", str(tmp_path / "two.json"), "--jobs", "2"]) == 0
    assert capsys.readouterr().err == one_process and one_process.count("noise.c3d") == 1
    assert (tmp_path / "two.json").read_bytes() == (tmp_path / "one.json").read_bytes()
    assert main([*arguments, "-o", str(tmp_path / "strict.json"), "--jobs", "2", "--strict"]) == 2
    assert "--strict: 2 file(s) failed, nothing written" in capsys.readouterr().err
    assert not (tmp_path / "strict.json").exists()


def test_a_bad_jobs_option_is_one_line(tmp_path, capsys):
    assert main(["db", "build", *_files(), "-o", str(tmp_path / "db.json"), "--jobs", "0"]) == 2
    assert capsys.readouterr().err == "gaitexport: error: --jobs: 0 is not positive; give 1 or more\n"


def _forked():
    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the workers see this test's patch only when they are forked")


def test_a_workers_warning_is_shown_once(monkeypatch):
    _forked()
    hash_of = database.file_sha256

    def warning_hash(path):
        warnings.warn("a capture was hashed", UserWarning, stacklevel=1)
        return hash_of(path)

    monkeypatch.setattr(database, "file_sha256", warning_hash)
    for executor in (None, ProcessExecutor(2)):
        with warnings.catch_warnings(record=True) as shown:
            warnings.simplefilter("default")
            build_database(_files(), osim=MODEL, executor=executor)
        assert [str(w.message) for w in shown] == ["a capture was hashed"]


def test_an_unexpected_exception_in_a_worker_is_raised_not_hung(monkeypatch):
    _forked()
    read_trial = database.read_trial

    def failing(path, options):
        if "walking2" in str(path):
            raise ZeroDivisionError("a bug in a reader")
        return read_trial(path, options)

    monkeypatch.setattr(database, "read_trial", failing)
    raised = []

    def build():
        try:
            build_database(_files(), osim=MODEL, executor=ProcessExecutor(2))
        except ZeroDivisionError as error:
            raised.append(error)

    worker = threading.Thread(target=build, daemon=True)
    worker.start()
    worker.join(timeout=120)
    assert not worker.is_alive(), "the build hung on a worker's exception"
    assert [str(error) for error in raised] == ["a bug in a reader"]


def test_small_builds_stay_in_this_process(monkeypatch):
    def no_pool(*args, **kwargs):
        raise AssertionError("a pool was started for a small build")

    executor = ProcessExecutor(2)
    monkeypatch.setattr(executor, "map", no_pool)
    files = _files()[: IN_PROCESS_BELOW - 1]
    document, reports = build_database(files, osim=MODEL, executor=executor)
    assert len(reports) == IN_PROCESS_BELOW - 1 and document["walks"]
