"""Benchmark of validation per walk: ``validate --loso`` in this one process, with the contact plans
(durations and angles) and without them, on the default database copied so that it holds as many
walks as round 2's x100 database did (63 copies: 7,875 walks against its 7,900), which makes a
figure per walk comparable with that round's (``scale.py``'s x100 now holds 12,500 walks).

Prints, one per line::

    validate_loso_ms_per_walk: N      with the plans (the default)
    validate_loso_no_plan_ms_per_walk: N   with --no-plan

CPU time of the whole validation over its walks, in one process (no executor). Figures, never a pass
or fail.

Run: ``python benchmarks/validate_walks.py [copies]`` (default 63; 63 copies take about 40 s)
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scale import database_copies  # noqa: E402  (benchmarks/, beside this file)

from gaitexport.database.document import load_database  # noqa: E402
from gaitexport.studies.validate import validate  # noqa: E402

ROUND_2_COPIES = 63
"""Copies of the default database (125 walks) that hold as many walks as round 2's x100 (7,900)."""


def main(copies: int = ROUND_2_COPIES) -> None:
    with tempfile.TemporaryDirectory() as scratch:
        database = load_database(database_copies(Path(scratch) / "copies.npz", copies))
        walks = len(database.walks)
        for name, plan in (("validate_loso_ms_per_walk", True), ("validate_loso_no_plan_ms_per_walk", False)):
            start = time.process_time()
            validate(database, leave_one_subject_out=True, plan=plan)
            print(f"{name}: {1000 * (time.process_time() - start) / walks:.2f} ({walks} walks, x{copies})")


if __name__ == "__main__":
    main(*(int(value) for value in sys.argv[1:2]))
