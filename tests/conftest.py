"""Shared test configuration: a non-interactive matplotlib backend and the records dir."""

from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

#: The shared ground-motion records (outside the package, which never reads them).
RECORDS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "records"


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
