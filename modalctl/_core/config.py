"""modalctl's configuration: a few documented keys, read at call time.

``defaults`` maps each key to its process-wide value (python-control's
``control.config.defaults`` style; modalctl never changes
``control.config``). ``override(**keys)`` changes keys for the code run
inside a ``with`` block only; it is based on `contextvars`, so other
threads and asyncio tasks do not see the change (a new thread starts from
``defaults``). Functions read the value in force when they are called.

Keys
----
spillover_warning_index : float, default 0.1
    `imsc` and `mimsc` warn (`SpilloverWarning`) when the design's
    spillover index ||D P - M Phi_c||_M^-1 / ||M Phi_c||_M^-1 exceeds this
    value: with the default, when the forces the actuators put into the
    uncontrolled modes exceed 10 % of those they put into the controlled
    ones. Indices up to 1e-8 are round-off and never warn; 0 warns whenever
    spillover is not eliminated, ``math.inf`` never. One threshold for
    both designs: with m = R actuators their allocations coincide, and so
    do their warnings. (``mimsc(..., strict=True)`` refuses any index
    above 1e-8 whatever this key says.)

Examples
--------
>>> import modalctl
>>> modalctl.config.defaults["spillover_warning_index"]
0.1
>>> with modalctl.config.override(spillover_warning_index=1.0):
...     modalctl.config.get("spillover_warning_index")
1.0
"""

from __future__ import annotations

import math
from collections.abc import Iterator, MutableMapping
from contextlib import contextmanager
from contextvars import ContextVar
from numbers import Real
from types import MappingProxyType
from typing import Any

__all__ = ["defaults", "override", "get"]


def _check_index(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"configuration key {key!r} must be a real number, got "
                        f"{value!r}")
    value = float(value)
    if math.isnan(value) or value < 0:
        raise ValueError(f"configuration key {key!r} must be >= 0 (math.inf "
                         f"to never warn), got {value!r}")
    return value


# key -> (default value, validator returning the value to store)
_KEYS = {"spillover_warning_index": (0.1, _check_index)}


def _checked(key: str, value: Any) -> Any:
    if key not in _KEYS:
        raise KeyError(f"unknown modalctl configuration key {key!r}; the keys "
                       f"are {sorted(_KEYS)}")
    return _KEYS[key][1](key, value)


class _Defaults(MutableMapping):
    """The process-wide values: known keys only, each value checked when set."""

    def __init__(self):
        self._values = {k: v for k, (v, _) in _KEYS.items()}

    def __getitem__(self, key: str) -> Any:
        if key not in self._values:
            _checked(key, None)  # raises the KeyError naming the known keys
        return self._values[key]

    def __setitem__(self, key: str, value: Any) -> None:
        self._values[key] = _checked(key, value)

    def __delitem__(self, key: str) -> None:
        raise TypeError(f"modalctl configuration keys cannot be deleted; set "
                        f"{key!r} back to its documented default instead")

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"modalctl.config.defaults({self._values!r})"


#: Process-wide values of the configuration keys (see the module docstring).
defaults = _Defaults()

_OVERRIDES: ContextVar = ContextVar("modalctl_config_overrides",
                                    default=MappingProxyType({}))


@contextmanager
def override(**keys: Any) -> Iterator[None]:
    """Change configuration keys inside a ``with`` block, for this context only.

    Parameters
    ----------
    **keys
        Key = value pairs (see the module docstring for the keys).

    Raises
    ------
    TypeError
        For an unknown key or a value of the wrong type.
    ValueError
        For a value out of range.

    Examples
    --------
    >>> import math, modalctl
    >>> with modalctl.config.override(spillover_warning_index=math.inf):
    ...     pass  # designs made here never warn about spillover
    """
    new = dict(_OVERRIDES.get())
    for key, value in keys.items():
        try:
            new[key] = _checked(key, value)
        except KeyError as exc:
            raise TypeError(exc.args[0]) from None
    token = _OVERRIDES.set(MappingProxyType(new))
    try:
        yield
    finally:
        _OVERRIDES.reset(token)


def get(key: str) -> Any:
    """The value of `key` in force here: an active `override`, else `defaults`.

    Raises
    ------
    KeyError
        For an unknown key.
    """
    over = _OVERRIDES.get()
    return over[key] if key in over else defaults[key]
