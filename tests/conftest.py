"""Shared test configuration: a non-interactive matplotlib backend and the records dir."""

import os
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

#: The shared ground-motion records (outside the package, which never reads them);
#: MODALCTL_TEST_RECORDS points elsewhere, e.g. from a git worktree.
RECORDS_DIR = Path(os.environ.get(
    "MODALCTL_TEST_RECORDS",
    Path(__file__).resolve().parents[1].parent / "shared" / "data" / "records"))


@pytest.fixture(scope="session")
def records_dir() -> Path:
    """Directory of the shared records; skips the test when it is absent."""
    if not RECORDS_DIR.is_dir():
        pytest.skip(f"shared records directory {RECORDS_DIR} not found")
    return RECORDS_DIR


@pytest.fixture(scope="session")
def six():
    """The six-story building of the paper's examples 1 and 2 (immutable)."""
    from modalctl import examples
    return examples.six_story()
