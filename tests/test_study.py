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
    assert not np.signbit(unc["peak_force"]).any() and (unc["peak_force"] == 0).all()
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


class _Scaled:
    """A duck-typed uncertainty (until modalctl.uncertainty is merged): sample k
    scales the stiffness by 1 + 0.1 k."""

    samples = 2
    cov = (0.0, 0.1)

    def sample(self, structure, k):
        return modalctl.Structure(structure.M, structure.K * (1 + 0.1 * k),
                                  damping=modalctl.modal_damping(0.02), D=structure.D)

    def fingerprint(self):
        return "scaled-0.1"


def test_structure_samples_and_remade_designs(case):
    b, designs, gms = case
    unc = _Scaled()
    df = modalctl.study(b, {"fixed": designs["MIMSC"], "remade": _mimsc}, gms[:2],
                        uncertainty=unc)
    assert len(df) == 3 * 2 * 2
    assert list(df.columns[4:6]) == ["cov_mass", "cov_stiffness"]
    assert sorted(set(df["sample"])) == [0, 1]
    s1 = unc.sample(b, 1)
    remade = df[(df.design == "remade") & (df["sample"] == 1)]
    assert (remade["spillover_index"] == _mimsc(s1).spillover_index).all()
    for row in df[df["sample"] == 1].itertuples():
        c = {"fixed": designs["MIMSC"], "remade": _mimsc(s1)}.get(row.design)
        r = modalctl.simulate(modalctl.closed_loop(s1, c), gms[row.motion_index])
        for key, value in _expected(r).items():
            assert abs(getattr(row, key) - value) <= 1e-10 * max(abs(value), 1e-300)


def test_threads_give_the_synchronous_frame(case):
    b, designs, gms = case
    ref = modalctl.study(b, designs, gms, scheduler="synchronous", batch_size=1)
    threadpoolctl = pytest.importorskip("threadpoolctl")
    before = [p["num_threads"] for p in threadpoolctl.threadpool_info()]
    df = modalctl.study(b, designs, gms, scheduler="threads", batch_size=1)
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert df.attrs == ref.attrs
    # BLAS limits are restored (no process-wide change survives the study)
    assert [p["num_threads"] for p in threadpoolctl.threadpool_info()] == before


@pytest.mark.cluster
def test_processes_and_a_local_cluster_give_the_synchronous_frame(case):
    # The one slow test (worker processes start and import modalctl).
    distributed = pytest.importorskip("distributed")
    b, designs, gms = case
    ref = modalctl.study(b, designs, gms[:2], batch_size=1)
    df = modalctl.study(b, designs, gms[:2], batch_size=1, scheduler="processes")
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        df = modalctl.study(b, designs, gms[:2], batch_size=1, scheduler=client)
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert df.attrs == ref.attrs


_INTERRUPT = {"armed": False, "calls": 0}


def _interrupting(structure):
    """A design function interrupted (Ctrl-C) at its second call when armed."""
    _INTERRUPT["calls"] += 1
    if _INTERRUPT["armed"] and _INTERRUPT["calls"] == 2:
        raise KeyboardInterrupt
    return modalctl.mimsc(structure, 1, 1e5, 1e5, 0.1)


def test_an_interrupted_study_resumes_to_the_same_frame(case, tmp_path):
    b, designs, gms = case
    full = {"MIMSC": designs["MIMSC"], "late": _interrupting}
    _INTERRUPT["armed"] = True
    with pytest.raises(KeyboardInterrupt):
        modalctl.study(b, full, gms, out=tmp_path, batch_size=1)
    folder, = tmp_path.glob(".modalctl-study-*")
    parts = sorted(p.name for p in folder.glob("part-*.parquet"))
    # at least the task before the interruption is kept, not the interrupted one
    assert 1 <= len(parts) < 9 and not list(folder.glob(".tmp-*"))
    _INTERRUPT["armed"] = False
    resumed = modalctl.study(b, full, gms, out=tmp_path, batch_size=1)
    assert len(list(folder.glob("part-*.parquet"))) == 9
    fresh = modalctl.study(b, full, gms, batch_size=1)
    pd.testing.assert_frame_equal(resumed, fresh, check_exact=True)
    # deleted parts are run again; resume=False runs everything
    for p in list(folder.glob("part-001-*"))[:2]:
        p.unlink()
    again = modalctl.study(b, full, gms, out=tmp_path, batch_size=1)
    pd.testing.assert_frame_equal(again, fresh, check_exact=True)
    rerun = modalctl.study(b, full, gms, out=tmp_path, batch_size=1, resume=False)
    pd.testing.assert_frame_equal(rerun, fresh, check_exact=True)


def test_a_changed_input_changes_the_fingerprint(case, tmp_path):
    b, designs, gms = case
    a = modalctl.study(b, designs, gms[:1], out=tmp_path)
    c = modalctl.study(b, designs, gms[:1], out=tmp_path, roof=4)
    with modalctl.config.override(spillover_warning_index=0.5):
        d = modalctl.study(b, designs, gms[:1], out=tmp_path)
    assert len({a.attrs["fingerprint"], c.attrs["fingerprint"], d.attrs["fingerprint"]}) == 3
    assert d.attrs["config"]["spillover_warning_index"] == 0.5
    assert len(list(tmp_path.glob(".modalctl-study-*"))) == 3


def test_publish_study_writes_parquet_and_csv_with_the_attrs(case, tmp_path):
    b, designs, gms = case
    df = modalctl.study(b, designs, gms[:1], out=tmp_path)
    written = modalctl.publish_study(df, tmp_path)
    assert [p.name for p in written] == ["study.parquet", "study.csv"]
    back = pd.read_parquet(tmp_path / "study.parquet")
    pd.testing.assert_frame_equal(back, df, check_exact=True)
    assert back.attrs["fingerprint"] == df.attrs["fingerprint"]
    assert (tmp_path / ".modalctl-manifest.json").exists()
    # a second publication replaces the files modalctl wrote; the parts stay
    modalctl.publish_study(df.head(1), tmp_path)
    assert len(pd.read_csv(tmp_path / "study.csv")) == 1
    assert list(tmp_path.glob(".modalctl-study-*/part-*.parquet"))


class _Suite(list):
    """A duck-typed RecordSuite (until modalctl.record_suite is merged)."""

    labels = ("first", "second")
    scale_factors = np.array([0.5, 2.0])


def test_suite_labels_and_scale_factors_and_the_modal_route(case):
    b, designs, gms = case
    suite = _Suite([gms[0].scaled(0.5), gms[1].scaled(2.0)])
    df = modalctl.study(b, designs, suite, options={"method": "modal"}, roof=4)
    assert list(df["motion"][:2]) == ["first", "second"]
    assert list(df["scale_factor"][:2]) == [0.5, 2.0]
    np.testing.assert_allclose(df["pga"][:2], [suite[0].pga, suite[1].pga])
    for row in df.itertuples():
        loop = modalctl.closed_loop(b, designs.get(row.design), method="modal")
        r = modalctl.simulate(loop, suite[row.motion_index])
        for key, value in _expected(r, roof=4).items():
            assert abs(getattr(row, key) - value) <= 1e-10 * max(abs(value), 1e-300), key


def test_motions_of_different_grids_are_separate_tasks(case):
    b, designs, gms = case
    other = modalctl.band_limited_white_noise(0.0159, 10.0, 1.0, 0.005, seed=7)
    df = modalctl.study(b, {"MIMSC": designs["MIMSC"]}, [gms[0], other, gms[1]])
    assert list(df["motion_index"][:3]) == [0, 1, 2]
    r = modalctl.simulate(modalctl.closed_loop(b, designs["MIMSC"]), other)
    row = df[(df.design == "MIMSC") & (df.motion_index == 1)].iloc[0]
    assert abs(row.peak_drift - np.max(r.peak_of("drift"))) <= 1e-10 * row.peak_drift


def _fp(b, designs, gms, **kwargs):
    return modalctl.study(b, designs, gms, **kwargs).attrs["fingerprint"]


def test_a_model_over_the_dense_damping_limit_runs_without_forming_c():
    # the limit lowered (a config value, shipped to every task): a sparse
    # chain with modal damping whose C cannot be formed, as at 20,000 DOFs
    # (where the automatic route is the modal one, as chosen here)
    b = modalctl.shear_building(3.456e5, 3.405e8, n=30, sparse=True,
                                damping=modalctl.modal_damping(0.02))
    gm = modalctl.band_limited_white_noise(0.0159, 10.0, 1.0, 0.01, seed=0)
    with modalctl.config.override(dense_damping_limit=10):
        with pytest.raises(ValueError, match="damping matrix"):
            b.C
        df = modalctl.study(b, {"MIMSC": modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)}, [gm],
                            options={"method": "modal"})
        assert (df["error"] == "").all() and df["stable"].all()
        loop = modalctl.closed_loop(b, modalctl.mimsc(b, 2, 1e5, 1e5, 0.1),
                                    method="modal")
        r = modalctl.simulate(loop, gm)
    row = df[df.design == "MIMSC"].iloc[0]
    expected = _expected(r, roof=29)
    for key, value in expected.items():
        assert abs(getattr(row, key) - value) <= 1e-10 * max(abs(value), 1e-300), key


def test_the_fingerprint_hashes_the_damping_specification_and_sparse_matrices(case):
    _, _, gms = case
    gm = gms[:1]

    def chain(**kwargs):
        return modalctl.shear_building(3.456e5, 3.405e8, n=8, **kwargs)

    base = _fp(chain(damping=modalctl.modal_damping(0.02)), {"u": None}, gm)
    # a ratio that the damping's repr ("2 %") rounds away still counts
    assert _fp(chain(damping=modalctl.modal_damping(0.0200001)), {"u": None}, gm) != base
    assert _fp(chain(damping=modalctl.rayleigh_damping(0.02)), {"u": None}, gm) != base
    explicit = chain(damping=modalctl.modal_damping(0.02)).C
    assert _fp(chain(damping=np.array(explicit)), {"u": None}, gm) != base
    # sparse: the same matrices give the same fingerprint whatever their
    # storage (format, explicit zeros), and a changed entry another one
    chain_ = chain(damping=modalctl.modal_damping(0.02), sparse=True)

    def sparse(M, K):
        return modalctl.Structure(M, K, D=chain_.D, damping=modalctl.modal_damping(0.02))

    fp_sparse = _fp(sparse(chain_.M, chain_.K), {"u": None}, gm)
    K = chain_.K.tolil()
    K[0, 7] = 0.0                      # an explicit zero: the same matrix
    assert _fp(sparse(chain_.M.tocoo(), K.tocsc()), {"u": None}, gm) == fp_sparse
    K[0, 0] *= 1 + 1e-12
    assert _fp(sparse(chain_.M, K.tocsr()), {"u": None}, gm) != fp_sparse


def test_a_changed_config_value_changes_the_fingerprint(case):
    b, designs, gms = case
    base = _fp(b, {"u": None}, gms[:1])
    value = modalctl.config.get("verify_rtol")
    with modalctl.config.override(verify_rtol=2 * value):
        assert _fp(b, {"u": None}, gms[:1]) != base
    assert _fp(b, {"u": None}, gms[:1]) == base


def test_outputs_in_groups_give_the_same_rows(case, monkeypatch):
    # an internal on purpose: the group size is what a 20,000-DOF model
    # exercises (its drifts and forces simulated OUTPUT_CHUNK at a time);
    # here 14 outputs in groups of 4, with force limits (time saturated)
    b, designs, gms = case
    opts = modalctl.StudyOptions(force_limit=5e4, actuator=0.01)
    whole = modalctl.study(b, designs, gms, options=opts)
    monkeypatch.setattr(modalctl.analysis.study, "OUTPUT_CHUNK", 4)
    loop = opts.loop(b, designs["MIMSC"])
    groups = modalctl.analysis.study._output_groups(loop, 6, 5)
    assert [len(g) for g in groups] == [4, 4, 4, 2]
    grouped = modalctl.study(b, designs, gms, options=opts)
    assert (grouped["time_saturated"] > 0).any()
    pd.testing.assert_frame_equal(grouped, whole, check_exact=False, rtol=1e-12)
    _assert_rows_equal_simulate(grouped, b, designs, gms, options=opts)


def test_the_batch_partition_does_not_change_the_rows(case):
    # one run's rows, bit for bit, whatever the motions beside it in its task
    b, designs, gms = case
    ref = modalctl.study(b, designs, gms, batch_size=1)
    for size in (2, 3):
        df = modalctl.study(b, designs, gms, batch_size=size)
        pd.testing.assert_frame_equal(df, ref, check_exact=True)
