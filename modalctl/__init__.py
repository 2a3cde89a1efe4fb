"""modalctl: active vibration control of structures by modal space control.

Independent modal space control (IMSC) and the modified IMSC (MIMSC) of
Fang, Li & Jeary, "Modified independent modal space control of m.d.o.f.
systems", J. Sound Vib. 261 (2003) 421-441, built on python-control.

Data flow one way: `Structure` -> `modal_analysis` (a `ModalModel`) ->
`imsc` / `mimsc` (a `ModalController`) -> `closed_loop` (a
`control.StateSpace`) -> responses and reports. All quantities are SI.
"""

from ._core import config, exceptions
from ._core.version import __version__
from .paper import examples
from .loop.closed_loop import closed_loop
from .design.controller import ModalController
from .model.damping import ModalDamping, RayleighDamping, modal_damping, rayleigh_damping
from ._core.exceptions import (DampingCouplingWarning, DesignError, ModalctlWarning,
                         RecordFormatError, RepeatedFrequencyWarning,
                         SavedDesignError, SpilloverWarning, StabilityWarning)
from ._core.exceptions import (IllConditioningWarning, ImplausibleRecordWarning,
                               OutputConflictError, OutputLockedError,
                               OverdampedModeWarning)
from .io.persistence import (load_controller, load_estimator, load_implementation,
                              save_controller, versions)
from .excitation.ground_motion import (GroundMotion, band_limited_white_noise, kanai_tajimi,
                            kanai_tajimi_psd, near_fault_substitute)
from .model.identify import identify_masses
from .design.imsc import imsc
from .design.mimsc import mimsc
from .model.modal_analysis import ModalModel, modal_analysis
from .loop.modal_closed_loop import ModalClosedLoop, h2_norm, modal_closed_loop
from .loop.interface import ClosedLoop, StateSpaceLoop, as_closed_loop
from .analysis.spillover import SpilloverReport, spillover
from .loop.plant import modal_plant, plant
from .excitation.records import read_record, write_text_record
from .analysis.simulate import (Comparison, SimulationResult, compare,
                       higher_mode_response, simulate)
from .analysis.plots import (HigherModeContributionsResponse,
                             higher_mode_contributions_response, plot_ground_motion,
                             plot_higher_mode_contributions, plot_time_histories)
from .paper.tables import Table1Statistics, Table2Result, table1_statistics, table2
from .model.structure import (Structure, floor_actuators, interstory_actuators,
                        shear_building)
from .analysis.frequency import select_channels
from .analysis.bode import (BodeComparisonResponse, bode_comparison,
                            bode_comparison_response)
from .analysis.singular_values import (SingularValuesComparisonResponse,
                                       singular_values_comparison,
                                       singular_values_comparison_response)
from .analysis.pole_zero import (PoleZeroComparisonResponse, pole_zero_comparison,
                                 pole_zero_comparison_response)
from .analysis.damping_table import ModalDampingTable, modal_damping_table
from .analysis.h2 import (H2Table, H2VarianceCheck, h2_norm_checked, h2_table,
                          h2_variance_check)
from .io.design_file import DesignFile, DesignFileError, load_design_file
from .paper.report import Report, ReportTable, design_report, reproduce
from .loop.sensors import Sensors, psd_from_datasheet, sensors
from .loop.estimators import KalmanFilter, ModalFilter, kalman_filter, modal_filter
from .loop.compensator import output_feedback
from .loop.modal_estimator_loop import ModalEstimatorLoop
from .loop.actuators import ActuatorGainWarning, first_order_actuator
from .loop.sampled import AliasingWarning, SampledLoop, SamplingWarning
from .loop.implemented import DelayedLoop, SaturatedLoop
from ._core.exceptions import SaturationWarning
from .loop.loop_transfer import loop_transfer
from .analysis.margins import DelayMargin, DiskMargins, delay_margin, disk_margins
# suites, spectra and uncertainty
from .excitation.spectrum import ResponseSpectrum, response_spectrum
from .excitation.suite import RecordSuite, record_suite, synthetic_suite
from .model.uncertainty import Uncertainty, uncertainty
from ._core.exceptions import ScaleFactorWarning
# studies
from .loop.batched import BatchResponse, batch_time_response
from .analysis.study import StudyOptions, study
from .io.study_output import publish_study
# tuning and study figures
from ._core.exceptions import MonotonicityWarning
from .analysis.tuning import TuneResult, instability_sweep, tradeoff, tune
from .analysis.study_plots import (plot_force_cdf, plot_instability_rate,
                                   plot_reduction_cdf, plot_tradeoff)

__all__ = [
    "Structure", "shear_building", "floor_actuators", "interstory_actuators",
    "ModalDamping", "RayleighDamping", "modal_damping", "rayleigh_damping",
    "ModalModel", "modal_analysis", "plant", "modal_plant", "identify_masses",
    "ModalController", "imsc", "mimsc", "closed_loop", "examples", "config", "exceptions",
    "SpilloverReport", "spillover",
    "ModalClosedLoop", "modal_closed_loop", "h2_norm",
    "GroundMotion", "band_limited_white_noise", "kanai_tajimi", "kanai_tajimi_psd",
    "near_fault_substitute", "read_record", "write_text_record",
    "SimulationResult", "simulate", "Comparison", "compare", "higher_mode_response",
    "plot_time_histories", "plot_higher_mode_contributions", "plot_ground_motion",
    "Table1Statistics", "table1_statistics", "Table2Result", "table2",
    "DesignError", "RecordFormatError", "ModalctlWarning", "SpilloverWarning",
    "DampingCouplingWarning", "RepeatedFrequencyWarning", "__version__",
    "save_controller", "load_controller", "load_estimator", "load_implementation",
    "versions", "SavedDesignError",
    "StabilityWarning", "IllConditioningWarning", "OverdampedModeWarning",
    "ImplausibleRecordWarning", "OutputConflictError", "OutputLockedError",
    "bode_comparison", "singular_values_comparison", "pole_zero_comparison",
    "modal_damping_table", "ModalDampingTable", "h2_table", "H2Table",
    "h2_variance_check", "H2VarianceCheck", "h2_norm_checked", "select_channels",
    "DesignFile", "DesignFileError", "load_design_file",
    "reproduce", "design_report", "Report", "ReportTable",
    "ClosedLoop", "StateSpaceLoop", "as_closed_loop",
    # output feedback
    "Sensors", "sensors", "psd_from_datasheet", "KalmanFilter", "kalman_filter",
    "ModalFilter", "modal_filter", "output_feedback", "ModalEstimatorLoop",
    # implementation effects
    "first_order_actuator", "ActuatorGainWarning",
    # implementation effects (sampled)
    "SampledLoop", "SamplingWarning", "AliasingWarning",
    "DelayedLoop", "SaturatedLoop", "SaturationWarning",
    # robustness (margins)
    "loop_transfer", "disk_margins", "DiskMargins", "delay_margin", "DelayMargin",
    "bode_comparison_response", "BodeComparisonResponse",
    "singular_values_comparison_response", "SingularValuesComparisonResponse",
    "pole_zero_comparison_response", "PoleZeroComparisonResponse",
    "higher_mode_contributions_response", "HigherModeContributionsResponse",
    # suites, spectra and uncertainty
    "record_suite", "synthetic_suite", "RecordSuite", "response_spectrum",
    "ResponseSpectrum", "uncertainty", "Uncertainty", "ScaleFactorWarning",
    # studies
    "study", "StudyOptions", "BatchResponse", "batch_time_response", "publish_study",
    # tuning and study figures
    "tune", "TuneResult", "tradeoff", "instability_sweep", "MonotonicityWarning",
    "plot_reduction_cdf", "plot_force_cdf", "plot_tradeoff", "plot_instability_rate",
]
