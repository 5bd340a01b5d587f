"""Tests import their helpers (walker, fuzzing, paths) from this folder, and the fixtures' generator
(make_fixtures) from fixtures/; the fixtures several test modules share."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))


@pytest.fixture(scope="module")
def database():
    """The embedded default database, loaded once per test module (its pool's memos are the module's)."""
    from gaitexport.database.document import load_database

    return load_database(None)


@pytest.fixture(scope="module")
def lucy():
    """Lucy's target, measured from fixtures/lucy.glb (a module may give its own ``lucy``)."""
    from gaitexport.targets import load_target
    from gaitexport.targets.target import TargetOptions

    from paths import FIXTURES

    return load_target(FIXTURES / "lucy.glb", TargetOptions())[0]
