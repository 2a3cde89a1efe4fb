"""Saved designs (modalctl.persistence) and reproducibility.

Bad files (truncated, corrupted, edited, missing entries, wrong shapes,
newer formats) are covered row by row in tests/test_errors.py; this file
checks that good files round-trip bit for bit, that ``verify=True`` accepts
them and catches a design that does not reproduce, and that seeded results
are the same on every run.
"""

from __future__ import annotations

import json
import re
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sps
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import modalctl as mc
# internal: the archive format and its writer, to build saved files by hand
from modalctl.io.persistence import FORMAT_NAME, FORMAT_VERSION, _write_archive


# Fresh designs per call, for DESIGNS and the determinism test; the other tests
# take conftest's example2 (the same MIMSC design as six_mimsc).
def six_imsc():
    return mc.imsc(mc.examples.six_story(), 2, [57.2, 1.0], 2.0)


def six_mimsc():
    return mc.mimsc(mc.examples.six_story(), 1, 1e5, 1e5, 0.1)


def partial_mimsc():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        return mc.mimsc(mc.examples.six_story(actuators=[0, 3, 5]), [0, 1],
                        [1e5, 2e5], 1e5, 0.1, method="lqr")


def ucla_weighted_lqr():
    return mc.imsc(mc.examples.ucla_math_science(), 3, [[2.0, 0.5], [0.5, 1.0]],
                   [1.0, 2.0, 3.0], allocation="weighted",
                   weight=np.diag([1.0, 2.0, 3.0, 4.0, 5.0]), method="lqr")


def explicit_c_mass_normalized():
    M = np.diag([2.0e5, 1.5e5, 1.0e5])
    K = 1e8 * np.array([[3.0, -1.5, 0.0], [-1.5, 2.5, -1.0], [0.0, -1.0, 1.0]])
    C = 1e-3 * K + 0.05 * M
    s = mc.Structure(M, K, C=C, D=mc.interstory_actuators(3), r=[1.0, 1.0, 0.5],
                     dof_names=["ground floor", "first", "roof"],
                     actuator_names=["brace 1", "brace 2", "brace 3"], name="frame")
    return mc.imsc(s, [0, 2], [1.0, 1.0], 1e-6, allocation="mass",
                   normalization="mass")


def from_truncated_modal_model():
    b = mc.shear_building(np.linspace(3e5, 2e5, 8), np.linspace(4e8, 2e8, 8),
                          damping=mc.rayleigh_damping(0.02), actuators=[0, 4, 7])
    mm = mc.modal_analysis(b, 4, "max")
    return mc.imsc(mm, [0, 1], [1.0, 0.5], 1e-3)


def large_sparse():
    b = mc.shear_building(1e5, 1e8, n=2500, damping=mc.modal_damping(0.02),
                          actuators=[999, 1999, 2499])
    assert b.is_sparse
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        return mc.mimsc(b, [0, 1], 1e5, 1e5, 0.1)


DESIGNS = {f.__name__: f for f in (six_imsc, six_mimsc, partial_mimsc,
                                   ucla_weighted_lqr, explicit_c_mass_normalized,
                                   from_truncated_modal_model, large_sparse)}


def same_matrix(a, b) -> bool:
    if sps.issparse(a) or sps.issparse(b):
        return (sps.issparse(a) and sps.issparse(b) and a.shape == b.shape
                and np.array_equal(a.toarray(), b.toarray()))
    return np.array_equal(a, b) and np.asarray(a).dtype == np.asarray(b).dtype


def assert_identical(c, c2):
    s, s2 = c.structure, c2.structure
    for name in ("M", "K", "D", "r"):
        assert same_matrix(getattr(s, name), getattr(s2, name)), f"structure.{name}"
    # the explicit C (a damping specification's C would need all n modes)
    assert (s.C_given is None and s2.C_given is None) or \
        same_matrix(s.C_given, s2.C_given)
    assert (s.dof_names, s.actuator_names, s.name) == \
        (s2.dof_names, s2.actuator_names, s2.name)
    assert repr(s.damping) == repr(s2.damping)
    mm, mm2 = c.modal_model, c2.modal_model
    for name in ("omega", "xi", "Phi", "m_star", "k_star", "c_star", "C_modal",
                 "participation", "effective_mass"):
        assert np.array_equal(getattr(mm, name), getattr(mm2, name)), f"modal.{name}"
    assert mm.normalization == mm2.normalization
    assert mm.damping_coupling == mm2.damping_coupling
    for name in ("g1", "g2", "P", "Q", "R", "G1", "G2", "modal_filter"):
        assert np.array_equal(getattr(c, name), getattr(c2, name)), name
    for name in ("s", "d"):
        a, b = getattr(c, name), getattr(c2, name)
        assert (a is None and b is None) or np.array_equal(a, b), name
    assert (c.kind, c.modes, c.design) == (c2.kind, c2.modes, c2.design)
    assert c.spillover_index == c2.spillover_index
    assert c.riccati_residual == c2.riccati_residual
    assert np.array_equal(c.closed_loop_poles, c2.closed_loop_poles)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_round_trip_is_bit_for_bit(name, tmp_path):
    c = DESIGNS[name]()
    path = mc.save_controller(c, tmp_path / "design.npz")
    assert path == tmp_path / "design.npz" and path.is_file()
    c2 = mc.load_controller(path)
    assert_identical(c, c2)
    # the loaded design saves to the same arrays again
    mc.save_controller(c2, tmp_path / "again.npz")
    with np.load(path) as a, np.load(tmp_path / "again.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for key in a.files:
            if key != "meta":  # meta holds the same content; compare parsed
                assert np.array_equal(a[key], b[key]), key
        assert json.loads(str(a["meta"])) == json.loads(str(b["meta"]))


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_verify_accepts_a_good_file(name, tmp_path):
    c = DESIGNS[name]()
    c2 = mc.load_controller(mc.save_controller(c, tmp_path / "d.npz"), verify=True)
    assert np.array_equal(c.g1, c2.g1)


def test_physical_gain_and_closed_loop_survive(tmp_path, example2):
    c = example2
    c2 = mc.load_controller(mc.save_controller(c, tmp_path / "d.npz"))
    assert np.array_equal(c.K, c2.K)
    A = np.asarray(mc.closed_loop(c.structure, c).A)
    A2 = np.asarray(mc.closed_loop(c2.structure, c2).A)
    assert np.array_equal(A, A2)
    # the paper's Example 2 value, recomputed on the reloaded design
    assert c2.s[0] == pytest.approx(8730.37, rel=1e-6), \
        f"s1 = {c2.s[0]:.6g}, expected 8730.37 (paper 8.725e3)"


def test_archive_is_open_and_unpickled(tmp_path, example2):
    path = mc.save_controller(example2, tmp_path / "d.npz")
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        assert all(n.endswith(".npy") for n in names)
        for n in names:
            header = zf.read(n)[:256].decode("latin1")
            assert "'descr': '|O'" not in header, f"{n} holds Python objects"
    with np.load(path, allow_pickle=False) as z:
        assert str(z["format"]) == FORMAT_NAME
        # without an estimator a file keeps format version 1 (older modalctl
        # read it); version 2 is for files with an estimator, FORMAT_VERSION (3)
        # for those with implementation options
        assert int(z["format_version"]) == 1 < FORMAT_VERSION
        assert str(z["modalctl_version"]) == mc.__version__
        assert re.fullmatch(r"[0-9a-f]{64}", str(z["checksum"]))
        meta = json.loads(str(z["meta"]))
    assert meta["written_with"] == mc.versions()
    design = meta["design"]
    for key in ("method", "Q1", "Q2", "R1", "allocation", "normalization",
                "modes", "strict"):
        assert key in design, key


def test_save_overwrites_and_leaves_no_temporary_file(tmp_path, example2):
    path = tmp_path / "d.npz"
    mc.save_controller(six_imsc(), path)
    c = example2
    mc.save_controller(c, str(path))
    assert mc.load_controller(path).kind == "MIMSC"
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]


def test_save_does_not_add_a_suffix(tmp_path):
    path = mc.save_controller(six_imsc(), tmp_path / "design.modalctl")
    assert path.name == "design.modalctl"
    assert mc.load_controller(path).kind == "IMSC"


@pytest.mark.parametrize("n", [1500, 2500])
def test_identity_D_is_stored_compactly(tmp_path, n):
    # D = I for n DOFs is 8 n^2 bytes dense; stored as CSR it is O(n)
    b = mc.shear_building(1e5, 1e8, n=n, damping=mc.modal_damping(0.02),
                          sparse=True)
    c = mc.imsc(mc.modal_analysis(b, 2), 2, [1.0, 1.0], 1e-6)
    path = mc.save_controller(c, tmp_path / "d.npz")
    assert path.stat().st_size < 1e6
    D = mc.load_controller(path).structure.D
    assert sps.issparse(D) == sps.issparse(b.D) and same_matrix(D, b.D)


def tamper(path, edit):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "checksum"}
    edit(arrays)
    _write_archive(path, arrays)


@pytest.mark.parametrize("key, change, what", [
    ("controller.P", lambda a: a * (1 + 1e-6), "P differs"),
    ("controller.s", lambda a: a * (1 + 1e-6), "s differs"),
    ("modal.omega", lambda a: a * (1 + 1e-6), "not an eigenvector"),
    ("modal.m_star", lambda a: a * (1 + 1e-6), "m_star differs"),
])
def test_verify_catches_a_design_that_does_not_reproduce(tmp_path, key, change, what, example2):
    path = mc.save_controller(example2, tmp_path / "d.npz")
    tamper(path, lambda arrays: arrays.update({key: change(arrays[key])}))
    mc.load_controller(path)  # consistent checksum: loads without verify
    with pytest.raises(mc.SavedDesignError, match=what):
        mc.load_controller(path, verify=True)


def test_verify_catches_modes_that_are_not_the_lowest(tmp_path, six):
    # store modes 1.. as if they were 0..: still eigenpairs, wrong frequencies
    b = six
    c = mc.imsc(mc.modal_analysis(b, 3), [0], [1.0, 1.0], 1.0)
    path = mc.save_controller(c, tmp_path / "d.npz")
    full = mc.modal_analysis(b)

    def shift(arrays):
        for name in ("omega", "xi", "Phi", "m_star", "k_star", "c_star",
                     "participation", "effective_mass"):
            value = getattr(full, name)
            arrays[f"modal.{name}"] = np.ascontiguousarray(
                value[:, 1:4] if value.ndim == 2 else value[1:4])
        arrays["modal.C_modal"] = np.diag(full.c_star[1:4])
    tamper(path, shift)
    with pytest.raises(mc.SavedDesignError, match="omega\\^2 of mode 0"):
        mc.load_controller(path, verify=True)


# ---------------------------------------------------------------------------
# reproducibility


def test_versions():
    v = mc.versions()
    assert set(v) == {"modalctl", "python", "python-control", "slycot", "numpy",
                      "scipy"}
    import control
    import scipy
    assert v["modalctl"] == mc.__version__
    assert v["numpy"] == np.__version__
    assert v["scipy"] == scipy.__version__
    assert v["python-control"] == control.__version__
    assert all(isinstance(x, str) and x for x in v.values())


def test_same_seed_same_noise():
    a = mc.band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=7)
    b = mc.band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=7)
    c = mc.band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=8)
    assert np.array_equal(a.acceleration, b.acceleration)
    assert a.source == b.source
    assert not np.array_equal(a.acceleration, c.acceleration)


def test_same_seed_same_kanai_tajimi_and_near_fault():
    a = mc.kanai_tajimi(0.01, 10.0, 0.01, seed=3, envelope=(1.0, 4.0, 0.5))
    b = mc.kanai_tajimi(0.01, 10.0, 0.01, seed=3, envelope=(1.0, 4.0, 0.5))
    assert np.array_equal(a.acceleration, b.acceleration)
    assert np.array_equal(mc.near_fault_substitute().acceleration,
                          mc.near_fault_substitute().acceleration)


def test_same_inputs_same_simulation(six, example2):
    b, c = six, example2
    cl = mc.closed_loop(b, c)
    runs = [mc.simulate(cl, mc.band_limited_white_noise(0.0159, 10.0, 5.0, 0.01,
                                                        seed=11))
            for _ in range(2)]
    assert runs[0].labels == runs[1].labels
    for label in runs[0].labels:
        assert np.array_equal(runs[0].signals[label], runs[1].signals[label]), label
    assert np.array_equal(runs[0].time, runs[1].time)


def test_same_inputs_same_design():
    a, b = six_mimsc(), six_mimsc()
    for name in ("g1", "g2", "P", "s", "d"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    a, b = ucla_weighted_lqr(), ucla_weighted_lqr()
    assert np.array_equal(a.G1, b.G1) and np.array_equal(a.G2, b.G2)


# ---------------------------------------------------------------------------
# untrusted files: bounded memory, checked before reading


def _with_member(path, name, writer, compress=zipfile.ZIP_DEFLATED):
    """Append a member to the archive at `path`, streamed (never in memory)."""
    with zipfile.ZipFile(path, "a") as zf:
        with zf.open(zipfile.ZipInfo(name) if compress == zipfile.ZIP_STORED
                     else _deflated(name), "w", force_zip64=True) as fh:
            writer(fh)


def _deflated(name):
    info = zipfile.ZipInfo(name)
    info.compress_type = zipfile.ZIP_DEFLATED
    return info


def _zeros_npy(n_bytes):
    """Writer of an .npy float64 member of `n_bytes` zero bytes, in 1 MB chunks."""
    def write(fh):
        n = n_bytes // 8
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
        chunk = bytes(1 << 20)
        left = n * 8
        while left:
            fh.write(chunk[:min(left, len(chunk))])
            left -= min(left, len(chunk))
    return write


def _load_peak(path, **kwargs):
    """(exception, peak traced memory in bytes) of load_controller(path)."""
    import tracemalloc
    tracemalloc.start()
    try:
        with pytest.raises(mc.SavedDesignError) as info:
            mc.load_controller(path, **kwargs)
        return info.value, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_zip_bomb_member_is_refused_unread(tmp_path, example2):
    # ~100 kB compressed inflating to 100 MB, under a name no design has
    path = mc.save_controller(example2, tmp_path / "d.npz")
    _with_member(path, "junk.npy", _zeros_npy(100 << 20))
    assert path.stat().st_size < 2 << 20
    err, peak = _load_peak(path)
    assert "unexpected entry 'junk.npy'" in str(err)
    assert peak < 50 << 20, f"peak {peak / 2**20:.0f} MB while refusing"


def test_compressed_member_under_a_design_name_is_refused_unread(tmp_path, example2):
    path = mc.save_controller(example2, tmp_path / "d.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "controller.g1"}
    np.savez(path, **arrays)
    _with_member(path, "controller.g1.npy", _zeros_npy(100 << 20))
    err, peak = _load_peak(path)
    assert "entry 'controller.g1' is compressed" in str(err)
    assert peak < 50 << 20, f"peak {peak / 2**20:.0f} MB while refusing"


def test_forged_zip_sizes_are_refused(tmp_path, example2):
    # the central directory claims 4 GB for a stored member of a few bytes
    path = mc.save_controller(example2, tmp_path / "d.npz")
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("controller.g1.npy")
    # this member's central-directory record: signature, 42 bytes, its name
    name = b"controller.g1.npy"
    at = data.find(b"PK\x01\x02")
    while data[at + 46:at + 46 + len(name)] != name:
        at = data.find(b"PK\x01\x02", at + 1)
        assert at > 0
    data[at + 20:at + 28] = (0xFFFFFFF0).to_bytes(4, "little") * 2
    path.write_bytes(bytes(data))
    err, peak = _load_peak(path)
    assert re.search(r"entry 'controller\.g1' declares \d+ bytes, more than the "
                     r"file holds", str(err)), str(err)
    assert info.file_size < 1000 and peak < 50 << 20


def test_npy_header_larger_than_its_member_is_refused_unread(tmp_path, example2):
    # a stored member whose .npy header claims 8 GB of data
    path = mc.save_controller(example2, tmp_path / "d.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "modal.Phi"}
    np.savez(path, **arrays)

    def forged(fh):
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": (6, 1 << 27)})
        fh.write(bytes(48))
    _with_member(path, "modal.Phi.npy", forged, zipfile.ZIP_STORED)
    err, peak = _load_peak(path)
    assert "entry 'modal.Phi' declares shape (6, 134217728)" in str(err)
    assert peak < 50 << 20


def test_header_shape_is_checked_against_the_design_before_reading(tmp_path, example2):
    # a consistent but oversized Phi (10000 modes for 6 DOFs): refused by its
    # header, before its 480 kB are read
    path = mc.save_controller(example2, tmp_path / "d.npz")
    tamper(path, lambda a: a.update({"modal.Phi": np.zeros((6, 10000))}))
    # internal: the archive reader is patched or its source inspected
    from modalctl.io import persistence
    read = []
    orig = persistence._Archive.read

    def spy(self, key):
        read.append(key)
        return orig(self, key)
    try:
        persistence._Archive.read = spy
        with pytest.raises(mc.SavedDesignError,
                           match=r"entry 'modal\.Phi' has shape \(6, 10000\), "
                                 r"expected \(6, 6\)"):
            mc.load_controller(path)
    finally:
        persistence._Archive.read = orig
    assert "modal.Phi" not in read


def test_deeply_nested_metadata_is_a_saved_design_error(tmp_path, example2):
    path = mc.save_controller(example2, tmp_path / "d.npz")
    tamper(path, lambda a: a.update({"meta": np.array("[" * 100000 + "]" * 100000)}))
    with pytest.raises(mc.SavedDesignError, match="entry 'meta' is not valid "
                                                  "JSON: nested too deeply"):
        mc.load_controller(path)


@pytest.mark.parametrize("old, new", [
    ('"spillover_index": 0.0', '"spillover_index": NaN'),
    ('"spillover_index": 0.0', '"spillover_index": 1e999'),
    ('"R1": 0.1', '"R1": Infinity'),
])
def test_non_finite_metadata_is_refused(tmp_path, old, new, example2):
    path = mc.save_controller(example2, tmp_path / "d.npz")

    def edit(arrays):
        text = str(arrays["meta"]).replace(" ", "")
        old_, new_ = old.replace(" ", ""), new.replace(" ", "")
        assert old_ in text, text
        arrays["meta"] = np.array(text.replace(old_, new_))
    tamper(path, edit)
    with pytest.raises(mc.SavedDesignError, match="meta"):
        mc.load_controller(path)


def _scale(key, factor):
    return lambda a: a.update({key: a[key] * factor})


def _offdiag(a):
    C = a["modal.C_modal"].copy()
    C[0, 1] = C[1, 0] = 1e-3 * C[0, 0]
    a["modal.C_modal"] = C


@pytest.mark.parametrize("edit, what", [
    (_scale("structure.damping_ratios", 1.5), "xi differs"),
    (_scale("structure.r", 1.01), "participation differs"),
    (_scale("modal.xi", 1.01), "xi differs"),
    (_scale("modal.participation", 1.01), "participation differs"),
    (_scale("modal.effective_mass", 1.01), "effective_mass differs"),
    (_scale("modal.c_star", 1.01), "c_star differs"),
    (_offdiag, "C_modal differs"),
], ids=["damping_ratios", "r", "xi", "participation", "effective_mass", "c_star",
        "C_modal"])
def test_verify_recomputes_every_stored_modal_quantity(tmp_path, edit, what, example2):
    path = mc.save_controller(example2, tmp_path / "d.npz")
    tamper(path, edit)
    mc.load_controller(path)  # consistent checksum: loads without verify
    with pytest.raises(mc.SavedDesignError, match="verification failed: " + what):
        mc.load_controller(path, verify=True)


def test_verify_recomputes_c_modal_of_an_explicit_c(tmp_path):
    path = mc.save_controller(explicit_c_mass_normalized(), tmp_path / "d.npz")
    tamper(path, _scale("structure.C", 1.01))
    with pytest.raises(mc.SavedDesignError, match="verification failed: xi differs"):
        mc.load_controller(path, verify=True)


def test_verify_gives_no_warning_again(tmp_path):
    path = mc.save_controller(partial_mimsc(), tmp_path / "d.npz")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mc.load_controller(path, verify=True)
    assert not caught, [str(w.message) for w in caught]


# ---------------------------------------------------------------------------
# how files are written


def _umask_modes(tmp_path, umask):
    import os
    old = os.umask(umask)
    try:
        path = mc.save_controller(six_imsc(), tmp_path / f"d{umask:o}.npz")
        return path.stat().st_mode & 0o777
    finally:
        os.umask(old)


def test_new_file_gets_the_umask_mode(tmp_path):
    assert _umask_modes(tmp_path, 0o022) == 0o644
    assert _umask_modes(tmp_path, 0o077) == 0o600


def test_replaced_file_keeps_its_mode(tmp_path, example2):
    path = mc.save_controller(six_imsc(), tmp_path / "d.npz")
    path.chmod(0o640)
    mc.save_controller(example2, path)
    assert path.stat().st_mode & 0o777 == 0o640
    assert mc.load_controller(path).kind == "MIMSC"


def test_read_only_file_is_not_replaced(tmp_path, example2):
    # the mode bits decide, also for root (who may write anything)
    path = mc.save_controller(six_imsc(), tmp_path / "d.npz")
    path.chmod(0o444)
    before = path.read_bytes()
    with pytest.raises(PermissionError, match=r"d\.npz: the file is read-only "
                                              r"\(mode 444\)"):
        mc.save_controller(example2, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]


def test_symlink_is_written_through(tmp_path, example2):
    target = mc.save_controller(six_imsc(), tmp_path / "real.npz")
    link = tmp_path / "link.npz"
    link.symlink_to("real.npz")
    assert mc.save_controller(example2, link) == link
    assert link.is_symlink() and link.resolve() == target
    assert mc.load_controller(target).kind == "MIMSC"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.npz", "real.npz"]


def test_missing_folder_names_the_target(tmp_path):
    with pytest.raises(FileNotFoundError) as info:
        mc.save_controller(six_imsc(), tmp_path / "no" / "d.npz")
    msg = str(info.value)
    assert str(tmp_path / "no" / "d.npz") in msg and "does not exist" in msg
    assert ".tmp" not in msg


def test_directory_target_is_refused(tmp_path):
    (tmp_path / "d.npz").mkdir()
    with pytest.raises(IsADirectoryError, match=r"d\.npz: it is a directory"):
        mc.save_controller(six_imsc(), tmp_path / "d.npz")
    assert list((tmp_path / "d.npz").iterdir()) == []


def test_persistence_never_changes_warning_filters():
    import inspect
    # internal: the archive reader is patched or its source inspected
    from modalctl.io import persistence
    src = inspect.getsource(persistence)
    assert "catch_warnings" not in src and "simplefilter" not in src


# ---------------------------------------------------------------------------
# estimators saved with the design (format version 2)

DATA = Path(__file__).resolve().parent / "data"


def six_kalman():
    b = mc.examples.six_story()
    c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
    S = mc.sensors(b, ["a[2]", "a[5]", "a[2]"], [1e-5, 2e-5, 3e-5])
    return c, mc.kalman_filter(c, S, S0=0.0159, process_noise=[1e-3, 2e-3, 5e-4],
                               extra_modes=[3])


def six_modal_filter():
    b = mc.examples.six_story()
    c = mc.imsc(b, 2, [57.2, 1.0], 2.0)
    S = mc.sensors(b, ["z[5]", "drift[1]", "v[5]", "v[2]"], 0.0)
    return c, mc.modal_filter(c, S)


def ucla_kalman_no_cross_term():
    # displacement and velocity sensors: no ground-motion feed-through
    b = mc.examples.ucla_math_science()
    c = mc.mimsc(b, 1, 1e5, 1e5, 1e-4)
    S = mc.sensors(b, ["z[4]", "v[4]"], 1e-8)
    return c, mc.kalman_filter(c, S, S0=0.0159)


ESTIMATED = {f.__name__: f for f in (six_kalman, six_modal_filter,
                                     ucla_kalman_no_cross_term)}


def assert_same_estimator(est, est2):
    assert type(est) is type(est2)
    assert est2.sensors.channels == est.sensors.channels
    assert est2.sensors.noise.dtype == est.sensors.noise.dtype
    assert np.array_equal(est2.sensors.noise, est.sensors.noise)
    assert (est2.sensors.groups, est2.sensors.indices) == \
        (est.sensors.groups, est.sensors.indices)
    assert est2.modes == est.modes and est2.kind == est.kind
    if isinstance(est, mc.KalmanFilter):
        for name in ("L", "P", "error_poles", "A", "B", "G", "C", "D", "H", "QN", "RN",
                     "NN", "process_noise"):
            assert np.array_equal(getattr(est, name), getattr(est2, name)), name
        assert est2.S0 == est.S0
        assert np.array_equal(est.observation_spillover, est2.observation_spillover)
    else:
        for name in ("F", "observation_spillover"):
            assert np.array_equal(getattr(est, name), getattr(est2, name)), name
        assert est2.condition_number == est.condition_number
        assert est2.uncontrolled_modes == est.uncontrolled_modes


@pytest.mark.parametrize("name", sorted(ESTIMATED))
def test_estimator_round_trip_is_bit_for_bit(name, tmp_path):
    c, est = ESTIMATED[name]()
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=est)
    with np.load(path) as z:
        assert int(z["format_version"]) == 2 < FORMAT_VERSION
    est2 = mc.load_estimator(path, verify=True)
    assert_same_estimator(est, est2)
    c2 = mc.load_controller(path)
    assert_identical(c, c2)
    # the loaded pair closes the same loop as the original
    A = np.asarray(mc.closed_loop(c.structure, c, estimator=est, method="direct").A)
    A2 = np.asarray(mc.closed_loop(c2.structure, c2, estimator=est2,
                                   method="direct").A)
    assert np.array_equal(A, A2)
    # saved again, the same arrays
    mc.save_controller(c2, tmp_path / "again.npz", estimator=est2)
    with np.load(path) as a, np.load(tmp_path / "again.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for key in a.files:
            if key != "meta":
                assert np.array_equal(a[key], b[key]), key
        assert json.loads(str(a["meta"])) == json.loads(str(b["meta"]))


def test_file_without_estimator_gives_none(tmp_path):
    path = mc.save_controller(six_mimsc(), tmp_path / "d.npz")
    assert mc.load_estimator(path) is None


def test_a_file_of_the_previous_release_loads():
    # written by modalctl at commit 0e60c24 (format version 1, before
    # estimators): tests/data/saved_design_v1.npz
    path = DATA / "saved_design_v1.npz"
    with np.load(path) as z:
        assert int(z["format_version"]) == 1 and "sensors.noise" not in z.files
    c = mc.load_controller(path, verify=True)
    # the same design recomputed here (to round-off: another machine's
    # eigensolver may differ in the last bits)
    fresh = mc.mimsc(mc.examples.six_story(), 2, 1e5, 1e5, 0.1)
    assert (c.kind, c.modes, c.design) == (fresh.kind, fresh.modes, fresh.design)
    for name in ("G1", "G2", "s", "d"):
        np.testing.assert_allclose(getattr(c, name), getattr(fresh, name), rtol=1e-9,
                                   atol=1e-12 * np.abs(getattr(fresh, name)).max())
    assert mc.load_estimator(path, verify=True) is None


def test_estimator_for_another_controller_is_not_saved(tmp_path):
    c, kf = six_kalman()
    with pytest.raises(ValueError, match="built for another controller"):
        mc.save_controller(six_imsc(), tmp_path / "d.npz", estimator=kf)
    with pytest.raises(TypeError, match="KalmanFilter or ModalFilter"):
        mc.save_controller(c, tmp_path / "d.npz", estimator=kf.sensors)
    assert not (tmp_path / "d.npz").exists()


def _scale_entry(key, factor):
    return lambda a: a.update({key: a[key] * factor})


def _set_meta(edit):
    def change(arrays):
        meta = json.loads(str(arrays["meta"]))
        edit(meta)
        arrays["meta"] = np.array(json.dumps(meta))
    return change


@pytest.mark.parametrize("maker, edit, what", [
    (six_kalman, _scale_entry("estimator.L", 1 + 1e-6),
     r"the stored estimator's L differs from the one recomputed from its sensors "
     r"and specification by 1e-06 \(relative\) > 1e-08"),
    (six_kalman, _scale_entry("estimator.P", 1 + 1e-6), r"estimator's P differs"),
    (six_kalman, _scale_entry("sensors.noise", 2.0), r"estimator's L differs"),
    (six_kalman, _scale_entry("estimator.process_noise", 2.0), r"estimator's L differs"),
    (six_kalman, _set_meta(lambda m: m["estimator"].update(S0=0.03)),
     r"estimator's L differs"),
    (six_modal_filter, _scale_entry("estimator.F", 1 + 1e-6), r"estimator's F differs"),
    (six_kalman, _set_meta(lambda m: m["estimator"].update(channels=["a[2]", "a[9]",
                                                                     "a[2]"])),
     r"the stored sensors are invalid: sensor channel 'a\[9\]': index 9 is out of range"),
    (six_kalman, _set_meta(lambda m: m["estimator"].update(extra_modes=[1])),
     r"the stored Kalman filter cannot be rebuilt .*mode 1 is controlled already"),
    (six_kalman, _set_meta(lambda m: m["estimator"].update(extra_modes=[9])),
     r"cannot be rebuilt .*extra_modes: mode index 9 is out of range"),
    (six_kalman, lambda a: a.update({"sensors.noise": np.zeros(3)}),
     r"cannot be rebuilt .*sensor 0 \(a\[2\]\) has zero noise"),
])
def test_inconsistent_estimator_is_refused(tmp_path, maker, edit, what):
    c, est = maker()
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=est)
    tamper(path, edit)
    mc.load_controller(path)     # the controller alone is fine
    with pytest.raises(mc.SavedDesignError, match=what) as info:
        mc.load_estimator(path)
    assert str(info.value).startswith(f"{path}: ")


@pytest.mark.parametrize("edit, what", [
    (lambda a: a.update({"estimator.L": np.zeros((6, 2))}),
     r"entry 'estimator\.L' has shape \(6, 2\), expected \(6, 3\)"),
    (lambda a: a.update({"sensors.noise": np.zeros(4)}),
     r"entry 'sensors\.noise' has shape \(4,\), expected \(3,\)"),
    (lambda a: a.update({"estimator.P": a["estimator.P"].astype(np.float32)}),
     r"entry 'estimator\.P' has dtype float32, expected float64"),
    (lambda a: a.update({"estimator.L": np.full((6, 3), np.nan)}),
     r"entry 'estimator\.L' contains NaN or inf"),
    (lambda a: a.pop("estimator.P"), r"missing entry 'estimator\.P'"),
    (lambda a: a.update({"estimator.F": np.zeros((4, 3))}),
     r"entry 'estimator\.F' is not part of a design with a Kalman filter"),
    (_set_meta(lambda m: m["estimator"].update(kind="particle filter")),
     r"unknown estimator kind 'particle filter'"),
    (_set_meta(lambda m: m["estimator"].update(channels="a[2]")),
     r"metadata entry 'estimator\.channels' has the wrong type \(str\)"),
    (_set_meta(lambda m: m["estimator"].update(channels=[2])),
     r"'estimator\.channels' must be a non-empty list of plant output names"),
    (_set_meta(lambda m: m["estimator"].update(extra_modes=[3, 3])),
     r"'estimator\.extra_modes' must be distinct mode indices"),
    (_set_meta(lambda m: m["estimator"].update(S0=-1.0)),
     r"'estimator\.S0' must be a PSD >= 0, got -1\.0"),
    (_set_meta(lambda m: m["estimator"].pop("S0")), r"missing entry 'estimator\.S0'"),
    (_set_meta(lambda m: m.pop("estimator")),
     r"entry 'estimator\.L' is not part of a design with no estimator"),
    (lambda a: a.update({"format_version": np.array(1, dtype=np.int64)}),
     r"holds an estimator but is of format version 1"),
], ids=["L-shape", "noise-shape", "P-dtype", "L-nan", "P-missing", "F-in-kalman",
        "kind", "channels-type", "channels-entries", "extra-repeated", "S0-negative",
        "S0-missing", "no-estimator-meta", "version-1"])
def test_malformed_estimator_entries_are_refused(tmp_path, edit, what):
    c, kf = six_kalman()
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=kf)
    tamper(path, edit)
    # malformed entries are refused by load_controller too: the file is
    # checked as a whole before anything is built
    for load in (mc.load_controller, mc.load_estimator):
        with pytest.raises(mc.SavedDesignError, match=what):
            load(path)


def test_estimator_header_shape_is_checked_before_reading(tmp_path):
    c, kf = six_kalman()
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=kf)
    tamper(path, lambda a: a.update({"estimator.P": np.zeros((6, 10000))}))
    from modalctl.io import persistence
    read = []
    orig = persistence._Archive.read

    def spy(self, key):
        read.append(key)
        return orig(self, key)
    try:
        persistence._Archive.read = spy
        with pytest.raises(mc.SavedDesignError,
                           match=r"entry 'estimator\.P' has shape \(6, 10000\), "
                                 r"expected \(6, 6\)"):
            mc.load_estimator(path)
    finally:
        persistence._Archive.read = orig
    assert "estimator.P" not in read


def test_corrupted_estimator_fails_the_checksum(tmp_path):
    c, kf = six_kalman()
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=kf)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["estimator.L"] = arrays["estimator.L"] * (1 + 1e-15)
    np.savez(path, **arrays)
    with pytest.raises(mc.SavedDesignError, match="checksum mismatch"):
        mc.load_estimator(path)


def test_newer_format_is_refused(tmp_path):
    c, kf = six_kalman()
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=kf)
    tamper(path, lambda a: a.update({"format_version": np.array(4, dtype=np.int64)}))
    with pytest.raises(mc.SavedDesignError, match=r"format version 4 is not supported "
                                                  r"\(this modalctl reads versions 1 "
                                                  r"to 3\); the file was written by a "
                                                  r"newer modalctl"):
        mc.load_estimator(path)


_CHANNEL = st.tuples(st.sampled_from(["a", "z", "v", "drift"]), st.integers(0, 5)).map(
    lambda gi: f"{gi[0]}[{gi[1]}]")


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(channels=st.lists(_CHANNEL, min_size=1, max_size=5),
       noise=st.lists(st.floats(1e-9, 1e-3), min_size=5, max_size=5),
       process_noise=st.floats(0.0, 1e-2), extra=st.booleans())
def test_any_kalman_filter_round_trips_bit_for_bit(tmp_path, channels, noise,
                                                   process_noise, extra):
    b = mc.examples.six_story()
    c = six_mimsc()
    S = mc.sensors(b, channels, noise[:len(channels)])
    try:
        kf = mc.kalman_filter(c, S, S0=0.0159, process_noise=process_noise,
                              extra_modes=[2] if extra else None)
    except ValueError:       # a sensor set that cannot see an estimated mode
        assume(False)
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=kf)
    assert_same_estimator(kf, mc.load_estimator(path))


# ---------------------------------------------------------------------------
# implementation options saved with the design (format version 3)

def six_mimsc():
    b = mc.examples.six_story()
    return mc.mimsc(b, 1, 1e5, 1e5, 0.1)


def test_implementation_round_trip_gives_the_same_loop(tmp_path):
    c = six_mimsc()
    opts = dict(actuator=mc.first_order_actuator([0.01, 0.02, 0.01, 0.02, 0.01, 0.02]),
                delay=0.004, pade_order=3, force_limit=[1e6, 2e6, 1e6, 2e6, 1e6, np.inf])
    path = mc.save_controller(c, tmp_path / "d.npz", implementation=opts)
    with np.load(path) as z:
        assert int(z["format_version"]) == FORMAT_VERSION == 3
    back = mc.load_implementation(path, verify=True)
    assert sorted(back) == ["actuator", "delay", "force_limit", "pade_order"]
    assert back["delay"] == 0.004 and back["pade_order"] == 3
    assert back["force_limit"].tolist() == opts["force_limit"]
    for x in "ABCD":
        assert np.array_equal(getattr(back["actuator"], x), getattr(opts["actuator"], x))
    assert back["actuator"].input_labels == opts["actuator"].input_labels
    c2 = mc.load_controller(path)
    a = mc.closed_loop(c.structure, c, method="direct", **opts)
    b = mc.closed_loop(c2.structure, c2, method="direct", **back)
    assert np.array_equal(a.linear.A, b.linear.A)


def test_implementation_sampled_scalar_and_estimator(tmp_path):
    c, kf = six_kalman()
    opts = dict(sample_time=0.0003, computation_delay=True, delay=None,
                actuator=mc.first_order_actuator(0.01))
    path = mc.save_controller(c, tmp_path / "d.npz", estimator=kf, implementation=opts)
    back = mc.load_implementation(path)
    assert back["sample_time"] == 0.0003 and back["computation_delay"] is True
    assert "delay" not in back                                 # None: the default
    assert back["actuator"].ninputs == 1
    assert_same_estimator(kf, mc.load_estimator(path))
    path = mc.save_controller(c, tmp_path / "f.npz", implementation={"force_limit": 5e5})
    assert mc.load_implementation(path) == {"force_limit": 5e5}


def test_files_without_implementation_load_none(tmp_path):
    c, kf = six_kalman()
    p1 = mc.save_controller(c, tmp_path / "v1.npz")
    p2 = mc.save_controller(c, tmp_path / "v2.npz", estimator=kf)
    assert mc.load_implementation(p1) is None and mc.load_implementation(p2) is None
    with np.load(p1) as z1, np.load(p2) as z2:
        assert int(z1["format_version"]) == 1 and int(z2["format_version"]) == 2
    # the shipped files of older versions still load
    for old in sorted(DATA.glob("*.npz")):
        mc.load_controller(old)


@pytest.mark.parametrize("impl, exc, match", [
    ([("delay", 0.1)], TypeError, "implementation must be a dict"),
    ({"tau": 0.1}, ValueError, "implementation has an unknown key 'tau'"),
    ({"delay": -1.0}, ValueError, "delay must be >= 0 s"),
    ({"pade_order": 0}, ValueError, "implementation pade_order must be an integer in "
                                    "1..10, got 0"),
    ({"sample_time": 0.0}, ValueError, "sample_time must be > 0 s"),
    ({"computation_delay": 1}, TypeError, "implementation computation_delay must be "
                                          "True or False, got 1"),
    ({"force_limit": [1.0, 2.0]}, ValueError, "force_limit must be one value or one "
                                              "per actuator"),
    ({"force_limit": 0.0}, ValueError, "force_limit must be > 0 N"),
    ({"actuator": mc.first_order_actuator([0.01, 0.02])}, ValueError, "actuator"),
])
def test_bad_implementation_is_refused_before_writing(tmp_path, impl, exc, match):
    with pytest.raises(exc, match=match):
        mc.save_controller(six_mimsc(), tmp_path / "d.npz", implementation=impl)
    assert not (tmp_path / "d.npz").exists()


def _impl_file(tmp_path):
    return mc.save_controller(six_mimsc(), tmp_path / "d.npz", implementation=dict(
        actuator=mc.first_order_actuator(0.01), force_limit=1e6, delay=0.01))


def _meta_edit(edit):
    def change(a):
        meta = json.loads(str(a["meta"]))
        edit(meta)
        a["meta"] = np.array(json.dumps(meta))
    return change


@pytest.mark.parametrize("edit, match", [
    (lambda a: a.update({"format_version": np.array(2, dtype=np.int64)}),
     "holds implementation options but is of format version 2"),
    (_meta_edit(lambda m: m["implementation"].update({"gain": 1})),
     "metadata entry 'implementation' has an unknown key 'gain'"),
    (_meta_edit(lambda m: m["implementation"].update({"delay": -1.0})),
     "the stored implementation options are invalid: delay must be >= 0 s"),
    (_meta_edit(lambda m: m["implementation"].pop("actuator")),
     "entry 'implementation.actuator.A' is not part of this design's implementation"),
    (lambda a: a.pop("implementation.force_limit"),
     "missing entry 'implementation.force_limit'"),
    (lambda a: a.update({"implementation.force_limit": np.array([1e6, 1e6])}),
     r"entry 'implementation.force_limit' must hold float64 values of shape \(1,\)"),
    (lambda a: a.update({"implementation.actuator.A": np.array([[1.0]])}),
     "the stored implementation options are invalid: actuator must be "
     "asymptotically stable"),
    (lambda a: a.update({"implementation.actuator.B": np.ones((2, 1))}),
     "the stored actuator's matrices have inconsistent shapes"),
])
def test_tampered_implementation_is_refused(tmp_path, edit, match):
    path = _impl_file(tmp_path)
    tamper(path, edit)
    with pytest.raises(mc.SavedDesignError, match=match):
        mc.load_implementation(path)
    with pytest.raises(mc.SavedDesignError, match=match):
        mc.load_controller(path)                  # checked when the design loads too
