"""Tests of modalctl.simulate: time histories, comparisons, higher-mode parts."""

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st
import scipy.signal

import modalctl
from modalctl import (Comparison, GroundMotion, SimulationResult, band_limited_white_noise,
                      compare, higher_mode_response, simulate)
# internal: split_signal is the simulation's own parser of signal names, pinned here
from modalctl.analysis.simulate import split_signal


@pytest.fixture(scope="module")
def building(six):
    return six


@pytest.fixture(scope="module")
def designs(building):
    return {"MIMSC": modalctl.mimsc(building, 1, 1e5, 1e5, 0.1),
            "IMSC": modalctl.imsc(building, 1, np.diag([57.2, 1.0]), 2.0)}


@pytest.fixture(scope="module")
def noise():
    return band_limited_white_noise(0.0159, 10.0, 5.0, 0.01, seed=0)


@pytest.fixture(scope="module")
def mimsc_loop(building, designs):
    return modalctl.closed_loop(building, designs["MIMSC"])


@pytest.fixture(scope="module")
def nonuniform():
    """A shear building whose masses decrease upwards: IMSC spills over."""
    masses = [4e5, 3.5e5, 3e5, 2.5e5, 2e5, 1.5e5]
    return modalctl.shear_building(masses, 3.405e8,
                                   damping=modalctl.modal_damping([0.02] * 6))


# -- simulate ---------------------------------------------------------------

def test_simulate_matches_scipy_lsim(mimsc_loop, noise):
    r = simulate(mimsc_loop, noise)
    A, B, C, D = (np.asarray(x) for x in (mimsc_loop.A, mimsc_loop.B,
                                          mimsc_loop.C, mimsc_loop.D))
    _, y, _ = scipy.signal.lsim((A, B, C, D), noise.acceleration, noise.time,
                                X0=np.zeros(A.shape[0]))
    for k, label in enumerate(mimsc_loop.output_labels):
        scale = np.max(np.abs(y[:, k]))
        assert np.max(np.abs(r.outputs[label] - y[:, k])) <= 1e-9 * scale, label
    np.testing.assert_array_equal(r.time, noise.time)
    np.testing.assert_array_equal(r.inputs["ag"], noise.acceleration)


def test_simulate_starts_from_rest(mimsc_loop):
    # a_g(0) != 0, but the structure starts at rest: every output is zero
    # at t = 0 (the closed loop has no feed-through from a_g).
    gm = GroundMotion(0.01, np.full(101, 2.0))
    r = simulate(mimsc_loop, gm)
    assert all(r.signals[label][0] == 0.0 for label in r.labels)
    assert r.peak["z[5]"] > 0


def test_result_signals_and_units(mimsc_loop, noise):
    r = simulate(mimsc_loop, noise)
    assert r.labels == tuple(mimsc_loop.output_labels)
    assert r.groups == ("z", "v", "a", "drift", "u")
    assert r.group("z").shape == (6, noise.n_samples)
    np.testing.assert_array_equal(r.group("z")[5], r.signals["z[5]"])
    np.testing.assert_array_equal(r.signals["z[-1]"], r.signals["z[5]"])
    np.testing.assert_array_equal(r.control_forces, r.group("u"))
    np.testing.assert_allclose(r.peak_of("z"), [r.peak[f"z[{i}]"] for i in range(6)])
    # drift[0] is the first-storey drift z[0] - 0, drift[5] = z[5] - z[4]
    np.testing.assert_allclose(r.signals["drift[5]"],
                               r.signals["z[5]"] - r.signals["z[4]"], atol=1e-15)
    assert r.name == "MIMSC closed loop" and "seed=0" in r.motion_name
    assert r.sysname == r.name
    assert "z[5]" in r.signals and "z[-1]" not in r.signals
    assert list(r.signals) == list(r.labels) and len(r.signals) == r.noutputs
    with pytest.raises(KeyError, match="z\\[6\\]"):
        r.signals["z[6]"]
    with pytest.raises(KeyError, match="groups"):
        r.group("q")


def test_peak_and_rms_definitions():
    t = np.arange(400) * 0.01                    # 4 s: two full periods
    x = 0.03 * np.sin(2 * np.pi * 0.5 * t) - 0.0  # amplitude 3 cm
    y = np.where(t < 1.0, -0.2, 0.1)
    r = SimulationResult(t, [x, y], output_labels=["z[0]", "u[0]"])
    assert r.peak["u[0]"] == 0.2                 # max |x|, not max x
    assert r.peak["z[0]"] == pytest.approx(0.03, rel=1e-4)
    # RMS about zero over the samples: A / sqrt(2) for a sine over full periods
    assert r.rms["z[0]"] == pytest.approx(0.03 / np.sqrt(2), rel=1e-12)
    assert r.rms["u[0]"] == pytest.approx(np.sqrt((100 * 0.04 + 300 * 0.01) / 400))
    np.testing.assert_allclose(r.rms_of("z"), [r.rms["z[0]"]])


def test_result_is_read_only(mimsc_loop, noise):
    r = simulate(mimsc_loop, noise)
    with pytest.raises(AttributeError):
        r.time = None
    with pytest.raises(TypeError):
        r.signals["z[0]"] = np.zeros(3)
    with pytest.raises(ValueError):
        r.signals["z[0]"][0] = 1.0
    with pytest.raises(ValueError):
        r.outputs["z[0]"][0] = 1.0
    with pytest.raises(ValueError):
        r.time[0] = 1.0
    with pytest.raises(ValueError):
        r.inputs["ag"][0] = 1.0
    with pytest.raises(ValueError):
        r.group("z")[0, 0] = 1.0
    with pytest.raises(TypeError):
        r.peak["z[0]"] = 0.0


def test_result_checks_shapes():
    with pytest.raises(ValueError, match="signals\\['z\\[0\\]'\\]"):
        SimulationResult.from_signals(np.arange(3.0), {"z[0]": np.zeros(4)})
    with pytest.raises(TypeError, match="mapping"):
        SimulationResult.from_signals(np.arange(3.0), [np.zeros(3)])
    with pytest.raises(TypeError, match="from_signals"):
        SimulationResult(np.arange(3.0), {"z[0]": np.zeros(3)})
    with pytest.raises(ValueError, match="outputs must have shape"):
        SimulationResult(np.arange(3.0), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="time"):
        SimulationResult(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="distinct"):
        SimulationResult(np.arange(3.0), np.zeros((2, 3)),
                         output_labels=["z[0]", "z[0]"])
    with pytest.raises(TypeError, match="output_labels"):
        SimulationResult(np.arange(3.0), np.zeros((1, 3)), output_labels="z[0]")


def test_result_is_a_python_control_time_response(mimsc_loop, noise):
    r = simulate(mimsc_loop, noise)
    assert isinstance(r, ct.TimeResponseData)
    # the same data as python-control's own forced_response
    ref = ct.forced_response(mimsc_loop, noise.time, noise.acceleration)
    assert list(r.output_labels) == list(ref.output_labels)
    assert r.input_labels == ["ag"] and not r.issiso and r.ntraces == 0
    np.testing.assert_allclose(r.outputs["z[5]"], ref.outputs["z[5]"], rtol=1e-12)
    assert isinstance(r.outputs, ct.NamedSignal)
    assert r.outputs[["z[5]", "u[0]"]].shape == (2, noise.n_samples)
    # python-control's legacy tuple and index interface
    t, y = r
    assert t is r.time and y.shape == (r.noutputs, noise.n_samples)
    np.testing.assert_array_equal(r[1], r.outputs)
    with pytest.raises(TypeError, match="signals"):
        r["z[5]"]
    # calling a response changes its processing keywords, not its data
    r2 = r(transpose=True)
    assert isinstance(r2, SimulationResult)
    assert r2.outputs.shape == (noise.n_samples, r.noutputs)
    assert r2.peak == r.peak and r2.signals["z[5]"] is not None
    r3 = r(output_labels=[f"y{k}" for k in range(r.noutputs)])
    assert r3.peak["y5"] == r.peak["z[5]"] and "z[5]" not in r3.signals
    assert "z[5]" in r.signals                     # the original is unchanged


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4), nt=st.integers(1, 40))
def test_result_statistics_and_views_agree(seed, n, nt):
    # whatever the data: 0 <= rms <= peak, the NamedSignal, the mapping view
    # and the groups hold the same numbers, and from_signals is the constructor
    rng = np.random.default_rng(seed)
    t, y = np.arange(nt) * 0.01, rng.standard_normal((n, nt)) * 10.0 ** rng.integers(-6, 6)
    labels = [f"z[{i}]" for i in range(n)]
    r = SimulationResult(t, y, inputs=rng.standard_normal(nt), output_labels=labels,
                         input_labels=["ag"])
    r2 = SimulationResult.from_signals(t, dict(zip(labels, y)), inputs=r.u,
                                       input_labels=["ag"])
    for i, label in enumerate(labels):
        assert 0.0 <= r.rms[label] <= r.peak[label]
        assert r.peak[label] == np.max(np.abs(y[i])) == r2.peak[label]
        np.testing.assert_array_equal(r.signals[label], y[i])
        np.testing.assert_array_equal(np.atleast_2d(r.outputs)[i], y[i])
    np.testing.assert_array_equal(r.group("z"), y)
    np.testing.assert_array_equal(r.signals["z[-1]"], y[-1])
    np.testing.assert_allclose(r.rms_of("z"), [r.rms[k] for k in labels], rtol=1e-15)


def test_result_does_not_share_the_callers_arrays():
    t, y = np.arange(4.0), np.ones((1, 4))
    r = SimulationResult(t, y, output_labels=["z[0]"])
    t[0], y[0, 0] = 9.0, 9.0
    assert r.time[0] == 0.0 and r.signals["z[0]"][0] == 1.0


def test_result_pickles(mimsc_loop, noise):
    import pickle
    r = simulate(mimsc_loop, noise)
    r.peak                                         # the caches are rebuilt
    r2 = pickle.loads(pickle.dumps(r))
    assert isinstance(r2, SimulationResult) and r2.labels == r.labels
    assert dict(r2.peak) == dict(r.peak) and r2.motion_name == r.motion_name
    np.testing.assert_array_equal(r2.signals["z[-1]"], r.signals["z[5]"])
    with pytest.raises(ValueError):
        r2.outputs["z[0]"][0] = 1.0


def test_result_plots_with_python_control(mimsc_loop, noise):
    from matplotlib.figure import Figure
    r = simulate(mimsc_loop[["z[5]", "u[5]"], :], noise)
    fig = Figure()
    cp = r.plot(ax=fig.subplots(3, 1, squeeze=False))
    assert isinstance(cp, ct.ControlPlot) and cp.figure is fig
    assert [a.get_ylabel() for a in cp.axes[:, 0]] == ["z[5]", "u[5]", "ag"]
    np.testing.assert_array_equal(cp.lines[0, 0][0].get_ydata(), r.outputs["z[5]"])
    np.testing.assert_array_equal(cp.lines[2, 0][0].get_ydata(), noise.acceleration)


def test_result_to_pandas(mimsc_loop, noise):
    pd = pytest.importorskip("pandas")
    r = simulate(mimsc_loop, noise)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame)
    np.testing.assert_array_equal(df["time"], r.time)
    np.testing.assert_array_equal(df["z[5]"], r.signals["z[5]"])
    np.testing.assert_array_equal(df["ag"], noise.acceleration)


def test_same_seed_same_numbers(mimsc_loop):
    r1 = simulate(mimsc_loop, band_limited_white_noise(0.0159, 10, 5, 0.01, seed=7))
    r2 = simulate(mimsc_loop, band_limited_white_noise(0.0159, 10, 5, 0.01, seed=7))
    r3 = simulate(mimsc_loop, band_limited_white_noise(0.0159, 10, 5, 0.01, seed=8))
    assert dict(r1.peak) == dict(r2.peak) and dict(r1.rms) == dict(r2.rms)
    assert r1.peak["z[5]"] != r3.peak["z[5]"]


def test_mimsc_reduces_roof_response_on_white_noise(building, designs):
    gm = band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=0)
    cmp = compare(building, designs["MIMSC"], gm)
    for col in ("max disp (cm)", "rms disp (cm)", "rms vel (cm/s)"):
        assert cmp.reduction(col) > 25.0, (col, cmp.reduction(col))
    assert cmp.reduction("rms acc (cm/s^2)") > 0.0


def test_summary_repr_and_html(mimsc_loop, noise):
    r = simulate(mimsc_loop, noise)
    text = repr(r)
    assert text.startswith("SimulationResult(MIMSC closed loop under")
    for label in ("z[5]", "v[5]", "a[5]", "drift[5]", "u[0]", "u[5]"):
        assert label in r.summary()
    assert "z[4]" not in r.summary()              # roof only, all forces
    assert f"{r.peak['u[5]']:.5g}" in r.summary()
    html = r._repr_html_()
    assert html.startswith("<table>") and "u[5]" in html


class _FakeModalLoop:
    """Duck-typed stand-in for the future ModalClosedLoop."""

    def __init__(self, sys, bad_shape=False):
        self.sys, self.bad_shape, self.name = sys, bad_shape, "fake modal loop"

    def forced_response(self, t, ag):
        A, B, C, D = (np.asarray(x) for x in (self.sys.A, self.sys.B,
                                              self.sys.C, self.sys.D))
        _, y, _ = scipy.signal.lsim((A, B, C, D), ag, t, X0=np.zeros(A.shape[0]))
        Y = y.T[:, :-1] if self.bad_shape else y.T
        return Y, list(self.sys.output_labels)


def test_simulate_accepts_forced_response_objects(mimsc_loop, noise):
    r = simulate(_FakeModalLoop(mimsc_loop), noise)
    ref = simulate(mimsc_loop, noise)
    assert r.name == "fake modal loop" and r.labels == ref.labels
    assert r.peak["u[5]"] == pytest.approx(ref.peak["u[5]"], rel=1e-9)
    with pytest.raises(ValueError, match="shape"):
        simulate(_FakeModalLoop(mimsc_loop, bad_shape=True), noise)


def test_simulate_argument_checks(building, mimsc_loop, noise):
    with pytest.raises(TypeError, match="motion must be a GroundMotion"):
        simulate(mimsc_loop, noise.acceleration)
    with pytest.raises(TypeError, match="forced_response"):
        simulate(object(), noise)
    with pytest.raises(ValueError, match="single input 'ag'"):
        simulate(modalctl.plant(building), noise)
    with pytest.raises(ValueError, match="continuous-time"):
        simulate(ct.c2d(mimsc_loop, 0.01), noise)


def test_long_white_noise_rms_approaches_lyapunov():
    # 2-DOF building (0.98 and 2.58 Hz, 10 % damping) under 2000 s of noise
    # band-limited to 6 Hz, well above both modes. Stationary covariance:
    # A X + X A^T + 2 pi S0 B B^T = 0 (two-sided PSD S0 per rad/s).
    # The sample RMS of one realisation scatters by about 1.5 % (the noise
    # amplitudes are random), so 5 % is > 3 standard deviations.
    S0 = 0.01
    b = modalctl.shear_building(1e5, 1e7, n=2,
                                damping=modalctl.modal_damping([0.1, 0.1]))
    gm = band_limited_white_noise(S0, 6.0, 2000.0, 0.02, seed=0)
    for cl in (modalctl.closed_loop(b),
               modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))):
        r = simulate(cl, gm)
        A, B, C = (np.asarray(x) for x in (cl.A, cl.B, cl.C))
        X = sla.solve_continuous_lyapunov(A, -2 * np.pi * S0 * B @ B.T)
        for label in ("z[1]", "v[1]"):
            c = C[list(cl.output_labels).index(label)]
            stationary = float(np.sqrt(c @ X @ c))
            assert r.rms[label] == pytest.approx(stationary, rel=0.05), (
                f"{cl.name} {label}: simulated RMS {r.rms[label]:.5g}, "
                f"Lyapunov {stationary:.5g}")


def test_split_signal():
    assert split_signal("drift[12]") == ("drift", 12)
    assert split_signal("z[-1]") == ("z", -1)
    assert split_signal("ag") == ("ag", None)


# -- compare ------------------------------------------------------------------

def test_compare_table_layout_and_reduction(building, designs, noise):
    cmp = compare(building, [designs["MIMSC"], designs["IMSC"]], noise)
    assert isinstance(cmp, Comparison) and cmp.labels == ("MIMSC", "IMSC")
    rows = cmp.table()
    assert [(r["design"], r["case"]) for r in rows] == [
        ("MIMSC", "uncontrolled"), ("MIMSC", "controlled"), ("MIMSC", "reduction (%)"),
        ("IMSC", "uncontrolled"), ("IMSC", "controlled"), ("IMSC", "reduction (%)")]
    assert cmp.columns() == [
        "max disp (cm)", "max vel (cm/s)", "max acc (cm/s^2)",
        "rms disp (cm)", "rms vel (cm/s)", "rms acc (cm/s^2)"] + [
        f"max u[{j}] (kN)" for j in range(6)]
    unc, ctl, red = rows[:3]
    assert unc["max disp (cm)"] == pytest.approx(100 * cmp.uncontrolled.peak["z[5]"])
    assert ctl["rms acc (cm/s^2)"] == pytest.approx(100 * cmp.controlled[0].rms["a[5]"])
    for col in cmp.columns()[:6]:
        assert red[col] == pytest.approx(100 * (unc[col] - ctl[col]) / unc[col])
    forces = cmp.controlled[0].peak_of("u") / 1e3
    assert [ctl[f"max u[{j}] (kN)"] for j in range(6)] == pytest.approx(forces)
    assert unc["max u[0] (kN)"] is None and red["max u[5] (kN)"] is None
    assert cmp.reduction("max disp (cm)", "IMSC") == rows[5]["max disp (cm)"]
    # plain Python numbers, not np.float64(...)
    assert all(type(v) is float for r in rows for k, v in r.items()
               if k not in ("design", "case") and v is not None)
    assert "np.float64" not in repr(rows)


def test_compare_display(building, designs, noise):
    cmp = compare(building, designs["MIMSC"], noise, labels="MIMSC (Q=1e5)")
    md = cmp.to_markdown().splitlines()
    assert len(md) == 2 + 3
    assert md[0].startswith("| design | case | max disp (cm) |")
    assert "reduction (%)" in md[4]
    # the reduction row's cells are percentages, whatever the column's unit
    cells = [c.strip() for c in md[4].strip("|").split("|")]
    assert all(c.endswith(" %") for c in cells[2:8]), cells
    assert "%" not in md[3]
    assert "floor index 5 under" in repr(cmp)      # zero-based, as the API
    assert repr(cmp).startswith("Comparison(")
    assert "<table>" in cmp._repr_html_() and "MIMSC (Q=1e5)" in cmp._repr_html_()


def test_compare_floor_and_outputs(building, designs, noise):
    cmp = compare(building, designs["MIMSC"], noise, outputs=("z", "drift"), floor=0)
    row = cmp.table()[1]
    assert set(cmp.columns()[:4]) == {"max disp (cm)", "max drift (cm)",
                                      "rms disp (cm)", "rms drift (cm)"}
    assert row["max drift (cm)"] == pytest.approx(100 * cmp.controlled[0].peak["drift[0]"])
    assert cmp.floor == 0


def test_compare_argument_checks(building, designs, noise):
    with pytest.raises(ValueError, match="labels"):
        compare(building, [designs["MIMSC"]], noise, labels=["a", "b"])
    with pytest.raises(ValueError, match="outputs"):
        compare(building, designs["MIMSC"], noise, outputs=("q",))
    with pytest.raises(ValueError, match="floor"):
        compare(building, designs["MIMSC"], noise, floor=6)
    with pytest.raises(TypeError, match="controllers"):
        compare(building, [designs["MIMSC"], "IMSC"], noise)
    with pytest.raises(ValueError, match="distinct"):
        compare(building, [designs["MIMSC"]] * 2, noise, labels=["x", "x"])
    # repeated kinds are numbered by default
    assert compare(building, [designs["MIMSC"]] * 2, noise).labels == ("MIMSC #1", "MIMSC #2")


# -- higher_mode_response -------------------------------------------------------

def _relative_difference(r1, r2):
    return max(np.max(np.abs(r1.group(g) - r2.group(g))) / np.max(np.abs(r2.group(g)))
               for g in ("z", "v", "a"))


@pytest.mark.parametrize("structure_name", ["six_story", "nonuniform"])
def test_mimsc_leaves_higher_modes_as_uncontrolled(structure_name, building,
                                                   nonuniform, noise):
    b = building if structure_name == "six_story" else nonuniform
    c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    h = higher_mode_response(b, c, noise)
    h0 = higher_mode_response(b, None, noise, modes=range(1, 6))
    assert _relative_difference(h, h0) < 1e-8
    assert h.name == "modes 2-6 of MIMSC closed loop"


def test_imsc_spillover_changes_higher_modes(nonuniform, noise):
    m1 = modalctl.modal_analysis(nonuniform).m_star[0]
    c = modalctl.imsc(nonuniform, 1, np.diag([1e5, 1e5]), 0.1 * m1)
    assert c.spillover_index > 0.1
    h = higher_mode_response(nonuniform, c, noise)
    h0 = higher_mode_response(nonuniform, None, noise, modes=range(1, 6))
    assert _relative_difference(h, h0) > 1e-2


def test_all_modes_rebuild_the_full_response(nonuniform, noise):
    c = modalctl.imsc(nonuniform, 1, np.diag([57.2, 1.0]), 2.0)
    full = simulate(modalctl.closed_loop(nonuniform, c), noise)
    parts = [higher_mode_response(nonuniform, c, noise, modes=[k]) for k in range(6)]
    for g in ("z", "v", "a", "drift"):
        total = sum(p.group(g) for p in parts)
        np.testing.assert_allclose(total, full.group(g), rtol=0,
                                   atol=1e-10 * np.max(np.abs(full.group(g))))


def test_higher_mode_response_checks(building, designs, noise):
    with pytest.raises(ValueError, match="modes is required"):
        higher_mode_response(building, None, noise)
    with pytest.raises(ValueError, match="out of range"):
        higher_mode_response(building, designs["MIMSC"], noise, modes=[6])
    all_modes = modalctl.mimsc(building, 6, 1e5, 1e5, 0.1)
    with pytest.raises(ValueError, match="every mode"):
        higher_mode_response(building, all_modes, noise)
    with pytest.raises(TypeError, match="controller"):
        higher_mode_response(building, "MIMSC", noise)
