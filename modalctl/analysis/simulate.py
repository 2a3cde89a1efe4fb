"""Time histories of closed loops under a ground motion, and their statistics.

`simulate` runs a closed loop of `closed_loop` (or any system with the same
named signals) under a `GroundMotion` and returns a `SimulationResult`;
`compare` tabulates an uncontrolled structure against one or more designs
in the layout of the paper's Tables 1 and 2; `higher_mode_response` splits
off the part of a response carried by the uncontrolled (higher) modes, the
paper's Figs. 6-8.

Signals keep the names of `modalctl.plant`: ``z[i]`` (m), ``v[i]`` (m/s)
relative to the ground, ``a[i]`` absolute acceleration (m/s^2),
``drift[i]`` (m) and ``u[j]`` actuator forces (N); index 0 is the bottom
floor (floor 0).
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import control as ct
import numpy as np

# TABLE_UNITS: compare()'s default table units under the name its users know
from .._core.signals import DISPLAY_UNITS as TABLE_UNITS, UNITS as SIGNAL_UNITS, split_signal
from .._core.validation import markdown_table, nonempty_list, readonly
from ..loop.closed_loop import closed_loop
from ..loop.interface import as_closed_loop, warn_if_unstable
from ..design.controller import ModalController, resolve_modes
from ..excitation.ground_motion import GroundMotion
from ..model.modal_analysis import modal_analysis
from .._core.signals import signal_names
from ..loop.plant import drift_matrix
from ..model.structure import Structure

__all__ = ["SimulationResult", "simulate", "Comparison", "compare",
           "higher_mode_response", "SIGNAL_UNITS", "split_signal"]




# ---------------------------------------------------------------------------
# a single simulation

class _Signals(Mapping):
    """Read-only mapping signal name -> time history of a `SimulationResult`.

    ``signals["z[-1]"]`` counts from the end of the group (the roof); ``in``
    and iteration see the exact names only, in output order.
    """

    __slots__ = ("_result",)

    def __init__(self, result: "SimulationResult"):
        self._result = result

    def __getitem__(self, label: str) -> np.ndarray:
        if not isinstance(label, str):
            raise TypeError(f"signal name must be a str such as 'z[5]', got "
                            f"{type(label).__name__}")
        r = self._result
        return r.y[r._index[r._resolve(label)]]

    def __iter__(self):
        return iter(self._result.output_labels)

    def __len__(self) -> int:
        return len(self._result.output_labels)

    def __contains__(self, label: object) -> bool:
        return isinstance(label, str) and label in self._result._index

    def __repr__(self) -> str:
        return f"<signals of {self._result._title()}: {_abbreviate(list(self))}>"


class SimulationResult(ct.TimeResponseData):
    """The time histories of one simulation and their peaks and RMS values.

    A `control.TimeResponseData` of a single trace, so it is used as
    python-control's own responses are: ``result.outputs["z[5]"]`` (a
    `control.NamedSignal`), ``result.inputs["ag"]``, ``result.time``,
    ``result.to_pandas()`` (needs pandas) and ``result.plot()``
    (`control.time_response_plot`). All data arrays are read-only.

    Parameters
    ----------
    time : (nt,) array_like
        Sample times (s).
    outputs : (noutputs, nt) array_like
        Output time histories, in SI units (see `SIGNAL_UNITS`), one row per
        name of `output_labels`. A single output may be given as (nt,).
    states : (nstates, nt) array_like, optional
        State time histories, if the system has them.
    inputs : (ninputs, nt) array_like, optional
        Input time histories, e.g. the ground acceleration ``ag`` (m/s^2).
    output_labels, state_labels, input_labels : sequence of str, optional
        Signal names (python-control's defaults ``y[i]``, ``x[i]``, ``u[i]``
        if omitted); output names must be distinct.
    sysname : str, optional
        Name of the simulated system (also `name`).
    motion_name : str, optional
        Name of the excitation.
    **kwargs
        Passed to `control.TimeResponseData` (e.g. ``title``,
        ``plot_inputs``); multi-trace data is not supported.

    Attributes
    ----------
    signals : mapping of str to (nt,) ndarray
        Read-only view output name -> time history (SI units); a negative
        index counts from the end of a group (``"z[-1]"`` is the roof).
    labels : tuple of str
        Output names, in the system's output order.
    peak : mapping of str to float
        max_t |x(t)| of every output (SI units).
    rms : mapping of str to float
        sqrt(mean_t x(t)^2) over the samples, about zero (not the standard
        deviation), of every output (SI units).
    time_saturated : (m,) ndarray
        Time (s) each actuator's command exceeded its force limit in a
        loop with ``force_limit`` (zeros otherwise).

    Raises
    ------
    TypeError
        If `outputs` is a mapping (use `from_signals`), a label is not a
        str, or `sysname` / `motion_name` is not a str.
    ValueError
        If `time` is not a non-empty 1-D array, the data do not match it, or
        output names repeat.

    See Also
    --------
    simulate, control.TimeResponseData, control.time_response_plot

    Examples
    --------
    >>> import numpy as np
    >>> r = SimulationResult(np.arange(3) * 0.1, [[0.0, 0.02, -0.04]],
    ...                      output_labels=["z[0]"])
    >>> r.peak["z[0]"], r.signals["z[0]"].shape, r.outputs.shape
    (0.04, (3,), (1, 3))
    >>> r2 = SimulationResult.from_signals(r.time, {"z[0]": [0, 1, 0], "u[0]": [1, 0, 1]})
    >>> r2.outputs["u[0]"].tolist(), r2.labels
    ([1.0, 0.0, 1.0], ('z[0]', 'u[0]'))
    """

    def __init__(self, time, outputs, states=None, inputs=None, *,
                 output_labels: Sequence[str] | None = None,
                 state_labels: Sequence[str] | None = None,
                 input_labels: Sequence[str] | None = None,
                 sysname: str | None = None, motion_name: str = "", **kwargs):
        if isinstance(outputs, Mapping):
            raise TypeError("outputs must be an (n_outputs, n_samples) array; "
                            "build a result from a mapping of signal names with "
                            "SimulationResult.from_signals(time, signals)")
        for attr, value in (("sysname", sysname), ("motion_name", motion_name)):
            if value is not None and not isinstance(value, str):
                raise TypeError(f"{attr} must be a str, got {type(value).__name__}")
        t = np.asarray(time, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ValueError(f"time must be a non-empty 1-D array (s), got "
                             f"shape {t.shape}")
        y = np.asarray(outputs, dtype=float)
        if y.ndim not in (1, 2) or y.shape[-1] != t.size:
            raise ValueError(f"outputs must have shape (n_outputs, {t.size}) like "
                             f"time, got {y.shape}")
        for what, labels in (("output", output_labels), ("state", state_labels),
                             ("input", input_labels)):
            if labels is not None and (isinstance(labels, str) or not all(
                    isinstance(s, str) for s in labels)):
                raise TypeError(f"{what}_labels must be a sequence of signal "
                                f"names (str), got {labels!r}")
        if kwargs.get("multi_trace"):
            raise ValueError("SimulationResult holds a single trace")
        self.motion_name = motion_name
        super().__init__(t, y, states, inputs,
                         issiso=None if inputs is not None else False,
                         output_labels=output_labels, state_labels=state_labels,
                         input_labels=input_labels, sysname=sysname or "",
                         **kwargs)
        if self.title is None:
            self.title = self._title()
        self._freeze()

    def _freeze(self) -> None:
        """Make the data read-only and index the output names.

        Read-only copies: a result cannot be changed after the statistics
        (cached in `peak` and `rms`) were taken from it.
        """
        if len(set(self.output_labels)) != len(self.output_labels):
            raise ValueError("output names must be distinct")
        for attr in ("t", "y", "x", "u"):
            arr = getattr(self, attr)
            if arr is None:
                continue
            arr = np.asarray(arr, dtype=float)
            if arr.flags.writeable:
                # TimeResponseData keeps the caller's time array but copies
                # the data (np.array): time is copied, the data only locked,
                # so that a large simulation is not held twice
                if attr == "t":
                    arr = arr.copy()
                arr.flags.writeable = False
            setattr(self, attr, arr)
        self._index = {k: i for i, k in enumerate(self.output_labels)}

    def __getstate__(self) -> dict:
        # the caches are mapping proxies (not picklable) and are rebuilt
        state = dict(self.__dict__)
        for key in ("peak", "rms", "_index"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._freeze()

    def __call__(self, **kwargs) -> "SimulationResult":
        """A copy with other processing keywords or labels (python-control's).

        See `control.TimeResponseData.__call__` (``squeeze``,
        ``transpose``, ``return_x``, ``output_labels``, ...); new output
        labels re-index `signals`, `peak` and `rms`.
        """
        response = super().__call__(**kwargs)
        for key in ("peak", "rms"):
            response.__dict__.pop(key, None)
        response._freeze()
        return response

    @classmethod
    def from_signals(cls, time, signals: Mapping[str, Any], *, inputs=None,
                     input_labels: Sequence[str] | None = None,
                     sysname: str | None = None, motion_name: str = "",
                     **kwargs) -> "SimulationResult":
        """A result from a mapping signal name -> time history (the outputs).

        Parameters
        ----------
        time : (nt,) array_like
            Sample times (s).
        signals : mapping of str to (nt,) array_like
            Output name -> time history (SI units), in output order.
        inputs, input_labels, sysname, motion_name, **kwargs
            As for `SimulationResult`.

        Returns
        -------
        SimulationResult

        Raises
        ------
        TypeError
            If `signals` is not a mapping of str keys.
        ValueError
            If a history does not have the shape of `time`.
        """
        if not isinstance(signals, Mapping):
            raise TypeError(f"signals must be a mapping of signal names to "
                            f"arrays, got {type(signals).__name__}")
        t = np.asarray(time, dtype=float)
        rows = []
        for label, values in signals.items():
            if not isinstance(label, str):
                raise TypeError(f"signals keys must be signal names (str), got "
                                f"{label!r}")
            arr = np.asarray(values, dtype=float)
            if arr.shape != t.shape:
                raise ValueError(f"signals[{label!r}] must have shape {t.shape} "
                                 f"like time, got {arr.shape}")
            rows.append(arr)
        y = np.vstack(rows) if rows else np.zeros((0, t.size))
        return cls(t, y, inputs=inputs, output_labels=list(signals),
                   input_labels=input_labels, sysname=sysname,
                   motion_name=motion_name, **kwargs)

    # -- access ------------------------------------------------------------

    @property
    def name(self) -> str:
        """Name of the simulated system (python-control's `sysname`)."""
        return self.sysname or ""

    @property
    def signals(self) -> Mapping[str, np.ndarray]:
        """Read-only mapping output name -> (nt,) time history (SI units)."""
        return _Signals(self)

    @property
    def labels(self) -> tuple[str, ...]:
        """Output names in output order."""
        return tuple(self.output_labels)

    @property
    def n_samples(self) -> int:
        """Number of time samples nt."""
        return int(self.t.size)

    def _resolve(self, label: str) -> str:
        if label in self._index:
            return label
        group, index = split_signal(label)
        if index is not None and index < 0:
            # z[-1]: the last signal of the group (the roof)
            size = len(self._group_labels(group))
            if -size <= index:
                return f"{group}[{size + index}]"
        raise KeyError(f"no signal {label!r} in this result; signals are "
                       f"{_abbreviate(self.labels)}")

    def __getitem__(self, index):
        """python-control's legacy indexing: 0 time, 1 outputs, 2 states.

        Signal names are not keys of the result itself: use
        ``result.outputs["z[5]"]`` or ``result.signals["z[5]"]``.
        """
        if isinstance(index, str):
            raise TypeError(f"a SimulationResult is indexed as a "
                            f"control.TimeResponseData (0: time, 1: outputs); "
                            f"use result.outputs[{index!r}] or "
                            f"result.signals[{index!r}]")
        return super().__getitem__(index)

    def _group_labels(self, group: str) -> list[str]:
        found = {}
        for label in self.output_labels:
            g, index = split_signal(label)
            if g == group and index is not None:
                found[index] = label
        return [found[k] for k in sorted(found)]

    @property
    def groups(self) -> tuple[str, ...]:
        """The signal groups present (``"z"``, ``"v"``, ``"a"``, ...), in order."""
        seen = []
        for label in self.output_labels:
            g, index = split_signal(label)
            if index is not None and g not in seen:
                seen.append(g)
        return tuple(seen)

    def group(self, group: str) -> np.ndarray:
        """All signals ``group[0]``, ``group[1]``, ... as an (n, nt) array (SI units).

        Raises
        ------
        KeyError
            If the result has no signal of that group.
        """
        labels = self._group_labels(group)
        if not labels:
            raise KeyError(f"no signal group {group!r} in this result; groups "
                           f"are {list(self.groups)}")
        return readonly(self.y[[self._index[k] for k in labels]], float)

    @property
    def time_saturated(self) -> np.ndarray:
        """Time (s) each actuator's command exceeded its force limit, (m,).

        Set by `simulate` for a loop with ``force_limit``; zeros otherwise
        (one per ``u[j]`` signal).
        """
        value = self.__dict__.get("_time_saturated")
        if value is None:
            return readonly(np.zeros(self.control_forces.shape[0]), float)
        return value

    def _record_saturation(self, response) -> "SimulationResult":
        """Keep the ``time_saturated`` of a force-limited loop's response."""
        saturated = getattr(response, "time_saturated", None)
        if saturated is not None:
            self._time_saturated = readonly(saturated, float)
        return self

    @property
    def control_forces(self) -> np.ndarray:
        """Actuator forces u[j] as an (m, nt) array (N); (0, nt) if none."""
        if "u" not in self.groups:
            return readonly(np.zeros((0, self.n_samples)), float)
        return self.group("u")

    # -- statistics ----------------------------------------------------------

    @cached_property
    def peak(self) -> Mapping[str, float]:
        """max_t |x(t)| of every output (SI units)."""
        return MappingProxyType({k: float(np.max(np.abs(x)))
                                 for k, x in zip(self.output_labels, self.y)})

    @cached_property
    def rms(self) -> Mapping[str, float]:
        """Root mean square sqrt(mean x^2) over the samples of every output (SI)."""
        return MappingProxyType({k: float(np.sqrt(np.mean(x * x)))
                                 for k, x in zip(self.output_labels, self.y)})

    def peak_of(self, group: str) -> np.ndarray:
        """Peaks max |x| of ``group[0]``, ``group[1]``, ... (e.g. per floor; SI)."""
        return readonly(np.max(np.abs(self.group(group)), axis=1), float)

    def rms_of(self, group: str) -> np.ndarray:
        """RMS values of ``group[0]``, ``group[1]``, ... (SI)."""
        x = self.group(group)
        return readonly(np.sqrt(np.mean(x * x, axis=1)), float)

    # -- display ---------------------------------------------------------------

    def _summary_rows(self) -> list[tuple[str, str, float, float]]:
        """(signal, unit, peak, rms) of the roof signals and every u[j]."""
        rows = []
        for group in self.groups:
            labels = self._group_labels(group)
            chosen = labels if group == "u" else labels[-1:]
            unit = SIGNAL_UNITS.get(group, "")
            rows += [(label, unit, self.peak[label], self.rms[label])
                     for label in chosen]
        return rows

    def summary(self) -> str:
        """A text table of the peak and RMS of the roof signals and control forces."""
        lines = [f"{'signal':>10} {'unit':>6} {'peak':>12} {'rms':>12}"]
        for label, unit, pk, rm in self._summary_rows():
            lines.append(f"{label:>10} {unit:>6} {pk:12.5g} {rm:12.5g}")
        return "\n".join(lines)

    def _title(self) -> str:
        parts = [p for p in (self.name, self.motion_name) if p]
        return " under ".join(parts) if parts else "simulation"

    def __repr__(self) -> str:
        dt = self.t[1] - self.t[0] if self.n_samples > 1 else 0.0
        head = (f"SimulationResult({self._title()}: {self.n_samples} samples, "
                f"dt={dt:g} s, {self.noutputs} signals; roof and "
                f"control-force peaks / RMS)")
        return head + "\n" + self.summary()

    def _repr_html_(self) -> str:
        body = "".join(
            f"<tr><td>{html.escape(label)}</td><td>{html.escape(unit)}</td>"
            f"<td>{pk:.5g}</td><td>{rm:.5g}</td></tr>"
            for label, unit, pk, rm in self._summary_rows())
        return (f"<table><caption>{html.escape(self._title())}</caption>"
                f"<tr><th>signal</th><th>unit</th><th>peak</th><th>rms</th></tr>"
                f"{body}</table>")


def _abbreviate(labels: Sequence[str], limit: int = 8) -> str:
    labels = list(labels)
    if len(labels) <= limit:
        return ", ".join(labels)
    return ", ".join(labels[:limit]) + f", ... ({len(labels)} in all)"


def simulate(system: Any, motion: GroundMotion, *,
             name: str | None = None, noise_seed: Any = 0) -> SimulationResult:
    """Response of a closed loop to a ground motion, from rest.

    The system is driven by the ground acceleration as its input ``ag`` on
    the motion's own time grid, from the zero initial condition (the
    structure at rest relative to the ground). For a `control.StateSpace`
    this is `control.forced_response`, which holds the input linear between
    samples (first-order hold, as `scipy.signal.lsim`). Any other object
    with a method ``forced_response(t, ag) -> (Y, output_labels)`` (the
    modal closed loops) is simulated by that method.

    A loop with an estimator (``closed_loop(..., estimator=...)``, dense or
    modal) also has the sensor-noise inputs ``noise[k]``: they are driven
    by seeded white noise, ``loop.sensors.noise_samples(nt, dt,
    noise_seed)`` on the motion's grid (Gaussian, variance 2 pi S_k / dt:
    the sensors' two-sided PSD S_k up to the Nyquist frequency), so the
    same seed gives the same numbers on every machine; the measurements
    ``y[k]`` are among the outputs.

    Parameters
    ----------
    system : control.StateSpace or object with ``forced_response``
        A continuous-time system with the input ``ag`` (m/s^2), such as
        `closed_loop` returns (with an estimator also ``noise[k]``); its
        outputs are named e.g. ``z[i]`` (m), ``v[i]`` (m/s), ``a[i]``
        (m/s^2), ``drift[i]`` (m), ``u[j]`` (N), ``y[k]`` (the sensors).
    motion : GroundMotion
        The ground acceleration a_g(t) (m/s^2).
    name : str, optional
        Name of the result (default the system's name).
    noise_seed : int, numpy.random.SeedSequence or None, optional
        Seed of the sensor noise of a loop with ``noise[k]`` inputs
        (`numpy.random.default_rng`; default 0); None runs it without
        noise. Ignored for a loop without noise inputs.

    Returns
    -------
    SimulationResult
        A `control.TimeResponseData`: time (s), every output
        (``outputs["z[5]"]``) and the input ``ag`` (``inputs["ag"]``, and
        the noise samples ``inputs["noise[k]"]`` of a loop with sensors),
        with their peaks and RMS values.

    Raises
    ------
    TypeError
        If `system` is neither a StateSpace nor has ``forced_response``, or
        `motion` is not a GroundMotion.
    ValueError
        If the StateSpace is discrete-time or does not have the input
        ``ag`` (followed only by ``noise[k]`` inputs), a loop with noise
        inputs has no sensors to draw the noise from (give
        ``noise_seed=None``), or a ``forced_response`` method returns
        outputs of the wrong shape.

    See Also
    --------
    compare : the same motion with several designs, tabulated.
    higher_mode_response : the part of the response in chosen modes.
    closed_loop : the loop to simulate.

    Examples
    --------
    >>> import modalctl
    >>> from modalctl import band_limited_white_noise
    >>> b = modalctl.examples.six_story()
    >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))
    >>> gm = band_limited_white_noise(0.0159, 10.0, 5.0, 0.01, seed=0)
    >>> r = modalctl.simulate(cl, gm)
    >>> r.group("z").shape, r.outputs["z[5]"].shape, r.inputs["ag"].shape
    ((6, 501), (501,), (501,))

    With a Kalman filter from two accelerometers (seeded sensor noise):

    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> S = modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5)
    >>> kf = modalctl.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    >>> r = modalctl.simulate(modalctl.closed_loop(b, c, estimator=kf), gm, noise_seed=1)
    >>> r.input_labels, r.labels[-2:]
    (['ag', 'noise[0]', 'noise[1]'], ('y[0]', 'y[1]'))
    """
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got "
                        f"{type(motion).__name__}")
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")
    t, ag = motion.time, motion.acceleration
    loop = as_closed_loop(system, name="system", legacy=True)
    if loop.dt not in (0, None) and not getattr(loop, "hybrid", False):
        raise ValueError("system must be a continuous-time StateSpace "
                         f"(dt = 0), got dt = {loop.dt}")
    inputs = list(loop.input_labels)
    noisy = inputs[1:] and all(split_signal(s)[0] == "noise" for s in inputs[1:])
    if inputs[:1] != ["ag"] or (len(inputs) > 1 and not noisy):
        raise ValueError(f"system must have the single input 'ag' (ground "
                         f"acceleration, m/s^2), or 'ag' and sensor noise "
                         f"'noise[k]' (closed_loop with an estimator), got "
                         f"inputs {inputs}")
    U = np.array(ag)
    if len(inputs) > 1:
        U = np.vstack([U, _noise_inputs(loop, inputs[1:], t, noise_seed)])
    warn_if_unstable(loop)                  # the stability policy: warn, run
    warn_if_below_band(loop, motion, stacklevel=2)
    response = loop.time_response(t, U)
    labels = list(response.output_labels)
    Y = np.asarray(response.y).reshape(len(labels), t.size)
    sys_name = str(loop.name or "")
    if len(set(labels)) != len(labels):
        raise ValueError("the system's output names must be unique")
    return SimulationResult(t, Y, inputs=np.atleast_2d(U), output_labels=labels,
                            input_labels=inputs,
                            sysname=sys_name if name is None else name,
                            motion_name=motion.name)._record_saturation(response)


#: The excitation band of `warn_if_below_band`: frequencies up to the one
#: under which the ground motion holds this fraction of its energy.
BAND_ENERGY = 0.99


def excitation_band(motion: GroundMotion, fraction: float = BAND_ENERGY) -> float:
    """Frequency (rad/s) under which `motion` holds `fraction` of its energy.

    From the periodogram of the acceleration record (one-sided, the FFT of
    the samples): the lowest frequency at which the cumulative energy
    reaches `fraction` of the total; 0 for a record without energy.

    Examples
    --------
    >>> import modalctl
    >>> from modalctl.analysis.simulate import excitation_band
    >>> gm = modalctl.band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=0)
    >>> 9.0 < excitation_band(gm) / (2 * 3.141592653589793) <= 10.0
    True
    """
    a = np.asarray(motion.acceleration, dtype=float)
    if a.size < 2:
        return 0.0
    dt = float(motion.time[1] - motion.time[0])
    energy = np.abs(np.fft.rfft(a)) ** 2
    cum = np.cumsum(energy)
    if not cum[-1] > 0:
        return 0.0
    k = int(np.searchsorted(cum, fraction * cum[-1]))
    return float(2 * np.pi * np.fft.rfftfreq(a.size, dt)[min(k, energy.size - 1)])


def warn_if_below_band(loop, motion: GroundMotion, *, stacklevel: int = 2) -> None:
    """`ModeTruncationWarning` when a truncated modal loop misses the excitation band.

    A modal loop that keeps N < n evaluation modes represents the others by
    their static response (or not at all); that is accurate while the
    excitation has no energy near or above them. The warning is given when
    the highest kept mode's frequency lies below `excitation_band` (the
    frequency under which the record holds `BAND_ENERGY`, 99 %, of its
    energy), naming both and the fix (more modes, ``n_modes=``).
    """
    mm = getattr(loop, "modal_model", None)
    if mm is None:          # a StateSpaceLoop on the evaluation modes
        mm = getattr(loop, "evaluation_model", None)
    if mm is None or not getattr(loop, "truncated", False):
        return
    top = float(np.max(np.asarray(mm.omega, dtype=float)))
    band = excitation_band(motion)
    if top < band:
        import warnings
        from .._core.exceptions import ModeTruncationWarning
        n_modes = getattr(loop, "n_modes", np.size(mm.omega))
        warnings.warn(
            f"the highest evaluation mode of the modal loop ({n_modes} modes) is at "
            f"{top:.4g} rad/s ({top / (2 * np.pi):.3g} Hz), below the excitation "
            f"band: {motion.name or 'the ground motion'} holds "
            f"{100 * BAND_ENERGY:g} % of its energy below {band:.4g} rad/s "
            f"({band / (2 * np.pi):.3g} Hz); the truncated modes respond "
            f"dynamically, which the static correction leaves out: keep more modes "
            f"(closed_loop(..., n_modes=...))", ModeTruncationWarning,
            stacklevel=stacklevel + 1)


def _noise_inputs(loop, labels: list, t: np.ndarray, seed: Any) -> np.ndarray:
    """Samples of the loop's noise inputs `labels` (zeros for seed None)."""
    if seed is None:
        return np.zeros((len(labels), t.size))
    sensors = getattr(loop, "sensors", None)
    if sensors is None:
        raise ValueError("the system has sensor-noise inputs but no sensors to draw "
                         "the noise from (a loop of closed_loop with an estimator "
                         "has them); pass noise_seed=None to run without noise")
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    samples = sensors.noise_samples(t.size, dt, seed)
    return samples[[split_signal(s)[1] for s in labels]]


# ---------------------------------------------------------------------------
# uncontrolled against controlled: the paper's Tables 1 and 2

def _reduction(unc: float, ctl: float) -> float:
    """100 (unc - ctl) / unc (%), NaN when the uncontrolled value is zero."""
    return float(100.0 * (unc - ctl) / unc) if unc != 0 else math.nan


def _column(stat: str, group: str, units=TABLE_UNITS) -> str:
    factor, unit, short = units[group]
    return f"{stat} {short} ({unit})"


@dataclass(frozen=True, eq=False, repr=False)
class Comparison:
    """Uncontrolled against controlled responses of one floor (Tables 1, 2).

    Attributes
    ----------
    uncontrolled : SimulationResult
        The structure without control.
    controlled : tuple of SimulationResult
        One result per design, in the order of `labels`.
    labels : tuple of str
        Names of the designs.
    outputs : tuple of str
        Signal groups tabulated (from ``"z"``, ``"v"``, ``"a"``, ``"drift"``).
    floor : int
        Zero-based index of the tabulated floor (DOF).
    motion : GroundMotion
        The excitation.
    structure_name : str
        Name of the structure.
    units : mapping, optional
        Table units per signal group (``"z"``, ``"v"``, ``"a"``,
        ``"drift"``, ``"u"``): ``(factor from SI, unit, short name)``;
        default `TABLE_UNITS` (cm, cm/s, cm/s^2, kN).

    See Also
    --------
    compare : builds one.

    Notes
    -----
    With the default units displacements and drifts are in cm, velocities
    in cm/s, accelerations (absolute) in cm/s^2, forces in kN (the layout
    of the paper's Tables 1 and 2). Reduction (%) = 100 (uncontrolled -
    controlled) / uncontrolled.
    """

    uncontrolled: SimulationResult
    controlled: tuple
    labels: tuple
    outputs: tuple
    floor: int
    motion: GroundMotion
    structure_name: str = ""
    units: Mapping[str, tuple] = field(default_factory=lambda: TABLE_UNITS, repr=False)

    def _force_column(self, j: int) -> str:
        return f"max u[{j}] ({self.units['u'][1]})"

    @property
    def results(self) -> dict[str, SimulationResult]:
        """``{"uncontrolled": ..., label: ...}``, every simulation by name."""
        return {"uncontrolled": self.uncontrolled,
                **dict(zip(self.labels, self.controlled))}

    @property
    def n_actuators(self) -> int:
        """Number m of actuators (u[j] signals)."""
        return self.uncontrolled.control_forces.shape[0]

    def columns(self) -> list[str]:
        """Column names of `table` after ``design`` and ``case``."""
        cols = [_column(stat, g, self.units) for stat in ("max", "rms")
                for g in self.outputs]
        return cols + [self._force_column(j) for j in range(self.n_actuators)]

    def _values(self, result: SimulationResult) -> dict[str, float]:
        row = {}
        for stat, source in (("max", result.peak), ("rms", result.rms)):
            for g in self.outputs:
                row[_column(stat, g, self.units)] = float(
                    self.units[g][0] * source[f"{g}[{self.floor}]"])
        return row

    def table(self) -> list[dict]:
        """Rows uncontrolled / controlled / reduction (%) for each design.

        Returns
        -------
        list of dict
            Keys ``design``, ``case`` (``"uncontrolled"``, ``"controlled"``
            or ``"reduction (%)"``), then `columns`: e.g. ``"max disp
            (cm)"``, ``"rms acc (cm/s^2)"`` of floor `floor`, and ``"max
            u[j] (kN)"`` (None where not applicable); Python floats. In a
            ``"reduction (%)"`` row every value is a percentage, whatever
            the column's unit (the displays write it with "%").
        """
        unc = self._values(self.uncontrolled)
        forces0 = {self._force_column(j): None for j in range(self.n_actuators)}
        rows = []
        for label, result in zip(self.labels, self.controlled):
            ctl = self._values(result)
            peaks = result.peak_of("u") if self.n_actuators else []
            forces = {self._force_column(j): self.units["u"][0] * float(p)
                      for j, p in enumerate(peaks)}
            rows.append({"design": label, "case": "uncontrolled", **unc, **forces0})
            rows.append({"design": label, "case": "controlled", **ctl, **forces})
            rows.append({"design": label, "case": "reduction (%)",
                         **{k: _reduction(unc[k], ctl[k]) for k in unc}, **forces0})
        return rows

    def reduction(self, column: str, design: int | str = 0) -> float:
        """Reduction (%) of one column (e.g. ``"max disp (cm)"``) for one design."""
        k = self.labels.index(design) if isinstance(design, str) else design
        return self.table()[3 * k + 2][column]

    def _caption(self) -> str:
        return (f"{self.structure_name or 'structure'}, floor index {self.floor} "
                f"under {self.motion.name or 'motion'}")

    def _cell(self, row: dict, column: str, digits: int) -> str:
        text = _fmt(row[column], digits)
        # a reduction is a percentage, not in the column's unit (cm, ...)
        if row["case"] == "reduction (%)" and column not in ("design", "case") and text:
            text += " %"
        return text

    def to_markdown(self, digits: int = 4) -> str:
        """The table as GitHub markdown (values to `digits` significant digits)."""
        cols = ["design", "case"] + self.columns()
        rows = [[self._cell(row, c, digits) for c in cols] for row in self.table()]
        return "\n".join(markdown_table(cols, rows))

    def __repr__(self) -> str:
        cols = self.columns()
        width = max(12, max(len(c) for c in cols) + 1)
        head = f"Comparison({self._caption()})"
        lines = [head, f"{'design':<16}{'case':<15}" + "".join(f"{c:>{width}}" for c in cols)]
        for row in self.table():
            lines.append(f"{row['design'][:15]:<16}{row['case']:<15}"
                         + "".join(f"{self._cell(row, c, 4):>{width}}" for c in cols))
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        cols = ["design", "case"] + self.columns()
        head = "<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cols) + "</tr>"
        body = "".join("<tr>" + "".join(f"<td>{html.escape(self._cell(row, c, 4))}</td>"
                                        for c in cols) + "</tr>"
                       for row in self.table())
        return (f"<table><caption>{html.escape(self._caption())}</caption>"
                f"{head}{body}</table>")


def _fmt(value: Any, digits: int) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if not math.isfinite(value):
        return "nan"
    return f"{value:.{digits}g}"


def _check_structure(structure: Any) -> Structure:
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    return structure


def _check_controllers(controllers: Any) -> list[ModalController]:
    if isinstance(controllers, ModalController):
        return [controllers]
    items = nonempty_list(
        controllers, f"controllers must be a ModalController or a sequence of "
                     f"them, got {type(controllers).__name__}",
        "controllers must contain at least one ModalController")
    for k, c in enumerate(items):
        if not isinstance(c, ModalController):
            raise TypeError(f"controllers[{k}] must be a ModalController, got "
                            f"{type(c).__name__}")
    return items


def _design_labels(controllers: list[ModalController], labels: Any) -> tuple[str, ...]:
    if labels is None:
        kinds = [c.kind for c in controllers]
        out = [k if kinds.count(k) == 1 else f"{k} #{kinds[:i + 1].count(k)}"
               for i, k in enumerate(kinds)]
    else:
        out = [labels] if isinstance(labels, str) else list(labels)
        if len(out) != len(controllers):
            raise ValueError(f"labels must give one name per controller "
                             f"({len(controllers)}), got {len(out)}")
        if not all(isinstance(s, str) for s in out):
            raise TypeError("labels must be strings")
    if len(set(out)) != len(out) or "uncontrolled" in out:
        raise ValueError(f"labels must be distinct and not 'uncontrolled', got {out}")
    return tuple(out)


def _check_floor(floor: Any, n: int) -> int:
    if isinstance(floor, bool) or not isinstance(floor, (int, np.integer)):
        raise TypeError(f"floor must be an int (zero-based DOF index; -1 is the "
                        f"roof), got {type(floor).__name__}")
    if not -n <= floor < n:
        raise ValueError(f"floor must be in -{n}..{n - 1} for {n} DOFs, got {floor}")
    return int(floor) % n


def compare(structure: Structure, controllers: ModalController | Sequence[ModalController],
            motion: GroundMotion, *, labels: str | Sequence[str] | None = None,
            outputs: Sequence[str] = ("z", "v", "a"), floor: int = -1,
            method: str = "auto", units: Mapping[str, tuple] | None = None) -> Comparison:
    """Simulate the uncontrolled structure and each design on one motion.

    Parameters
    ----------
    structure : Structure
        The structure (the full model: spillover is part of the response).
    controllers : ModalController or sequence of ModalController
        The designs to compare.
    motion : GroundMotion
        Ground acceleration (m/s^2).
    labels : str or sequence of str, optional
        Names of the designs (default their kind, numbered if repeated).
    outputs : sequence of str, optional
        Signal groups to tabulate, from ``"z"`` (displacement, cm),
        ``"v"`` (velocity, cm/s), ``"a"`` (absolute acceleration, cm/s^2)
        and ``"drift"`` (cm); default ``("z", "v", "a")`` as in Table 1.
    floor : int, optional
        Zero-based DOF index of the tabulated floor; default -1, the roof.
    method : str, optional
        Passed to `closed_loop`.
    units : mapping, optional
        Table units per group, ``(factor from SI, unit, short name)``
        (see `Comparison`); default `TABLE_UNITS`.

    Returns
    -------
    Comparison
        The simulations and a table (``table()``, ``to_markdown()``) in the
        layout of the paper's Tables 1 and 2: uncontrolled / controlled /
        reduction (%) rows, peak and RMS columns, peak actuator forces (kN).

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError
        If `outputs` names an unknown group, `floor` is out of range, the
        labels do not match the controllers, or a controller does not fit
        the structure.

    See Also
    --------
    simulate : one loop's response.
    Comparison : the result.

    Examples
    --------
    >>> import modalctl
    >>> from modalctl import band_limited_white_noise
    >>> b = modalctl.examples.six_story()
    >>> gm = band_limited_white_noise(0.0159, 10.0, 5.0, 0.01, seed=0)
    >>> cmp = modalctl.compare(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1), gm)
    >>> [row["case"] for row in cmp.table()]
    ['uncontrolled', 'controlled', 'reduction (%)']
    """
    structure = _check_structure(structure)
    items = _check_controllers(controllers)
    names = _design_labels(items, labels)
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got {type(motion).__name__}")
    outputs = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    allowed = ("z", "v", "a", "drift")
    bad = [g for g in outputs if g not in allowed]
    if bad or not outputs or len(set(outputs)) != len(outputs):
        raise ValueError(f"outputs must be distinct groups from {allowed}, got "
                         f"{outputs!r}")
    floor = _check_floor(floor, structure.n)
    unc = simulate(closed_loop(structure, method=method), motion, name="uncontrolled")
    ctl = tuple(simulate(closed_loop(structure, c, method=method), motion, name=label)
                for c, label in zip(items, names))
    return Comparison(unc, ctl, names, outputs, floor, motion,
                      structure_name=structure.name or "",
                      units=TABLE_UNITS if units is None else MappingProxyType(dict(units)))


# ---------------------------------------------------------------------------
# the part of a response carried by the uncontrolled modes (Figs. 6-8)

def higher_mode_response(structure: Structure, controller: ModalController | None,
                         motion: GroundMotion, *, modes: Sequence[int] | None = None,
                         method: str = "auto") -> SimulationResult:
    """The response of every floor rebuilt from the uncontrolled modes only.

    The closed loop of the full structure is simulated; its state is split
    into modes by the modal filter of *all* n modes of the structure, q =
    M*^-1 Phi^T M z (exact, not truncated), and the chosen modes r rebuild

        z_r = Phi_r q_r,   v_r = Phi_r q_r',
        a_r = Phi_r q_r'' + Phi_r Gamma_r a_g = Phi_r M_r*^-1 Phi_r^T M a,

    i.e. each signal is projected by P_r = Phi_r M_r*^-1 Phi_r^T M. The
    acceleration part a_r is the r-contribution of the *absolute*
    acceleration a = z'' + r a_g: the relative acceleration of modes r
    plus their share Phi_r Gamma_r of the rigid ground motion r a_g (the
    shares of all n modes add up to r, so the contributions of all modes
    add up to a). Because the projection is exact, non-classical damping
    and control spillover are both included.

    With MIMSC and D = I the control forces are M-orthogonal to the
    uncontrolled modes, so this equals the uncontrolled structure's
    higher-mode response; with IMSC on a structure of non-uniform mass it
    does not (control spillover).

    Parameters
    ----------
    structure : Structure
        The structure (n DOFs; its modes are computed here, all of them).
    controller : ModalController or None
        The design; None gives the uncontrolled structure (then `modes` is
        required).
    motion : GroundMotion
        Ground acceleration (m/s^2).
    modes : sequence of int, optional
        Zero-based indices of the modes to keep; default the modes the
        controller does not control.
    method : str, optional
        Passed to `closed_loop`.

    Returns
    -------
    SimulationResult
        Signals ``z[i]`` (m), ``v[i]`` (m/s), ``a[i]`` (absolute, m/s^2)
        and ``drift[i]`` (m) of the chosen modes' contribution.

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError
        If `modes` is missing for the uncontrolled structure, empty, out of
        range or repeated, or the controller controls every mode.

    See Also
    --------
    simulate
    plot_higher_mode_contributions : draws the result.

    Examples
    --------
    >>> import modalctl
    >>> from modalctl import band_limited_white_noise
    >>> b = modalctl.examples.six_story()
    >>> gm = band_limited_white_noise(0.0159, 10.0, 5.0, 0.01, seed=0)
    >>> h = modalctl.higher_mode_response(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1), gm)
    >>> h.name
    'modes 2-6 of MIMSC closed loop'
    """
    structure = _check_structure(structure)
    if controller is not None and not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController or None, got "
                        f"{type(controller).__name__}")
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got {type(motion).__name__}")
    n = structure.n
    if modes is None:
        if controller is None:
            raise ValueError("modes is required for the uncontrolled structure "
                             "(controller=None)")
        modes = [k for k in range(n) if k not in controller.modes]
        if not modes:
            raise ValueError("the controller controls every mode: there are no "
                             "uncontrolled modes; pass modes=...")
    idx = list(resolve_modes(list(modes), n))
    cl = closed_loop(structure, controller, method=method)
    full = simulate(cl, motion)
    # All n modes so that the modal filter is exact (q = Phi^-1 z).
    mm = modal_analysis(structure, n)
    phi = mm.Phi[:, idx]
    filt = np.asarray(structure.M @ phi).T / mm.m_star[idx][:, None]   # F_r
    proj = phi @ filt                                                   # P_r
    parts = {"z": proj @ full.group("z"), "v": proj @ full.group("v"),
             "a": proj @ full.group("a")}
    parts["drift"] = drift_matrix(n) @ parts["z"]
    outputs = {}
    for g in ("z", "v", "a", "drift"):
        outputs.update(zip(signal_names(g, n), parts[g]))
    return SimulationResult.from_signals(
        full.time, outputs, inputs=full.u, input_labels=full.input_labels,
        sysname=f"modes {_mode_text(idx)} of {cl.name}", motion_name=motion.name)


def _mode_text(idx: list[int]) -> str:
    """One-based mode numbers: [1, 2, 3] -> '2-4', [1, 4] -> '2, 5'."""
    nums = [k + 1 for k in idx]
    if nums == list(range(nums[0], nums[-1] + 1)) and len(nums) > 1:
        return f"{nums[0]}-{nums[-1]}"
    return ", ".join(str(k) for k in nums)
