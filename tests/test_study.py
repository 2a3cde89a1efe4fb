"""modalctl.study: rows equal simulate, errors isolated, schedulers agree, resume."""

import dataclasses
import math

import numpy as np
import pytest

import modalctl

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def case():
    b = modalctl.examples.six_story()
    gms = [modalctl.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=k)
           for k in range(3)]
    designs = {"MIMSC": modalctl.mimsc(b, 1, 1e5, 1e5, 0.1),
               "IMSC": modalctl.imsc(b, 1, np.diag([57.2, 1.0]), 2.0)}
    return b, designs, gms


def _expected(result, roof=5):
    u = result.control_forces
    return {"peak_roof_displacement": result.peak[f"z[{roof}]"],
            "rms_roof_displacement": result.rms[f"z[{roof}]"],
            "peak_drift": float(np.max(result.peak_of("drift"))),
            "peak_roof_acceleration": result.peak[f"a[{roof}]"],
            "peak_force": float(np.max(np.abs(u))) if u.size else 0.0,
            "rms_force": float(np.sqrt(np.mean(np.sum(u * u, axis=0)))) if u.size else 0.0}


def _assert_rows_equal_simulate(df, b, designs, gms, options=None, noise_seed=0):
    opts = modalctl.StudyOptions() if options is None else options
    for row in df.itertuples():
        c = designs.get(row.design)
        loop = opts.loop(b, c)
        r = modalctl.simulate(loop, gms[row.motion_index], noise_seed=
                              modalctl.analysis.study.run_noise_seed(
                                  noise_seed, row.motion_index, row.sample))
        for key, value in _expected(r).items():
            assert abs(getattr(row, key) - value) <= 1e-10 * max(abs(value), 1e-300), key


def test_rows_equal_separate_simulate_calls(case):
    b, designs, gms = case
    df = modalctl.study(b, designs, gms)
    assert list(df["design"].unique()) == ["uncontrolled", "MIMSC", "IMSC"]
    assert len(df) == 9 and (df["sample"] == 0).all() and (df["error"] == "").all()
    assert df["stable"].all()
    _assert_rows_equal_simulate(df, b, designs, gms)
    unc = df[df.design == "uncontrolled"].set_index("motion_index")
    ctl = df[df.design == "MIMSC"].set_index("motion_index")
    np.testing.assert_allclose(ctl["reduction_peak_drift"],
                               1 - ctl["peak_drift"] / unc["peak_drift"])
    assert (unc["spillover_index"].isna()).all()
    assert (ctl["spillover_index"] == designs["MIMSC"].spillover_index).all()
    assert df.attrs["config"] == {k: modalctl.config.get(k)
                                  for k in modalctl.config.defaults}
    assert len(df.attrs["fingerprint"]) == 64
    assert df.attrs["modalctl_version"] == modalctl.__version__


def test_output_feedback_rows_equal_simulate_with_the_run_seed(case):
    b, _, gms = case
    designs = {"MIMSC": modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)}
    opts = modalctl.StudyOptions(sensors=["a[2]", "a[5]"], sensor_noise=1e-5, S0=0.0159,
                                 process_noise=1e-3, actuator=0.01)
    df = modalctl.study(b, designs, gms[:2], options=opts, noise_seed=3)
    _assert_rows_equal_simulate(df, b, designs, gms, opts, noise_seed=3)


def test_design_functions_are_remade_and_a_none_design_is_the_reference(case):
    b, _, gms = case
    df = modalctl.study(b, {"bare": None, "MIMSC": _mimsc}, gms[:2])
    assert list(df["design"].unique()) == ["bare", "MIMSC"]
    assert (df[df.design == "bare"]["reduction_peak_drift"] == 0).all()


def _mimsc(structure):
    return modalctl.mimsc(structure, 1, 1e5, 1e5, 0.1)


def _failing(structure):
    raise RuntimeError("no design here")


def test_a_failing_task_is_isolated_to_its_rows(case):
    b, designs, gms = case
    df = modalctl.study(b, {"MIMSC": designs["MIMSC"], "broken": _failing}, gms)
    bad = df[df.design == "broken"]
    assert len(bad) == 3 and (bad["error"] == "RuntimeError: no design here").all()
    assert bad["peak_drift"].isna().all() and bad["stable"].isna().all()
    good = df[df.design != "broken"]
    assert (good["error"] == "").all() and good["peak_drift"].notna().all()


def test_an_unstable_loop_is_a_result(case):
    b, _, gms = case
    c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    # negative velocity feedback: the controlled mode is driven unstable
    bad = dataclasses.replace(c, g2=-50 * np.asarray(c.g2))
    df = modalctl.study(b, {"bad": bad}, gms[:2])
    rows = df[df.design == "bad"]
    assert (~rows["stable"]).all() and (rows["error"] == "").all()
    assert np.isinf(rows["peak_drift"]).all() and np.isinf(rows["peak_force"]).all()
    assert (rows["reduction_peak_drift"] == -math.inf).all()
    assert rows["time_saturated"].isna().all()
