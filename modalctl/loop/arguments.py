"""Argument checks and the stability warning shared by the loop constructors.

`closed_loop` dispatches to `modal_closed_loop`, and both check their
arguments the same way; the check lives here so that the modal loop need not
import the dispatcher (which would make the two modules import each other).
"""

from __future__ import annotations

import warnings

from .._core import config
from .._core.exceptions import StabilityWarning
from ..design.controller import ModalController
from ..model.structure import Structure

__all__ = ["check_loop_arguments", "check_controller_fits", "check_structure_and_controller",
           "warn_if_unstable"]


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


def check_controller_fits(structure: Structure, controller: ModalController | None) -> None:
    """Raise ValueError unless `controller` was designed for `structure`'s n and m."""
    if controller is None:
        return
    n, m = structure.n, structure.m
    cs = controller.structure
    if (cs.n, cs.m) != (n, m):
        raise ValueError(f"the controller was designed for n={cs.n} DOFs and "
                         f"m={cs.m} actuators, the structure has n={n}, m={m}")


def check_structure_and_controller(structure, controller) -> None:
    """Type checks of the analyses that need a structure and a controller."""
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    if not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController, got "
                        f"{type(controller).__name__}")


def warn_if_unstable(loop, structure: Structure,
                     controller: ModalController | None, stacklevel: int = 3) -> None:
    """Warn when a controller makes a structure other than its own unstable.

    On its design model a modal controller keeps the loop stable by
    construction (the controlled modes are checked at design time, the
    uncontrolled ones keep their own damping). On another structure (model
    error, non-classical damping) observation and control spillover can
    destabilise it, which must not pass silently. The stability policy
    (docs/errors.md): a loop constructor warns, never raises. A dense loop
    is checked up to config "stability_check_limit" DOFs (an eigenvalue solve of
    2n states), a modal loop always (its poles come from its blocks).
    """
    if controller is None:
        return
    same = controller.structure is structure \
        and controller.modal_model.damping_coupling == 0
    if same:
        return
    pole = loop.unstable_pole(2 * config.get("stability_check_limit"))
    if pole is not None:
        warnings.warn(f"the {controller.kind} closed loop is not asymptotically "
                      f"stable on this structure: pole at {pole:.4g} rad/s "
                      f"(the controller was designed on another model)",
                      StabilityWarning, stacklevel=stacklevel)
