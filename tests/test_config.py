"""Tests of modalctl.config: documented keys, read at call time, per-context overrides."""

from __future__ import annotations

import asyncio
import math
import threading
import warnings

import control as ct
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


def test_defaults_and_get():
    assert dict(config.defaults) == {KEY: 0.1}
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


def test_zero_warns_on_any_spillover_but_not_on_round_off():
    nonuniform = mc.shear_building([3e5, 3.2e5, 3.4e5, 3.6e5, 3.8e5, 4e5], 3.405e8,
                                   damping=mc.modal_damping(0.02))
    c = mc.imsc(nonuniform, 1, [57.2, 1.0], 2.0)
    assert 1e-8 < c.spillover_index < 0.1  # below the default: no warning
    assert not spillover_warnings(lambda: mc.imsc(nonuniform, 1, [57.2, 1.0], 2.0))
    with config.override(spillover_warning_index=0):
        assert spillover_warnings(lambda: mc.imsc(nonuniform, 1, [57.2, 1.0], 2.0))
        six = mc.examples.six_story()  # equal masses: index at round-off, 1e-16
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


def test_control_config_is_never_changed():
    before = dict(ct.config.defaults)
    with config.override(spillover_warning_index=3.0):
        mc.imsc(mc.examples.six_story(), 1, [57.2, 1.0], 2.0)
    assert dict(ct.config.defaults) == before
