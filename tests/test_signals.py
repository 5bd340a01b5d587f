"""Signals at any moment of a run, start-up included (gaitexport/io/signals.py, gaitexport/cli/program.py):
SIGINT exits 130 and SIGTERM 143, each with its one line, no traceback, nothing written; a signal during
an import is delivered once the import is done; an inherited SIG_IGN is kept."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from gaitexport.io import signals
from gaitexport.io.writing import write_set

from paths import FIXTURES, ROOT

LINES = {signal.SIGINT: "gaitexport: error: interrupted; nothing was written",
         signal.SIGTERM: "gaitexport: error: terminated (SIGTERM); nothing was written"}


def _default_signals() -> None:
    """In the child, SIGINT and SIGTERM as a terminal's program has them (see tests/test_writing.py)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _handles_sigterm(pid: int) -> bool:
    """Whether process ``pid`` has its own SIGTERM handler yet (/proc's SigCgt mask), or is gone."""
    try:
        caught = next(line for line in Path(f"/proc/{pid}/status").read_text().splitlines() if line.startswith("SigCgt"))
    except (FileNotFoundError, StopIteration):
        return True
    return bool(int(caught.split()[1], 16) & 1 << (signal.SIGTERM - 1))


def _walk(output: Path, preexec=_default_signals) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "gaitexport", str(FIXTURES / "lucy.glb"), "--step", "35",
                             "--spacing", "4", "-o", f"{output}/"], cwd=ROOT, preexec_fn=preexec, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="needs /proc to see when the handlers are in")
def test_16_signals_at_random_moments_of_the_first_half_second(tmp_path):
    """Seeded moments in 0-0.5 s from the start, SIGINT and SIGTERM in turn, each to a new main command: the
    imports of the command line, of pxr and jsonschema_rs, the target and the database are under way then.
    Before them, the interpreter's own start-up (20-80 ms here: the interpreter, site, runpy) is not
    gaitexport's: a signal waits for the handlers (seen in /proc), as a moment drawn before them."""
    moments = random.Random(29).choices([k / 1000 for k in range(501)], k=16)
    results = []
    for k, moment in enumerate(moments):
        signum = (signal.SIGINT, signal.SIGTERM)[k % 2]
        output = tmp_path / f"out{k}"
        start = time.monotonic()
        process = _walk(output)
        while not _handles_sigterm(process.pid) or time.monotonic() - start < moment:
            time.sleep(0.001)
        process.send_signal(signum)
        _, err = process.communicate(timeout=120)
        results.append((k, signum, round(time.monotonic() - start, 2), process.returncode, err.splitlines()))
    expected = [(k, signum, 128 + signum, [LINES[signum]]) for k, signum, *_ in results]
    assert [(k, signum, code, err) for k, signum, _, code, err in results] == expected, results
    assert sorted(os.listdir(tmp_path)) == [], "an output folder, or a scratch one, was left"


def test_a_signal_during_an_import_comes_once_the_import_is_done(tmp_path, monkeypatch):
    """A module that runs for 0.3 s as it is imported, SIGINT sent 0.05 s in: raised inside, a module's
    initialisation may swallow it (pxr's), print its own traceback or make another exception of it
    (jsonschema_rs's PanicException); delivered again, it is raised once the import is done."""
    (tmp_path / "slow_module.py").write_text("import time\nstart = time.monotonic()\n"
                                             "while time.monotonic() - start < 0.3:\n    pass\nDONE = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    restore = signals.install()
    try:
        threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt):
            import slow_module

            assert slow_module.DONE  # imported whole
            time.sleep(5)  # the delivery again comes here
        assert signals.received() == signal.SIGINT
    finally:
        restore()
        sys.modules.pop("slow_module", None)
    assert signals.received() is None


def test_a_signal_swallowed_while_a_set_was_staged_still_writes_nothing(tmp_path):
    """A writer whose library swallows the SIGTERM (caught here as a library would): the set is not committed."""
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "lucy.usda").write_text("old")

    def stage(scratch: Path) -> list[Path]:
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
        except signals.Terminated:
            pass  # swallowed
        (scratch / "lucy.usda").write_text("new")
        return [scratch / "lucy.usda"]

    restore = signals.install()
    try:
        with pytest.raises(signals.Terminated):
            write_set(folder, "lucy", stage)
    finally:
        restore()
    assert sorted(os.listdir(folder)) == ["lucy.usda"] and (folder / "lucy.usda").read_text() == "old"


def _sigint_ignored() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_an_inherited_sig_ign_is_kept(tmp_path):
    """Started with SIGINT ignored (a shell's background job): the terminal's Ctrl-C does not stop it."""
    process = _walk(tmp_path / "out", _sigint_ignored)
    while not _handles_sigterm(process.pid):
        time.sleep(0.001)
    time.sleep(0.3)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert (process.returncode, err) == (0, "") and "wrote    " in out
    assert sorted(os.listdir(tmp_path / "out")) == ["lucy_walk.glb", "lucy_walk.usda"]
