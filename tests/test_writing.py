"""All-or-nothing writing: failures injected at every rename, kills mid-write swept by the next run,
SIGTERM and Ctrl-C, byte-identical assets in every format, ``-o`` resolution, one-line messages."""

from __future__ import annotations

import dataclasses
import io
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

import gaitexport.io.writing as files
from gaitexport.cli.main import main
from gaitexport.database.document import load_database
from gaitexport.errors import ExportError, InputError
from gaitexport.export import FORMATS, output_prefix, write_assets
from gaitexport.io.writing import SCRATCH_NAME, sweep_stale_scratch
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.pipeline import generate, record_of
from gaitexport.targets.bones import measure_files

from paths import FIXTURES

ROOT = Path(__file__).resolve().parents[1]
EVERY_FORMAT = ["usda", "usdc", "usdz", "glb", "gltf", "mot", "csv", "png"]
NEW_NAMES = ["lucy.usda", "lucy.usdc", "lucy.usdz", "lucy.glb", "lucy.gltf", "lucy.mot", "lucy.csv",
             "lucy_angles.png", "lucy_poulaines.png"]
BEFORE = {"lucy.usda": b"old usda", "lucy.glb": b"old glb", "lucy_angles.png": b"old png", "notes.txt": b"mine"}
"""A folder's content before a write: three of the nine assets from an earlier run, and a file of the user's."""


def content(folder: Path) -> dict[str, bytes]:
    """Every entry of ``folder`` (hidden ones too) -> its bytes."""
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def fake_writers(monkeypatch) -> None:
    """Writers that stage fixed bytes through the real atomic write, one file per asset (two for png)."""

    def writer(suffixes):
        def write(walk, record, stem):
            base = stem.with_suffix("")
            return [files.atomic_write_bytes(base.with_name(base.name + s), f"new {s}".encode()) for s in suffixes]
        return write

    for name in EVERY_FORMAT:
        written = writer(["_angles.png", "_poulaines.png"] if name == "png" else [f".{name}"])
        monkeypatch.setitem(FORMATS, name, dataclasses.replace(FORMATS[name], write=written))


def prepared(folder: Path) -> Path:
    folder.mkdir()
    for name, data in BEFORE.items():
        (folder / name).write_bytes(data)
    return folder


def replace_failing_at(monkeypatch, k: int | None, also_next: bool = False) -> list[int]:
    """Make the k-th call of os.replace (and the one after if ``also_next``) fail; the calls, counted."""
    real = os.replace
    calls = [0]

    def replace(source, target):
        calls[0] += 1
        if calls[0] == k or (also_next and calls[0] == (k or 0) + 1):
            raise OSError(5, "Input/output error (injected)")
        return real(source, target)

    monkeypatch.setattr(os, "replace", replace)
    return calls


def test_a_failure_at_any_rename_restores_the_folder_exactly(tmp_path, monkeypatch):
    fake_writers(monkeypatch)
    counting = replace_failing_at(monkeypatch, None)
    write_assets(None, {}, prepared(tmp_path / "count") / "lucy", EVERY_FORMAT)
    total = counting[0]
    expected = {**{n: f"new {n[4:]}".encode() for n in NEW_NAMES}, "notes.txt": b"mine"}
    assert content(tmp_path / "count") == expected
    assert total == 9 + 9 + 3  # 9 staged by atomic writes, 3 previous files moved aside, 9 moved in
    for k in range(1, total + 1):
        folder = prepared(tmp_path / f"k{k}")
        replace_failing_at(monkeypatch, k)
        with pytest.raises(ExportError) as error:
            write_assets(None, {}, folder / "lucy", EVERY_FORMAT)
        assert content(folder) == BEFORE, k
        line = error.value.one_line()
        if k > 9:  # a rename of the commit: the message names it and says the folder is as it was
            assert "after" in line and "renames" in line and "previous files are restored" in line, line
            assert "permission" not in line.lower()
    folder = prepared(tmp_path / "success")
    replace_failing_at(monkeypatch, total + 1)
    write_assets(None, {}, folder / "lucy", EVERY_FORMAT)
    assert content(folder) == expected


@pytest.mark.parametrize("k", range(9 + 2, 9 + 3 + 9))
def test_a_restoration_that_fails_is_finished_by_the_next_sweep(tmp_path, monkeypatch, k):
    """The k-th rename fails (one of the commit, after at least one done), and so does the first undo.
    Up to the first new file moved in (k <= 13), the first undo puts a previous file back: it stays
    aside, for the next sweep to finish; after (k >= 14), the first undo moves lucy.usda's new file out,
    which its previous file replaces all the same: the folder is restored at once."""
    fake_writers(monkeypatch)
    folder = prepared(tmp_path / "out")
    replace_failing_at(monkeypatch, k, also_next=True)
    left = r"1 previous file\(s\) could not be restored .* next write in this" if k <= 13 else "previous files are restored"
    with pytest.raises(ExportError, match=left):
        write_assets(None, {}, folder / "lucy", EVERY_FORMAT)
    replace_failing_at(monkeypatch, None)
    monkeypatch.setattr(files, "_alive", lambda pid: False)  # as if the next run, in another process
    assert len(sweep_stale_scratch(folder)) == (1 if k <= 13 else 0)
    assert content(folder) == BEFORE


def test_an_interrupt_while_staging_leaves_nothing_and_removes_the_folder_it_made(tmp_path, monkeypatch):
    fake_writers(monkeypatch)

    def interrupted(*_):
        raise KeyboardInterrupt

    monkeypatch.setitem(FORMATS, "csv", dataclasses.replace(FORMATS["csv"], write=interrupted))
    with pytest.raises(KeyboardInterrupt):
        write_assets(None, {}, tmp_path / "made" / "here" / "lucy", EVERY_FORMAT)
    assert list(tmp_path.iterdir()) == []


def test_a_folder_where_an_asset_goes_is_refused_untouched(tmp_path, monkeypatch):
    fake_writers(monkeypatch)
    folder = prepared(tmp_path / "out")
    (folder / "lucy.csv").mkdir()
    with pytest.raises(ExportError, match="lucy.csv: is a folder"):
        write_assets(None, {}, folder / "lucy", EVERY_FORMAT)
    assert sorted(p.name for p in folder.iterdir()) == sorted([*BEFORE, "lucy.csv"])


KILLED_WRITER = """
import os, sys
from pathlib import Path
import dataclasses
import gaitexport.export as export
import gaitexport.io.writing as files

def write(walk, record, stem):
    return [files.atomic_write_bytes(stem, b"new")]

for name in export.FORMATS:
    export.FORMATS[name] = dataclasses.replace(export.FORMATS[name], write=write)
real, calls, die_at = os.replace, [0], int(sys.argv[2])

def replace(source, target):
    calls[0] += 1
    if calls[0] == die_at:
        os._exit(9)  # no cleanup runs: as kill -9
    return real(source, target)

os.replace = replace
export.write_assets(None, {}, Path(sys.argv[1]) / "lucy", ["usda", "glb", "csv", "mot"])
"""


@pytest.mark.parametrize("die_at", [2, 4, 5, 6, 8, 10, 11])
def test_a_kill_mid_commit_is_rolled_back_by_the_next_run(tmp_path, die_at):
    """Calls 1-4 stage, 5-6 move lucy.usda and lucy.glb aside, 7-10 move the new ones in, 11 is past the end."""
    folder = prepared(tmp_path / "out")
    done = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(folder), str(die_at)], cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert done.returncode == (0 if die_at == 11 else 9)
    if die_at < 11:
        assert [n for n in os.listdir(folder) if SCRATCH_NAME.fullmatch(n)], "the kill left its scratch folder"
    sweep_stale_scratch(folder)
    new = {"lucy.usda": b"new", "lucy.glb": b"new", "lucy.csv": b"new", "lucy.mot": b"new"}
    assert content(folder) == ({**BEFORE, **new} if die_at == 11 else BEFORE)


SLOW_MAIN = """
import dataclasses, sys, time
from pathlib import Path
import gaitexport.export as export
from gaitexport.cli.main import main

original = export.FORMATS["csv"]

def slow(walk, record, stem):
    written = original.write(walk, record, stem)
    Path(sys.argv[1]).write_text("staged")
    time.sleep(60)
    return written

export.FORMATS["csv"] = dataclasses.replace(original, write=slow)
sys.exit(main(sys.argv[2:]))
"""


def _default_signals() -> None:
    """In the child, SIGINT and SIGTERM as a terminal's program has them, whatever the test runner's
    (a background job, nohup or a CI runner starts it with SIGINT ignored, which a child inherits)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def start_slow_main(tmp_path: Path, output: str) -> tuple[subprocess.Popen, Path]:
    flag = tmp_path / "staged.flag"
    argv = [str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "--format", "usda,glb,csv", "-o", output]
    process = subprocess.Popen([sys.executable, "-c", SLOW_MAIN, str(flag), *argv], cwd=ROOT, text=True,
                               env={**os.environ, "PYTHONPATH": str(ROOT)}, stderr=subprocess.PIPE,
                               preexec_fn=_default_signals)
    deadline = time.monotonic() + 60
    while not flag.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert flag.exists(), process.stderr.read() if process.poll() is not None else "not staged in 60 s"
    return process, flag


def test_kill_9_mid_write_leaves_a_scratch_folder_that_the_next_run_sweeps(tmp_path):
    folder = prepared(tmp_path / "out")
    process, _ = start_slow_main(tmp_path, str(folder / "lucy"))
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    stale = [n for n in os.listdir(folder) if SCRATCH_NAME.fullmatch(n)]
    assert len(stale) == 1 and stale[0].startswith(f".lucy.gaitexport-{process.pid}-")
    assert content(folder / stale[0] / "new").keys() >= {"lucy.usda", "lucy.glb"}
    code = main([str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "--format", "csv", "-q",
                 "-o", str(folder / "lucy")], io.StringIO(), io.StringIO())
    assert code == 0
    assert sorted(os.listdir(folder)) == sorted([*BEFORE, "lucy.csv"])


@pytest.mark.parametrize("signum, code, message", [(signal.SIGTERM, 143, "terminated (SIGTERM)"),
                                                   (signal.SIGINT, 130, "interrupted")])
def test_sigterm_and_ctrl_c_exit_with_one_line_and_nothing_written(tmp_path, signum, code, message):
    process, flag = start_slow_main(tmp_path, str(tmp_path / "made" / "here") + "/")
    process.send_signal(signum)
    assert process.wait(timeout=30) == code
    err = process.stderr.read()
    assert err.splitlines() == [f"gaitexport: error: {message}; nothing was written"], err
    assert sorted(os.listdir(tmp_path)) == [flag.name]


@pytest.fixture(scope="module")
def lucy_walk():
    database = load_database()
    target, _ = measure_files(FIXTURES / "lucy.glb")
    walk = generate(database, target, Hypotheses(step=0.35, spacing=0.04))
    return walk, record_of(walk, database)


@pytest.mark.parametrize("name", EVERY_FORMAT)
def test_writing_twice_gives_identical_bytes(lucy_walk, tmp_path, name):
    walk, record = lucy_walk
    first = write_assets(walk, record, tmp_path / "a" / "walk", [name])
    time.sleep(1.1 if name == "usdz" else 0)  # a zip entry time has a 2 s resolution: cross a tick
    second = write_assets(walk, record, tmp_path / "b" / "walk", [name])
    assert [p.name for p in first] == [p.name for p in second]
    for a, b in zip(first, second):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_usdz_is_a_valid_package_with_fixed_entry_times(lucy_walk, tmp_path):
    from pxr import Sdf, Usd, UsdValidation

    walk, record = lucy_walk
    (package,) = write_assets(walk, record, tmp_path / "walk", ["usdz"])
    archive = zipfile.ZipFile(package)
    assert archive.testzip() is None
    assert [(i.filename, i.date_time, i.compress_type) for i in archive.infolist()] == [
        ("walk.usdc", (1980, 1, 1, 0, 0, 0), zipfile.ZIP_STORED)]
    zipped = Sdf.ZipFile.Open(str(package))
    assert zipped.GetFileNames() == ["walk.usdc"]
    assert zipped.GetFileInfo("walk.usdc").dataOffset % 64 == 0
    stage = Usd.Stage.Open(str(package))
    assert stage.GetDefaultPrim().GetPath() == "/Walk"
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert [e.GetMessage() for e in UsdValidation.ValidationContext(validators).Validate(stage)] == []


def test_output_prefix(tmp_path):
    (tmp_path / "existing").mkdir()
    assert output_prefix(None, "lucy_walk", ["usda"]) == Path("lucy_walk")
    assert output_prefix(str(tmp_path / "existing"), "lucy_walk", ["usda"]) == tmp_path / "existing" / "lucy_walk"
    assert output_prefix(f"{tmp_path}/missing/", "lucy_walk", ["usda"]) == tmp_path / "missing" / "lucy_walk"
    assert output_prefix(f"{tmp_path}/walk.usda", "x", ["usda", "glb"]) == tmp_path / "walk"
    assert output_prefix(f"{tmp_path}/walk.v2", "x", ["usda"]) == tmp_path / "walk.v2"


def test_dash_o_folder_writes_inside_it_with_the_default_name(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    code = main([str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "--format", "csv", "-q",
                 "-o", f"{tmp_path}/new/"], out, err)
    assert code == 0, err.getvalue()
    assert os.listdir(tmp_path / "new") == ["lucy_walk.csv"]


def test_messages_have_no_placeholder_and_no_doubled_prefix(tmp_path):
    assert InputError("-", "--step", "is not positive", "give more").one_line() == "--step: is not positive; give more"
    assert InputError("x.json", "-", "no such file", "give one").one_line() == "x.json: no such file; give one"
    assert InputError("x.json", "/a", "bad", "fix").one_line() == "x.json: /a: bad; fix"
    for argv, line in ([["lucy.glb", "--step", "far"], "gaitexport: error: argument --step: invalid float value: 'far'"],
                       [["db", "build"], "gaitexport: error: db build: the following arguments are required: paths, "
                                         "-o/--output"]):
        err = io.StringIO()
        assert main(argv, io.StringIO(), err) == 2
        assert [e for e in err.getvalue().splitlines() if "error" in e] == [line]


def tree(folder: Path) -> dict[str, bytes | None]:
    """Every entry under ``folder`` (hidden ones too), by its path relative to it -> its bytes (None for a folder)."""
    return {p.relative_to(folder).as_posix(): None if p.is_dir() else p.read_bytes() for p in sorted(folder.rglob("*"))}


def writer_with_geometry(monkeypatch) -> None:
    """The osim format as a writer of a model and two meshes in ``Geometry/`` beside it (as the real one stages them)."""

    def write(walk, record, stem):
        (stem.parent / "Geometry").mkdir(exist_ok=True)
        return [files.atomic_write_bytes(stem, b"new osim"),
                *(files.atomic_write_bytes(stem.parent / "Geometry" / f"lucy_{bone}.vtp", f"new {bone}".encode())
                  for bone in ("femur_l", "tibia_l"))]

    monkeypatch.setitem(FORMATS, "osim", dataclasses.replace(FORMATS["osim"], write=write))


@pytest.mark.parametrize("geometry_before", [False, True])
def test_a_set_with_a_geometry_folder_is_written_whole_or_not_at_all(tmp_path, monkeypatch, geometry_before):
    """The model's meshes go in Geometry/ beside it: made by the commit when missing, and removed again
    when any rename fails; an existing Geometry/ keeps the user's files, and the previous mesh comes back."""
    writer_with_geometry(monkeypatch)

    def prepared_with_geometry(folder: Path) -> Path:
        prepared(folder)
        if geometry_before:
            (folder / "Geometry").mkdir()
            (folder / "Geometry" / "lucy_femur_l.vtp").write_bytes(b"old femur")
            (folder / "Geometry" / "theirs.vtp").write_bytes(b"theirs")
        return folder

    counting = replace_failing_at(monkeypatch, None)
    paths = write_assets(None, {}, prepared_with_geometry(tmp_path / "count") / "lucy", ["osim"])
    total = counting[0]
    assert [p.relative_to(tmp_path / "count").as_posix() for p in paths] == [
        "lucy.osim", "Geometry/lucy_femur_l.vtp", "Geometry/lucy_tibia_l.vtp"]
    after = tree(tmp_path / "count")
    assert after["Geometry/lucy_femur_l.vtp"] == b"new femur_l" and after["lucy.osim"] == b"new osim"
    assert total == 3 + 3 + (1 if geometry_before else 0)  # staged, moved in, the previous femur moved aside
    for k in range(1, total + 1):
        folder = prepared_with_geometry(tmp_path / f"k{k}")
        before = tree(folder)
        replace_failing_at(monkeypatch, k)
        with pytest.raises(ExportError):
            write_assets(None, {}, folder / "lucy", ["osim"])
        assert tree(folder) == before, k


KILLED_GEOMETRY_WRITER = """
import os, sys
from pathlib import Path
import dataclasses
import gaitexport.export as export
import gaitexport.io.writing as files

def write(walk, record, stem):
    (stem.parent / "Geometry").mkdir(exist_ok=True)
    return [files.atomic_write_bytes(stem, b"new"),
            *(files.atomic_write_bytes(stem.parent / "Geometry" / f"lucy_{b}.vtp", b"new") for b in "ab")]

export.FORMATS["osim"] = dataclasses.replace(export.FORMATS["osim"], write=write)
real, calls, die_at = os.replace, [0], int(sys.argv[2])

def replace(source, target):
    calls[0] += 1
    if calls[0] == die_at:
        os._exit(9)  # no cleanup runs: as kill -9
    return real(source, target)

os.replace = replace
export.write_assets(None, {}, Path(sys.argv[1]) / "lucy", ["osim"])
"""


@pytest.mark.parametrize("die_at", [4, 5, 6])
def test_a_kill_mid_commit_of_a_geometry_folder_is_rolled_back_by_the_next_run(tmp_path, die_at):
    """Calls 1-3 stage; 4-6 move the model and its two meshes in, the commit having made Geometry/:
    killed there, the next run's sweep takes the meshes and the folder out again."""
    folder = prepared(tmp_path / "out")
    done = subprocess.run([sys.executable, "-c", KILLED_GEOMETRY_WRITER, str(folder), str(die_at)], cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert done.returncode == 9
    assert (folder / "Geometry").is_dir() and len(list((folder / "Geometry").iterdir())) == max(0, die_at - 5)
    sweep_stale_scratch(folder)
    assert content(folder) == BEFORE
def _snapshots(monkeypatch, folder: Path) -> list[dict[str, bytes]]:
    """What a reader of ``folder`` sees after every rename (os.replace and os.rename), recorded as they run."""
    seen = []
    for name in ("replace", "rename"):
        real = getattr(os, name)

        def moved(source, target, real=real):
            real(source, target)
            if folder.is_dir():
                seen.append({p.name: p.read_bytes() for p in folder.iterdir() if not SCRATCH_NAME.fullmatch(p.name)})

        monkeypatch.setattr(os, name, moved)
    return seen


def test_a_reader_never_sees_previous_and_new_files_of_a_set_together(tmp_path, monkeypatch):
    """Into a folder shared with other files: after each rename of the commit, and of the rollback of a
    commit cut short at its 4th new file, each of the set's names holds its previous file or nothing, or
    else its new file or nothing, never both kinds at once (safety.md: what a reader may see)."""
    fake_writers(monkeypatch)
    new = {n: f"new {n[4:]}".encode() for n in NEW_NAMES}
    for fail_at in (None, 9 + 3 + 4):
        folder = prepared(tmp_path / f"out{fail_at}")
        real = os.replace
        calls = [0]

        def replace(source, target, real=real, calls=calls, fail_at=fail_at):
            calls[0] += 1
            if calls[0] == fail_at:
                raise OSError(5, "Input/output error (injected)")
            return real(source, target)

        monkeypatch.setattr(os, "replace", replace)
        seen = _snapshots(monkeypatch, folder)
        try:
            write_assets(None, {}, folder / "lucy", EVERY_FORMAT)
        except ExportError:
            assert fail_at is not None
        for snapshot in seen:
            assert snapshot["notes.txt"] == b"mine"
            ours = {n: data for n, data in snapshot.items() if n != "notes.txt"}
            previous = all(BEFORE.get(n) == data for n, data in ours.items())
            assert previous or all(new[n] == data for n, data in ours.items()), sorted(ours)
        assert content(folder) == ({**new, "notes.txt": b"mine"} if fail_at is None else BEFORE)
        monkeypatch.undo()
        fake_writers(monkeypatch)


def test_a_new_output_folder_appears_whole_in_one_rename(tmp_path, monkeypatch):
    """-o made/here/: the set is staged in .made.gaitexport-....tmp beside where made/ goes, which one
    os.rename moves into place: before it nothing is there, after it the nine files; mode as mkdir's."""
    fake_writers(monkeypatch)
    renames = []
    real = os.rename
    monkeypatch.setattr(os, "rename", lambda source, target: (renames.append((Path(source), Path(target))),
                                                              real(source, target))[1])
    written = write_assets(None, {}, tmp_path / "made" / "here" / "lucy", EVERY_FORMAT)
    assert [target for _, target in renames] == [tmp_path / "made"]
    assert SCRATCH_NAME.fullmatch(renames[0][0].name) and renames[0][0].parent == tmp_path
    assert sorted(p.name for p in written) == sorted(NEW_NAMES) == sorted(os.listdir(tmp_path / "made" / "here"))
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "made").stat().st_mode & 0o777 == 0o777 & ~umask
    assert sorted(os.listdir(tmp_path)) == ["made"]


@pytest.mark.parametrize("die_at", [1, 3, 4, 5])
def test_a_kill_writing_into_a_new_folder_leaves_no_folder_or_the_whole_set(tmp_path, die_at):
    """A kill -9 at the k-th rename (1-4 stage the four files, 5 is the folder's): before the folder's
    rename there is no output folder, only a hidden scratch one that the next write there removes."""
    killer = KILLED_WRITER.replace("os.replace = replace", "os.replace = os.rename = replace")
    done = subprocess.run([sys.executable, "-c", killer, str(tmp_path / "made"), str(die_at)], cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert done.returncode == 9
    left = os.listdir(tmp_path)
    assert len(left) == 1 and SCRATCH_NAME.fullmatch(left[0]) and not (tmp_path / "made").exists()
    code = main([str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "--format", "csv", "-q",
                 "-o", str(tmp_path / "made" / "lucy")], io.StringIO(), io.StringIO())
    assert code == 0 and sorted(os.listdir(tmp_path)) == ["made"]
    assert sorted(os.listdir(tmp_path / "made")) == ["lucy.csv"]
