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
# The frequency-domain tests (test_frequency, test_bode, test_singular_values,
# test_pole_zero, test_damping_table, test_h2) compare designs on these loops.

@pytest.fixture(scope="session")
def six_designs(six):
    """(six, IMSC, MIMSC, {label: dense closed loop}) of the paper's example 1."""
    import numpy as np
    import modalctl
    c_imsc = modalctl.imsc(six, 1, np.diag([57.2, 1.0]), 2.0)
    c_mimsc = modalctl.mimsc(six, 1, 1e5, 1e5, 0.1)
    systems = {"uncontrolled": modalctl.closed_loop(six),
               "IMSC": modalctl.closed_loop(six, c_imsc),
               "MIMSC": modalctl.closed_loop(six, c_mimsc)}
    return six, c_imsc, c_mimsc, systems


@pytest.fixture(scope="session")
def ucla_designs():
    """UCLA building: unequal masses, so minimum-norm IMSC spills over."""
    import numpy as np
    import modalctl
    from modalctl import examples
    b = examples.ucla_math_science(0.01)
    m1 = modalctl.modal_analysis(b).m_star[0]
    c_imsc = modalctl.imsc(b, 1, np.diag([1e5, 1e5]), examples.UCLA_R1_SI * m1)
    c_mimsc = modalctl.mimsc(b, 1, 1e5, 1e5, examples.UCLA_R1_SI)
    return b, c_imsc, c_mimsc


@pytest.fixture(scope="session")
def forty_designs():
    """40-DOF non-uniform building, 5 actuators: IMSC (2 modes, R = 2), MIMSC;
    (structure, controllers, dense loops, modal loops)."""
    import warnings
    import control as ct
    import numpy as np
    import modalctl
    rng = np.random.default_rng(20030421)
    masses = 3.456e5 * (1 + 0.4 * rng.random(40))     # non-uniform: IMSC spills over
    stiff = 3.405e8 * (1 + 0.3 * rng.random(40))
    b = modalctl.shear_building(masses, stiff, damping=modalctl.modal_damping(0.02),
                                actuators=[0, 9, 19, 29, 39])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", modalctl.SpilloverWarning)
        ctrl = {"IMSC": modalctl.imsc(b, 2, (57.2, 1.0), 2.0),
                "MIMSC": modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)}
    ss = {"uncontrolled": modalctl.closed_loop(b, method="direct")}
    ss.update({k: modalctl.closed_loop(b, c, method="direct") for k, c in ctrl.items()})
    mo = {"uncontrolled": modalctl.closed_loop(b, method="modal")}
    mo.update({k: modalctl.closed_loop(b, c, method="modal") for k, c in ctrl.items()})
    assert all(isinstance(s, ct.StateSpace) for s in ss.values())
    assert all(isinstance(s, modalctl.ModalClosedLoop) for s in mo.values())
    return b, ctrl, ss, mo


def pytest_configure(config):
    # the one test allowed beyond ~2 s: a study on a distributed.LocalCluster
    config.addinivalue_line("markers", "cluster: starts a dask.distributed.LocalCluster "
                                       "(a few seconds; runs in CI)")
