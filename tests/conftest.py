"""Tests import their helpers (walker, fuzzing, paths) from this folder, and the fixtures' generator
(make_fixtures) from fixtures/."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
