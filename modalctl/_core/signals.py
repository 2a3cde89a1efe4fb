"""Signal names and units: the one parser of the naming convention.

Closed loops, plants and simulations name their signals ``z[i]``, ``v[i]``,
``a[i]`` (absolute), ``drift[i]`` (zero-based DOF or story i), ``u[j]``
(zero-based actuator j) and the input ``ag``; modal coordinates are ``q[i]``
and ``dq[i]``. A bare prefix (``"drift"``) stands for every channel of its
group. `split_signal` parses any name, `parse_output` only the outputs of
the convention; `UNITS` is the SI unit of each group and `DISPLAY_UNITS`
the engineering units (cm, kN) tables and plots show it in.

Examples
--------
>>> from modalctl._core.signals import split_signal, parse_output, UNITS
>>> split_signal("z[5]"), split_signal("ag")
(('z', 5), ('ag', None))
>>> parse_output("drift"), parse_output("q[0]")
(('drift', None), None)
>>> UNITS["a"]
'm/s^2'

Signal and system names follow python-control's conventions: vector signals are
named ``prefix[i]`` with zero-based indices and a system name may not contain
``'.'``. The design, loop and analysis layers all name signals, so the names
live here, in the base layer, where each of them may import them.
"""

from __future__ import annotations

import re
from types import MappingProxyType

__all__ = ["UNITS", "DISPLAY_UNITS", "OUTPUT_GROUPS", "split_signal", "parse_output",
           "signal_group", "signal_names", "system_name"]


def signal_names(prefix: str, count: int) -> list[str]:
    """``['prefix[0]', 'prefix[1]', ...]``, python-control's vector naming.

    Examples
    --------
    >>> signal_names("z", 3)
    ['z[0]', 'z[1]', 'z[2]']
    """
    return [f"{prefix}[{i}]" for i in range(count)]


def system_name(text: str) -> str:
    """A python-control system name (which may not contain '.') from text.

    Examples
    --------
    >>> system_name("MIMSC v0.1")
    'MIMSC v01'
    """
    if not isinstance(text, str):
        raise TypeError(f"name must be a str, got {type(text).__name__}")
    return text.replace(".", "")


# ---------------------------------------------------------------------------
# signal-name parser and unit table

#: SI unit of each signal group of `plant` / `closed_loop` / `simulate`
#: (``q``, ``dq``: modal coordinates of dimensionless mode shapes).
UNITS = MappingProxyType({"z": "m", "v": "m/s", "a": "m/s^2", "drift": "m",
                          "u": "N", "q": "m", "dq": "m/s"})

#: Engineering display units of each signal group, for tables and plots:
#: (factor from SI, unit, short column name), i.e. cm, cm/s, cm/s^2 and kN.
#: Generic, not the paper's: `compare` tabulates in them by default and
#: ``plot_time_histories(units="table")`` plots in them; that the paper's
#: Tables 1 and 2 use the same units is why ``paper.tables.PAPER_TABLE_UNITS``
#: is this mapping. (``simulate.TABLE_UNITS`` is the same object.)
DISPLAY_UNITS = MappingProxyType({"z": (100.0, "cm", "disp"),
                                  "v": (100.0, "cm/s", "vel"),
                                  "a": (100.0, "cm/s^2", "acc"),
                                  "drift": (100.0, "cm", "drift"),
                                  "u": (1e-3, "kN", "force")})

#: The output groups of a closed loop, in their order of `output_names`.
OUTPUT_GROUPS = ("z", "v", "a", "drift", "u")

# group, then an optional [index]; the group is the shortest prefix, so
# "a[b][3]" is group "a[b]", index 3
_SIGNAL = re.compile(r"^(?P<group>.+?)(?:\[(?P<index>-?\d+)\])?$")


def split_signal(label: str) -> tuple[str, int | None]:
    """``"z[5]"`` -> ``("z", 5)``; a name without an index -> ``(name, None)``.

    Parameters
    ----------
    label : str
        Any signal name.

    Returns
    -------
    (str, int or None)
        The group and the index (None for a bare name).
    """
    match = _SIGNAL.match(label)
    if match is None or match["index"] is None:
        return label, None
    return match["group"], int(match["index"])


def signal_group(label: str) -> str:
    """The group of a signal name: ``"z"`` for ``"z[5]"`` and for ``"z"``."""
    return split_signal(label)[0]


def parse_output(label: str) -> tuple[str, int | None] | None:
    """(group, index) of an output of the convention, None for anything else.

    Only the groups of `OUTPUT_GROUPS` with a non-negative decimal index or
    none (a bare prefix); no surrounding blanks.
    """
    match = _SIGNAL.match(label)
    if match is None or match["group"] not in OUTPUT_GROUPS:
        return None
    index = match["index"]
    if index is None:
        return match["group"], None
    if index.startswith("-"):
        return None
    return match["group"], int(index)
