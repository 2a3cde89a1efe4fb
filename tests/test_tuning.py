"""tune, tradeoff and instability_sweep: weights from a force budget over a suite,
checked against separate simulate calls of the same runs."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import modalctl
# internal: the bisection alone, on closed-form force laws (no study needed)
from modalctl.analysis.tuning import _Search


def suite(count=2, duration=2.0):
    return [modalctl.band_limited_white_noise(0.0159, 10.0, duration, 0.01, seed=k)
            for k in range(count)]


def forces(structure, controller, motions):
    """(peak, rms) force of each run, by simulate."""
    out = []
    for m in motions:
        u = modalctl.simulate(modalctl.closed_loop(structure, controller), m).control_forces
        out.append((np.max(np.abs(u)), np.sqrt(np.mean(np.sum(u * u, axis=0)))))
    return np.array(out)


def test_tuned_mimsc_meets_the_peak_budget_by_separate_simulations(six):
    motions = suite(2, 1.0)
    r = modalctl.tune(six, "mimsc", force_budget=2e4, motions=motions,
                      bounds=(0.01, 10.0), rtol=1e-3)
    assert isinstance(r, modalctl.TuneResult) and r.converged
    peak = forces(six, r.controller, motions)[:, 0].max()
    assert peak == pytest.approx(r.force, rel=1e-10)
    assert 2e4 * (1 - 1e-3) <= peak <= 2e4
    assert r.controller.kind == "MIMSC" and r.controller.design["R1"] == r.weight
    assert r.weight_name == "R1" and (r.weight, r.force) in r.evaluations
    assert r.evaluations[:2] == ((0.01, r.evaluations[0][1]), (10.0, r.evaluations[1][1]))


def test_tuned_imsc_meets_a_median_rms_budget_from_an_automatic_bracket(six):
    motions = suite(3)
    r = modalctl.tune(six, "imsc", force_budget=1e4, motions=motions, statistic="rms",
                      quantile=0.5, weights={"modes": [0], "Q": [57.2, 1.0]}, rtol=1e-2)
    rms = forces(six, r.controller, motions)[:, 1]
    assert np.median(rms) == pytest.approx(r.force, rel=1e-10)
    assert 1e4 * (1 - 1e-2) <= np.median(rms) <= 1e4
    assert r.converged and r.kind == "imsc" and r.statistic == "rms" and r.quantile == 0.5
    # the search started from the paper's R = 2 and went up by decades
    assert r.evaluations[0][0] == 2.0 and r.evaluations[1][0] == 20.0


def test_tune_over_structure_samples_keeps_the_nominal_controller(six):
    motions = suite(1)
    u = modalctl.uncertainty(stiffness=0.1, samples=2, seed=1)
    r = modalctl.tune(six, "mimsc", force_budget=2e4, motions=motions, bounds=(0.1, 10.0),
                      rtol=1e-2, uncertainty=u)
    peaks = [np.max(np.abs(modalctl.simulate(modalctl.closed_loop(
        u.sample(six, k), r.controller), m).control_forces)) for k in range(2)
        for m in motions]
    assert max(peaks) == pytest.approx(r.force, rel=1e-10)
    nominal = modalctl.mimsc(six, 1, 1e5, 1e5, r.weight)
    assert np.array_equal(r.controller.g1, nominal.g1)


def test_a_run_that_fails_is_an_error_naming_it(six):
    with pytest.raises(ValueError, match=r"the run of MIMSC with R1=0\.1 on motion .* "
                                         r"failed: ValueError: tau must be > 0"):
        modalctl.tune(six, "mimsc", force_budget=2e4, motions=suite(1, 1.0),
                      bounds=(0.1, 10.0), options={"actuator": -1.0})


def test_result_is_readable_and_frozen(six):
    r = modalctl.tune(six, "mimsc", force_budget=2e4, motions=suite(1),
                      bounds=(0.1, 10.0), rtol=1e-2)
    text = repr(r)
    assert text.startswith("TuneResult(kind='mimsc', R1=") and "budget of 20000 N" in text
    assert "converged after" in text
    html = r._repr_html_()
    assert "<table>" in html and "R1" in html and "20000 N" in html
    with pytest.raises(AttributeError):
        r.weight = 1.0


def sine_case():
    """A one-story building under a sine at twice its frequency: stiffness
    feedback drives it through resonance, so the peak force first rises and
    then falls as the weight R grows (a force that is not monotone)."""
    s = modalctl.shear_building(1e5, 1e7, n=1, damping=modalctl.modal_damping(0.02))
    t = np.arange(1001) * 0.01
    return s, [modalctl.GroundMotion(0.01, np.sin(20.0 * t), name="sine")]


def test_a_force_that_is_not_monotone_in_the_weight_warns():
    s, motions = sine_case()
    with pytest.warns(modalctl.MonotonicityWarning, match="not monotone in R: it rises"):
        r = modalctl.tune(s, "imsc", force_budget=1.05e5, motions=motions,
                          weights={"Q": [1e3, 0.0]}, bounds=(1e-4, 1.0))
    assert r.converged and 1.05e5 * (1 - 1e-3) <= r.force <= 1.05e5


def test_a_monotone_search_does_not_warn(six):
    with warnings.catch_warnings():
        warnings.simplefilter("error", modalctl.MonotonicityWarning)
        modalctl.tune(six, "mimsc", force_budget=2e4, motions=suite(1),
                      bounds=(0.1, 10.0), rtol=1e-2)


@pytest.mark.parametrize("kwargs, match", [
    (dict(force_budget=1.0, bounds=(1e-3, 1.0)), "the peak force is .* N even at the "
                                                 "largest weight R1 = 1"),
    (dict(force_budget=1e9, bounds=(1e-3, 1.0)), "the peak force stays below it, .* N "
                                                 "at the smallest weight R1 = 0.001"),
])
def test_a_budget_that_cannot_be_met_inside_the_bounds_is_an_error(six, kwargs, match):
    with pytest.raises(modalctl.DesignError, match="cannot be met inside the bounds: "
                                                   + match):
        modalctl.tune(six, "mimsc", motions=suite(1, 1.0), **kwargs)


def test_a_budget_above_the_force_of_the_strongest_control_is_an_error():
    s, motions = sine_case()
    with pytest.raises(modalctl.DesignError, match="stops growing as the weight decreases"):
        modalctl.tune(s, "mimsc", force_budget=1e7, motions=motions)


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(kind="lqr"), ValueError, "kind must be 'imsc' or 'mimsc'"),
    (dict(force_budget=-1.0), ValueError, "force_budget must be finite and positive"),
    (dict(force_budget="1"), TypeError, "force_budget must be a real number"),
    (dict(statistic="max"), ValueError, "statistic must be 'peak'"),
    (dict(quantile=0.0), ValueError, r"quantile must lie in \(0, 1\]"),
    (dict(quantile=1.5), ValueError, r"quantile must lie in \(0, 1\]"),
    (dict(rtol=1.0), ValueError, r"rtol must lie in \(0, 1\)"),
    (dict(bounds=(1.0, 0.1)), ValueError, "bounds must be increasing"),
    (dict(bounds=(0.0, 1.0)), ValueError, r"bounds\[0\] must be finite and positive"),
    (dict(bounds=1.0), TypeError, "bounds must be a pair"),
    (dict(weights={"R1": 1.0}), ValueError, "weights must not give R1"),
    (dict(weights={"Q": 1.0}), ValueError, "'Q', which is not an argument of mimsc"),
    (dict(weights=[1.0]), TypeError, "weights must be a mapping"),
    (dict(options={"force_limit": 1e5}), ValueError, "tune applies no saturation"),
    (dict(max_evaluations=1), ValueError, "max_evaluations must be at least 2"),
])
def test_bad_arguments_are_refused_before_any_run(six, kwargs, error, match):
    args = dict(kind="mimsc", force_budget=1e4, motions=[]) | kwargs
    kind = args.pop("kind")
    with pytest.raises(error, match=match):
        modalctl.tune(six, kind, **args)


# The bisection on its own, on force laws known in closed form, so that its
# invariants are checked over many budgets without running a study.

@settings(max_examples=60, deadline=None)
@given(power=st.floats(0.5, 3.0), scale=st.floats(1e2, 1e8),
       budget_exp=st.floats(-2.0, 2.0), rtol=st.sampled_from([1e-2, 1e-3, 1e-6]),
       start=st.floats(1e-3, 1e3))
def test_bisection_meets_any_budget_of_a_decreasing_power_law(power, scale, budget_exp,
                                                              rtol, start):
    def law(ws):
        return [scale * w ** -power for w in ws]
    budget = scale * 10.0 ** budget_exp
    search = _Search(law, budget, rtol, "R", "peak force")
    lo, hi, done = search.automatic(start)
    weight, converged = (lo, True) if done else search.bisect(lo, hi, 200)
    assert converged
    f = law([weight])[0]
    assert budget * (1 - rtol) <= f <= budget
    assert search.points[weight] == f
    # evaluations after the bracket: about log2(decade / (rtol / power))
    assert len(search.points) <= 12 + math.log2(math.log(10) * power / rtol) + 2


def test_a_jump_across_the_budget_warns_and_is_not_converged():
    def step(ws):
        return [1e5 if w < 1.0 else 1e3 for w in ws]
    search = _Search(step, 1e4, 1e-3, "R", "peak force")
    with pytest.warns(modalctl.MonotonicityWarning, match="jumps from 100000 N to 1000 N"):
        weight, converged = search.bisect(0.1, 10.0, 200)
    assert not converged and 1.0 <= weight < 1.0 + 1e-5


# -- tradeoff ------------------------------------------------------------------

def test_tradeoff_rows_are_the_statistics_of_the_runs(six):
    motions = suite(2)
    df = modalctl.tradeoff(six, ["imsc", "mimsc"], {"imsc": [1.0, 10.0],
                                                    "mimsc": [0.1]}, motions)
    assert df[["kind", "weight"]].values.tolist() == [["imsc", 1.0], ["imsc", 10.0],
                                                      ["mimsc", 0.1]]
    for col in ("design", "runs", "errors", "force", "peak_force", "rms_force",
                "peak_drift", "peak_roof_displacement", "rms_roof_displacement",
                "peak_roof_acceleration", "reduction_peak_drift", "unstable_fraction"):
        assert col in df.columns
    assert df.attrs["statistic"] == "peak" and df.attrs["quantile"] is None
    c = modalctl.imsc(six, 1, [57.2, 1.0], 10.0)
    peaks = forces(six, c, motions)[:, 0]
    assert df.loc[1, "force"] == pytest.approx(np.mean(peaks), rel=1e-10)
    assert df.loc[1, "runs"] == 2 and df.loc[1, "errors"] == 0
    assert df.loc[0, "force"] > df.loc[1, "force"]           # more control, more force
    assert (df["unstable_fraction"] == 0).all()


def test_tradeoff_counts_every_motion_and_sample(six):
    u = modalctl.uncertainty(stiffness=0.1, samples=2, seed=0)
    df = modalctl.tradeoff(six, "mimsc", [0.1], suite(2, 1.0), uncertainty=u)
    assert df.loc[0, "runs"] == 4 and df.loc[0, "errors"] == 0


def test_tradeoff_with_a_quantile_of_rms_forces(six):
    motions = suite(2)
    df = modalctl.tradeoff(six, "mimsc", [0.1], motions, statistic="rms", quantile=1.0,
                           design_weights={"mimsc": {"modes": 2}})
    c = modalctl.mimsc(six, 2, 1e5, 1e5, 0.1)
    assert df.loc[0, "force"] == pytest.approx(forces(six, c, motions)[:, 1].max(),
                                               rel=1e-10)
    assert df.loc[0, "force"] == df.loc[0, "rms_force"]


@pytest.mark.parametrize("args, kwargs, error, match", [
    (("lqr", [1.0]), {}, ValueError, "kind must be"),
    (([], [1.0]), {}, ValueError, "at least one"),
    ((["imsc", "imsc"], [1.0]), {}, ValueError, "must not repeat"),
    (("imsc", []), {}, TypeError, "non-empty sequence"),
    (("imsc", [1.0, -1.0]), {}, ValueError, "must be finite and positive"),
    ((["imsc", "mimsc"], {"imsc": [1.0]}), {}, ValueError, "no sweep for kind 'mimsc'"),
    (("imsc", [1.0]), dict(quantile=2.0), ValueError, r"quantile must lie in \[0, 1\]"),
    (("imsc", [1.0]), dict(design_weights={"mimsc": {}}), ValueError,
     "not among kinds"),
    (("imsc", [1.0]), dict(design_weights={"imsc": {"R": 1.0}}), ValueError,
     "must not give R"),
])
def test_tradeoff_refuses_bad_arguments(six, args, kwargs, error, match):
    with pytest.raises(error, match=match):
        modalctl.tradeoff(six, args[0], args[1], suite(1, 1.0), **kwargs)


# -- instability sweep ---------------------------------------------------------------

def test_instability_sweep_adds_the_cov_column(six, example2):
    motions = suite(1, 1.0)
    df = modalctl.instability_sweep(six, {"MIMSC": example2}, motions, [0.0, 0.2],
                                    samples=2, seed=3)
    assert sorted(set(df["cov"])) == [0.0, 0.2]
    assert df.attrs["covs"] == [0.0, 0.2]
    rows = df[(df["cov"] == 0.2) & (df["design"] == "MIMSC")]
    assert sorted(rows["sample"]) == [0, 1]
    assert (rows["cov_stiffness"] == 0.2).all()
    cp = modalctl.plot_instability_rate(df, ax=__import__(
        "matplotlib.figure", fromlist=["Figure"]).Figure().add_subplot())
    assert list(cp.lines[0, 0][0].get_xdata()) == [0.0, 20.0]


@pytest.mark.parametrize("covs, kwargs, error, match", [
    ([0.1], dict(kind="damping"), ValueError, "kind must be one of"),
    ([], {}, ValueError, "at least one"),
    ([-0.1], {}, ValueError, "finite and >= 0"),
    (0.1, {}, TypeError, "covs must be a sequence"),
])
def test_instability_sweep_refuses_bad_arguments(six, example2, covs, kwargs, error,
                                                 match):
    with pytest.raises(error, match=match):
        modalctl.instability_sweep(six, {"MIMSC": example2}, suite(1, 1.0), covs,
                                   **kwargs)
