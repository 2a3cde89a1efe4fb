"""Record suites: strict folder reading, labels, scaling, synthetic suites."""

import os
import shutil
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import modalctl as mc

PEER = ("PEER NGA STRONG MOTION DATABASE RECORD\nTest event, test station\n"
        "ACCELERATION TIME HISTORY IN UNITS OF G\nNPTS=    4, DT=   .0100 SEC\n"
        "  .1000000E-01  .2000000E-01 -.1000000E-01  .0000000E+00\n")


@pytest.fixture
def folder(tmp_path, records_dir):
    """The shared records, a README, a subfolder, a link, mixed-case extensions."""
    d = tmp_path / "suite"
    d.mkdir()
    shutil.copy(records_dir / "RRS228.AT2", d / "RRS228.AT2")
    shutil.copy(records_dir / "2516b_a.smc", d / "2516B_A.SMC")
    (d / "small.at2").write_text(PEER)
    (d / "README.md").write_text("# records\n")
    (d / "notes.TXT").write_text("0.0\n0.1\n")
    (d / "sub").mkdir()
    shutil.copy(records_dir / "NIS090.AT2", d / "sub" / "NIS090.AT2")
    os.symlink(records_dir / "NIS090.AT2", d / "link.AT2")
    (d / "._RRS228.AT2").write_bytes(b"\x00\x05\x16\x07")   # macOS metadata
    return d


def test_folder_is_read_strictly(folder):
    suite = mc.record_suite(folder)
    assert suite.labels == ("2516B_A", "RRS228", "small")     # sorted by file name
    assert len(suite) == 3 and all(isinstance(m, mc.GroundMotion) for m in suite)
    assert suite.sources == tuple(str(folder / n) for n in ("2516B_A.SMC", "RRS228.AT2",
                                                             "small.at2"))
    reasons = {os.path.basename(f): r for f, r in suite.skipped}
    assert set(reasons) == {"README.md", "notes.TXT", "sub", "link.AT2", "._RRS228.AT2"}
    assert reasons["._RRS228.AT2"] == "a hidden file"
    assert "not a record file" in reasons["README.md"]
    assert "units=" in reasons["notes.TXT"]
    assert "subfolders are not read" in reasons["sub"]
    assert "symbolic link (not followed)" in reasons["link.AT2"]
    np.testing.assert_array_equal(suite.scale_factors, 1.0)
    assert suite[1] == mc.read_record(folder / "RRS228.AT2")


def test_text_records_with_units(folder):
    suite = mc.record_suite(folder, units="m/s2", dt=0.01)
    assert "notes" in suite.labels
    assert suite[suite.labels.index("notes")].acceleration.tolist() == [0.0, 0.1]


def test_a_corrupt_record_names_the_file(folder):
    (folder / "bad.AT2").write_text(PEER.replace("-.1000000E-01", "-.1000000E-0"))
    with pytest.raises(mc.RecordFormatError, match=r"bad\.AT2, line 5"):
        mc.record_suite(folder)


def test_a_list_of_paths(folder, records_dir):
    suite = mc.record_suite([records_dir / "RRS228.AT2", folder / "RRS228.AT2",
                             str(folder / "small.at2")])
    # the given order; equal stems get the file name, then a number
    assert suite.labels == ("RRS228.AT2", "RRS228.AT2#2", "small")
    assert mc.record_suite(folder / "small.at2").labels == ("small",)


@pytest.mark.parametrize("name, match", [
    ("README.md", r"README\.md: not a record file: the extension '\.md'"),
    ("link.AT2", r"link\.AT2: a symbolic link; record_suite does not follow links"),
    ("sub", r"sub: a directory, not a regular file"),
    ("notes.TXT", r"notes\.TXT: a text record needs units="),
])
def test_a_listed_path_that_is_not_a_record(folder, name, match):
    with pytest.raises(ValueError, match=match):
        mc.record_suite([folder / "small.at2", folder / name])


def test_missing_and_empty(tmp_path):
    with pytest.raises(FileNotFoundError):
        mc.record_suite(tmp_path / "nowhere")
    (tmp_path / "README").write_text("x")
    with pytest.raises(ValueError, match=r"no record files .*1 entries skipped"):
        mc.record_suite(tmp_path)
    with pytest.raises(ValueError, match="list of record files is empty"):
        mc.record_suite([])
    with pytest.raises(TypeError, match="record_suite needs a folder"):
        mc.record_suite(3)


def test_count_is_bounded(tmp_path, monkeypatch):
    # internal: MAX_SUITE_FILES lowered so that the bound is reached with 3 files
    import modalctl.excitation.suite as suite_module
    monkeypatch.setattr(suite_module, "MAX_SUITE_FILES", 2)
    for i in range(3):
        (tmp_path / f"r{i}.AT2").write_text(PEER)
    with pytest.raises(ValueError, match="more than MAX_SUITE_FILES = 2 entries"):
        mc.record_suite(tmp_path)


def test_size_is_bounded(tmp_path, monkeypatch):
    # internal: MAX_SUITE_BYTES lowered below the size of two small records
    import modalctl.excitation.suite as suite_module
    monkeypatch.setattr(suite_module, "MAX_SUITE_BYTES", len(PEER) + 10)
    for i in range(2):
        (tmp_path / f"r{i}.AT2").write_text(PEER)
    with pytest.raises(ValueError, match="more than MAX_SUITE_BYTES"):
        mc.record_suite(tmp_path)


def test_scaling_to_pga(records_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("error")       # factors in [0.25, 4]: no warning
        suite = mc.record_suite([records_dir / "RRS228.AT2", records_dir / "NIS090.AT2"],
                                scale=("pga", 3.0))
    np.testing.assert_allclose([m.pga for m in suite], 3.0, rtol=1e-14)
    raw = [mc.read_record(records_dir / n) for n in ("RRS228.AT2", "NIS090.AT2")]
    np.testing.assert_allclose(suite.scale_factors, [3.0 / m.pga for m in raw], rtol=1e-15)
    np.testing.assert_array_equal(suite[0].acceleration,
                                  raw[0].scaled(suite.scale_factors[0]).acceleration)


def test_scaling_to_sa_warns_far_factors(records_dir):
    paths = [records_dir / "2516b_a.smc", records_dir / "RRS228.AT2"]
    with pytest.warns(mc.ScaleFactorWarning, match=r"outside \[0\.25, 4\].*2516b_a \(24\.4\)"):
        suite = mc.record_suite(paths, scale=("sa", 1.0, 3.0))
    sa = [mc.response_spectrum(m, 1.0).sa[0] for m in suite]
    np.testing.assert_allclose(sa, 3.0, rtol=1e-12)
    with pytest.warns(mc.ScaleFactorWarning):
        damped = mc.record_suite(paths, scale=("sa", 1.0, 3.0, 0.02))
    np.testing.assert_allclose(mc.response_spectrum(damped[1], 1.0, damping=0.02).sa, 3.0,
                               rtol=1e-12)
    assert "Sa(1 s, 2 %) = 3 m/s^2" in repr(damped)


@pytest.mark.parametrize("scale, error, match", [
    (("pga",), ValueError, r"scale must be None, \('pga', m/s\^2\)"),
    (("rms", 1.0), ValueError, "scale must be None"),
    ("pga", ValueError, "scale must be None"),
    (("pga", -1.0), ValueError, r"the target PGA must be finite and > 0 m/s\^2, got -1"),
    (("pga", "3"), TypeError, "the target PGA must be a real number"),
    (("sa", -1.0, 3.0), ValueError, "the scaling period must be finite and >= 0 s"),
    (("sa", 1.0, 3.0, 1.5), ValueError, r"damping of scale=\('sa', \.\.\.\) must be a ratio"),
])
def test_bad_scale(records_dir, scale, error, match):
    with pytest.raises(error, match=match):
        mc.record_suite(records_dir / "RRS228.AT2", scale=scale)


def test_all_zero_motion_cannot_be_scaled(tmp_path):
    zero = PEER.replace(".1000000E-01", ".0000000E+00").replace(".2000000E-01", ".0000000E+00")
    (tmp_path / "zero.AT2").write_text(zero)
    with pytest.raises(ValueError, match="zero: cannot scale a motion whose PGA is 0"):
        mc.record_suite(tmp_path, scale=("pga", 1.0))


def test_suite_object():
    s = mc.synthetic_suite("near_fault", 7, seed=5, duration=4.0, dt=0.02)
    assert isinstance(s, mc.RecordSuite) and len(s) == 7
    assert s[-1] is s.motions[6] and list(s) == list(s.motions)
    part = s[2:4]
    assert isinstance(part, mc.RecordSuite) and part.labels == s.labels[2:4]
    with pytest.raises(AttributeError, match="frozen"):
        s.labels = ()
    with pytest.raises(ValueError):
        s.scale_factors[0] = 2.0
    assert repr(s).startswith("RecordSuite(7 motions: 'near_fault-seed5-k0'") and \
        "(2 more)" in repr(s)
    page = s._repr_html_()
    assert page.count("<tr>") == 8 and "near_fault-seed5-k6" in page


def test_pickles(folder):
    # studies ship suites to worker processes
    import pickle
    with pytest.warns(mc.ScaleFactorWarning):
        suite = mc.record_suite(folder, scale=("pga", 2.0))
    back = pickle.loads(pickle.dumps(suite))
    assert back.fingerprint() == suite.fingerprint()
    assert (back.labels, back.skipped, back.sources, back.scale) == \
        (suite.labels, suite.skipped, suite.sources, suite.scale)
    np.testing.assert_array_equal(back.scale_factors, suite.scale_factors)


def test_html_escapes_and_lists_skipped(folder):
    suite = mc.record_suite(folder)
    page = suite._repr_html_()
    assert "Skipped:" in page and "README.md" in page
    odd = mc.RecordSuite([mc.GroundMotion(0.01, [0.0, 1.0])], labels=["<b>x</b>"])
    assert "&lt;b&gt;x&lt;/b&gt;" in odd._repr_html_() and "<b>x" not in odd._repr_html_()


def test_direct_construction_checks():
    gm = mc.GroundMotion(0.01, [0.0, 1.0], name="a")
    assert mc.RecordSuite([gm, gm]).labels == ("a", "a#2")
    with pytest.raises(ValueError, match=r"labels must be unique: labels\[0\] and labels\[1\]"):
        mc.RecordSuite([gm, gm], labels=["x", "x"])
    with pytest.raises(TypeError, match=r"motions\[1\] must be a GroundMotion"):
        mc.RecordSuite([gm, np.zeros(3)])
    with pytest.raises(ValueError, match="at least one ground motion"):
        mc.RecordSuite([])
    with pytest.raises(ValueError, match=r"scale_factors must have one entry per motion \(1\)"):
        mc.RecordSuite([gm], scale_factors=[1.0, 2.0])


def test_fingerprint():
    a = mc.synthetic_suite("near_fault", 2, seed=1, duration=4.0, dt=0.02)
    b = mc.synthetic_suite("near_fault", 2, seed=1, duration=4.0, dt=0.02)
    assert a.fingerprint() == b.fingerprint() and len(a.fingerprint()) == 64
    assert a.fingerprint() != mc.synthetic_suite("near_fault", 2, seed=2, duration=4.0,
                                                 dt=0.02).fingerprint()
    with pytest.warns(mc.ScaleFactorWarning):
        scaled = mc.synthetic_suite("near_fault", 2, seed=1, duration=4.0, dt=0.02,
                                    scale=("pga", 0.5))
    assert scaled.fingerprint() != a.fingerprint()
    relabelled = mc.RecordSuite(a.motions, labels=["x", "y"])
    assert relabelled.fingerprint() != a.fingerprint()


@settings(max_examples=10, deadline=None)
@given(count=st.integers(1, 6), seed=st.integers(0, 2 ** 32))
def test_motion_k_does_not_depend_on_count(count, seed):
    small = mc.synthetic_suite("kanai_tajimi", count, seed=seed, duration=2.0, dt=0.02,
                               S0=0.01)
    large = mc.synthetic_suite("kanai_tajimi", count + 3, seed=seed, duration=2.0, dt=0.02,
                               S0=0.01)
    for k in range(count):
        np.testing.assert_array_equal(small[k].acceleration, large[k].acceleration)
        assert small.labels[k] == large.labels[k] == f"kanai_tajimi-seed{seed}-k{k}"


def test_synthetic_kinds_use_their_generators():
    wn = mc.synthetic_suite("white_noise", 2, seed=3, duration=5.0, dt=0.01, S0=0.0159,
                            f_max=10.0)
    ref = mc.band_limited_white_noise(0.0159, 10.0, 5.0, 0.01,
                                      seed=np.random.SeedSequence(3, spawn_key=(1,)))
    np.testing.assert_array_equal(wn[1].acceleration, ref.acceleration)
    assert wn[1].name == "white_noise-seed3-k1"
    assert "seed=SeedSequence(3, spawn_key=(1,))" in wn.sources[1]
    assert not np.array_equal(wn[0].acceleration, wn[1].acceleration)
    nf = mc.synthetic_suite("near_fault", 1, seed=0, duration=6.0, dt=0.01, pga=2.0)
    assert nf[0].pga == pytest.approx(2.0, rel=1e-14)
    kt = mc.synthetic_suite("kanai_tajimi", 1, seed=0, duration=6.0, dt=0.01, S0=0.01,
                            envelope=(1.0, 2.0, 0.5))
    assert kt[0].acceleration[0] == 0.0                  # the envelope starts at 0


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(kind="pink"), ValueError, "kind must be one of 'white_noise', 'kanai_tajimi', "
                                    "'near_fault', got 'pink'"),
    (dict(kind=1), TypeError, "kind must be a str"),
    (dict(count=0), ValueError, r"count must be in 1\.\.10000"),
    (dict(count=2.0), TypeError, "count must be an int"),
    (dict(seed=-1), ValueError, "seed must be a non-negative int, got -1"),
    (dict(seed=1.5), TypeError, "seed must be a non-negative int"),
    (dict(S0=None, f_max=None), TypeError,
     r"synthetic_suite\('white_noise'\) needs S0 and f_max"),
    (dict(foo=1), TypeError, r"unknown parameter 'foo'; band_limited_white_noise takes S0, "
                             r"f_max, f_min"),
    (dict(dt=-0.01), ValueError, "dt must be positive"),
])
def test_synthetic_bad_input(kwargs, error, match):
    args = dict(kind="white_noise", count=2, seed=0, duration=2.0, dt=0.01, S0=0.01,
                f_max=10.0)
    args.update(kwargs)
    args = {key: value for key, value in args.items() if value is not None}
    with pytest.raises(error, match=match):
        mc.synthetic_suite(args.pop("kind"), args.pop("count"), **args)
