"""The Examples sections of every module's docstrings run, and leave the process as it was.

Each module of modalctl that has examples is one test: its doctests run with
`doctest` (ELLIPSIS and NORMALIZE_WHITESPACE), and the state a user's session
would notice is compared before and after: the pyplot figures, the warning filters, python-control's defaults and modalctl's
configuration; choosing matplotlib's backend fails the test. An example that plots draws on a `matplotlib.figure.Figure` of
its own (``ax=Figure().subplots()``), so it needs neither pyplot nor a backend.
"""

from __future__ import annotations

import copy
import doctest
import importlib
import io
import pkgutil
import sys
import warnings

import control as ct
import matplotlib
import pytest

import modalctl

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _modules() -> list[str]:
    names = ["modalctl"] + [m.name for m in pkgutil.walk_packages(modalctl.__path__, "modalctl.")]
    return sorted(names)


def _tests(name: str) -> list[doctest.DocTest]:
    module = importlib.import_module(name)
    # Only the docstrings of objects defined in the module (not re-exports).
    found = doctest.DocTestFinder(exclude_empty=True).find(module, name)
    return [t for t in found if any(not ex.options.get(doctest.SKIP) for ex in t.examples)]


WITH_EXAMPLES = [name for name in _modules() if _tests(name)]


def _state() -> dict:
    plt = sys.modules.get("matplotlib.pyplot")
    return {
        "figures": plt.get_fignums() if plt is not None else [],
        "warning filters": list(warnings.filters),
        "control.config.defaults": copy.deepcopy(ct.config.defaults),
        "modalctl.config": dict(modalctl.config.defaults),
    }


def test_the_examples_cover_the_package():
    # A guard against the finder silently finding nothing.
    assert len(WITH_EXAMPLES) >= 20, WITH_EXAMPLES
    assert "modalctl._core.signals" in WITH_EXAMPLES


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_examples_run_and_change_no_process_state(name, monkeypatch):
    def use(*args, **kwargs):
        raise AssertionError("an example chose matplotlib's backend: draw on a "
                             "matplotlib.figure.Figure instead")
    monkeypatch.setattr(matplotlib, "use", use)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    out = io.StringIO()
    before = _state()
    for test in _tests(name):
        runner.run(test, out=out.write)
    after = _state()
    result = runner.summarize(verbose=False)
    assert result.failed == 0, out.getvalue()
    assert result.attempted > 0
    changed = [key for key in before if before[key] != after[key]]
    assert not changed, f"the examples of {name} changed {changed}"
