"""Benchmark of scale: the sweep's rate, a database of 100 copies of each walk, the main command
end to end and the import floor of its dependencies, all measured in this run.

Prints, one per line::

    sweep_hypotheses_per_s: N    the Lucy grid --step 20:50:0.5 --spacing 0:10:0.5 (1,281 points),
                                 whole process (start-up included), local processes on every core,
                                 median of 3
    db100_main_ratio: N          the main command for Lucy with the database x100 (.npz, the columns form)
                                 / with the default one (its .json figure on the last line)
    db100_validate_loso_s: N     gaitexport validate --loso on the database x100 (12,500 walks, .npz)
    db100_validate_loso_no_plan_s: N   the same with --no-plan (the curves, speeds and reach check, no
                                 contact plan: no duration at the measured speed, no angles)
    lucy_cli_s: N                gaitexport fixtures/lucy.glb --step 35 --spacing 4, median of 5
    import_floor_s: N            a process importing only the third-party modules that command loads
    db_build_s: serial N, processes N   the default database rebuilt from ../shared/data (whole
                                 process, median of 3), in one process / on 2 local processes
    sweep_1e6_rss_mb, sweep_1e6_rss_by_process_mb, sweep_1e6_table_rows, sweep_1e6_rows_per_s
                                 a 1,002,001-point grid's memory at 1e4 and 1e5 rows, then Ctrl-C
                                 (benchmarks/sweep_memory.py)

then each figure beside its target (:data:`TARGETS`, issue 17) and their ratio, then the figures
behind them. A run that exceeds ``TIMEOUT_S`` prints ``inf``. Figures, never a pass or fail.

Run: ``python benchmarks/scale.py``
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import sweep_memory  # noqa: E402  (benchmarks/, beside this file)

from gaitexport.database.document import write_database
from gaitexport.resources import DEFAULT_DATABASE  # noqa: E402

COPIES = 100
MEMORY_ROWS = (10_000, 100_000)
"""The rows of the 1e6-point grid at which benchmarks/sweep_memory.py samples the sweep's memory."""
TIMEOUT_S = 600
TARGETS = {"sweep_hypotheses_per_s": (">=", 500.0), "db100_main_ratio": ("<=", 1.5),
           "db100_validate_loso_s": ("<=", 5.0), "lucy_cli_s": ("<=", 0.6)}
"""Issue 17's targets: (which way, value) per figure."""
LUCY = str(ROOT / "fixtures" / "lucy.glb")
GRID = ["--step", "20:50:0.5", "--spacing", "0:10:0.5"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
DATA = ROOT.parent / "shared" / "data"
_IMPORT_SET = """
import runpy, sys
sys.argv = ["gaitexport", *sys.argv[1:]]
before = set(sys.modules)
try:
    runpy.run_module("gaitexport", run_name="__main__")
except SystemExit:
    pass
third = sorted(name for name in set(sys.modules) - before if name.split(".")[0] not in sys.stdlib_module_names
               and name.split(".")[0] not in ("gaitexport", "cython_runtime") and "._" not in name
               and not name.startswith("_") and getattr(sys.modules[name], "__spec__", None) is not None)
print("\\n" + " ".join(third))
"""


def wall(argv: list[str], runs: int = 1) -> float:
    """Median wall time, seconds, of ``python argv`` in a new process (inf past the timeout)."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        try:
            subprocess.run([sys.executable, *argv], check=True, env=ENV, capture_output=True, timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return float("inf")
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def database_copies(path: Path, copies: int = COPIES) -> Path:
    """The default database with every walk copied ``copies`` times, ids and subjects made distinct."""
    document = json.loads(DEFAULT_DATABASE.read_text(encoding="utf-8"))
    walks = []
    for copy in range(copies):
        for walk in document["walks"]:
            walks.append({**walk, "id": f"{walk['id']}-c{copy}", "subject": f"{walk['subject']}-c{copy}"})
    document["walks"] = walks
    document["name"] = f"{document['name']} x{copies}"
    return write_database(document, path)


def db_build_s(scratch: str, jobs: int) -> float:
    """The default database's rebuild (see gaitexport/data/default_database.sources) on ``jobs`` local processes."""
    sources = (ROOT / "gaitexport" / "data" / "default_database.sources").read_text(encoding="utf-8").splitlines()
    paths = [str(DATA / line) for line in sources if line and not line.startswith("#")]
    model = str(DATA / "opensim-models" / "gait2392_millard2012muscle.osim")
    return wall(["-m", "gaitexport", "db", "build", *paths, "--osim", model, "--name", "default", "-q",
                 "--jobs", str(jobs), "-o", f"{scratch}/default_{jobs}.json"], 3)


def main() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        db100_json = database_copies(Path(scratch) / "db100.json")
        db100 = database_copies(Path(scratch) / "db100.npz")  # the columns form, for thousands of walks
        lucy = ["-m", "gaitexport", LUCY, "--step", "35", "--spacing", "4", "-q", "-o", f"{scratch}/lucy_walk"]
        sweep_s = wall(["-m", "gaitexport", "sweep", LUCY, *GRID, "-q", "-o", f"{scratch}/sweep"], 3)
        lucy_s = wall(lucy, 5)
        db100_main_s = wall([*lucy, "--db", str(db100)], 5)  # as many runs as lucy_s: a ratio of medians alike
        db100_json_main_s = wall([*lucy, "--db", str(db100_json)], 3)
        loso_s = wall(["-m", "gaitexport", "validate", "--loso", "--db", str(db100)])
        loso_no_plan_s = wall(["-m", "gaitexport", "validate", "--loso", "--no-plan", "--db", str(db100)])
        modules = subprocess.run([sys.executable, "-c", _IMPORT_SET, *lucy[2:]], env=ENV, capture_output=True,
                                 text=True, check=True).stdout.split("\n")[-2].split()
        floor_s = wall(["-c", f"import importlib\nfor m in {modules!r}:\n    try: importlib.import_module(m)\n"
                        "    except ImportError: pass"], 5)
        builds = [db_build_s(scratch, jobs) for jobs in (1, 2)] if DATA.is_dir() else None
    figures = {"sweep_hypotheses_per_s": 1281 / sweep_s, "db100_main_ratio": db100_main_s / lucy_s,
               "db100_validate_loso_s": loso_s, "lucy_cli_s": lucy_s}
    print(f"sweep_hypotheses_per_s: {figures['sweep_hypotheses_per_s']:.0f}")
    print(f"db100_main_ratio: {figures['db100_main_ratio']:.2f}")
    print(f"db100_validate_loso_s: {loso_s:.1f}")
    print(f"db100_validate_loso_no_plan_s: {loso_no_plan_s:.1f}")
    print(f"lucy_cli_s: {lucy_s:.2f}")
    print(f"import_floor_s: {floor_s:.2f}")
    print(f"db_build_s: serial {builds[0]:.2f}, processes {builds[1]:.2f}" if builds
          else f"db_build_s: not measured, the captures are not at {DATA}")
    print("# against the targets: " + "; ".join(f"{name} {figures[name]:.3g} (target {way} {value:g}, ratio "
                                                 f"{figures[name] / value:.2f})" for name, (way, value) in TARGETS.items()))
    print(f"# {os.cpu_count()} cores; sweep of 1281 hypotheses {sweep_s:.2f} s; main command with the database "
          f"x{COPIES} ({COPIES * len(json.loads(DEFAULT_DATABASE.read_text(encoding='utf-8'))['walks'])} walks) "
          f"{db100_main_s:.2f} s as .npz, {db100_json_main_s:.2f} s (ratio {db100_json_main_s / lucy_s:.2f}) as .json; "
          f"the import floor: {len(modules)} modules of "
          f"{', '.join(sorted({m.split('.')[0] for m in modules}))}")
    sweep_memory.main(*MEMORY_ROWS)


if __name__ == "__main__":
    main()
