"""Where the tests' inputs are: the repository's fixtures and the real captures of ../shared/data."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures"
"""The repository's fixtures (Lucy's bones, the paper's Table 1 descriptors, make_fixtures.py)."""
DATA = ROOT.parent / "shared" / "data"
"""The real captures and bones (absent on a machine without ../shared: those tests skip)."""
