"""Exceptions and warnings raised by modalctl.

Every error that modalctl raises for bad input is a `ValueError` or a
`TypeError` (or a subclass of one of them), so callers can catch the
standard types; the subclasses below let them be told apart.
"""

__all__ = ["ModalctlWarning", "SpilloverWarning", "DampingCouplingWarning",
           "RepeatedFrequencyWarning", "StabilityWarning", "RecordFormatError",
           "DesignError", "SavedDesignError", "ImplausibleRecordWarning",
           "SaturationWarning",
           # model layer (structures, damping, eigensolvers)
           "IllConditioningWarning", "OverdampedModeWarning"]


class ModalctlWarning(UserWarning):
    """Base class of the warnings modalctl issues."""


class SpilloverWarning(ModalctlWarning):
    """A design that was asked to eliminate spillover cannot do so exactly."""


class DampingCouplingWarning(ModalctlWarning):
    """The damping matrix couples the modes (non-classical damping)."""


class RepeatedFrequencyWarning(ModalctlWarning):
    """Two natural frequencies are equal or nearly so; mode order is ambiguous."""


# -- model layer: structures, damping, eigensolvers ------------------------
class IllConditioningWarning(ModalctlWarning):
    """The lowest eigenvalue is at the eigensolver's round-off level.

    For a structure that is nearly a mechanism (lambda_min / lambda_max
    below about 1e3 eps) the dense and Lanczos solvers, whose eigenvalues
    carry an absolute error of about eps * lambda_max, can get omega_0 wrong
    by a large factor; the message gives the estimated relative error.
    """


class OverdampedModeWarning(ModalctlWarning):
    """A mode's damping ratio is 1 or more: it does not oscillate."""
# -- end of model layer -----------------------------------------------------


class StabilityWarning(ModalctlWarning):
    """The closed loop is not asymptotically stable outside the controlled modes."""


class SaturationWarning(ModalctlWarning):
    """A frequency-domain quantity (poles, frequency response, H2 norm) of a
    force-limited loop is that of the loop without its limits: clipping is
    nonlinear and only its time response (`simulate`) shows it."""


class RecordFormatError(ValueError):
    """A ground-motion record file is malformed or inconsistent with its header."""


class DesignError(ValueError):
    """A controller cannot be designed as asked (infeasible or unstable)."""


class SavedDesignError(ValueError):
    """A saved design file is unreadable, corrupted, truncated or inconsistent."""


class ImplausibleRecordWarning(ModalctlWarning):
    """A ground-motion record is physically implausible (e.g. PGA > 10 g): wrong units?"""


class _FolderError(FileExistsError):
    """A FileExistsError whose text is the message alone (errno EEXIST and
    the path are in its attributes)."""

    def __init__(self, message: str, filename):
        import errno
        super().__init__(errno.EEXIST, message, str(filename))

    def __str__(self) -> str:
        return self.strerror


class OutputConflictError(_FolderError):
    """A path a report run writes holds a file that modalctl did not write.

    Raised instead of overwriting (or deleting) a file that the folder's
    manifest does not vouch for; ``force=True`` (``--force``) overwrites a
    foreign *file* at one of the run's own paths, never a folder and never
    anything else. ``filename`` is the path in question.

    Parameters
    ----------
    message : str
        The whole text of the error (``str(error)``).
    filename : str or path-like
        The path that holds the foreign file.

    See Also
    --------
    OutputLockedError
    """


class OutputLockedError(_FolderError):
    """Another run holds the lock ``DIR/.modalctl.lock`` of the output folder.

    ``filename`` is the lock file.

    Parameters
    ----------
    message : str
        The whole text of the error (``str(error)``), naming the holder.
    filename : str or path-like
        The lock file.

    See Also
    --------
    OutputConflictError
    """


# (appended separately so that the list above merges cleanly)
__all__ += ["OutputConflictError", "OutputLockedError"]


# -- suites, spectra and uncertainty ---------------------------------------
class ScaleFactorWarning(ModalctlWarning):
    """A motion of a suite was scaled by a factor outside [0.25, 4]: scaling a
    record that far changes its character (magnitude, frequency content)
    more than a scale factor can stand for."""


__all__ += ["ScaleFactorWarning"]


class MonotonicityWarning(ModalctlWarning):
    """The force statistic of a tuned design is not monotone in its control
    weight over the weights `tune` evaluated (a budget may be met at more
    than one weight), or jumps across the budget."""


__all__ += ["MonotonicityWarning"]
