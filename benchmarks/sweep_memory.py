"""Benchmark of a sweep's memory: a grid of 1,002,001 hypotheses, its resident memory sampled as the
table grows, then interrupted (Ctrl-C) and its table checked.

Prints, one per line::

    sweep_1e6_rss_mb: A at N1 rows, B at N2 rows (C MB per 1e5 rows)
                                 the resident memory of the sweep's processes (the main one and its
                                 workers, summed from /proc), at two row counts of the 1e6-point grid;
                                 C is the growth between them projected to 1e5 rows
    sweep_1e6_rss_by_process_mb: M, W1, W2   the same at the first count, per process: the main one,
                                 then its workers (largest first)
    sweep_1e6_table_rows: N      whole rows in the interrupted table (all of them valid)
    sweep_1e6_rows_per_s: N      rows made per second between the two samples (the sweep's rate once
                                 started, without its start-up and its figure)

Memory is flat when C is a small fraction of A: the main process keeps a bounded aggregate (the
plot's bins, the best hypotheses) and a window of chunks in flight, whatever the grid. Figures,
never a pass or fail. Linux only (it reads /proc).

Run: ``python benchmarks/sweep_memory.py [rows_first rows_last]`` (default 5,000 and 20,000)
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LUCY = str(ROOT / "fixtures" / "lucy.glb")
GRID = ["--step", "20:50:0.03", "--spacing", "0:10:0.01"]
"""1,001 x 1,001 hypotheses."""
TIMEOUT_S = 900
PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024


def _tree(pid: int) -> list[int]:
    """``pid`` and its descendants."""
    found, queue = [], [pid]
    while queue:
        current = queue.pop()
        found.append(current)
        for task in Path(f"/proc/{current}/task").glob("*"):
            try:
                queue.extend(int(child) for child in (task / "children").read_text().split())
            except OSError:
                pass
    return found


def rss_by_process_mb(pid: int) -> list[float]:
    """Resident memory of ``pid`` and of each of its descendants, MB (a process gone meanwhile: 0)."""
    sizes = []
    for member in _tree(pid):
        try:
            sizes.append(int(Path(f"/proc/{member}/statm").read_text().split()[1]) * PAGE_KB / 1024.0)
        except (OSError, IndexError, ValueError):
            sizes.append(0.0)
    return sizes



def _rows(table: Path) -> int:
    try:
        with open(table, "rb") as handle:
            return max(0, sum(1 for _ in handle) - 1)
    except OSError:
        return 0


def _wait_for(process: subprocess.Popen, table: Path, rows: int, deadline: float) -> tuple[int, list[float], float]:
    while process.poll() is None and time.monotonic() < deadline:
        count = _rows(table)
        if count >= rows:
            return count, rss_by_process_mb(process.pid), time.monotonic()
        time.sleep(0.2)
    raise SystemExit(f"the sweep stopped or timed out before {rows} rows")


def main(first: int, last: int) -> None:
    with tempfile.TemporaryDirectory() as folder:
        stem = Path(folder) / "million"
        table = stem.with_suffix(".csv")
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        # SIGINT restored in the child: a shell's background job (``&``) starts with it ignored, and then
        # Python installs no KeyboardInterrupt handler, so the Ctrl-C below would go unheard.
        process = subprocess.Popen([sys.executable, "-m", "gaitexport", "sweep", LUCY, *GRID, "-o", str(stem), "-q"],
                                   env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                   preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        deadline = time.monotonic() + TIMEOUT_S
        try:
            rows_a, by_process, time_a = _wait_for(process, table, first, deadline)
            rows_b, rss_b, time_b = _wait_for(process, table, last, deadline)
            rss_a, rss_b = sum(by_process), sum(rss_b)
        finally:
            process.send_signal(signal.SIGINT)
            try:
                _, err = process.communicate(timeout=120)
            except subprocess.TimeoutExpired:  # not stopped by Ctrl-C: stopped, its workers with it
                for member in reversed(_tree(process.pid)):
                    os.kill(member, signal.SIGKILL)
                raise SystemExit("the sweep did not stop within 120 s of Ctrl-C") from None
        with open(table, newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            header = next(reader)
            rows = [row for row in reader]
        whole = sum(1 for row in rows if len(row) == len(header))
        rows_b = max(rows_b, rows_a + 1)  # the first sample may already have passed the second count
        growth = (rss_b - rss_a) / (rows_b - rows_a) * 1e5
        print(f"sweep_1e6_rss_mb: {rss_a:.0f} at {rows_a} rows, {rss_b:.0f} at {rows_b} rows "
              f"({growth:+.1f} MB per 1e5 rows)")
        print(f"sweep_1e6_rss_by_process_mb: {by_process[0]:.0f}, "
              + ", ".join(f"{size:.0f}" for size in sorted(by_process[1:], reverse=True)) + f" at {rows_a} rows")
        print(f"sweep_1e6_table_rows: {whole} (of {len(rows)}; exit {process.returncode})")
        print(f"sweep_1e6_rows_per_s: {(rows_b - rows_a) / (time_b - time_a):.0f} (between the two samples: "
              "the rate once started, without the start-up and the figure)")
        if err.strip():
            print("  stderr:", err.decode(errors="replace").strip().splitlines()[-1])


if __name__ == "__main__":
    counts = [int(value) for value in sys.argv[1:3]] or [5_000, 20_000]
    if len(counts) != 2 or not 0 < counts[0] < counts[1]:
        raise SystemExit("give two row counts, the first smaller")
    main(*counts)
