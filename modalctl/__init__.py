"""modalctl: active vibration control of structures by modal space control.

Independent modal space control (IMSC) and the modified IMSC (MIMSC) of
Fang, Li & Jeary, "Modified independent modal space control of m.d.o.f.
systems", J. Sound Vib. 261 (2003) 421-441, built on python-control.

Data flow one way: `Structure` -> `modal_analysis` (a `ModalModel`) ->
`imsc` / `mimsc` (a `ModalController`) -> `closed_loop` (a
`control.StateSpace`) -> responses and reports. All quantities are SI.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from . import examples
from .closed_loop import closed_loop
from .controller import ModalController
from .damping import ModalDamping, RayleighDamping, modal_damping, rayleigh_damping
from .exceptions import (DampingCouplingWarning, DesignError, ModalctlWarning,
                         RecordFormatError, RepeatedFrequencyWarning,
                         SpilloverWarning)
from .ground_motion import (GroundMotion, band_limited_white_noise, kanai_tajimi,
                            kanai_tajimi_psd, near_fault_substitute)
from .identify import identify_masses
from .imsc import imsc
from .mimsc import mimsc
from .modal_analysis import ModalModel, modal_analysis
from .spillover import SpilloverReport, spillover
from .plant import modal_plant, plant
from .records import read_record, write_text_record
from .structure import (Structure, floor_actuators, interstory_actuators,
                        shear_building)

try:
    __version__ = _version("modalctl")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.1.0"

__all__ = [
    "Structure", "shear_building", "floor_actuators", "interstory_actuators",
    "ModalDamping", "RayleighDamping", "modal_damping", "rayleigh_damping",
    "ModalModel", "modal_analysis", "plant", "modal_plant", "identify_masses",
    "ModalController", "imsc", "mimsc", "closed_loop", "examples",
    "SpilloverReport", "spillover",
    "GroundMotion", "band_limited_white_noise", "kanai_tajimi", "kanai_tajimi_psd",
    "near_fault_substitute", "read_record", "write_text_record",
    "DesignError", "RecordFormatError", "ModalctlWarning", "SpilloverWarning",
    "DampingCouplingWarning", "RepeatedFrequencyWarning", "__version__",
]
