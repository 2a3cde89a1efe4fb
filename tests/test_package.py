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


def test_every_public_error_and_warning_is_exported():
    """Each class of modalctl.exceptions is importable from modalctl and in __all__."""
    mc = importlib.import_module("modalctl")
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
