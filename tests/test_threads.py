"""Designs in threads leave the process-wide warning filters as they were.

`warnings.catch_warnings` saves and restores the global `warnings.filters`;
python-control's Riccati solvers use it internally, so concurrent designs
with ``method="lqr"`` used to leave a permanent "ignore" filter behind and
later warnings were lost. modalctl serialises those calls through one lock
(`modalctl._core.pycontrol.CONTROL_LOCK`) and never uses catch_warnings itself.
"""

from __future__ import annotations

import ast
import sys
import threading
import warnings
from pathlib import Path

import pytest

import modalctl as mc
# internal: the python-control lock is what these tests exercise
from modalctl._core import pycontrol as _pycontrol

N_THREADS = 8
N_DESIGNS = 4


def _design_in_threads(target) -> list[BaseException]:
    errors: list[BaseException] = []
    barrier = threading.Barrier(N_THREADS)

    def work():
        try:
            barrier.wait()
            for _ in range(N_DESIGNS):
                target()
        except BaseException as exc:  # reported by the main thread
            errors.append(exc)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)  # switch threads as often as possible
    try:
        threads = [threading.Thread(target=work) for _ in range(N_THREADS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    return errors


def test_threaded_lqr_designs_keep_warning_filters(six):
    b = six
    mm = mc.modal_analysis(b)
    before = list(warnings.filters)
    errors = _design_in_threads(
        lambda: mc.imsc(mm, 6, [57.2, 1.0], 2.0, method="lqr"))
    assert not errors, errors[0]
    assert warnings.filters == before
    # a SpilloverWarning still reaches the user under the filters in force
    # (record=True keeps the current filters; pytest.warns would reset them)
    two = mc.examples.six_story(actuators=[0, 5])
    with warnings.catch_warnings(record=True) as caught:
        mc.mimsc(two, 1, 1.0, 1.0, 0.1)
    assert any(issubclass(w.category, mc.SpilloverWarning) for w in caught)


def test_lqr_goes_through_the_lock(monkeypatch, six):
    """The lqr wrapper holds CONTROL_LOCK while control.lqr runs."""
    held = []
    real = _pycontrol.ct.lqr

    def spy(*args, **kwargs):
        # an RLock owned by this thread can be re-acquired without blocking;
        # another thread's would make acquire(blocking=False) fail
        held.append(_pycontrol.CONTROL_LOCK._is_owned())
        return real(*args, **kwargs)

    monkeypatch.setattr(_pycontrol.ct, "lqr", spy)
    mc.imsc(six, 2, [57.2, 1.0], 2.0, method="lqr")
    mc.mimsc(six, 2, 1e5, 1e5, 0.1, method="lqr")
    assert held and all(held)


FILTER_CALLS = {"catch_warnings", "simplefilter", "filterwarnings", "resetwarnings"}
RISKY = {"lqr", "dlqr", "lqe", "dlqe", "care", "dare", "lyap", "dlyap"}


def _package_files():
    root = Path(mc.__file__).parent
    return sorted(root.rglob("*.py"))


def _rel(path: Path) -> str:
    return path.relative_to(Path(mc.__file__).parent).as_posix()


def _warning_filter_uses(tree: ast.AST) -> list[int]:
    """Lines that use a warnings-filter function, however it was imported.

    Parsed with `ast`, so a docstring or comment naming the functions does not
    count; ``import warnings as w`` and ``from warnings import simplefilter``
    do.
    """
    aliases = {"warnings"}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            aliases |= {a.asname or a.name for a in node.names if a.name == "warnings"}
        elif isinstance(node, ast.ImportFrom) and node.module == "warnings":
            found += [node.lineno for a in node.names if a.name in FILTER_CALLS | {"*"}]
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and node.attr in FILTER_CALLS):
            found.append(node.lineno)
    return sorted(found)


def test_the_filter_check_sees_every_spelling():
    source = ('"""warnings.simplefilter in a docstring does not count."""\n'
              "# nor warnings.catch_warnings in a comment\n"
              "import warnings as w\n"
              "from warnings import filterwarnings\n"
              "w.simplefilter('ignore')\n")
    assert _warning_filter_uses(ast.parse(source)) == [4, 5]


@pytest.mark.parametrize("path", _package_files(), ids=_rel)
def test_no_module_touches_warning_filters(path):
    """No module of modalctl calls catch_warnings / simplefilter /
    filterwarnings / resetwarnings (the CLI included)."""
    found = _warning_filter_uses(ast.parse(path.read_text(encoding="utf-8")))
    assert not found, f"{_rel(path)} touches the warning filters at lines {found}"


@pytest.mark.parametrize("path", _package_files(), ids=_rel)
def test_riccati_solvers_only_through_the_wrappers(path):
    """control.lqr and friends are called only in modalctl/_core/pycontrol.py."""
    if _rel(path) == "_core/pycontrol.py":
        return
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = [node.lineno for node in ast.walk(tree)
             if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
             and node.value.id in ("ct", "control") and node.attr in RISKY]
    assert not found, (f"{_rel(path)} calls a python-control solver that uses "
                       f"catch_warnings at lines {found}: use modalctl._core.pycontrol")


# python-control functions modalctl calls directly, without the lock.
DIRECT_CALLS = ("ss", "StateSpace", "interconnect", "forced_response",
                "frequency_response", "bode_plot", "singular_values_plot",
                "singular_values_response", "pole_zero_map", "pole_zero_plot",
                "damp", "frd", "FrequencyResponseData", "norm")


@pytest.mark.parametrize("name", DIRECT_CALLS)
def test_unlocked_python_control_calls_leave_the_filters_alone(name):
    """The modules of the python-control functions called without the lock do
    not use catch_warnings (a python-control upgrade that adds it fails here:
    route the call through modalctl._core.pycontrol)."""
    import inspect

    import control as ct
    module = inspect.getmodule(getattr(ct, name))
    source = inspect.getsource(module)
    assert "catch_warnings" not in source and "simplefilter" not in source, \
        f"control.{name} ({module.__name__}) now touches the warning filters"
