"""Signal and system names, python-control's conventions.

Vector signals are named ``prefix[i]`` with zero-based indices (``z[0]`` is
the first DOF, ``u[j]`` actuator j); a system name may not contain ``'.'``.
The design, loop and analysis layers all name signals, so the names live here,
in the base layer, where each of them may import them.
"""

from __future__ import annotations

__all__ = ["signal_names", "system_name"]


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
