"""The benchmark report sections are formatted from their results (no timing here)."""

import numpy as np

import benchmarks


def _result():
    Row = benchmarks.Row
    rows = [Row(200, "build", 0.5, 2.0, 120.0, 480.0),
            Row(200, "simulate (2000 steps)", 2.5, 4.9, 39.0, 218.0, agreement=2.4e-7),
            Row(200, "build + simulate", 1.0, 6.0, 160.0, 480.0, agreement=2.4e-7)]
    return dict(n=200, R=10, core=40, sensors=("a[39]", "a[199]"), outputs=["z[199]", "y[0]"],
                rows=rows, coupling="triangular (upstream)", generic_states=1620,
                pade_order=5, same_noise=True)


def test_loop_sections_are_markdown_with_their_table_and_targets():
    machine = {"date": "2026-12-15T00:00:00", "load average (start)": "0 0 0"}
    for fun, title, targets in ((benchmarks.output_feedback_markdown, benchmarks.OF_SECTION,
                                 benchmarks.OF_TARGETS),
                                (benchmarks.implemented_markdown, benchmarks.IMPL_SECTION,
                                 benchmarks.IMPL_TARGETS)):
        text = fun(_result(), machine)
        assert isinstance(text, str) and text.startswith(title)
        assert "| 200 | build + simulate | " in text and "| 160x | 2.4e-07 |" in text
        met = "met" if 2.4e-7 <= targets["agreement"] else "NOT met"
        assert f"agreement 2.4e-07 (needs <= {targets['agreement']:g}: {met})." in text


def test_implemented_section_lists_the_checks_beside_the_target():
    result = dict(_result(), n=1000, m=10, same_model_agreement=3e-10, simulate_vs_pade=0.0,
                  refined=dict(generic=5e-8, modal=1e-13, refined_agreement=4e-8),
                  layouts_agreement=2e-9,
                  floors={100: dict(modal=(0.1, 0.5, 0.6), generic=(4.0, 5.0), states=820,
                                    agreement=3e-8,
                                    refined=dict(generic=2e-8, modal=3e-14,
                                                 refined_agreement=3e-8))})
    text = benchmarks.implemented_markdown(result, {})
    assert "10 modal actuator groups (D = M Phi_R" in text
    assert "own realisation (`loop.to_statespace()`, every mode kept): 3.0e-10." in text
    assert "the generic result moves by 5.0e-08, the modal route's by 1.0e-13" in text
    assert "both by the modal route: 2.0e-09." in text
    assert "every-floor layout (m = n = 100)" in text and "ratio 15x, agreement 3.0e-08" in text
    assert "(record step halved: the generic result moves by 2.0e-08" in text


def test_implemented_pade_keywords_follow_the_loop_signature():
    from benchmarks.implemented import _pade_kw

    class WithOption:
        def time_response(self, t, inputs, outputs=None, *, exact_delay=True):
            return None

    class Without:
        def time_response(self, t, inputs, outputs=None):
            return None

    assert _pade_kw(WithOption()) == {"exact_delay": False}
    assert _pade_kw(Without()) == {}


def test_implemented_actuator_groups_allocate_the_controlled_modes_exactly():
    # D = M Phi_R: MIMSC's allocation is the identity (no control spillover),
    # the property that makes it the every-floor loop with R channels
    import modalctl as mc
    from benchmarks.implemented import _structure

    b = _structure(12, "groups")
    c = mc.mimsc(b, 6, 1e5, 1e5, 0.1)
    assert b.m == 6
    np.testing.assert_allclose(c.P, np.eye(6), atol=1e-10)
    assert c.spillover_index < 1e-10
    assert _structure(12, "floors").m == 12


def test_chain_smoke_and_section():
    # a tiny chain (seconds): the same code path as the 20,000-DOF benchmark
    from benchmarks import chain
    result = chain.chain(n=30, duration=0.5, log=lambda *_: None)
    assert result["loop"] == "ModalSaturatedLoop" and result["stable"]
    assert abs(result["T1"] - chain.PERIOD) < 1e-9
    assert result["time_saturated"].shape == (3,) and result["time_saturated"].max() > 0
    assert result["total"] == sum(result["times"].values())
    text = chain.chain_markdown(result, {"date": "2026-12-15T00:00:00"})
    assert text.startswith(chain.CHAIN_SECTION) and "| **build + simulate** |" in text


def test_saturated_section_is_markdown_with_its_targets():
    result = dict(n=200, R=3, actuators="every floor", sensors=("a[49]", "a[199]"),
                  F=2.5e6, states=606, time_saturated=np.array([0.0, 1.8]),
                  duration=5.0, steps=500, build=0.7, simulate=4.0, dense_build=0.8,
                  dense_simulate=4.5, loop="ModalSaturatedLoop", n_modes=200,
                  substeps=4, generic={"Radau": (800.0, 3.8e-5, True, 3.9e-5)},
                  same_noise=True, outputs=["z[199]", "drift[0]", "u[0]"], rtol=1e-6,
                  fraction=0.5)
    text = benchmarks.saturated_markdown(result, {"date": "2026-12-15T00:00:00"})
    assert text.startswith(benchmarks.SAT_SECTION)
    assert "| Radau | 800.00 s | 4.00 s | 200x | 3.8e-05 |" in text and "| yes |" in text


def test_the_studies_section_is_markdown_with_its_tables_and_targets():
    from benchmarks import studies
    result = {"table1": {"runs": 3000, "motions": 1000, "study": 1.5, "loop": 150.0,
                         "loop_runs": 3000, "loop_measured": 150.0, "ratio": 100.0,
                         "agreement": 1e-12, "mean_reduction": {"IMSC": 0.2, "MIMSC": 0.3}},
              "throughput": [{"n": 6, "route": "StateSpaceLoop", "batch": 256, "loops": 32,
                              "generic_runs": 32, "batched": 2000.0, "simulate": 100.0,
                              "forced_response": 50.0, "agreement": 1e-13,
                              "agreement_simulate": 0.0}],
              "scaling": {"runs": 100, "times": {1: 30.0, 2: 16.0}, "speedup": 1.875,
                          "same": True},
              "large": {"n": 20000, "runs": 200, "motions": 20, "samples": 10, "workers": 2,
                        "duration": 10.0, "design": 3.0, "time": 100.0,
                        "rss": [2 ** 30, 2 ** 31], "cpu": [150.0, 160.0], "load": [1.5, 2.5],
                        "agreement": 2e-14, "batch_size": 20, "memory_limit": "6GB",
                        "errors": 0, "stable": True}}
    text = studies.markdown(result, {"date": "2026-12-15T00:00:00",
                                     "load average (start)": "0 0 0"})
    assert text.startswith(studies.SECTION)
    assert "| 3000 | 1.50 s | 150.0 s | 100x | 1.0e-12 |" in text
    assert "under 2 s (met), at least 50x (met; aim 100x)" in text
    assert "| 6 | StateSpaceLoop | 2000.0 | 100.0 | 50 | 20.0x | 40x | 0.0e+00, 1.0e-13 |" \
        in text
    assert "speed-up 1.88x (target >= 1.6x: met)" in text and "are equal" in text
    assert "1024, 2048 MiB" in text and "CPU per worker 150, 160 s" in text
    assert "load average 1.5-2.5 during the run" in text and "to 2.0e-14" in text
    assert "20 motions per task" in text and "**100.0 s** wall" in text


def test_the_table_1_benchmark_runs_on_a_few_motions():
    """A smoke run (seconds): the study agrees with the forced_response loop."""
    from benchmarks import studies
    r = studies.table1(runs=2, loop_runs=1, duration=2.0, log=lambda s: None)
    assert r["runs"] == 6 and r["loop_runs"] == 3
    assert r["agreement"] < 1e-8
