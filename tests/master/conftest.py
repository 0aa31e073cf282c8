import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "src"))
sys.path.insert(0, str(HERE))

from master_support import build_fixture_fmus  # noqa: E402


@pytest.fixture(scope="session")
def fixture_fmus(tmp_path_factory):
    """The fixture FMUs of tests/master/fixtures, built once per test run."""
    return build_fixture_fmus(tmp_path_factory.mktemp("master_fmus"))


@pytest.fixture
def temp_root(tmp_path):
    """An empty folder to pass as ``temp_dir``: it must be empty again after every load or run."""
    root = tmp_path / "temp_root"
    root.mkdir()
    return root
