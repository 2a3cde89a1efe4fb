"""modalctl.paper.beyond: the output-feedback study of notebook 05 and the report.

Every number of the study is checked against the library's public functions
called here independently, so the notebook and the report show what the
library computes.
"""

import numpy as np
import pytest
from matplotlib.figure import Figure

import modalctl
from modalctl.paper.beyond import (CASES, OutputFeedbackStudy, output_feedback_study,
                                   plot_output_feedback_study, study_table)

pytestmark = pytest.mark.filterwarnings(
    "ignore::modalctl.SpilloverWarning", "ignore::modalctl.StabilityWarning",
    "ignore::modalctl.SamplingWarning")


@pytest.fixture(scope="module")
def study() -> OutputFeedbackStudy:
    return output_feedback_study()


def test_imsc_is_unstable_and_mimsc_stable_with_the_kalman_filter(study):
    assert study.stable == {"IMSC": False, "MIMSC": True}
    assert study.max_real["IMSC"]["Kalman filter"] > 0
    assert study.max_real["MIMSC"]["+ actuators, sampled"] < 0
    # the unstable design has no margins and no responses
    assert set(study.disk) == set(study.delay) == {"MIMSC"}
    assert "IMSC" not in study.responses


def test_poles_equal_the_librarys_loops(study):
    act = modalctl.first_order_actuator(study.tau)
    for k, c in study.designs.items():
        kf = study.filters[k]
        cl = modalctl.closed_loop(study.building, c, estimator=kf)
        assert study.max_real[k]["Kalman filter"] == pytest.approx(
            np.max(cl.poles().real), rel=1e-9)
    cl = modalctl.closed_loop(study.building, study.designs["MIMSC"],
                              estimator=study.filters["MIMSC"], actuator=act)
    assert study.max_real["MIMSC"]["+ actuators"] == pytest.approx(
        np.max(cl.poles().real), rel=1e-9)
    assert set(study.max_real["IMSC"]) == {"Kalman filter"}
    sampled = modalctl.closed_loop(study.building, study.designs["MIMSC"],
                                   estimator=study.filters["MIMSC"], actuator=act,
                                   sample_time=study.sample_time)
    z = sampled.z_poles()
    # the sampled poles, read back from the z-plane: Re ln z / T = ln |z| / T
    assert study.max_real["MIMSC"]["+ actuators, sampled"] == pytest.approx(
        np.log(np.max(np.abs(z))) / study.sample_time, rel=1e-9)
    np.testing.assert_allclose(study.error_poles, study.filters["MIMSC"].error_poles)
    np.testing.assert_allclose(np.sort_complex(study.filters["IMSC"].error_poles),
                               np.sort_complex(study.error_poles), rtol=1e-8)


def test_margins_equal_the_librarys(study):
    c, kf = study.designs["MIMSC"], study.filters["MIMSC"]
    act = modalctl.first_order_actuator(study.tau)
    dm = modalctl.disk_margins(study.building, c, estimator=kf, actuator=act)
    tau = modalctl.delay_margin(study.building, c, estimator=kf, actuator=act)
    assert study.disk["MIMSC"].disk_margin == pytest.approx(dm.disk_margin, rel=1e-12)
    assert study.delay["MIMSC"].delay == pytest.approx(tau.delay, rel=1e-12)
    assert 0 < study.disk["MIMSC"].disk_margin < 1
    assert study.tau < study.delay["MIMSC"].delay < np.inf


def test_force_limit_is_half_the_unsaturated_peak_and_holds(study):
    r = study.responses["MIMSC"]
    linear = np.max(np.abs(r["+ actuators"].control_forces))
    assert study.force_limit == pytest.approx(0.5 * linear, rel=1e-12)
    z, u, sat = study.peaks("MIMSC", "+ actuators, force limit")
    # a first-order actuator fed a clipped command stays within the limit (its
    # state projected onto the exact bound, loop/saturation.py), to round-off
    assert u <= study.force_limit * (1 + 1e-9)
    assert sat > 0
    assert study.peaks("MIMSC", "+ actuators")[2] == 0.0
    unc = np.max(np.abs(study.responses["uncontrolled"].signals["z[9]"]))
    assert all(study.peaks("MIMSC", case)[0] < unc for case in CASES)


def test_a_given_force_limit_is_used(study):
    st = output_feedback_study(study.record.truncated(3.0), force_limit=1e6)
    assert st.force_limit == 1e6
    assert st.peaks("MIMSC", "+ actuators, force limit")[1] <= 1e6 * (1 + 1e-9)


def test_table_cells_are_the_studys_numbers(study):
    t = study_table(study)
    assert len(t.rows) == 2 * len(CASES) + 1 and all(len(r) == len(t.header) for r in t.rows)
    row = next(r for r in t.rows if r[:2] == ("MIMSC", "+ actuators"))
    assert row[3] == "stable"
    assert float(row[4]) == pytest.approx(study.disk["MIMSC"].disk_margin, rel=1e-2)
    assert float(row[7]) == pytest.approx(1e3 * study.delay["MIMSC"].delay, rel=1e-3)
    z, u, _ = study.peaks("MIMSC", "+ actuators")
    assert float(row[8]) == pytest.approx(100 * z, rel=1e-3)
    assert float(row[9]) == pytest.approx(1e-3 * u, rel=1e-3)
    imsc = next(r for r in t.rows if r[:2] == ("IMSC", "Kalman filter"))
    assert imsc[3] == "UNSTABLE" and imsc[8] == ""


def test_plot_draws_on_the_given_axes(study):
    fig = Figure()
    axes = fig.subplots(2, 1)
    assert plot_output_feedback_study(study, ax=axes) is axes
    assert len(axes[0].lines) == 1 + len(CASES)
    assert len(axes[1].lines) == len(CASES) + 2     # + the two limit lines


def test_the_report_settings_emit_no_warning():
    """The report prints nothing but its progress: its study must not warn."""
    import warnings

    from modalctl.paper.beyond import REPORT_SAMPLE_TIME
    rec = modalctl.near_fault_substitute().truncated(2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        st = output_feedback_study(rec, sample_time=REPORT_SAMPLE_TIME)
    assert st.sample_time == REPORT_SAMPLE_TIME and st.stable["MIMSC"]
