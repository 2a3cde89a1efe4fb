"""Packaging facts: the import leaves python-control alone, the README and CI agree."""

import importlib
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_does_not_change_control_defaults():
    code = ("import copy, control; before = copy.deepcopy(control.config.defaults); "
            "import modalctl; assert control.config.defaults == before, "
            "'modalctl changed control.config.defaults'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_public_names_exist():
    mc = importlib.import_module("modalctl")
    missing = [name for name in mc.__all__ if not hasattr(mc, name)]
    assert not missing, f"names in modalctl.__all__ that do not exist: {missing}"


# modalctl.__all__ before the package was split into layer subpackages (issue
# "Architecture"): every one of these names must keep working from the facade.
NAMES_BEFORE_THE_LAYERS = (
    'Structure', 'shear_building', 'floor_actuators', 'interstory_actuators',
    'ModalDamping', 'RayleighDamping', 'modal_damping', 'rayleigh_damping', 'ModalModel',
    'modal_analysis', 'plant', 'modal_plant', 'identify_masses', 'ModalController', 'imsc',
    'mimsc', 'closed_loop', 'examples', 'config', 'SpilloverReport', 'spillover',
    'ModalClosedLoop', 'modal_closed_loop', 'GroundMotion', 'band_limited_white_noise',
    'kanai_tajimi', 'kanai_tajimi_psd', 'near_fault_substitute', 'read_record',
    'write_text_record', 'SimulationResult', 'simulate', 'Comparison', 'compare',
    'higher_mode_response', 'plot_time_histories', 'plot_higher_mode_contributions',
    'plot_ground_motion', 'DesignError', 'RecordFormatError', 'ModalctlWarning',
    'SpilloverWarning', 'DampingCouplingWarning', 'RepeatedFrequencyWarning', '__version__',
    'save_controller', 'load_controller', 'versions', 'SavedDesignError',
    'StabilityWarning', 'IllConditioningWarning', 'OverdampedModeWarning',
    'ImplausibleRecordWarning', 'OutputConflictError', 'OutputLockedError',
    'bode_comparison', 'singular_values_comparison', 'pole_zero_comparison',
    'modal_damping_table', 'ModalDampingTable', 'select_channels', 'DesignFile',
    'DesignFileError', 'load_design_file', 'reproduce', 'design_report', 'Report',
    'ReportTable',
)


def test_every_name_of_the_flat_package_still_works():
    mc = importlib.import_module("modalctl")
    assert len(NAMES_BEFORE_THE_LAYERS) == 68
    missing = [name for name in NAMES_BEFORE_THE_LAYERS
               if name not in mc.__all__ or not hasattr(mc, name)]
    assert not missing, f"names of the flat package that no longer work: {missing}"
    assert callable(mc.examples.six_story)      # modalctl.examples keeps working


# The data functions of the plots (compute/draw separation) and their results.
RESPONSE_NAMES = (
    "bode_comparison_response", "BodeComparisonResponse",
    "singular_values_comparison_response", "SingularValuesComparisonResponse",
    "pole_zero_comparison_response", "PoleZeroComparisonResponse",
    "higher_mode_contributions_response", "HigherModeContributionsResponse",
)


def test_the_response_data_names_are_exported():
    mc = importlib.import_module("modalctl")
    missing = [name for name in RESPONSE_NAMES if name not in mc.__all__ or not hasattr(mc, name)]
    assert not missing, f"response names missing from the facade: {missing}"


# The study inputs: suites of ground motions, response spectra, uncertain structures.
SUITE_NAMES = (
    "record_suite", "synthetic_suite", "RecordSuite", "response_spectrum",
    "ResponseSpectrum", "uncertainty", "Uncertainty", "ScaleFactorWarning",
)


def test_the_suite_names_are_exported():
    mc = importlib.import_module("modalctl")
    missing = [name for name in SUITE_NAMES if name not in mc.__all__ or not hasattr(mc, name)]
    assert not missing, f"suite names missing from the facade: {missing}"


# Tuning and the study figures.
TUNING_NAMES = (
    "tune", "TuneResult", "tradeoff", "instability_sweep", "MonotonicityWarning",
    "plot_reduction_cdf", "plot_force_cdf", "plot_tradeoff", "plot_instability_rate",
)


def test_the_tuning_names_are_exported():
    mc = importlib.import_module("modalctl")
    missing = [name for name in TUNING_NAMES if name not in mc.__all__ or not hasattr(mc, name)]
    assert not missing, f"tuning names missing from the facade: {missing}"


def test_every_public_error_and_warning_is_exported():
    """Each class of modalctl.exceptions is importable from modalctl and in __all__."""
    mc = importlib.import_module("modalctl")
    # internal: the classes the facade must export are those its home module defines
    exc = importlib.import_module("modalctl._core.exceptions")
    classes = [name for name, obj in vars(exc).items()
               if isinstance(obj, type) and issubclass(obj, Exception)
               and obj.__module__ == exc.__name__ and not name.startswith("_")]
    assert "ImplausibleRecordWarning" in classes
    missing = [name for name in classes
               if getattr(mc, name, None) is not getattr(exc, name) or name not in mc.__all__]
    assert not missing, f"not exported from modalctl: {missing}"


def test_py_typed_is_shipped():
    assert (ROOT / "modalctl" / "py.typed").exists()
    assert "py.typed" in (ROOT / "pyproject.toml").read_text()


def test_readme_starts_with_the_two_commands_and_ci_runs_the_second():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```\n(.*?)\n```", text, re.S)
    assert len(blocks) >= 2
    main_cmd, test_cmd = blocks[0].strip(), blocks[1].strip()
    assert "modalctl reproduce" in main_cmd
    assert "pytest" in test_cmd
    # Both commands come before any other code block or section.
    assert text.index(blocks[1]) < text.index("## ")
    ci = (ROOT / ".ci" / "run").read_text()
    assert "blocks[1]" in ci, ".ci/run must run the README's second command"


def test_readme_python_examples_run():
    """The README's Python blocks run as written (in order, one namespace)."""
    import matplotlib
    matplotlib.use("Agg")
    import warnings
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)\n```", text, re.S)
    assert blocks, "the README has no Python example"
    namespace: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an example that warns is a bad example
        for block in blocks:
            exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["result"].peak["z[19999]"] > 0


# The studies (issue 14).
STUDY_NAMES = ("study", "StudyOptions", "BatchResponse", "batch_time_response",
               "publish_study")


def test_the_study_names_are_exported():
    mc = importlib.import_module("modalctl")
    missing = [name for name in STUDY_NAMES if name not in mc.__all__ or not hasattr(mc, name)]
    assert not missing, f"study names missing from the facade: {missing}"
