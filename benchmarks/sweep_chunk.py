"""Benchmark of a sweep chunk's memory, in this one process: the walks of 128 Lucy hypotheses made
together as a sweep's worker makes them, and the default database loaded as the sweep holds it.

Prints, one per line::

    chunk_peak_mb: N           the most memory traced (tracemalloc) while ``generate_many`` makes the
                               first chunk of benchmarks/sweep_memory.py's grid (step 20 cm, spacings
                               0 to 1.27 cm), least of 3
    chunk_held_mb: N           what the chunk's walks hold once made (all alive, as the sweep's rows
                               are taken from them)
    chunk_cpu_ms_per_hypothesis: N   CPU time of the same, untraced, least of 3
    compact_load_saves_mb: N   what the default database's records hold less loaded ``compact``
                               (traced, after the load)
    compact_load_costs_ms: N   the compact load's time less the plain one's (least of 5 each)

Figures, never a pass or fail. Run: ``python benchmarks/sweep_chunk.py``
"""

from __future__ import annotations

import gc
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gaitexport.database.document import load_database  # noqa: E402
from gaitexport.method.hypotheses import Hypotheses  # noqa: E402
from gaitexport.pipeline import generate_many  # noqa: E402
from gaitexport.studies.sweep import CHUNK  # noqa: E402
from gaitexport.targets import load_target  # noqa: E402

HYPOTHESES = [Hypotheses(step=0.20, spacing=round(k * 0.0001, 6)) for k in range(CHUNK)]
"""The first chunk of benchmarks/sweep_memory.py's grid (``--step 20:50:0.03 --spacing 0:10:0.01``)."""


def _traced(make) -> tuple[float, float]:
    """(peak, held) MB traced while ``make()`` runs and once it has, above what was traced before."""
    gc.collect()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    made = make()
    held, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del made
    return (peak - before) / 1e6, (held - before) / 1e6


def _least_time(make, runs: int, clock=time.process_time) -> float:
    best = float("inf")
    for _ in range(runs):
        start = clock()
        make()
        best = min(best, clock() - start)
    return best


def main() -> None:
    database, (target, _) = load_database(None, compact=True), load_target(ROOT / "fixtures" / "lucy.glb")
    chunk = lambda: generate_many(database, target, HYPOTHESES)  # noqa: E731
    chunk()  # the caches a worker fills once (the phase grids, the pool's rows)
    peaks = [_traced(chunk) for _ in range(3)]
    cpu = _least_time(chunk, 3)
    saved = _traced(lambda: load_database(None))[1] - _traced(lambda: load_database(None, compact=True))[1]
    cost = (_least_time(lambda: load_database(None, compact=True), 5, time.perf_counter)
            - _least_time(lambda: load_database(None), 5, time.perf_counter))
    print(f"chunk_peak_mb: {min(peak for peak, _ in peaks):.1f}")
    print(f"chunk_held_mb: {min(held for _, held in peaks):.1f}")
    print(f"chunk_cpu_ms_per_hypothesis: {1000 * cpu / CHUNK:.2f}")
    print(f"compact_load_saves_mb: {saved:.1f}")
    print(f"compact_load_costs_ms: {1000 * cost:.0f}")


if __name__ == "__main__":
    main()
