"""Batched time responses of closed loops (contract 1 of PLAN14)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BatchResponse:
    """Responses of one loop to a batch of input histories.

    Attributes
    ----------
    time : (nt,) ndarray
        The uniform time grid (s).
    outputs : (runs, noutputs, nt) ndarray
        The outputs of each run.
    output_labels : tuple of str
    time_saturated : (runs, m) ndarray or None
        Time (s) each command spent beyond its force limit (saturated
        loops), None for linear loops.
    """

    time: np.ndarray
    outputs: np.ndarray
    output_labels: tuple[str, ...]
    time_saturated: np.ndarray | None
