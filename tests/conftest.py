"""Shared test configuration: a non-interactive matplotlib backend, the records
dir and the objects many tests use. Session-scoped fixtures hold only objects
modalctl makes read-only (frozen dataclasses with read-only arrays)."""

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


@pytest.fixture(scope="session")
def six_modal(six):
    """Modal analysis of `six`: all six modes (a ModalModel, read-only)."""
    import modalctl
    return modalctl.modal_analysis(six)


@pytest.fixture(scope="session")
def example1(six):
    """The paper's example 1: IMSC of mode 0 of `six`, Q = diag(57.2, 1), R = 2
    (a ModalController: its arrays are read-only; leave its `design` dict alone)."""
    import modalctl
    return modalctl.imsc(six, 1, [57.2, 1.0], 2.0)


@pytest.fixture(scope="session")
def example2(six):
    """The paper's example 2: MIMSC of mode 0 of `six`, Q1 = Q2 = 1e5, R1 = 0.1
    (a ModalController: its arrays are read-only; leave its `design` dict alone)."""
    import modalctl
    return modalctl.mimsc(six, 1, 1e5, 1e5, 0.1)


@pytest.fixture(scope="session")
def irregular():
    """A five-story shear building with unequal masses (kg) and stiffnesses
    (N/m), a force at every floor and 2 % modal damping (read-only)."""
    import modalctl
    return modalctl.shear_building([3e5, 2.5e5, 2e5, 1.8e5, 1.5e5],
                                   [5e8, 4e8, 3e8, 2e8, 1e8],
                                   damping=modalctl.modal_damping(0.02))


@pytest.fixture(scope="session")
def three_story():
    """A three-story shear building without damping: 1e5 kg floors, 1e8 N/m
    stories, a force at every floor (read-only)."""
    import modalctl
    return modalctl.shear_building(1e5, 1e8, n=3)
