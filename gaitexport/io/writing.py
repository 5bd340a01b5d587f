"""All-or-nothing writes.

A single file is written to a temporary file beside it, then renamed into place. A set of files
(a walk's assets) is staged in a scratch folder beside the outputs, then committed: the files it
replaces are first moved into the scratch folder, then the new ones are moved in; a failure or an
interrupt part-way moves the old ones back, so that the folder holds either the whole new set or
exactly what it held before.

A set may hold files in subfolders of the output folder (an OpenSim model's ``Geometry/``): a
subfolder missing before the commit is created by it, and removed again when the commit is undone.

A signal received meanwhile (:mod:`gaitexport.io.signals`) is raised again before anything is moved
into place, whatever a library made of it while the files were staged.

Scratch files and folders are named ``.<name>.gaitexport-<pid>-<random>.tmp``. One left behind by a
killed process (``kill -9``) is swept by the next write in the same folder once its process is gone:
a scratch folder whose commit was cut short is rolled back from its journal (the subfolders the
commit created, the set's names, and whether each replaced a file) before it is removed.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import ExportError
from .signals import raise_received

__all__ = ["atomic_write_bytes", "atomic_write_text", "write_set", "sweep_stale_scratch", "SCRATCH_NAME"]

SCRATCH_NAME = re.compile(r"\.(?P<name>.+)\.gaitexport-(?P<pid>[0-9]{1,10})-[A-Za-z0-9_]+\.tmp")
"""The name of a scratch file or folder; ``pid`` is the process that made it."""

_JOURNAL = "journal"
_NEW = "new"
_OLD = "old"


def _scratch_affixes(name: str) -> dict[str, str]:
    return {"prefix": f".{name}.gaitexport-{os.getpid()}-", "suffix": ".tmp"}


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (one of another user counts as alive)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError):  # no such process can exist
        return False
    return True


def sweep_stale_scratch(folder: Path) -> list[Path]:
    """Remove the scratch files and folders in ``folder`` of processes that no longer run.

    A scratch folder whose commit was interrupted is rolled back first (see :func:`write_set`); one
    that cannot be rolled back is kept.

    Returns
    -------
    list of Path
        The scratch entries removed.
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        match = SCRATCH_NAME.fullmatch(entry.name)
        if match is None or _alive(int(match["pid"])):
            continue
        path = Path(entry.path)
        try:
            if entry.is_dir(follow_symlinks=False):
                if _rollback(path, folder):
                    continue
                shutil.rmtree(path)
            else:
                path.unlink()
        except OSError:
            continue
        removed.append(path)
    return removed


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Raises
    ------
    ExportError
        When the folder does not exist or cannot be written.
    """
    path = Path(path)
    folder = path.parent
    sweep_stale_scratch(folder)
    try:
        handle, temporary = tempfile.mkstemp(dir=folder, **_scratch_affixes(path.name))
    except OSError as exc:
        raise ExportError(path, "-", f"cannot write in {folder} ({exc.strerror})",
                          "choose a folder that exists and is writable") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        raise_received()  # a signal a library swallowed: nothing is moved into place
        os.replace(temporary, path)
    except OSError as exc:
        Path(temporary).unlink(missing_ok=True)
        raise ExportError(path, "-", f"cannot write ({exc.strerror})", "choose another output path") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_set(folder: Path, name: str, stage: Callable[[Path], list[Path]]) -> list[Path]:
    """Write a set of files into ``folder``, all or none.

    Into a folder this write creates (``folder`` or one of its parents is missing), the whole new
    folder is staged beside where it goes and moved into place in one rename: a reader, a ``kill -9``
    at any moment included, sees no folder or the whole set. Into a folder that exists (shared with
    other files), the set is staged in a scratch folder there and committed with a journal
    (:func:`_commit`: what a reader may see meanwhile is said there).

    Parameters
    ----------
    folder : Path
        Where the files go; created (with its missing parents) if needed.
    name : str
        The set's name, for the scratch folder's name (``.<name>.gaitexport-<pid>-<random>.tmp``).
    stage : callable
        ``stage(staging_folder)`` writes the files into ``staging_folder`` (or into subfolders it makes
        there) and returns their paths.

    Returns
    -------
    list of Path
        The files in ``folder`` (or its subfolders, as staged), in the order ``stage`` returned them.

    Raises
    ------
    ExportError
        When the folder cannot be created or written, or a file cannot be moved into place (the
        message says which, and whether the previous files were restored).
    """
    folder = Path(folder)
    missing = _missing_folders(folder)
    if missing:
        return _write_new_folder(folder, missing[0], stage)
    if not folder.is_dir():
        raise ExportError(folder, "-", "is not a folder", "give -o in a folder")
    scratch = None
    try:
        sweep_stale_scratch(folder)
        scratch = _make_scratch(folder, name)
        staged = stage(scratch / _NEW)
        names = [path.relative_to(scratch / _NEW).as_posix() for path in staged]
        raise_received()  # a signal a library swallowed while the set was staged: nothing is committed
        _commit(scratch, folder, names)
    except BaseException:
        if scratch is not None and not os.path.lexists(scratch / _JOURNAL):  # else a restoration failed: kept
            shutil.rmtree(scratch, ignore_errors=True)
        raise
    shutil.rmtree(scratch, ignore_errors=True)
    return [folder / name for name in names]


def _missing_folders(folder: Path) -> list[Path]:
    """``folder`` and its parents that do not exist, outermost first."""
    missing = []
    current = folder
    while not os.path.lexists(current) and current != current.parent:
        missing.append(current)
        current = current.parent
    return missing[::-1]


def _write_new_folder(folder: Path, top: Path, stage: Callable[[Path], list[Path]]) -> list[Path]:
    """Write a set into ``folder``, whose outermost missing folder is ``top``: staged in a scratch
    folder beside ``top`` (``.<top>.gaitexport-<pid>-<random>.tmp``, swept by the next write there if a
    kill leaves it), then renamed to ``top`` at once."""
    parent = top.parent
    sweep_stale_scratch(parent)
    try:
        scratch = Path(tempfile.mkdtemp(dir=parent, **_scratch_affixes(top.name)))
    except OSError as exc:
        raise ExportError(top, "-", f"cannot create the output folder ({exc.strerror})",
                          "give -o in a writable folder") from None
    try:
        inside = scratch / folder.relative_to(top)
        inside.mkdir(parents=True, exist_ok=True)
        staged = stage(inside)
        names = [path.relative_to(inside).as_posix() for path in staged]
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(scratch, 0o777 & ~umask)  # as a folder made by mkdir, not mkdtemp's 0o700
        raise_received()  # a signal a library swallowed while the set was staged: nothing is moved
        os.rename(scratch, top)
    except OSError as exc:
        shutil.rmtree(scratch, ignore_errors=True)
        raise ExportError(top, "-", f"cannot move the output folder into place ({exc.strerror}); nothing was "
                          "written", "check the disk and the folder, then write again") from None
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    return [folder / name for name in names]


def _make_scratch(folder: Path, name: str) -> Path:
    try:
        scratch = Path(tempfile.mkdtemp(dir=folder, **_scratch_affixes(name)))
        (scratch / _NEW).mkdir()
    except OSError as exc:
        raise ExportError(folder, "-", f"cannot write in the output folder ({exc.strerror})",
                          "give -o in a writable folder") from None
    return scratch


def _subfolders(names: list[str]) -> list[str]:
    """The subfolders the names lie in (``Geometry`` of ``Geometry/a.vtp``), parents first."""
    folders = {"/".join(name.split("/")[:depth]) for name in names for depth in range(1, name.count("/") + 1)}
    return sorted(folders, key=lambda f: (f.count("/"), f))


def _check_places(folder: Path, names: list[str]) -> list[str]:
    """The subfolders of ``folder`` the commit must create; raise ExportError where a file should go
    and a folder is, or where a subfolder should be and something else is."""
    for name in names:
        if (folder / name).is_dir():
            raise ExportError(folder / name, "-", "is a folder, where an output file should go",
                              "move it away or choose another -o")
    missing = []
    for sub in _subfolders(names):
        if not os.path.lexists(folder / sub):
            missing.append(sub)
        elif (folder / sub).is_symlink() or not (folder / sub).is_dir():
            raise ExportError(folder / sub, "-", "is a link or a file, where a folder of the outputs should be",
                              "move it away or choose another -o")
    return missing


def _commit(scratch: Path, folder: Path, names: list[str]) -> None:
    """Move the staged files into ``folder`` (creating the subfolders they go in), the ones they
    replace into ``scratch/old`` first.

    On a failure or an interrupt the previous files are restored and the subfolders made removed
    (:func:`_rollback`); the error says what failed. No rename of several files at once exists in a
    folder shared with other files: while the renames run, and after a ``kill -9`` among them until
    the next write in the folder rolls them back, a reader sees for each name of the set its previous
    file or nothing (the previous files are all moved aside before the first new one is moved in),
    then nothing or its new file; never previous and new files of the set together.
    """
    missing = _check_places(folder, names)
    journal = scratch / _JOURNAL
    try:
        with journal.open("w", encoding="utf-8") as stream:
            stream.write("".join(f"*{sub}\n" for sub in missing))
            stream.write("".join(f"{'+' if os.path.lexists(folder / n) else '-'}{n}\n" for n in names))
            stream.flush()
            os.fsync(stream.fileno())
        (scratch / _OLD).mkdir()
        for sub in _subfolders(names):
            (scratch / _OLD / sub).mkdir()
    except OSError as exc:
        raise ExportError(folder, "-", f"cannot write in the output folder ({exc.strerror}); nothing was written",
                          "check the disk and the folder, then write again") from None
    moves = [(folder / n, scratch / _OLD / n, f"move the previous {n} aside") for n in names
             if os.path.lexists(folder / n)]
    moves += [(scratch / _NEW / n, folder / n, f"move {n} into place") for n in names]
    done = 0
    try:
        for sub in missing:
            (folder / sub).mkdir()
        for source, target, _ in moves:
            os.replace(source, target)
            done += 1
        journal.unlink()
    except BaseException as exc:
        unrestored = _rollback(scratch, folder)
        if not isinstance(exc, OSError):
            raise
        step = moves[done][2] if done < len(moves) else "finish the write"
        raise ExportError(folder, "-", f"could not {step} ({exc.strerror}) after {done} of {len(moves)} "
                          f"renames; {_restoration(unrestored, scratch)}",
                          "check the disk and the folder, then write again") from None


def _restoration(unrestored: list[str], scratch: Path) -> str:
    if not unrestored:
        return "the previous files are restored, nothing new was written"
    return (f"{len(unrestored)} previous file(s) could not be restored ({', '.join(unrestored)}): they are kept "
            f"in {scratch}, and the next write in this folder restores them")


def _rollback(scratch: Path, folder: Path) -> list[str]:
    """Undo an interrupted commit from its journal: every new file out, then every previous file back
    (so that a reader never sees previous and new files of the set together), then the subfolders it
    created removed.

    The journal has a line ``*sub`` per subfolder the commit creates, then a line per file of the
    set: ``+name`` when a previous file was there, ``-name`` when none was (a name may be a path
    into a subfolder, ``Geometry/a.vtp``). Running it again after a partial undo finishes the undo.

    Returns
    -------
    list of str
        The names that could not be restored (then the journal is kept, for the next sweep).
    """
    journal = scratch / _JOURNAL
    try:
        text = journal.read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    except (OSError, UnicodeDecodeError):
        return [_JOURNAL]
    lines = text.split("\n")[:-1]  # a line cut short by a kill has no newline: its file was never moved
    created = [line[1:] for line in lines if line[:1] == "*" and _inside(line[1:])]
    entries = [(line[:1] == "+", line[1:]) for line in lines if line[:1] in "+-" and _inside(line[1:])]
    unrestored = []
    for had_previous, name in entries:  # the new files out first: previous and new ones are never there together
        staged, final = scratch / _NEW / name, folder / name
        if os.path.lexists(staged) or not os.path.lexists(final):
            continue
        try:
            os.replace(final, staged)
        except OSError:
            if not had_previous:  # else its previous file replaces it below
                unrestored.append(name)
    for had_previous, name in entries:
        previous, final = scratch / _OLD / name, folder / name
        if had_previous and os.path.lexists(previous):
            try:
                os.replace(previous, final)
            except OSError:
                unrestored.append(name)
    for sub in reversed(created):  # children first; one that holds anything else stays
        try:
            (folder / sub).rmdir()
        except OSError:
            pass
    if not unrestored:
        journal.unlink(missing_ok=True)
    return unrestored


def _inside(name: str) -> bool:
    """Whether a journal's name is a relative path of plain names (it cannot lead out of the folder)."""
    parts = name.split("/")
    return bool(name) and all(part not in ("", ".", "..") and os.sep not in part for part in parts)
