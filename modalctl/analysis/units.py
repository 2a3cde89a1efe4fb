"""SI units of frequency-domain quantities from the ground acceleration ``ag``.

The unit of |G| (output unit per m/s^2 of ``ag``) and of ||G||_2 (|G| times
s^-1/2, the norm integrating |G|^2 over frequency), derived from the one
unit table of the package (`modalctl._core.signals.UNITS`).
"""

from __future__ import annotations

from typing import Mapping

from .._core.signals import UNITS, signal_group

__all__ = ["gain_unit", "h2_unit", "UNITS"]


# The same units as exponents of the base units, from which the units of
# |G| (output unit per m/s^2 of ground acceleration) and of ||G||_2 (|G|
# times s^-1/2: the norm integrates |G|^2 over frequency) are derived.
_EXPONENTS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s^2": {"m": 1, "s": -2},
              "N": {"N": 1}}
_INPUT_UNIT = "m/s^2"       # ground acceleration ag


def _unit_text(exponents: Mapping[str, float]) -> str:
    """'N s^1.5/m' from {'N': 1, 's': 1.5, 'm': -1}; '1' when dimensionless."""
    def power(base, e):
        return base if e == 1 else f"{base}^{e:g}"
    order = ("N", "m", "s")
    num = [power(b, exponents[b]) for b in order if exponents.get(b, 0) > 0]
    den = [power(b, -exponents[b]) for b in order if exponents.get(b, 0) < 0]
    if not num:
        # no numerator: negative exponents written out (s^-0.5, not 1/s^0.5)
        return " ".join(power(b, exponents[b]) for b in order
                        if exponents.get(b, 0) < 0) or "1"
    return " ".join(num) + ("/" + " ".join(den) if den else "")


def gain_unit(signal: str, extra_s: float = 0.0) -> str:
    """SI unit of the transfer from ``ag`` (m/s^2) to `signal`, times s^extra_s.

    ``gain_unit("z[5]")`` is ``"s^2"`` (m per m/s^2); ``extra_s=-0.5``
    gives the unit of the H2 norm: ``"s^1.5"`` for displacement and drift,
    ``"s^0.5"`` for velocity, ``"s^-0.5"`` for absolute acceleration and
    ``"N s^1.5/m"`` for a force. '' for an unknown signal prefix.
    """
    unit = UNITS.get(signal_group(signal))
    if unit is None:
        return ""
    exps: dict[str, float] = dict(_EXPONENTS[unit])
    for base, e in _EXPONENTS[_INPUT_UNIT].items():
        exps[base] = exps.get(base, 0) - e
    exps["s"] = exps.get("s", 0) + extra_s
    return _unit_text(exps)


def h2_unit(signal: str) -> str:
    """SI unit of the H2 norm from ``ag`` to `signal` (|G| times s^-1/2)."""
    return gain_unit(signal, -0.5)

