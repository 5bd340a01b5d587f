"""Benchmark: the main command for Lucy end to end, the core time per hypothesis, the sweep's rate.

* CLI wall time: ``gaitexport fixtures/lucy.glb --step 35 --spacing 4`` in a new process (start-up
  and imports included), median of several runs; target <= 1.5 s.
* Core time per hypothesis: retargeting + timing + IK of one cycle in-process, without start-up
  or writing (the database and the target already loaded); target <= 50 ms.
* Sweep: hypotheses per second of ``gaitexport sweep`` on a 4 x 4 grid (process pool included).

Run: ``python benchmarks/cli.py``
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gaitexport.database.document import load_database
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.pipeline import generate  # noqa: E402
from gaitexport.targets.bones import measure_files  # noqa: E402


def wall(argv: list[str], runs: int) -> float:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "gaitexport", *argv], check=True, env=env, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        lucy = str(ROOT / "fixtures" / "lucy.glb")
        cli = wall([lucy, "--step", "35", "--spacing", "4", "-q", "-o", f"{scratch}/lucy_walk"], 5)
        database = load_database()
        target, _ = measure_files(ROOT / "fixtures" / "lucy.glb")
        hypotheses = [Hypotheses(step=s / 100, spacing=w / 100) for s in (30, 35, 40, 45) for w in (2, 4, 6, 8)]
        generate(database, target, hypotheses[0])
        core = []
        for h in hypotheses:
            start = time.perf_counter()
            generate(database, target, h)
            core.append(time.perf_counter() - start)
        sweep = wall(["sweep", lucy, "--step", "30:45:5", "--spacing", "2:8:2", "-q", "-o", f"{scratch}/sweep"], 3)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, CPython {platform.python_version()}")
    print(f"CLI, Lucy end to end (median of 5): {cli:.2f} s    target <= 1.5 s    ratio {cli / 1.5:.2f}")
    print(f"core time per hypothesis (median of 16): {1000 * statistics.median(core):.1f} ms    target <= 50 ms    "
          f"ratio {statistics.median(core) / 0.050:.2f}")
    print(f"sweep, 16 hypotheses (median of 3, start-up included): {sweep:.2f} s = {16 / sweep:.1f} hypotheses/s")


if __name__ == "__main__":
    main()
