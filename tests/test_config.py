"""Tests of modalctl.config: documented keys, read at call time, per-context overrides."""

from __future__ import annotations

import asyncio
import math
import threading
import warnings

import control as ct
import numpy as np
import pytest

import modalctl as mc
from modalctl import config

KEY = "spillover_warning_index"


def interstory3():
    """Six-story building, 3 interstory actuators (stories 0-2): index 30.8 for R = 3."""
    return mc.examples.six_story(actuators=mc.interstory_actuators(6, [0, 1, 2]))


def spillover_warnings(design) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        design()
    return [str(w.message) for w in caught if issubclass(w.category, mc.SpilloverWarning)]


#: The documented defaults: the values the suite and the report were made with.
DEFAULTS = {
    "spillover_warning_index": 0.1, "spillover_exact_index": 1e-8,
    "damping_coupling_warning": 1e-3, "same_model_rtol": 1e-8,
    "separation_rtol": 1e-3, "coupling_rtol": 1e-8, "riccati_rtol": 1e-9, "closed_form_rtol": 1e-6,
    "symmetry_rtol": 1e-8, "verify_rtol": 1e-10, "all_modes_limit": 2000,
    "default_modes": 200, "dense_eigen_limit": 2000, "dense_eigen_small": 200,
    "dense_damping_limit": 5000, "dense_influence_limit": 2000,
    "dense_plant_limit": 5000, "interconnect_limit": 100,
    "stability_check_limit": 500, "statespace_mode_limit": 2500,
    "dense_preference": 1.25, "frequency_points": 800, "force_channels": 10,
    "modal_output_chunk": 256,
}


def test_defaults_and_get():
    assert dict(config.defaults) == DEFAULTS
    assert config.get(KEY) == 0.1
    assert "config" in mc.__all__ and mc.config is config


def test_override_is_scoped_and_nests():
    with config.override(spillover_warning_index=2.0):
        assert config.get(KEY) == 2.0
        with config.override(spillover_warning_index=math.inf):
            assert config.get(KEY) == math.inf
        assert config.get(KEY) == 2.0
        assert config.defaults[KEY] == 0.1  # the defaults are untouched
    assert config.get(KEY) == 0.1


def test_override_is_restored_after_an_exception():
    with pytest.raises(RuntimeError):
        with config.override(spillover_warning_index=5.0):
            raise RuntimeError
    assert config.get(KEY) == 0.1


def test_other_threads_do_not_see_an_override():
    seen = {}
    inside, release = threading.Event(), threading.Event()

    def other():
        inside.wait()
        seen["other"] = config.get(KEY)
        release.set()

    t = threading.Thread(target=other)
    t.start()
    with config.override(spillover_warning_index=7.0):
        inside.set()
        release.wait()
        seen["main"] = config.get(KEY)
    t.join()
    assert seen == {"other": 0.1, "main": 7.0}


def test_asyncio_tasks_do_not_see_each_others_override():
    async def task(value, ready, go):
        with config.override(spillover_warning_index=value):
            ready.set()
            await go.wait()
            return config.get(KEY)

    async def main():
        ready1, ready2, go = asyncio.Event(), asyncio.Event(), asyncio.Event()
        t1 = asyncio.create_task(task(1.0, ready1, go))
        t2 = asyncio.create_task(task(2.0, ready2, go))
        await ready1.wait()
        await ready2.wait()
        go.set()
        return await t1, await t2

    assert asyncio.run(main()) == (1.0, 2.0)


def test_values_are_read_at_call_time(monkeypatch):
    b = interstory3()
    assert spillover_warnings(lambda: mc.imsc(b, 3, [57.2, 1.0], 2.0))
    monkeypatch.setitem(config.defaults, KEY, 100.0)
    assert not spillover_warnings(lambda: mc.imsc(b, 3, [57.2, 1.0], 2.0))
    with config.override(spillover_warning_index=30.0):
        assert spillover_warnings(lambda: mc.imsc(b, 3, [57.2, 1.0], 2.0))


def test_zero_warns_on_any_spillover_but_not_on_round_off(six):
    nonuniform = mc.shear_building([3e5, 3.2e5, 3.4e5, 3.6e5, 3.8e5, 4e5], 3.405e8,
                                   damping=mc.modal_damping(0.02))
    c = mc.imsc(nonuniform, 1, [57.2, 1.0], 2.0)
    assert 1e-8 < c.spillover_index < 0.1  # below the default: no warning
    assert not spillover_warnings(lambda: mc.imsc(nonuniform, 1, [57.2, 1.0], 2.0))
    with config.override(spillover_warning_index=0):
        assert spillover_warnings(lambda: mc.imsc(nonuniform, 1, [57.2, 1.0], 2.0))
        # six: equal masses, so the index is at round-off, 1e-16
        assert not spillover_warnings(lambda: mc.imsc(six, 1, [57.2, 1.0], 2.0))


def test_values_are_checked():
    with pytest.raises(TypeError, match="unknown modalctl configuration key 'nope'"):
        with config.override(nope=1):
            pass
    with pytest.raises(KeyError, match="unknown modalctl configuration key 'nope'"):
        config.defaults["nope"] = 1
    with pytest.raises(KeyError, match="unknown modalctl configuration key 'nope'"):
        config.get("nope")
    for bad in ("1", True, None, 1j):
        with pytest.raises(TypeError, match="must be a real number"):
            with config.override(spillover_warning_index=bad):
                pass
        with pytest.raises(TypeError, match="must be a real number"):
            config.defaults[KEY] = bad
    for bad in (-1.0, math.nan):
        with pytest.raises(ValueError, match=r"must be >= 0"):
            with config.override(spillover_warning_index=bad):
                pass
    with pytest.raises(TypeError, match="cannot be deleted"):
        del config.defaults[KEY]
    assert config.get(KEY) == 0.1


def test_control_config_is_never_changed(six):
    before = dict(ct.config.defaults)
    with config.override(spillover_warning_index=3.0):
        mc.imsc(six, 1, [57.2, 1.0], 2.0)
    assert dict(ct.config.defaults) == before


def test_every_key_is_documented():
    """Each key has a row in the module docstring's table and a description."""
    doc = config.__doc__
    for key, value in DEFAULTS.items():
        assert f"\n{key} " in doc, key
        assert f"\n{key} : " in doc, key
    import pathlib
    errors = (pathlib.Path(__file__).parents[1] / "docs" / "errors.md").read_text()
    section = errors[errors.index("## Configuration"):]
    section = section[:section.index("\n## ", 3)]
    for key in DEFAULTS:
        assert f"`{key}`" in section, key


def test_integer_keys_are_checked():
    for bad in (1.5, "3", True, None):
        with pytest.raises(TypeError, match="must be an integer"):
            with config.override(all_modes_limit=bad):
                pass
    with pytest.raises(ValueError, match=r"'all_modes_limit' must be >= 0"):
        config.defaults["all_modes_limit"] = -1
    with pytest.raises(ValueError, match=r"'default_modes' must be >= 1"):
        with config.override(default_modes=0):
            pass
    with pytest.raises(ValueError, match=r"'dense_preference' must be > 0"):
        with config.override(dense_preference=0.0):
            pass
    assert dict(config.defaults) == DEFAULTS


def test_sample_keys_are_read_at_call_time(six, example1):
    """An override changes what the next call does, for a sample of keys."""
    c = example1
    # interconnect_limit: the StateSpace route taken
    with config.override(interconnect_limit=0):
        direct = mc.closed_loop(six, c, method="statespace")
    assert direct.nstates == 12
    # all_modes_limit: a controller's modal model and the modal loop's outputs
    assert mc.imsc(six, 2, [57.2, 1.0], 2.0).modal_model.n_modes == 6
    with config.override(all_modes_limit=5):
        assert mc.imsc(six, 2, [57.2, 1.0], 2.0).modal_model.n_modes == 2
        loop = mc.closed_loop(six, c, method="modal")
        assert list(loop.output_labels) == ["z[5]", "v[5]", "a[5]", "drift[0]", "u[0]"]
    assert len(mc.closed_loop(six, c, method="modal").output_labels) > 5
    # default_modes: the modal loop's evaluation modes
    big = mc.shear_building(1e5, 1e8, n=40, sparse=True, damping=mc.modal_damping(0.02))
    # internal: the registry's default_modes is read only by this helper
    from modalctl.loop.modal_closed_loop import default_modes
    assert default_modes(big, None) == 40
    with config.override(default_modes=10, all_modes_limit=20):
        assert default_modes(big, None) == 10
    # dense_plant_limit: refused above it
    with config.override(dense_plant_limit=5):
        with pytest.raises(ValueError, match="above 5 DOFs"):
            mc.plant(six)
    # statespace_mode_limit: ModalClosedLoop.to_statespace refused above it
    loop = mc.closed_loop(six, c, method="modal")
    with config.override(statespace_mode_limit=3):
        with pytest.raises(ValueError, match="at most 3 modes"):
            loop.to_statespace()
    # frequency_points: the default grid of the frequency tables
    # internal: frequency_points is read only by the tables' default grid
    from modalctl.analysis.frequency import _omega_grid
    n800 = _omega_grid({"a": direct}, None).size
    with config.override(frequency_points=50):
        assert _omega_grid({"a": direct}, None).size == n800 - 750
    # damping_coupling_warning: non-classical damping warns above it
    C = np.asarray(six.C).copy()
    C[0, 5] = C[5, 0] = 0.01 * C[0, 0]
    coupled = mc.Structure(six.M, six.K, C=C, D=six.D)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with config.override(damping_coupling_warning=math.inf):
            mc.modal_analysis(coupled)
    assert not [w for w in caught if issubclass(w.category, mc.DampingCouplingWarning)]
    with pytest.warns(mc.DampingCouplingWarning):
        with config.override(damping_coupling_warning=0.0):
            mc.modal_analysis(coupled)
    # symmetry_rtol: asymmetry accepted
    K = np.asarray(six.K).copy()
    K[0, 1] *= 1 + 1e-6
    with pytest.raises(ValueError, match="must be symmetric"):
        mc.Structure(six.M, K, C=six.C, D=six.D)
    with config.override(symmetry_rtol=1e-4):
        mc.Structure(six.M, K, C=six.C, D=six.D)


def test_importing_modalctl_changes_no_python_control_default():
    """A fresh interpreter: control.config.defaults before == after import modalctl."""
    import json
    import subprocess
    import sys
    code = ("import json, control; before = {k: repr(v) for k, v in "
            "control.config.defaults.items()}; import modalctl; modalctl.examples.six_story(); "
            "after = {k: repr(v) for k, v in control.config.defaults.items()}; "
            "print(json.dumps([before == after, sorted(set(before) ^ set(after))]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=str(__import__("pathlib").Path(__file__).parents[1]))
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [True, []]
