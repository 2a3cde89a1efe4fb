"""The session-scoped fixtures of conftest.py hold objects no test can change.

A session fixture is shared by every test that asks for it, so it must be
read-only: a frozen dataclass whose arrays (dense or sparse) are not writeable.
"""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sps

SHARED = ("six", "six_modal", "example1", "example2", "irregular", "three_story")


def writeable_fields(obj, prefix: str = "") -> list[str]:
    """Fields (nested dataclasses included) that hold a writeable array."""
    found = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            found += writeable_fields(value, f"{prefix}{f.name}.")
            continue
        arrays = ([value.data] if sps.issparse(value) else [value]
                  if isinstance(value, np.ndarray) else [])
        if any(a.flags.writeable for a in arrays):
            found.append(prefix + f.name)
    return found


def test_the_check_finds_a_writeable_array():
    @dataclasses.dataclass(frozen=True)
    class Record:
        a: np.ndarray

    @dataclasses.dataclass(frozen=True)
    class Outer:
        inner: Record
    assert writeable_fields(Outer(Record(np.zeros(2)))) == ["inner.a"]


@pytest.mark.parametrize("name", SHARED)
def test_session_fixtures_are_read_only(name, request):
    obj = request.getfixturevalue(name)
    assert dataclasses.is_dataclass(obj) and type(obj).__dataclass_params__.frozen
    assert not writeable_fields(obj), f"{name}: writeable arrays {writeable_fields(obj)}"
