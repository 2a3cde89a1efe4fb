"""Study files (docs/study-file.md): parsing, checks, and the messages naming file, table, key."""

import pickle
import re
from pathlib import Path

import numpy as np
import pytest

import modalctl as mc
import modalctl.io.study_file as sf

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "six_story_study.toml"

BASE = """format_version = 2
[structure]
masses = 3.456e5
stiffnesses = 3.405e8
floors = 3
[damping]
ratios = 0.02
[designs.MIMSC]
method = "mimsc"
Q1 = 1e5
Q2 = 1e5
R1 = 0.1
[motions]
synthetic = "white_noise"
count = 2
duration = 2.0
dt = 0.01
"""


def write(tmp_path, text, name="STUDY.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_documented_example_is_the_example_file():
    doc = (ROOT / "docs" / "study-file.md").read_text()
    block = re.search(r"This is `docs/six_story_study.toml`.*?```toml\n(.*?)```", doc,
                      re.S).group(1)
    assert block == EXAMPLE.read_text()


def test_example_file_reads_structure_designs_motions_uncertainty_options():
    s = sf.load_study_file(EXAMPLE)
    assert s.structure.n == 6 and list(s.designs) == ["IMSC", "MIMSC"]
    assert s.designs["MIMSC"]["weights"] == {"Q1": 1e5, "Q2": 1e5, "R1": 0.1}
    assert s.motions == {"synthetic": "white_noise", "count": 4, "seed": 0,
                         "duration": 5.0, "dt": 0.01, "scale": None,
                         "params": {"S0": 0.0159, "f_max": 10.0}}
    assert s.uncertainty == {"mass": (0.0,), "stiffness": (0.1,), "samples": 2, "seed": 0}
    assert s.options == {"force_limit": 2e6}
    assert s.metrics == {"roof": 5, "keep": None}
    assert s.scheduler == "synchronous" and s.swept_cov is None
    # IMSC, MIMSC and the uncontrolled runs, 4 motions, 2 samples
    assert s.runs() == 3 * 4 * 2


def test_controllers_equal_the_designers_of_the_same_weights():
    s = sf.load_study_file(EXAMPLE)
    c = s.controllers()
    ref = mc.mimsc(s.structure, [0], 1e5, 1e5, 0.1)
    np.testing.assert_allclose(c["MIMSC"].G1, ref.G1, rtol=1e-12)
    ref = mc.imsc(s.structure, [0], np.diag([57.2, 1.0]), 2.0)
    np.testing.assert_allclose(c["IMSC"].G1, ref.G1, rtol=1e-12)


def test_redesign_gives_a_picklable_design_function_and_uncontrolled_none(tmp_path):
    text = BASE.replace('R1 = 0.1', 'R1 = 0.1\nredesign = true') + \
        '[designs.none]\nmethod = "uncontrolled"\n'
    s = sf.load_study_file(write(tmp_path, text))
    c = s.controllers()
    assert c["none"] is None
    f = pickle.loads(pickle.dumps(c["MIMSC"]))
    np.testing.assert_allclose(f(s.structure).G1,
                               mc.mimsc(s.structure, [0], 1e5, 1e5, 0.1).G1)
    # the uncontrolled design is counted once, not added again
    assert s.runs() == 2 * 2


def test_records_folder_is_relative_to_the_file_with_scale(tmp_path):
    text = BASE.split("[motions]")[0] + ('[motions]\nrecords = "recs"\nunits = "g"\n'
                                         'dt = 0.01\nscale = {sa = 2.0, period = 1.0}\n')
    s = sf.load_study_file(write(tmp_path, text))
    assert s.motions == {"records": tmp_path / "recs", "units": "g", "dt": 0.01,
                         "scale": ("sa", 1.0, 2.0)}


def test_a_stiffness_sweep_gives_one_uncertainty_per_level(tmp_path):
    s = sf.load_study_file(write(tmp_path, BASE + "[uncertainty]\nstiffness = [0.0, 0.1, "
                                                  "0.2]\nmass = 0.05\nsamples = 3\n"))
    assert s.uncertainty["stiffness"] == (0.0, 0.1, 0.2)
    assert s.uncertainty["mass"] == (0.05, 0.05, 0.05)
    assert s.swept_cov == "stiffness"
    assert s.runs() == 2 * 2 * 3 * 3


def test_options_are_those_of_study(tmp_path):
    text = BASE + ('[options]\nsensors = ["a[1]", "a[2]"]\nsensor_noise = [1e-6, 2e-6]\n'
                   'process_noise = 1e-3\nactuator_tau = 0.01\ndelay = 0.005\n'
                   'pade_order = 3\nforce_limit = [1e5, 2e5, 3e5]\nS0 = 0.0159\n')
    s = sf.load_study_file(write(tmp_path, text))
    assert s.options == {"sensors": ["a[1]", "a[2]"], "sensor_noise": [1e-6, 2e-6],
                         "estimator": "kalman", "process_noise": 1e-3, "S0": 0.0159,
                         "actuator": 0.01, "delay": 0.005, "pade_order": 3,
                         "force_limit": [1e5, 2e5, 3e5]}


def test_tradeoff_and_scheduler_address(tmp_path):
    text = 'scheduler = "tcp://127.0.0.1:8786"\n' + BASE + \
        '[tradeoff]\nweights = {imsc = [1.0, 2.0], mimsc = [0.1]}\nstatistic = "rms"\n'
    s = sf.load_study_file(write(tmp_path, text))
    assert s.scheduler == "tcp://127.0.0.1:8786"
    assert s.tradeoff == {"kinds": ("imsc", "mimsc"),
                          "weights": {"imsc": (1.0, 2.0), "mimsc": (0.1,)},
                          "statistic": "rms"}
    # the fixed weights come from the file's MIMSC design; no IMSC design: defaults
    assert s.tradeoff_weights() == {"mimsc": {"modes": [0], "Q1": 1e5, "Q2": 1e5,
                                              "normalization": "unit",
                                              "method": "closed-form"}}


@pytest.mark.parametrize("change, message", [
    (("R1 = 0.1", "R1 = -1"), r"STUDY\.toml: \[designs\.MIMSC\] R1 must be > 0, got -1$"),
    (("R1 = 0.1", "R1 = 0.1\nR = 2.0"),
     r"\[designs\.MIMSC\] R is not used by method 'mimsc'"),
    (('method = "mimsc"', 'method = "lqg"'),
     r"\[designs\.MIMSC\] method must be one of 'imsc', 'mimsc', 'uncontrolled', got 'lqg'"),
    (("count = 2", "count = 0"), r"\[motions\] count must be an integer in 1\.\.10000, "
                                 r"got an integer 0"),
    (("count = 2", "count = 2\nunits = 'g'"), r"\[motions\] units is used only with records"),
    (('synthetic = "white_noise"', 'synthetic = "white_noise"\nrecords = "r"'),
     r"\[motions\] needs exactly one of records"),
    (("dt = 0.01", "dt = 3.0"), r"\[motions\] dt must be shorter than duration \(2 s\), got 3"),
    (("floors = 3", "floors = 3\nbogus = 1"), r"\[structure\] unknown key 'bogus'"),
    (("format_version = 2\n", ""), r"STUDY\.toml: format_version must be 2 \(study files "
                                   r"count indices from 0\), got none"),
])
def test_errors_name_the_file_the_table_and_the_key(tmp_path, change, message):
    path = write(tmp_path, BASE.replace(*change))
    with pytest.raises(mc.DesignFileError, match=message):
        sf.load_study_file(path)


@pytest.mark.parametrize("extra, message", [
    ('[options]\nsensors = ["a[7]"]\nsensor_noise = 1e-6\n',
     r"\[options\] sensors entry 0: sensor channel 'a\[7\]'"),
    ('[options]\nsensors = ["a[1]"]\n', r"\[options\] sensor_noise is required with "
                                         r"sensors"),
    ('[options]\nsensors = ["a[1]"]\nsensor_noise = 0.0\n',
     r"\[options\] sensor_noise must be > 0 for a Kalman filter"),
    ('[options]\nsensors = ["a[1]"]\nsensor_noise = 1e-6\n',
     r"\[options\] S0 is required for a Kalman filter"),
    ('[options]\nforce_limit = [1.0, 2.0]\n',
     r"\[options\] force_limit must be one number or one per actuator \(3\), got 2"),
    ('[options]\ndelay = 20.0\n', r"\[options\] delay must be at most 10 s"),
    ('[options]\npade_order = 3\n', r"\[options\] pade_order needs delay"),
    ('[options]\nprocess_noise = 1.0\n', r"\[options\] process_noise needs sensors"),
    ('[uncertainty]\nstiffness = 1.5\n', r"\[uncertainty\] stiffness must be coefficients "
                                         r"of variation below 1"),
    ('[uncertainty]\nstiffness = [0.1, 0.2]\nmass = [0.1, 0.2, 0.3]\n',
     r"\[uncertainty\] mass and stiffness must sweep the same number of levels"),
    ('[metrics]\nroof = 3\n', r"\[metrics\] roof must be an integer in 0\.\.2, got an "
                              r"integer 3"),
    ('[tradeoff]\nweights = [0.0]\n', r"\[tradeoff\] weights must be > 0: entry 0 is 0"),
    ('[tradeoff]\nkinds = ["lqr"]\nweights = [1.0]\n', r"\[tradeoff\] kinds must be a list "
                                                       r"of 'imsc' and 'mimsc'"),
])
def test_table_errors(tmp_path, extra, message):
    with pytest.raises(mc.DesignFileError, match=r"STUDY\.toml: " + message):
        sf.load_study_file(write(tmp_path, BASE + extra))


def test_scheduler_and_designs_errors(tmp_path):
    with pytest.raises(mc.DesignFileError, match=r"STUDY\.toml: scheduler must be one of "
                                                 r"'synchronous', 'threads', 'processes' "
                                                 r"or a scheduler address"):
        sf.load_study_file(write(tmp_path, 'scheduler = "cluster"\n' + BASE))
    with pytest.raises(mc.DesignFileError, match=r"\[designs\] table is required"):
        no_designs = BASE.split("[designs.MIMSC]")[0] + "[motions]" + BASE.split("[motions]")[1]
        sf.load_study_file(write(tmp_path, no_designs))


def test_missing_and_not_regular_files_are_named_as_study_files(tmp_path):
    with pytest.raises(mc.DesignFileError, match=r"nothing\.toml: study file not found"):
        sf.load_study_file(tmp_path / "nothing.toml")
    with pytest.raises(mc.DesignFileError, match=r": not a study file: a directory"):
        sf.load_study_file(tmp_path)


def test_too_many_runs_are_refused_up_front(tmp_path):
    text = BASE.replace("count = 2", "count = 10000") + "[uncertainty]\nstiffness = 0.1\n" \
        "samples = 10000\n"
    with pytest.raises(mc.DesignFileError, match=r"the study asks for 200000000 runs; a "
                                                 r"study file may ask for at most 1000000"):
        sf.load_study_file(write(tmp_path, text))
