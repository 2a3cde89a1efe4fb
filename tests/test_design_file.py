"""The TOML design-file loader: the shipped example and every error path."""

import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

import modalctl
from modalctl import DesignFileError, examples, load_design_file

ROOT = Path(__file__).resolve().parents[1]
SIX_STORY = ROOT / "docs" / "six_story.toml"

BASE = """
format_version = 2
name = "test model"

[structure]
masses = [2.0e5, 2.0e5, 1.5e5]
stiffnesses = [3.0e8, 2.5e8, 2.0e8]

[damping]
type = "modal"
ratios = 0.02

[design]
method = "mimsc"
modes = 1
Q1 = 1e5
Q2 = 1e5
R1 = 0.1
"""


def write(tmp_path, text, name="MODEL.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def replace(text, old, new):
    assert old in text, old
    return text.replace(old, new)


def test_shipped_six_story_file_reproduces_examples_1_and_2(example2):
    d = load_design_file(SIX_STORY)
    assert d.structure.n == 6 and d.structure.m == 6
    assert d.methods == ("IMSC", "MIMSC") and d.modes == (0,)
    c = d.design()
    ref = example2
    np.testing.assert_allclose(c["MIMSC"].G1, ref.G1, rtol=1e-12)
    s1 = float(c["MIMSC"].s[0])
    assert abs(s1 - 8725) / 8725 < 1e-3, f"s1: paper 8725, computed {s1:.1f}"
    g1 = float(c["IMSC"].g1[0])
    assert abs(g1 - 0.2517) / 0.2517 < 0.011, f"IMSC g1: paper 0.2517, computed {g1:.4f}"
    assert d.S0 == 0.0159 and d.f_max == 10.0


def test_documentation_examples_load(tmp_path):
    """Every TOML block of docs/design-file.md is a valid design file."""
    text = (ROOT / "docs" / "design-file.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, re.S)
    assert len(blocks) >= 3
    np.savetxt(tmp_path / "K.csv", examples.UCLA_K, delimiter=",")
    for k, block in enumerate(blocks):
        d = load_design_file(write(tmp_path, block, f"doc{k}.toml"))
        assert d.structure.n >= 3
    ucla = load_design_file(tmp_path / "doc1.toml")
    np.testing.assert_allclose(modalctl.modal_analysis(ucla.structure).periods,
                               examples.UCLA_PERIODS, rtol=2e-3)
    assert ucla.structure.m == 3


def test_base_file_and_defaults(tmp_path):
    d = load_design_file(write(tmp_path, BASE))
    assert d.name == "test model" and d.methods == ("MIMSC",)
    np.testing.assert_allclose(np.diag(d.structure.M), [2.0e5, 2.0e5, 1.5e5])
    np.testing.assert_allclose(d.structure.K[0, :2], [5.5e8, -2.5e8])
    assert d.normalization == "unit" and d.solver == "closed-form"
    assert d.imsc_options == {} and d.mimsc_options["R1"] == 0.1


@pytest.mark.parametrize("suffix, writer", [
    (".npy", lambda p, a: np.save(p, a)),
    (".csv", lambda p, a: np.savetxt(p, a, delimiter=",")),
    (".txt", lambda p, a: np.savetxt(p, a)),
])
def test_matrix_files(tmp_path, suffix, writer):
    K = np.array(examples.UCLA_K)
    writer(tmp_path / f"K{suffix}", K)
    text = replace(BASE, "masses = [2.0e5, 2.0e5, 1.5e5]\nstiffnesses = [3.0e8, 2.5e8, 2.0e8]",
                   f'masses = 1.0e5\nK = "K{suffix}"')
    d = load_design_file(write(tmp_path, text))
    np.testing.assert_allclose(d.structure.K, K)
    assert d.structure.n == 5


def test_inline_matrices_rayleigh_and_interstory(tmp_path):
    text = """
    format_version = 2
    [structure]
    M = [[2.0e5, 0.0], [0.0, 1.0e5]]
    K = [[4.0e8, -2.0e8], [-2.0e8, 2.0e8]]
    [damping]
    type = "rayleigh"
    ratios = [0.01, 0.02]
    [actuators]
    layout = "interstory"
    locations = [1]
    names = ["brace 2"]
    [design]
    method = "imsc"
    Q = [[10.0, 0.0], [0.0, 1.0]]
    R = 1.0
    """
    d = load_design_file(write(tmp_path, text))
    np.testing.assert_allclose(d.structure.D, [[-1.0], [1.0]])
    assert d.structure.actuator_names == ("brace 2",)
    np.testing.assert_allclose(modalctl.modal_analysis(d.structure).xi, [0.01, 0.02],
                               rtol=1e-10)
    assert "IMSC" in d.design()


def _error(tmp_path, text, files=None):
    for name, array in (files or {}).items():
        np.save(tmp_path / name, array)
    path = write(tmp_path, text)
    with pytest.raises(DesignFileError) as info:
        load_design_file(path)
    msg = str(info.value)
    # the path as given, not only the file name
    assert msg.startswith(f"{path}: "), msg
    return msg


# (description, edit of BASE, expected message)
ERRORS = [
    ("negative R1", ("R1 = 0.1", "R1 = -1"), "MODEL.toml: [design] R1 must be > 0, got -1"),
    ("R1 of wrong type", ("R1 = 0.1", 'R1 = "small"'),
     "[design] R1 must be a number, got a string 'small'"),
    ("negative mass", ("masses = [2.0e5, 2.0e5, 1.5e5]", "masses = [2.0e5, -2.0e5, 1.5e5]"),
     "[structure] masses must be > 0: entry 1 is -200000"),
    ("mass of wrong type", ("masses = [2.0e5, 2.0e5, 1.5e5]", 'masses = "heavy"'),
     "[structure] masses must be a number, got a string 'heavy'"),
    ("missing masses", ("masses = [2.0e5, 2.0e5, 1.5e5]\n", ""),
     "[structure] masses (or a mass matrix M) is required"),
    ("missing stiffnesses", ("stiffnesses = [3.0e8, 2.5e8, 2.0e8]\n", ""),
     "[structure] stiffnesses (or a stiffness matrix K) is required"),
    ("length mismatch", ("stiffnesses = [3.0e8, 2.5e8, 2.0e8]", "stiffnesses = [3.0e8, 2.5e8]"),
     "[structure] stiffnesses has 2 entries but the structure has 3 floors"),
    ("scalars without floors", ("masses = [2.0e5, 2.0e5, 1.5e5]\nstiffnesses = [3.0e8, 2.5e8, 2.0e8]",
                                "masses = 2.0e5\nstiffnesses = 3.0e8"),
     "floors is required when masses and stiffnesses are single numbers"),
    ("unknown method", ('method = "mimsc"', 'method = "lqg"'),
     "[design] method must be one of 'imsc', 'mimsc', 'both', got 'lqg'"),
    ("unknown key", ("R1 = 0.1", "R1 = 0.1\nR_1 = 0.1"), "[design] unknown key 'R_1'"),
    ("unknown top-level key", ('name = "test model"', 'name = "test model"\ncolour = 1'),
     "unknown key 'colour' at the top level"),
    ("missing weight", ("R1 = 0.1\n", ""),
     "[design] R1 is required for method 'mimsc' (MIMSC weights)"),
    ("IMSC weight for MIMSC", ("R1 = 0.1", "R1 = 0.1\nR = 2.0"),
     "IMSC weights Q, R and allocation are not used by method 'mimsc'"),
    ("mode out of range", ("modes = 1", "modes = 4"), "[design] modes as a count must be in 1..3, got 4"),
    ("mode list out of range", ("modes = 1", "modes = [1, 3]"),
     "[design] modes must be mode indices in 0..2, got 3"),
    ("negative mode index", ("modes = 1", "modes = [-1]"),
     "[design] modes must be mode indices in 0..2, got -1"),
    ("repeated mode", ("modes = 1", "modes = [1, 1]"), "must not repeat a mode"),
    ("damping ratio as percent", ("ratios = 0.02", "ratios = 2.0"),
     "[damping] ratios must be damping ratios in [0, 1) (1 % = 0.01), got 2"),
    ("unknown damping type", ('type = "modal"', 'type = "viscous"'),
     "[damping] type must be one of 'modal', 'rayleigh', 'matrix', 'none'"),
    ("rayleigh key for modal", ("ratios = 0.02", "ratios = 0.02\na0 = 0.1"),
     "[damping] a0 is not used by damping type 'modal'"),
    ("normalization", ("modes = 1", 'modes = 1\nnormalization = "euclid"'),
     "[design] normalization must be one of 'unit', 'mass', 'max'"),
    ("negative Q1", ("Q1 = 1e5", "Q1 = -1e5"), "[design] Q1 must be >= 0, got -100000"),
    ("Q1 per mode of wrong length", ("Q1 = 1e5", "Q1 = [1e5, 1e5]"),
     "[design] Q1 must be one number or one per controlled mode (1), got 2"),
    ("S0 negative", ("R1 = 0.1", "R1 = 0.1\n[analysis]\nS0 = -0.01"),
     "[analysis] S0 must be > 0, got -0.01"),
]


@pytest.mark.parametrize("what, edit, expected", ERRORS, ids=[e[0] for e in ERRORS])
def test_error_names_key_and_problem(tmp_path, what, edit, expected):
    msg = _error(tmp_path, replace(BASE, *edit))
    assert expected in msg, f"{what}: got {msg!r}"


def test_matrix_file_missing(tmp_path):
    text = replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]", 'K = "nowhere.npy"')
    msg = _error(tmp_path, text)
    assert "[structure] K file 'nowhere.npy' not found" in msg


def test_matrix_file_wrong_shape(tmp_path):
    text = replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]", 'K = "K.npy"')
    msg = _error(tmp_path, text, {"K.npy": np.eye(4)})
    assert "[structure] K must be 3 x 3 to match the masses, got 4 x 4" in msg


def test_matrix_file_unreadable_and_wrong_suffix(tmp_path):
    (tmp_path / "K.csv").write_text("1,2,SECRET\n")
    text = replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]", 'K = "K.csv"')
    msg = _error(tmp_path, text)
    assert "K file 'K.csv' line 1, column 2: not a real number" in msg
    assert "SECRET" not in msg
    text = replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]", 'K = "K.mat"')
    assert "must end in .npy, .csv or .txt" in _error(tmp_path, text)


def test_invalid_matrix_is_reported_with_the_structure_check(tmp_path):
    text = replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]",
                   "K = [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]")
    msg = _error(tmp_path, text)
    assert "[structure] invalid structure: K must be symmetric" in msg


def test_actuator_errors(tmp_path):
    text = BASE + '\n[actuators]\nlayout = "floors"\nlocations = [1, 3]\n'
    assert "[actuators] locations must be floor indices in 0..2, got 3" in _error(tmp_path, text)
    text = BASE + '\n[actuators]\nlayout = "matrix"\n'
    assert "[actuators] D is required for layout 'matrix'" in _error(tmp_path, text)
    text = BASE + '\n[actuators]\nD = "D.npy"\n'
    assert "[actuators] D must have 3 rows (one per DOF), got 2 x 1" in _error(
        tmp_path, text, {"D.npy": np.ones((2, 1))})
    text = BASE + '\n[actuators]\nlayout = "floors"\nnames = ["a", "b"]\n'
    assert "[actuators] names must have one name per actuator (3), got 2" in _error(
        tmp_path, text)


def test_imsc_Q_shape(tmp_path):
    text = replace(BASE, 'method = "mimsc"', 'method = "both"') + "Q = [1.0, 2.0, 3.0]\nR = 1.0\n"
    text = text.replace("[design]\n", "[design]\n", 1)
    msg = _error(tmp_path, text)
    assert "[design] Q must be a pair [Q_q, Q_dq], a 2x2 matrix, or one per controlled " \
           "mode (1), got shape (3,)" in msg


def test_not_toml_and_missing_file(tmp_path):
    msg = _error(tmp_path, "[structure\nmasses = 1")
    assert "not valid TOML" in msg
    with pytest.raises(DesignFileError, match="design file not found"):
        load_design_file(tmp_path / "absent.toml")
    assert issubclass(DesignFileError, ValueError)


def test_missing_tables(tmp_path):
    assert "[structure] table is required" in _error(tmp_path, '[design]\nmethod = "mimsc"\n')
    text = BASE[:BASE.index("[design]")]
    assert "[design] table is required" in _error(tmp_path, text)
    text = 'structure = 3\n' + BASE[BASE.index("[design]"):]
    assert "structure must be a table [structure], got an integer 3" in _error(tmp_path, text)


def test_infeasible_design_is_a_design_file_error(tmp_path):
    """Two controlled modes with one actuator: m < R (paper Appendix B)."""
    text = replace(BASE, "modes = 1", "modes = 2") + '\n[actuators]\nlocations = [2]\n'
    d = load_design_file(write(tmp_path, text))
    with pytest.raises(DesignFileError, match=r"MODEL.toml: \[design\] the MIMSC design "
                                              r"failed: 1 actuators cannot control 2 modes"):
        d.design()


# ---------------------------------------------------------------------------
# format versions: zero-based indices


V1_INDEX_EDITS = [
    ("design modes", ("modes = 1", "modes = [1]"), "[design] modes lists mode numbers"),
    ("damping modes", ('type = "modal"\nratios = 0.02',
                       'type = "rayleigh"\nratios = 0.02\nmodes = [1, 2]'),
     "[damping] modes lists mode numbers"),
    ("actuator locations", ("R1 = 0.1", "R1 = 0.1\n[actuators]\nlocations = [1, 3]"),
     "[actuators] locations lists floor or story numbers"),
]


@pytest.mark.parametrize("header", ["", "format_version = 1\n"], ids=["absent", "1"])
@pytest.mark.parametrize("what, edit, expected", V1_INDEX_EDITS,
                         ids=[e[0] for e in V1_INDEX_EDITS])
def test_version_1_file_with_indices_is_refused_with_advice(tmp_path, header, what,
                                                           edit, expected):
    text = header + replace(BASE, "format_version = 2\n", "").replace(*edit)
    msg = _error(tmp_path, text)
    assert expected in msg
    assert "subtract 1 from each index" in msg and "format_version = 2" in msg


def test_version_1_file_without_indices_is_read(tmp_path):
    d = load_design_file(write(tmp_path, replace(BASE, "format_version = 2\n", "")))
    assert d.modes == (0,) and d.structure.n == 3


def test_version_2_indices_are_zero_based(tmp_path):
    text = replace(BASE, "modes = 1", "modes = [0, 2]")
    text = replace(text, 'type = "modal"\nratios = 0.02',
                   'type = "rayleigh"\nratios = 0.02\nmodes = [0, 2]')
    text += '\n[actuators]\nlocations = [0, 2]\n'
    d = load_design_file(write(tmp_path, text))
    assert d.modes == (0, 2)
    np.testing.assert_allclose(d.structure.D, [[1, 0], [0, 0], [0, 1]])
    xi = modalctl.modal_analysis(d.structure).xi
    np.testing.assert_allclose(xi[[0, 2]], 0.02, rtol=1e-10)
    assert d.structure.dof_names == ("floor 0", "floor 1", "floor 2")


@pytest.mark.parametrize("value", ["3", "0", '"2"', "true"])
def test_unknown_format_version(tmp_path, value):
    msg = _error(tmp_path, replace(BASE, "format_version = 2", f"format_version = {value}"))
    assert "format_version must be 1 or 2" in msg


def test_shipped_files_are_version_2():
    assert SIX_STORY.read_text().count("format_version = 2") == 1
    text = (ROOT / "docs" / "design-file.md").read_text()
    for block in re.findall(r"```toml\n(.*?)```", text, re.S):
        assert block.startswith("format_version = 2"), block[:40]


# ---------------------------------------------------------------------------
# reading: paths, encodings, bounds


def test_error_shows_the_path_as_given(tmp_path, monkeypatch):
    (tmp_path / "models").mkdir()
    write(tmp_path / "models", replace(BASE, "R1 = 0.1", "R1 = -1"))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(DesignFileError) as info:
        load_design_file("models/MODEL.toml")
    assert str(info.value).startswith("models/MODEL.toml: [design] R1 must be > 0")


def test_byte_order_mark_is_ignored(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + textwrap.dedent(BASE).encode())
    assert load_design_file(path).name == "test model"


@pytest.mark.parametrize("value", ["100000", "9223372036854775807"])
def test_floors_above_the_maximum_are_refused(tmp_path, value):
    text = replace(BASE, "masses = [2.0e5, 2.0e5, 1.5e5]\nstiffnesses = [3.0e8, 2.5e8, 2.0e8]",
                   f"masses = 2.0e5\nstiffnesses = 3.0e8\nfloors = {value}")
    msg = _error(tmp_path, text)
    assert f"[structure] floors must be at most {modalctl.io.design_file.MAX_DOFS}" in msg
    assert value in msg


def test_long_lists_and_large_matrices_are_refused(tmp_path):
    n = modalctl.io.design_file.MAX_DOFS + 1
    text = replace(BASE, "masses = [2.0e5, 2.0e5, 1.5e5]", f"masses = {[1.0] * n}")
    assert f"[structure] masses has {n} entries; a design file may describe at most" \
        in _error(tmp_path, text)
    text = replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]", 'K = "K.npy"')
    assert f"[structure] K is {n} x 1; a design file may describe at most" in _error(
        tmp_path, text, {"K.npy": np.zeros((n, 1))})


def test_shear_building_above_1000_floors_is_sparse(tmp_path):
    import scipy.sparse as sps
    text = replace(BASE, "masses = [2.0e5, 2.0e5, 1.5e5]\nstiffnesses = [3.0e8, 2.5e8, 2.0e8]",
                   "masses = 2.0e5\nstiffnesses = 3.0e8\nfloors = 1001")
    st = load_design_file(write(tmp_path, text)).structure
    assert st.n == 1001 and sps.issparse(st.M) and sps.issparse(st.K)
    assert st.K.nnz == 3 * 1001 - 2
    text = replace(text, "floors = 1001", "floors = 1000")
    assert not sps.issparse(load_design_file(write(tmp_path, text)).structure.K)


def test_overflowing_stiffness_names_file_and_key(tmp_path):
    text = replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]", "stiffnesses = 1e308")
    msg = _error(tmp_path, text)
    assert "[structure] stiffnesses are too large" in msg


def test_matrix_file_is_relative_to_the_design_file(tmp_path, monkeypatch):
    (tmp_path / "models").mkdir()
    np.save(tmp_path / "models" / "K.npy", np.array(examples.UCLA_K))
    np.save(tmp_path / "K.npy", np.eye(5))  # a decoy in the current directory
    text = replace(BASE, "masses = [2.0e5, 2.0e5, 1.5e5]\nstiffnesses = [3.0e8, 2.5e8, 2.0e8]",
                   'masses = 1.0e5\nK = "K.npy"')
    write(tmp_path / "models", text)
    monkeypatch.chdir(tmp_path)
    d = load_design_file("models/MODEL.toml")
    np.testing.assert_allclose(d.structure.K, examples.UCLA_K)


def _k_file(tmp_path, name):
    return replace(BASE, "stiffnesses = [3.0e8, 2.5e8, 2.0e8]", f'K = "{name}"')


def test_matrix_file_must_be_a_regular_file(tmp_path):
    import os
    (tmp_path / "dir.npy").mkdir()
    assert "K file 'dir.npy' is a directory, not a file" in _error(
        tmp_path, _k_file(tmp_path, "dir.npy"))
    os.mkfifo(tmp_path / "fifo.csv")  # opening must not wait for a writer
    assert "K file 'fifo.csv' is not a regular file" in _error(
        tmp_path, _k_file(tmp_path, "fifo.csv"))
    (tmp_path / "zero.npy").symlink_to("/dev/zero")
    assert "K file 'zero.npy' is not a regular file" in _error(
        tmp_path, _k_file(tmp_path, "zero.npy"))


def test_design_file_must_be_a_regular_file(tmp_path):
    import os
    os.mkfifo(tmp_path / "fifo.toml")
    with pytest.raises(DesignFileError, match="fifo.toml: not a design file: not a "
                                              "regular file"):
        load_design_file(tmp_path / "fifo.toml")


def test_matrix_file_size_is_bounded(tmp_path, monkeypatch):
    monkeypatch.setattr(modalctl.io.design_file, "MAX_FILE_BYTES", 1000)
    np.savetxt(tmp_path / "K.txt", np.eye(30))
    assert re.search(r"K file 'K\.txt' is \d+ bytes, more than the 1000 bytes",
                     _error(tmp_path, _k_file(tmp_path, "K.txt")))


@pytest.mark.parametrize("name, content", [
    ("K.txt", "1 2 3\n4 SECRET 6\n7 8 9\n"),
    ("K.csv", "password = SECRET\n"),
    ("K.npy", "SECRET token\n"),
    ("K.csv", "\x00\x01SECRET\xff\n"),
])
def test_unreadable_matrix_file_is_not_echoed(tmp_path, name, content):
    (tmp_path / name).write_bytes(content.encode("latin-1"))
    msg = _error(tmp_path, _k_file(tmp_path, name))
    assert "SECRET" not in msg and f"K file {name!r}" in msg


def test_complex_matrix_files_are_refused(tmp_path):
    np.save(tmp_path / "K.npy", np.eye(3) * (1 + 1j))
    assert "K file 'K.npy' holds complex values" in _error(tmp_path, _k_file(tmp_path, "K.npy"))
    (tmp_path / "K.csv").write_text("1,0,0\n0,1+2j,0\n0,0,1\n")
    assert "K file 'K.csv' line 2, column 1: a complex number" in _error(
        tmp_path, _k_file(tmp_path, "K.csv"))


def test_design_file_never_changes_warning_filters():
    import inspect
    src = inspect.getsource(modalctl.io.design_file)
    assert "catch_warnings" not in src and "simplefilter" not in src


# ---------------------------------------------------------------------------
# an undamped model (no [damping], documented as optional)

UNDAMPED = BASE.replace('[damping]\ntype = "modal"\nratios = 0.02\n', "")


def test_undamped_design_prints_a_complete_result(tmp_path, capsys):
    from modalctl.cli import main
    assert "[damping]" not in UNDAMPED
    path = write(tmp_path, UNDAMPED)
    assert main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    assert "spillover: cannot be computed: uncontrolled modes 1, 2 have no damping" in out
    assert "give the structure damping" in out
    # the stability policy: h2_table refuses a loop without stationary variance
    assert "H2 norms: cannot be computed: the closed loop 'uncontrolled' is not " \
        "asymptotically stable" in out


def test_undamped_design_report_says_what_cannot_be_computed(tmp_path):
    with pytest.warns(modalctl.StabilityWarning, match="uncontrolled mode 1"):
        rep = modalctl.design_report(write(tmp_path, UNDAMPED), tmp_path / "out",
                                     progress=False)
    md = rep.markdown.read_text()
    assert "cannot be computed" in md
    assert "uncontrolled modes 1, 2 have no damping" in md
    assert "Frequency domain" in md


def _floors(n, extra=""):
    return replace(BASE, "masses = [2.0e5, 2.0e5, 1.5e5]\nstiffnesses = [3.0e8, 2.5e8, 2.0e8]",
                   f"masses = 2.0e5\nstiffnesses = 3.0e8\nfloors = {n}") + extra


def test_evaluation_modes_default_and_bounds(tmp_path):
    # internal: the documented bounds of [evaluation] modes
    from modalctl.io.design_file import DEFAULT_EVALUATION_MODES, MAX_EVALUATION_MODES
    assert (DEFAULT_EVALUATION_MODES, MAX_EVALUATION_MODES) == (200, 500)
    # small models: every mode; large ones: the first 200
    assert load_design_file(write(tmp_path, BASE)).evaluation_modes == 3
    assert load_design_file(write(tmp_path, _floors(300))).evaluation_modes == 200
    d = load_design_file(write(tmp_path, _floors(300, "\n[evaluation]\nmodes = 12\n")))
    assert d.evaluation_modes == 12
    big = _floors(1200, "\n[evaluation]\nmodes = 500\n")
    assert load_design_file(write(tmp_path, big)).evaluation_modes == 500
    # controlled modes beyond the default are covered, with an uncontrolled one
    d = load_design_file(write(tmp_path, replace(_floors(300), "modes = 1", "modes = [250]")))
    assert d.evaluation_modes == 251


@pytest.mark.parametrize("n, value, expected", [
    (1200, "501", r"\[evaluation\] modes must be in 2\.\.500 \(at most 500, the largest"),
    (1200, "2**63".replace("2**63", str(2 ** 63)), r"\[evaluation\] modes must be in 2\.\.500"),
    (3, "4", r"\[evaluation\] modes must be in 2\.\.3 \(at most the 3 modes"),
    (300, "1", r"\[evaluation\] modes must be in 2\.\.300 \(at least every controlled mode"),
    (300, "12.0", r"\[evaluation\] modes must be an integer \(a number of modes\), got a number 12\.0"),
    (300, "true", r"\[evaluation\] modes must be an integer"),
])
def test_evaluation_modes_refused(tmp_path, n, value, expected):
    text = _floors(n, f"\n[evaluation]\nmodes = {value}\n")
    assert re.search(expected, _error(tmp_path, text))


def test_controlled_modes_beyond_the_evaluation_bound_refused(tmp_path):
    for modes, top, low in (("[600]", 600, 601), ("500", 499, 501)):
        text = replace(_floors(1200), "modes = 1", f"modes = {modes}")
        msg = _error(tmp_path, text)
        assert re.search(r"\[design\] modes: the analysis covers at most 500 modes, "
                         r"so on this 1200-DOF model every controlled mode and an "
                         r"uncontrolled one must lie among modes 0\.\.499, got "
                         rf"controlled modes up to {top} \(needing {low}\)", msg), msg
    text = replace(_floors(1200), "modes = 1", "modes = [499]")
    assert load_design_file(write(tmp_path, text)).evaluation_modes == 500


# ---------------------------------------------------------------------------
# [sensors] and [estimator]: output feedback

SENSED = BASE + """
[sensors]
channels = ["a[0]", "a[2]"]
noise = [1e-5, 2e-5]

[estimator]
kind = "kalman"
process_noise = [1e-3, 2e-3]
extra_modes = [1]
"""


def test_sensors_and_kalman_filter(tmp_path):
    d = load_design_file(write(tmp_path, SENSED))
    assert d.sensors.channels == ("a[0]", "a[2]")
    assert d.sensors.noise.tolist() == [1e-5, 2e-5]
    assert d.estimator["kind"] == "kalman" and d.estimator["extra_modes"] == (1,)
    controllers = d.design()
    est = d.estimators(controllers)
    kf = est["MIMSC"]
    assert isinstance(kf, modalctl.KalmanFilter) and kf.modes == (0, 1)
    # the same filter as the Python API builds, with S0 of [analysis]
    ref = modalctl.kalman_filter(controllers["MIMSC"],
                                 modalctl.sensors(d.structure, ["a[0]", "a[2]"],
                                                  [1e-5, 2e-5]),
                                 S0=d.S0, process_noise=[1e-3, 2e-3], extra_modes=[1])
    assert np.array_equal(kf.L, ref.L) and np.array_equal(kf.P, ref.P)
    assert kf.S0 == 0.0159
    # without controllers given, design() is run
    assert np.array_equal(d.estimators()["MIMSC"].L, kf.L)


def test_defaults_kalman_and_no_sensors(tmp_path):
    d = load_design_file(write(tmp_path, BASE + '[sensors]\nchannels = ["v[2]"]\n'
                                              'noise = 1e-6\n'))
    assert d.estimator == {"kind": "kalman", "process_noise": None, "extra_modes": ()}
    kf = d.estimators()["MIMSC"]
    assert kf.modes == (0,) and np.all(kf.error_poles.real < 0)
    plain = load_design_file(write(tmp_path, BASE, "plain.toml"))
    assert plain.sensors is None and plain.estimator is None
    assert plain.estimators() == {}


def test_noise_asd_is_the_datasheet_density(tmp_path):
    text = BASE + '[sensors]\nchannels = ["a[0]", "a[2]"]\nnoise_asd = [1e-4, 3e-4]\n'
    d = load_design_file(write(tmp_path, text))
    expected = modalctl.psd_from_datasheet([1e-4, 3e-4], density="asd")
    assert np.array_equal(d.sensors.noise, expected)
    # S = G / (4 pi), G the square of the density
    np.testing.assert_allclose(d.sensors.noise, np.array([1e-8, 9e-8]) / (4 * np.pi),
                               rtol=1e-15)


def test_modal_filter(tmp_path):
    text = BASE + ('[sensors]\nchannels = ["z[2]", "v[2]", "drift[0]"]\nnoise = 0.0\n'
                   '[estimator]\nkind = "modal-filter"\n')
    d = load_design_file(write(tmp_path, text))
    mf = d.estimators()["MIMSC"]
    assert isinstance(mf, modalctl.ModalFilter) and mf.F.shape == (2, 3)


def test_shipped_six_story_file_has_accelerometers_and_a_kalman_filter():
    d = load_design_file(SIX_STORY)
    assert d.sensors.channels == ("a[1]", "a[3]", "a[5]")
    assert np.array_equal(d.sensors.noise, np.full(3, modalctl.psd_from_datasheet(
        1e-4, density="asd")))
    est = d.estimators()
    assert set(est) == {"IMSC", "MIMSC"}
    assert all(isinstance(e, modalctl.KalmanFilter) for e in est.values())


SENSOR_ERRORS = [
    ("unknown sensors key", ("noise = [1e-5, 2e-5]", "noise = [1e-5, 2e-5]\ngain = 1"),
     "[sensors] unknown key 'gain'"),
    ("unknown estimator key", ('kind = "kalman"', 'kind = "kalman"\nQN = 1'),
     "[estimator] unknown key 'QN'"),
    ("channels missing", ('channels = ["a[0]", "a[2]"]\n', ""),
     "[sensors] channels is required"),
    ("channels not a list", ('channels = ["a[0]", "a[2]"]', 'channels = "a[0]"'),
     "[sensors] channels must be a non-empty list of plant outputs such as \"a[2]\", "
     "got a string 'a[0]'"),
    ("channels empty", ('channels = ["a[0]", "a[2]"]', "channels = []"),
     "[sensors] channels must be a non-empty list"),
    ("channel not a string", ('channels = ["a[0]", "a[2]"]', 'channels = ["a[0]", 2]'),
     "[sensors] channels entry 1 must be a plant output name such as \"a[2]\", got "
     "an integer 2"),
    ("channel out of range", ('channels = ["a[0]", "a[2]"]', 'channels = ["a[0]", "a[3]"]'),
     "[sensors] channels entry 1: sensor channel 'a[3]': index 3 is out of range 0..2 "
     "for a 3-DOF structure"),
    ("channel negative", ('channels = ["a[0]", "a[2]"]', 'channels = ["a[-1]", "a[2]"]'),
     "[sensors] channels entry 0: sensor channel 'a[-1]' is not a plant output"),
    ("channel not a sensor", ('channels = ["a[0]", "a[2]"]', 'channels = ["u[0]", "a[2]"]'),
     "[sensors] channels entry 0: sensor channel 'u[0]' is not a plant output"),
    ("noise missing", ("noise = [1e-5, 2e-5]\n", ""),
     "[sensors] noise (two-sided PSD per rad/s) or noise_asd (one-sided datasheet "
     "density per sqrt(Hz)) is required"),
    ("noise twice", ("noise = [1e-5, 2e-5]", "noise = [1e-5, 2e-5]\nnoise_asd = 1e-4"),
     "[sensors] give either noise (two-sided PSD per rad/s) or noise_asd"),
    ("noise negative", ("noise = [1e-5, 2e-5]", "noise = [1e-5, -2e-5]"),
     "[sensors] noise must be >= 0: entry 1 is -2e-05"),
    ("noise wrong count", ("noise = [1e-5, 2e-5]", "noise = [1e-5, 2e-5, 3e-5]"),
     "[sensors] noise must be one number or one per sensor (2), got 3"),
    ("noise wrong type", ("noise = [1e-5, 2e-5]", 'noise = "low"'),
     "[sensors] noise must be a number, got a string 'low'"),
    ("noise zero for kalman", ("noise = [1e-5, 2e-5]", "noise = [1e-5, 0.0]"),
     "[sensors] noise must be > 0 for a Kalman filter ([estimator] kind 'kalman'): the "
     "measurement noise covariance must be positive definite, got 0 for sensor 1 (a[2])"),
    ("asd zero for kalman", ("noise = [1e-5, 2e-5]", "noise_asd = 0.0"),
     "[sensors] noise_asd must be > 0 for a Kalman filter"),
    ("unknown kind", ('kind = "kalman"', 'kind = "luenberger"'),
     "[estimator] kind must be one of 'kalman', 'modal-filter', got 'luenberger'"),
    ("extra mode controlled", ("extra_modes = [1]", "extra_modes = [0]"),
     "[estimator] extra_modes must list uncontrolled modes; mode 0 is controlled "
     "already ([design] modes [0])"),
    ("extra mode out of range", ("extra_modes = [1]", "extra_modes = [3]"),
     "[estimator] extra_modes must be mode indices in 0..2, got 3"),
    ("extra mode not an integer", ("extra_modes = [1]", "extra_modes = [1.5]"),
     "[estimator] extra_modes must be mode indices (integers from 0), got a number 1.5"),
    ("process noise count", ("process_noise = [1e-3, 2e-3]", "process_noise = [1e-3]"),
     "[estimator] process_noise must be one number or one per estimated mode (2: the "
     "controlled modes, then extra_modes), got 1"),
    ("process noise negative", ("process_noise = [1e-3, 2e-3]", "process_noise = -1.0"),
     "[estimator] process_noise must be >= 0, got -1"),
    ("process noise for a modal filter", ('kind = "kalman"', 'kind = "modal-filter"'),
     "[estimator] extra_modes is not used by kind 'modal-filter'"),
]


@pytest.mark.parametrize("what, edit, expected", SENSOR_ERRORS,
                         ids=[e[0] for e in SENSOR_ERRORS])
def test_sensor_and_estimator_errors_name_table_and_key(tmp_path, what, edit, expected):
    msg = _error(tmp_path, replace(SENSED, *edit))
    assert expected in msg, f"{what}: got {msg!r}"


@pytest.mark.parametrize("tables, expected", [
    ('[estimator]\nkind = "kalman"\n', "[estimator] needs a [sensors] table"),
    ('sensors = 3\n', "sensors must be a table [sensors], got an integer 3"),
    ('[sensors]\nchannels = ["z[2]", "a[1]"]\nnoise = 0.0\n[estimator]\n'
     'kind = "modal-filter"\n',
     "[sensors] channels must be displacement, drift and velocity sensors for "
     "[estimator] kind 'modal-filter', got accelerometer 'a[1]'; use kind 'kalman'"),
    ('[sensors]\nchannels = ["v[2]", "v[1]"]\nnoise = 0.0\n[estimator]\n'
     'kind = "modal-filter"\n',
     "[sensors] channels must hold at least 1 displacement (or drift) sensor for a "
     "modal filter of 1 controlled mode ([estimator] kind 'modal-filter'), got 0"),
    ('[sensors]\nchannels = ["z[2]", "v[1]"]\nnoise = 0.0\n[estimator]\n'
     'kind = "modal-filter"\nprocess_noise = 1.0\n',
     "[estimator] process_noise is not used by kind 'modal-filter'"),
])
def test_sensor_table_errors(tmp_path, tables, expected):
    # a top-level key ("sensors = 3") must precede the tables
    text = tables + BASE if tables.startswith("sensors =") else BASE + tables
    msg = _error(tmp_path, text)
    assert expected in msg, msg


def test_sensors_need_format_version_2(tmp_path):
    text = SENSED.replace("format_version = 2\n", "")
    msg = _error(tmp_path, text)
    assert "[sensors] needs format_version = 2 (zero-based indices)" in msg


def test_sensor_and_estimated_mode_counts_are_bounded(tmp_path, monkeypatch):
    n = modalctl.io.design_file.MAX_SENSORS + 1
    text = replace(SENSED, 'channels = ["a[0]", "a[2]"]',
                   "channels = [" + ", ".join(['"a[0]"'] * n) + "]")
    text = replace(text, "noise = [1e-5, 2e-5]", "noise = 1e-5")
    msg = _error(tmp_path, text)
    assert f"[sensors] channels lists {n} sensors; a design file may have at most " \
           f"{n - 1}" in msg
    monkeypatch.setattr(modalctl.io.design_file, "MAX_ESTIMATED_MODES", 1)
    msg = _error(tmp_path, SENSED)
    assert "[estimator] a Kalman filter of a design file estimates at most 1 modes " \
           "(controlled plus extra_modes), got 2" in msg


def test_estimator_that_cannot_be_built_names_the_design(tmp_path):
    # a fixed-fixed chain: mode 1 is [1, 0, -1], its node at the only sensor
    text = """
    format_version = 2
    [structure]
    masses = 1.0
    K = [[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]]
    [damping]
    ratios = 0.02
    [design]
    method = "both"
    modes = [1]
    Q = [1.0, 1.0]
    R = 1.0
    Q1 = 1.0
    Q2 = 1.0
    R1 = 1.0
    [sensors]
    channels = ["a[1]"]
    noise = 1e-5
    """
    d = load_design_file(write(tmp_path, text))
    with pytest.raises(DesignFileError, match=r"MODEL\.toml: \[estimator\] the kalman "
                                              r"estimator of the IMSC design failed: "
                                              r"mode 1 cannot be estimated"):
        d.estimators()


@pytest.mark.parametrize("kind", ["kalman", "modal-filter"])
def test_output_feedback_check_on_fewer_modes_matches_interconnect(kind):
    # output_feedback_check is internal (the CLI's verdict); its truncated
    # modal loop is checked against control.interconnect of modal_plant and
    # output_feedback built independently (a Kalman filter: sensor
    # feed-through from u; a modal filter: compensator feed-through)
    import control as ct
    from modalctl.io.design_file import output_feedback_check
    b = examples.six_story()
    c = modalctl.imsc(b, 2, [57.2, 1.0], 2.0)
    if kind == "kalman":
        kf = modalctl.kalman_filter(c, modalctl.sensors(b, ["a[1]", "a[4]", "z[5]"], 1e-5),
                                    S0=0.0159, process_noise=1e-3)
    else:
        kf = modalctl.modal_filter(c, modalctl.sensors(b, ["z[5]", "z[2]", "v[5]", "v[2]"],
                                                       0.0))
    check = output_feedback_check(b, c, kf, 4)
    assert check.loop.startswith("the first 4 of 6 modes")
    assert check.n_states == 8 + kf.n_states
    P = modalctl.modal_plant(c.modal_model, 4, sensors=kf.sensors)
    K = modalctl.output_feedback(c, kf)
    ref = ct.interconnect([P, K], inputs=["ag"], outputs=["y[0]"], check_unused=False)
    np.testing.assert_allclose(np.sort_complex(check.poles),
                               np.sort_complex(np.linalg.eigvals(ref.A)), rtol=1e-8)
    assert check.stable and "stable" in str(check)
    # all modes: the full structure's dense loop
    full = output_feedback_check(b, c, kf)
    cl = modalctl.closed_loop(b, c, estimator=kf, method="direct")
    assert full.n_states == cl.nstates == 12 + kf.n_states
    assert full.loop == "the full 6-DOF structure"
    np.testing.assert_allclose(np.sort_complex(full.poles),
                               np.sort_complex(np.linalg.eigvals(cl.A)), rtol=1e-10)
    np.testing.assert_allclose(full.observation_spillover,
                               np.linalg.norm(kf.observation_spillover, 2))


# ---------------------------------------------------------------------------
# [implementation]: actuators, delay, sampling, force limits

IMPLEMENTED = BASE + """
[implementation]
actuator_tau = [0.01, 0.02, 0.02]
delay = 0.004
pade_order = 3
force_limit = 2e6
"""


def test_implementation_options_build_the_closed_loop(tmp_path):
    d = load_design_file(write(tmp_path, IMPLEMENTED))
    assert d.implementation["pade_order"] == 3
    opts = d.closed_loop_options()
    assert sorted(opts) == ["actuator", "delay", "force_limit", "pade_order"]
    assert opts["delay"] == 0.004 and opts["pade_order"] == 3
    assert opts["force_limit"] == 2e6
    np.testing.assert_allclose(-1.0 / np.diag(opts["actuator"].A), [0.01, 0.02, 0.02])
    c = d.design()["MIMSC"]
    loop = modalctl.closed_loop(d.structure, c, method="direct", **opts)
    by_hand = modalctl.closed_loop(
        d.structure, c, method="direct", delay=0.004, pade_order=3, force_limit=2e6,
        actuator=modalctl.first_order_actuator([0.01, 0.02, 0.02]))
    np.testing.assert_allclose(np.sort_complex(loop.linear.poles()),
                               np.sort_complex(by_hand.linear.poles()), atol=1e-8)


def test_implementation_sampled_and_defaults(tmp_path):
    d = load_design_file(write(tmp_path, BASE + "[implementation]\nsample_time = 0.005\n"
                               "computation_delay = true\nactuator_tau = 0.01\n"))
    assert d.closed_loop_options()["sample_time"] == 0.005
    assert d.closed_loop_options()["computation_delay"] is True
    assert d.closed_loop_options()["actuator"].ninputs == 1       # SISO, every channel
    empty = load_design_file(write(tmp_path, BASE + "[implementation]\n"))
    assert empty.closed_loop_options() == {}
    plain = load_design_file(write(tmp_path, BASE))
    assert plain.implementation is None and plain.closed_loop_options() == {}


def test_implementation_sampled_with_force_limits(tmp_path):
    from modalctl.io.design_file import implementation_check
    d = load_design_file(write(tmp_path, BASE + "[implementation]\nsample_time = 0.005\n"
                               "force_limit = 2e6\nactuator_tau = 0.01\n"))
    c = d.design()["MIMSC"]
    check = implementation_check(d, "MIMSC", c)
    assert type(check.loop).__name__ == "SampledSaturatedLoop" and check.stable
    assert "force limits 2e+06 N" in str(check)


def test_implementation_check_is_the_loops_stability(tmp_path):
    from modalctl.io.design_file import implementation_check
    d = load_design_file(write(tmp_path, IMPLEMENTED))
    c = d.design()["MIMSC"]
    check = implementation_check(d, "MIMSC", c)
    assert check.stable and check.unstable_pole is None
    assert check.unstable_pole == check.loop.unstable_pole()
    text = str(check)
    assert "first-order actuators tau = [0.01, 0.02, 0.02] s, delay 0.004 s" in text
    assert "force limits 2e+06 N" in text and "Pade order 3" in text
    assert "stable, largest real part" in text
    # a delay far beyond the loop's margin destabilises it: the check says so
    slow = load_design_file(write(tmp_path, BASE.replace("R1 = 0.1", "R1 = 1e-4")
                                  + "[implementation]\ndelay = 0.5\n"))
    with pytest.warns(modalctl.StabilityWarning):
        bad = implementation_check(slow, "MIMSC", slow.design()["MIMSC"])
    assert not bad.stable and bad.unstable_pole.real >= 0
    assert "UNSTABLE, pole at" in str(bad)


def test_implementation_check_names_the_table_when_the_loop_cannot_be_built(tmp_path):
    from modalctl.io.design_file import implementation_check
    d = load_design_file(write(tmp_path, BASE + "[implementation]\nsample_time = 5.0\n"))
    with pytest.raises(DesignFileError, match=r"\[implementation\] the MIMSC loop "
                       r"cannot be built: .*sample"):
        implementation_check(d, "MIMSC", d.design()["MIMSC"])


IMPLEMENTATION_ERRORS = [
    ("unknown key", "tau = 0.01", "[implementation] unknown key 'tau'"),
    ("tau zero", "actuator_tau = 0.0", "[implementation] actuator_tau must be > 0, got 0"),
    ("tau count", "actuator_tau = [0.01, 0.02]",
     "[implementation] actuator_tau must be one number or one per actuator (3), got 2"),
    ("tau in ms", "actuator_tau = 20.0",
     "[implementation] actuator_tau must be at most 10 s (a time in s, not ms), got 20"),
    ("tau type", 'actuator_tau = "fast"',
     "[implementation] actuator_tau must be a number, got a string 'fast'"),
    ("delay negative", "delay = -0.01", "[implementation] delay must be >= 0, got -0.01"),
    ("pade order", "delay = 0.01\npade_order = 11",
     "[implementation] pade_order must be an integer in 1..10, got an integer 11"),
    ("pade order float", "delay = 0.01\npade_order = 2.0",
     "[implementation] pade_order must be an integer in 1..10, got a number 2.0"),
    ("pade order alone", "pade_order = 3", "[implementation] pade_order needs delay"),
    ("sample time zero", "sample_time = 0.0",
     "[implementation] sample_time must be > 0, got 0"),
    ("computation delay type", "sample_time = 0.01\ncomputation_delay = 1",
     "[implementation] computation_delay must be true or false, got an integer 1"),
    ("computation delay alone", "computation_delay = true",
     "[implementation] computation_delay needs sample_time"),
    ("force limit zero", "force_limit = [1e6, 0.0, 1e6]",
     "[implementation] force_limit must be > 0: entry 1 is 0"),
    ("force limit count", "force_limit = [1e6, 1e6]",
     "[implementation] force_limit must be one number or one per actuator (3), got 2"),
]


@pytest.mark.parametrize("what, body, expected", IMPLEMENTATION_ERRORS,
                         ids=[e[0] for e in IMPLEMENTATION_ERRORS])
def test_implementation_errors_name_table_and_key(tmp_path, what, body, expected):
    msg = _error(tmp_path, BASE + "[implementation]\n" + body + "\n")
    assert expected in msg, f"{what}: got {msg!r}"


def test_implementation_is_bounded_in_size(tmp_path, monkeypatch):
    monkeypatch.setattr(modalctl.io.design_file, "MAX_IMPLEMENTATION_DOFS", 2)
    msg = _error(tmp_path, BASE + "[implementation]\ndelay = 0.01\n")
    assert "[implementation] is available up to 2 DOFs (the loop with implementation " \
           "effects is dense), this model has 3" in msg
    msg = _error(tmp_path, "implementation = 1\n" + BASE)
    assert "implementation must be a table [implementation], got an integer 1" in msg
