"""Argument checks shared by the loop constructors.

`closed_loop` dispatches to `modal_closed_loop`, and both check their
arguments the same way; the check lives here so that the modal loop need not
import the dispatcher (which would make the two modules import each other).
"""

from __future__ import annotations

from ..design.controller import ModalController
from ..model.structure import Structure

__all__ = ["check_loop_arguments"]


def check_loop_arguments(structure, controller, name) -> None:
    """Type checks shared by `closed_loop` and `modal_closed_loop`."""
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    if controller is not None and not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController (from imsc or "
                        f"mimsc) or None, got {type(controller).__name__}")
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")
