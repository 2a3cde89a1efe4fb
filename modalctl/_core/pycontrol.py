"""The python-control calls that change process-wide warning filters, serialised.

python-control's Riccati and Lyapunov solvers (`control.care`, `control.dare`,
`control.lyap`, `control.dlyap` on their slycot route, and `control.lqr`,
`control.dlqr`, `control.lqe`, `control.dlqe`, which call them) wrap their
slycot calls in `warnings.catch_warnings`. That context manager saves and
restores the process-wide `warnings.filters` list, so two threads inside it
at once can restore each other's filters and leave a temporary filter in
place for good (a lost `SpilloverWarning` later). Every call modalctl makes
into those functions goes through the wrappers here, which hold
`CONTROL_LOCK`, so modalctl's own threads never interleave them.

Limitation: the lock protects calls made by modalctl only. A user thread
that calls these python-control functions directly while another thread
runs a modalctl design can still corrupt the filters; hold `CONTROL_LOCK`
around such calls (``with modalctl._core.pycontrol.CONTROL_LOCK: ...``).

Checked against python-control 0.10: `control.norm(sys, 2)` of a
continuous-time system, `control.ss`, `control.interconnect`,
`control.forced_response` and the frequency-response functions modalctl
uses do not touch the warning filters, so they are called directly.
"""

from __future__ import annotations

import threading

import control as ct

__all__ = ["CONTROL_LOCK", "lqr", "care", "lqe", "dare"]

# Re-entrant: a wrapper may call another wrapped function.
CONTROL_LOCK = threading.RLock()


def lqr(*args, **kwargs):
    """`control.lqr` under `CONTROL_LOCK`; same arguments and return value."""
    with CONTROL_LOCK:
        return ct.lqr(*args, **kwargs)


def care(*args, **kwargs):
    """`control.care` under `CONTROL_LOCK`; same arguments and return value."""
    with CONTROL_LOCK:
        return ct.care(*args, **kwargs)


def lqe(*args, **kwargs):
    """`control.lqe` under `CONTROL_LOCK`; same arguments and return value."""
    with CONTROL_LOCK:
        return ct.lqe(*args, **kwargs)


def dare(*args, **kwargs):
    """`control.dare` under `CONTROL_LOCK`; same arguments and return value."""
    with CONTROL_LOCK:
        return ct.dare(*args, **kwargs)
