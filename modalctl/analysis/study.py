"""Studies: every (design, ground motion, structure sample) run, as one DataFrame.

`study` answers the engineer's question of issue 14: over a suite of
ground motions and the uncertainty of the structure, how much does each
design reduce the response, at what force, and how often is it unstable.

The work is split into *tasks*, each one loop (a design on one structure
sample, or the uncontrolled sample) with a batch of motions on one time
grid, simulated by the batched kernel (`modalctl.loop.batched`). The
partition depends only on the inputs and `batch_size`, never on the
scheduler or the number of workers, and every task runs with BLAS on one
thread and the caller's configuration snapshot, so the DataFrame is the
same on every scheduler. Tasks run on Dask (imported only here, when a
study runs): synchronously for small studies, else on Dask's local
multiprocessing scheduler, or on a `distributed.Client`.

Conventions (the columns are documented in `study`):

- The uncontrolled structure of every (motion, sample) is simulated too;
  its rows (design ``"uncontrolled"``, unless `designs` gives ``None``
  under a name of its own) are the reference of the ``reduction_*``
  columns, ``1 - controlled / uncontrolled``.
- A loop that is not asymptotically stable on a sample is a result, not
  an error: its linear response grows without bound, so it is not
  simulated; ``stable`` is False, its response and force metrics are
  ``inf``, its reductions ``-inf`` and ``time_saturated`` NaN.
- A task that raises yields its rows with ``error`` ``"Type: message"``
  and NaN metrics (``stable`` missing); the other tasks' rows are kept.
- Sensor noise of run (motion k, sample s) is drawn as `simulate` draws
  it with ``noise_seed=numpy.random.SeedSequence(noise_seed, spawn_key=(k,
  s))``: the same for every design (common random numbers), and
  ``simulate(loop, motion, noise_seed=run_noise_seed(noise_seed, k, s))``
  reproduces the run.
"""

from __future__ import annotations

import hashlib
import math
import os
import pickle
import sys
from contextlib import nullcontext
from dataclasses import dataclass, fields
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.sparse as sps

from .._core import config
from .._core.files import atomic_write
from .._core.version import __version__
from ..design.controller import ModalController
from ..excitation.ground_motion import GroundMotion
from ..loop.actuators import first_order_actuator
from ..loop.batched import batch_statistics, statistics_in_output_chunks
from ..loop.closed_loop import METHODS, closed_loop
from ..loop.estimators import kalman_filter, modal_filter
from ..loop.sensors import sensors as make_sensors
from ..model.damping import ModalDamping, RayleighDamping
from ..model.structure import Structure
from .simulate import _noise_inputs

__all__ = ["study", "StudyOptions", "run_noise_seed", "RESPONSE_METRICS",
           "FORCE_METRICS", "STUDY_COLUMNS", "SYNCHRONOUS_LIMIT", "CHECKPOINT_PREFIX"]

#: Response metrics (SI units) that get a ``reduction_<metric>`` column.
RESPONSE_METRICS = ("peak_roof_displacement", "rms_roof_displacement", "peak_drift",
                    "peak_roof_acceleration")
#: Force metrics (N) and the time under saturation (s).
FORCE_METRICS = ("peak_force", "rms_force", "time_saturated")
#: The columns of every study, in order (``cov_mass``, ``cov_stiffness``
#: follow ``sample`` with an uncertainty).
STUDY_COLUMNS = (("design", "motion", "motion_index", "sample") + RESPONSE_METRICS
                 + FORCE_METRICS + ("stable", "spillover_index", "scale_factor", "pga",
                                    "error")
                 + tuple(f"reduction_{m}" for m in RESPONSE_METRICS))
#: Studies of fewer run-samples (runs x time samples) than this run on the
#: synchronous scheduler by default: a process pool costs about a second
#: to start, more than such a study takes.
SYNCHRONOUS_LIMIT = 4_000_000
#: Motions per task by default (`study`'s ``batch_size``): each task builds
#: its loop and checks its stability once, so larger tasks spread that cost
#: (Table 1 over 1000 motions: 0.53 s at 64, 0.43 s at 256, 0.38 s at 1000,
#: CPU, one BLAS thread) while a 1000-motion study still has 4 tasks per
#: design and structure sample for the workers.
DEFAULT_BATCH_SIZE = 256
#: The checkpoint folder inside ``out``: ``<prefix><fingerprint>``.
CHECKPOINT_PREFIX = ".modalctl-study-"
_UNCONTROLLED = "uncontrolled"
_SCHEDULERS = ("synchronous", "threads", "processes")


# ---------------------------------------------------------------------------
# options: how the loop of one run is built

@dataclass(frozen=True)
class StudyOptions:
    """How the loop of each run is built: output feedback and implementation.

    Every field is optional; the defaults give the state-feedback loop of
    `closed_loop`. They are specifications, not built objects, so that a
    design re-made on each structure sample gets its estimator re-made.

    Parameters
    ----------
    sensors : sequence of str, optional
        Measured signals, e.g. ``["a[2]", "a[5]"]`` (`modalctl.sensors`);
        output feedback through an estimator.
    sensor_noise : float or sequence of float, optional
        Two-sided noise PSD of the sensors (as `modalctl.sensors`'
        ``noise``); required with `sensors`.
    estimator : {"kalman", "modal"}, optional
        ``"kalman"`` (default with sensors): `kalman_filter`; ``"modal"``:
        the static `modal_filter`.
    S0 : float, optional
        Ground-acceleration PSD (m^2/s^3) of the Kalman filter's model;
        required for ``"kalman"``.
    process_noise : float or sequence of float, optional
        The Kalman filter's process noise (see `kalman_filter`).
    actuator : float, sequence of float or LTI system, optional
        Actuator time constant tau (s) of `first_order_actuator` (one, or
        one per actuator), or the actuator system itself.
    delay : float, optional
        Common delay of the commands (s).
    pade_order : int, optional
        Pade order of the delay in LTI analysis (default 5).
    sample_time : float, optional
        Sampled (digital) controller (s).
    computation_delay : bool, optional
        One sample of computation delay (with `sample_time`).
    force_limit : float or sequence of float, optional
        Actuator force limits (N).
    method : str, optional
        `closed_loop`'s route (default ``"auto"``).

    See Also
    --------
    study : uses it for every run.
    closed_loop : what `loop` calls.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> opts = modalctl.StudyOptions(actuator=0.01)
    >>> type(opts.loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))).__name__
    'StateSpaceLoop'
    """

    sensors: tuple | None = None
    sensor_noise: Any = None
    estimator: str | None = None
    S0: float | None = None
    process_noise: Any = None
    actuator: Any = None
    delay: float | None = None
    pade_order: int = 5
    sample_time: float | None = None
    computation_delay: bool = False
    force_limit: Any = None
    method: str = "auto"

    def __post_init__(self):
        if self.sensors is not None:
            names = [self.sensors] if isinstance(self.sensors, str) else list(self.sensors)
            if not names or not all(isinstance(s, str) for s in names):
                raise TypeError(f"StudyOptions.sensors must be signal names such as "
                                f"['a[2]', 'a[5]'], got {self.sensors!r}")
            object.__setattr__(self, "sensors", tuple(names))
            if self.sensor_noise is None:
                raise ValueError("StudyOptions.sensors needs sensor_noise (the "
                                 "sensors' noise PSD)")
        if self.estimator not in (None, "kalman", "modal"):
            raise ValueError(f"StudyOptions.estimator must be 'kalman' or 'modal', "
                             f"got {self.estimator!r}")
        if self.estimator is not None and self.sensors is None:
            raise ValueError("StudyOptions.estimator needs sensors")
        if self.sensors is not None and self.kind == "kalman" and self.S0 is None:
            raise ValueError("StudyOptions: a Kalman filter needs S0 (the ground "
                             "acceleration PSD of its model)")
        if self.method not in METHODS:
            raise ValueError(f"StudyOptions.method must be one of {METHODS}, got "
                             f"{self.method!r}")
        if isinstance(self.actuator, list):
            object.__setattr__(self, "actuator", tuple(self.actuator))

    @property
    def kind(self) -> str | None:
        """The estimator kind in force: None without sensors."""
        if self.sensors is None:
            return None
        return self.estimator or "kalman"

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any]) -> "StudyOptions":
        """Options from a mapping with (some of) the field names as keys.

        Raises
        ------
        TypeError
            If `options` is not a mapping.
        ValueError
            For a key that is not an option.
        """
        if not isinstance(options, Mapping):
            raise TypeError(f"options must be a StudyOptions or a mapping, got "
                            f"{type(options).__name__}")
        known = [f.name for f in fields(cls)]
        bad = sorted(set(options) - set(known))
        if bad:
            raise ValueError(f"unknown study options {bad}; the options are {known}")
        return cls(**dict(options))

    def _actuator(self):
        a = self.actuator
        if a is None:
            return None
        if isinstance(a, (int, float, np.floating, np.integer, tuple)) \
                and not isinstance(a, bool):
            return first_order_actuator(list(a) if isinstance(a, tuple) else float(a))
        return a

    def estimator_for(self, structure: Structure, controller: ModalController):
        """The estimator of the options for `controller` (None without sensors).

        The sensors are placed on the controller's design model (the
        structure the controller was designed on).
        """
        if self.sensors is None:
            return None
        S = make_sensors(controller.structure if controller.structure is not None
                         else structure, list(self.sensors), self.sensor_noise)
        if self.kind == "modal":
            return modal_filter(controller, S)
        return kalman_filter(controller, S, S0=self.S0, process_noise=self.process_noise)

    def loop(self, structure: Structure, controller: ModalController | None):
        """The closed loop of one run: `structure` under `controller`.

        Parameters
        ----------
        structure : Structure
            The structure the controller acts on (a sample).
        controller : ModalController or None
            None: the bare uncontrolled structure (no estimator, actuator,
            delay or limit).

        Returns
        -------
        ClosedLoop
        """
        if controller is None:
            return closed_loop(structure, method=self.method)
        return closed_loop(structure, controller,
                           estimator=self.estimator_for(structure, controller),
                           method=self.method, actuator=self._actuator(),
                           delay=self.delay, pade_order=self.pade_order,
                           force_limit=self.force_limit, sample_time=self.sample_time,
                           computation_delay=self.computation_delay)


def run_noise_seed(noise_seed: int | None, motion_index: int, sample: int):
    """The sensor-noise seed of run (motion `motion_index`, sample `sample`).

    ``numpy.random.SeedSequence(noise_seed, spawn_key=(motion_index,
    sample))`` (None for None: no noise); pass it as `simulate`'s
    ``noise_seed`` to reproduce the run.

    Examples
    --------
    >>> run_noise_seed(0, 3, 1).spawn_key
    (3, 1)
    """
    if noise_seed is None:
        return None
    return np.random.SeedSequence(noise_seed, spawn_key=(int(motion_index), int(sample)))


# ---------------------------------------------------------------------------
# checking the arguments

def _check_designs(designs) -> dict:
    if not isinstance(designs, Mapping) or not designs:
        raise TypeError(f"designs must be a non-empty mapping name -> ModalController, "
                        f"None or design function, got {type(designs).__name__}")
    out = {}
    for name, d in designs.items():
        if not isinstance(name, str) or not name:
            raise TypeError(f"design names must be non-empty str, got {name!r}")
        if not (d is None or isinstance(d, ModalController) or callable(d)):
            raise TypeError(f"designs[{name!r}] must be a ModalController, None or a "
                            f"function Structure -> ModalController, got "
                            f"{type(d).__name__}")
        if name == _UNCONTROLLED and d is not None:
            raise ValueError(f"the design name {_UNCONTROLLED!r} is kept for the "
                             f"uncontrolled structure (None)")
        out[name] = d
    return out


def _check_motions(motions) -> tuple[list, list, np.ndarray]:
    if isinstance(motions, GroundMotion):
        motions = [motions]
    try:
        items = list(motions)
    except TypeError:
        raise TypeError(f"motions must be a RecordSuite or a sequence of "
                        f"GroundMotion, got {type(motions).__name__}") from None
    if not items:
        raise ValueError("motions must contain at least one GroundMotion")
    for k, gm in enumerate(items):
        if not isinstance(gm, GroundMotion):
            raise TypeError(f"motions[{k}] must be a GroundMotion, got "
                            f"{type(gm).__name__}")
    labels = getattr(motions, "labels", None)
    if labels is None:
        names = [gm.name or f"motion {k}" for k, gm in enumerate(items)]
        labels = [n if names.count(n) == 1 else f"{n} #{k}" for k, n in enumerate(names)]
    labels = [str(s) for s in labels]
    factors = getattr(motions, "scale_factors", None)
    factors = np.ones(len(items)) if factors is None else \
        np.asarray(factors, dtype=float).reshape(len(items))
    return items, labels, factors


def _samples(uncertainty) -> int:
    if uncertainty is None:
        return 1
    for attr in ("samples", "sample"):
        if not hasattr(uncertainty, attr):
            raise TypeError(f"uncertainty must be an Uncertainty (with "
                            f"samples and sample(structure, k)), got "
                            f"{type(uncertainty).__name__}")
    return int(uncertainty.samples)


def _check_roof(roof, n: int) -> int:
    if roof is None:
        return n - 1
    if isinstance(roof, bool) or not isinstance(roof, (int, np.integer)):
        raise TypeError(f"roof must be an int (zero-based DOF index), got "
                        f"{type(roof).__name__}")
    if not -n <= roof < n:
        raise ValueError(f"roof must be in -{n}..{n - 1} for {n} DOFs, got {roof}")
    return int(roof) % n


# ---------------------------------------------------------------------------
# one task: one loop, a batch of motions on one grid

@dataclass(frozen=True)
class _Task:
    task_id: str
    design: str
    design_index: int
    value: Any                 # ModalController, None or a design function
    sample: int
    motion_indices: tuple
    motions: tuple             # the GroundMotion of each index (only these ship)
    spec: "_Spec"


@dataclass(frozen=True)
class _Spec:
    """What every task shares (pickled once per task)."""

    structure: Structure
    uncertainty: Any
    options: StudyOptions
    labels: tuple
    factors: tuple
    pgas: tuple                # of every motion, formed once (not once per design)
    roof: int
    noise_seed: Any
    config: tuple
    checkpoint: str | None


def _outputs(n: int, roof: int) -> list:
    return [f"z[{roof}]", "drift", f"a[{roof}]", "u"]


def _metrics(peak: np.ndarray, mean_square: np.ndarray, labels: tuple, roof: int) -> dict:
    """The response and force metrics of a batch from the peak and mean
    square (runs, k) of its outputs (`batch_statistics`), SI units."""
    idx = {s: i for i, s in enumerate(labels)}
    z, acc = idx[f"z[{roof}]"], idx[f"a[{roof}]"]
    drift = [i for s, i in idx.items() if s.startswith("drift[")]
    u = [i for s, i in idx.items() if s.startswith("u[")]
    runs = peak.shape[0]
    return {
        "peak_roof_displacement": peak[:, z],
        "rms_roof_displacement": np.sqrt(mean_square[:, z]),
        "peak_drift": np.max(peak[:, drift], axis=1) if drift else np.zeros(runs),
        "peak_roof_acceleration": peak[:, acc],
        "peak_force": np.max(peak[:, u], axis=1) if u else np.zeros(runs),
        "rms_force": np.sqrt(np.sum(mean_square[:, u], axis=1)) if u else np.zeros(runs),
    }


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _run_task(task: _Task, limit_blas: bool = True) -> list[dict]:
    """The rows of one task (errors isolated into them); its part is written.

    `limit_blas`: BLAS on one thread for the task (in a worker process). The
    local thread and synchronous schedulers limit it once around the whole
    computation instead: threadpoolctl's limits are process-wide, and
    concurrent enter/exit pairs of two threads could leave them changed.
    """
    spec = task.spec
    if limit_blas:
        from threadpoolctl import threadpool_limits
        with threadpool_limits(limits=1):
            return _run_task(task, False)
    with config.override(**dict(spec.config)):
        try:
            rows = _simulate_task(task)
        except Exception as exc:       # a failed task is a result (its rows)
            rows = _failed_rows(task, _error_text(exc))
    if spec.checkpoint is not None:
        _write_part(spec.checkpoint, task.task_id, rows)
    return rows


def _base_rows(task: _Task) -> list[dict]:
    spec = task.spec
    rows = []
    cov = getattr(spec.uncertainty, "cov", None) if spec.uncertainty is not None else None
    for k in task.motion_indices:
        row = {"design": task.design, "motion": spec.labels[k], "motion_index": k,
               "sample": task.sample}
        if cov is not None:
            row["cov_mass"], row["cov_stiffness"] = float(cov[0]), float(cov[1])
        row["_design_index"] = task.design_index
        rows.append(row)
    return rows


def _failed_rows(task: _Task, error: str) -> list[dict]:
    rows = _base_rows(task)
    for row in rows:
        row.update({m: math.nan for m in RESPONSE_METRICS + FORCE_METRICS})
    for row in rows:
        k = row["motion_index"]
        row.update(stable=None, spillover_index=math.nan,
                   scale_factor=task.spec.factors[k], pga=task.spec.pgas[k], error=error)
    return rows


#: Bytes of the outputs (runs x outputs x samples) simulated at once inside
#: a task: they are reduced to metrics before the next runs. Kept below
#: glibc's largest mmap threshold (32 MiB) so that the memory is reused, not
#: mapped (and page-faulted) afresh for every batch.
RUN_CHUNK_BYTES = 2 ** 23

#: Outputs simulated at once: a batched kernel's arrays grow with the
#: outputs asked for (its Markov rows are blocks x outputs x states), so a
#: large model's outputs (every story's drift, every actuator's force) are
#: simulated and reduced to peaks and mean squares in groups of this many,
#: the metrics then taken over all groups at once (the same numbers). A
#: linear `ModalClosedLoop` takes all of them in one call: its statistics
#: chunk the outputs themselves (`statistics_in_output_chunks`).
OUTPUT_CHUNK = 1024


def loop_actuators(loop) -> int:
    """Number of ``u[j]`` outputs of a loop (for the batch sizes)."""
    try:
        return len(loop.resolve_outputs("u"))
    except ValueError:
        return 0


def _output_groups(loop, n: int, roof: int) -> list:
    """The study's outputs in the groups simulated at once (`OUTPUT_CHUNK`)."""
    labels = loop.resolve_outputs(_outputs(n, roof))
    # a small model, or a loop whose statistics take any number of outputs
    # in chunks of their own (its states advanced once): one call for all
    if len(labels) <= OUTPUT_CHUNK or statistics_in_output_chunks(loop):
        return [_outputs(n, roof)]
    return [list(labels[lo:lo + OUTPUT_CHUNK]) for lo in range(0, len(labels), OUTPUT_CHUNK)]


def _batched_metrics(loop, task: _Task, motions: list, n: int) -> dict:
    """The metrics of every motion of a task (`batch_statistics` of its inputs).

    The outputs are simulated in groups (`_output_groups`; one for a loop
    whose statistics chunk the outputs themselves): memory
    O(states x outputs of a group + runs x group x samples), not
    O(n x samples) per run for every story's drift at once; the runs are
    taken `RUN_CHUNK_BYTES` of outputs at a time by `batch_statistics`.
    """
    spec = task.spec
    t = motions[0].time
    inputs = list(loop.input_labels)
    idx = task.motion_indices
    U = np.zeros((len(idx), len(inputs), t.size))
    for r, k in enumerate(idx):
        U[r, 0] = motions[r].acceleration
        if len(inputs) > 1:
            U[r, 1:] = _noise_inputs(loop, inputs[1:], t,
                                     run_noise_seed(spec.noise_seed, k, task.sample))
    labels, peaks, squares, sat = [], [], [], None
    for g, outputs in enumerate(_output_groups(loop, n, spec.roof)):
        response = batch_statistics(loop, t, U, outputs, chunk_bytes=RUN_CHUNK_BYTES)
        labels += response.output_labels
        peaks.append(response.peak)
        squares.append(response.mean_square)
        if g == 0:                  # of every actuator, whatever the outputs
            sat = response.time_saturated
    values = _metrics(np.hstack(peaks), np.hstack(squares), tuple(labels), spec.roof)
    values["time_saturated"] = np.zeros(len(idx)) if sat is None or \
        np.size(sat) == 0 else np.max(np.asarray(sat).reshape(len(idx), -1), axis=1)
    return values


def _simulate_task(task: _Task) -> list[dict]:
    spec = task.spec
    structure = spec.structure
    if spec.uncertainty is not None:
        structure = spec.uncertainty.sample(structure, task.sample)
    value = task.value
    if value is None or isinstance(value, ModalController):
        controller = value
    else:
        controller = value(structure)
        if not isinstance(controller, ModalController):
            raise TypeError(f"the design function of {task.design!r} must return a "
                            f"ModalController, got {type(controller).__name__}")
    loop = spec.options.loop(structure, None if controller is None else controller)
    spill = math.nan if controller is None else float(controller.spillover_index)
    stable = loop.unstable_pole() is None
    rows = _base_rows(task)
    motions = list(task.motions)
    if stable:
        values = _batched_metrics(loop, task, motions, structure.n)
    else:
        values = {m: np.full(len(motions), math.inf) for m in RESPONSE_METRICS
                  + ("peak_force", "rms_force")}
        values["time_saturated"] = np.full(len(motions), math.nan)
    # every metric to Python floats at once (tolist), not one float() per value
    names = RESPONSE_METRICS + FORCE_METRICS
    columns = [np.asarray(values[m], dtype=float).tolist() for m in names]
    for row, metrics in zip(rows, zip(*columns)):
        k = row["motion_index"]
        row.update(zip(names, metrics))
        row.update(stable=bool(stable), spillover_index=spill,
                   scale_factor=spec.factors[k], pga=spec.pgas[k], error="")
    return rows


# ---------------------------------------------------------------------------
# the partition, the fingerprint and the checkpoints

def _grid_key(gm: GroundMotion) -> tuple:
    return (gm.n_samples, float(gm.dt))


def _partition(designs: dict, n_samples: int, motions: list, batch_size: int,
               spec: _Spec) -> list[_Task]:
    """Tasks in a fixed order: sample, design, grid group, batch of motions."""
    groups: dict = {}
    for k, gm in enumerate(motions):
        groups.setdefault(_grid_key(gm), []).append(k)
    batches = [idx[lo:lo + batch_size] for idx in groups.values()
               for lo in range(0, len(idx), batch_size)]
    tasks = []
    for s in range(n_samples):
        for d, (name, value) in enumerate(designs.items()):
            for b, idx in enumerate(batches):
                tasks.append(_Task(f"{d:03d}-{s:05d}-{b:05d}", name, d, value, s,
                                   tuple(idx), tuple(motions[k] for k in idx), spec))
    return tasks


def _hash_value(h, value) -> None:
    """Feed `value` into the sha256 `h`, arrays by their bytes.

    A sparse matrix is hashed in sparse form (its canonical CSR: format,
    shape, data, indices, indptr), never densified: at 20,000 DOFs a dense
    copy of M, C or K is 3.2 GB.
    """
    if sps.issparse(value):
        csr = sps.csr_matrix(value, copy=True)
        csr.sum_duplicates()
        csr.eliminate_zeros()
        csr.sort_indices()
        h.update(f"csr{csr.dtype.str}{csr.shape}".encode())
        for part in (csr.data, csr.indices.astype(np.int64), csr.indptr.astype(np.int64)):
            _hash_value(h, part)
    elif isinstance(value, np.ndarray) or hasattr(value, "toarray"):
        arr = value.toarray() if hasattr(value, "toarray") else value
        arr = np.ascontiguousarray(arr)
        h.update(f"array{arr.dtype.str}{arr.shape}".encode())
        h.update(arr.tobytes())
    elif isinstance(value, (list, tuple)):
        h.update(f"seq{len(value)}".encode())
        for v in value:
            _hash_value(h, v)
    elif isinstance(value, dict):
        for key in sorted(value, key=str):
            h.update(str(key).encode())
            _hash_value(h, value[key])
    else:
        h.update(repr(value).encode())


def _damping_identity(structure: Structure) -> tuple:
    """The damping as given: an explicit C, or the specification's numbers.

    Never `structure.C`: a modal damping specification cannot form C above
    ``config.get("dense_damping_limit")`` DOFs, and its C follows from M, K
    and the ratios anyway. The specification's fields, not its repr (which
    rounds the ratios to a few digits).
    """
    if structure.C_given is not None:
        return ("C", structure.C_given)
    damping = structure.damping
    if damping is None:
        return ("undamped",)
    if isinstance(damping, ModalDamping):
        return ("modal", np.asarray(damping.ratios, dtype=float))
    if isinstance(damping, RayleighDamping):
        return ("rayleigh", float(damping.a0), float(damping.a1), damping.anchors)
    raise TypeError(f"unknown damping specification {type(damping).__name__}")


def _design_identity(value) -> tuple:
    if value is None:
        return ("none",)
    if isinstance(value, ModalController):
        return ("controller", value.kind, tuple(value.modes), value.g1, value.g2,
                value.P, value.modal_filter)
    name = f"{getattr(value, '__module__', '')}.{getattr(value, '__qualname__', '')}"
    try:
        blob = pickle.dumps(value)
    except Exception:          # not picklable: its name only (no resume across edits)
        blob = b""
    return ("function", name, hashlib.sha256(blob).hexdigest())


def _options_identity(options: StudyOptions) -> list:
    out = []
    for f in fields(options):
        v = getattr(options, f.name)
        if hasattr(v, "A") and hasattr(v, "B"):     # an LTI actuator: its matrices
            v = ("lti", np.asarray(v.A), np.asarray(v.B), np.asarray(v.C),
                 np.asarray(v.D))
        out.append((f.name, v))
    return out


def _fingerprint(structure: Structure, designs: dict, motions: list, labels, factors,
                 uncertainty, options, roof, noise_seed, batch_size, snapshot) -> str:
    h = hashlib.sha256(b"modalctl-study-1")
    for attr in ("M", "K", "D", "r"):
        _hash_value(h, getattr(structure, attr))
    _hash_value(h, _damping_identity(structure))
    # a chain's story stiffnesses steer its eigensolver (see Structure)
    _hash_value(h, getattr(structure, "_story_stiffnesses", None))
    for name, value in designs.items():
        h.update(name.encode())
        _hash_value(h, _design_identity(value))
    for gm, label, factor in zip(motions, labels, factors):
        _hash_value(h, (label, float(factor), float(gm.dt), np.asarray(gm.acceleration)))
    if uncertainty is not None:
        fp = getattr(uncertainty, "fingerprint", None)
        h.update((fp() if callable(fp) else repr(uncertainty)).encode())
    _hash_value(h, _options_identity(options))
    _hash_value(h, (roof, noise_seed, batch_size, sorted(snapshot), __version__))
    return h.hexdigest()


def _write_part(folder: str, task_id: str, rows: list[dict]) -> None:
    import io
    buf = io.BytesIO()
    _frame(rows).to_parquet(buf, index=False)
    atomic_write(os.path.join(folder, f"part-{task_id}.parquet"), buf.getvalue())


def _read_parts(folder: str) -> dict:
    import pandas as pd
    done = {}
    if not os.path.isdir(folder):
        return done
    for entry in sorted(os.listdir(folder)):
        if entry.startswith("part-") and entry.endswith(".parquet"):
            try:
                df = pd.read_parquet(os.path.join(folder, entry))
            except Exception:    # a damaged part: its task runs again
                continue
            done[entry[len("part-"):-len(".parquet")]] = df
    return done


def _frame(rows: list[dict]):
    import pandas as pd
    df = pd.DataFrame(rows)
    if "stable" in df:
        df["stable"] = df["stable"].astype("boolean")
    return df


# ---------------------------------------------------------------------------
# the engine

def _choose_scheduler(scheduler, work: int, n_tasks: int):
    if scheduler is None:
        return "synchronous" if work < SYNCHRONOUS_LIMIT or n_tasks < 2 else "processes"
    if isinstance(scheduler, str):
        if scheduler not in _SCHEDULERS:
            raise ValueError(f"scheduler must be 'synchronous', 'threads', 'processes' "
                             f"or a dask.distributed.Client, got {scheduler!r}")
        return scheduler
    if not (hasattr(scheduler, "map") and hasattr(scheduler, "gather")):
        raise TypeError(f"scheduler must be 'synchronous', 'threads', 'processes' or a "
                        f"dask.distributed.Client, got {type(scheduler).__name__}")
    return scheduler


def _execute(tasks: list[_Task], scheduler, progress: bool) -> list[list[dict]]:
    if not tasks:
        return []
    if not isinstance(scheduler, str):          # a distributed.Client
        futures = scheduler.map(_run_task, tasks, [True] * len(tasks), pure=False)
        if progress:
            from distributed import progress as show
            show(futures)
        return scheduler.gather(futures)
    from threadpoolctl import threadpool_limits
    if scheduler == "synchronous" and not progress:
        # the same calls in the same order as dask's synchronous scheduler,
        # without its graph (a noticeable share of a study of short tasks)
        with threadpool_limits(limits=1):
            return [_run_task(t, False) for t in tasks]
    import dask
    in_process = scheduler != "processes"
    # traverse=False: a task is one opaque argument (dask would otherwise walk
    # its fields, every motion and matrix, looking for collections)
    delayed = [dask.delayed(_run_task, pure=False)(dask.delayed(t, traverse=False),
                                                   not in_process)
               for t in tasks]
    with threadpool_limits(limits=1) if in_process else nullcontext():
        if progress:
            from dask.diagnostics import ProgressBar
            with ProgressBar(out=sys.stderr):   # on stderr, not the results' stdout
                return list(dask.compute(*delayed, scheduler=scheduler))
        return list(dask.compute(*delayed, scheduler=scheduler))


def _check_metrics(metrics) -> list | None:
    if metrics is None:
        return None
    known = RESPONSE_METRICS + FORCE_METRICS
    metrics = [metrics] if isinstance(metrics, str) else list(metrics)
    bad = [m for m in metrics if m not in known]
    if bad:
        raise ValueError(f"unknown metrics {bad}; the metrics are {list(known)}")
    return metrics


def _check_counts(batch_size, noise_seed) -> tuple[int, int | None]:
    if batch_size is None:
        batch_size = DEFAULT_BATCH_SIZE
    if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) \
            or batch_size < 1:
        raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")
    if noise_seed is not None and (isinstance(noise_seed, bool) or not isinstance(
            noise_seed, (int, np.integer)) or noise_seed < 0):
        raise ValueError(f"noise_seed must be a non-negative int or None, got "
                         f"{noise_seed!r}")
    return int(batch_size), None if noise_seed is None else int(noise_seed)


def _columns(uncertain: bool, metrics) -> list:
    columns = list(STUDY_COLUMNS)
    if uncertain:
        columns[4:4] = ["cov_mass", "cov_stiffness"]
    if metrics is not None:
        drop = [m for m in RESPONSE_METRICS + FORCE_METRICS if m not in metrics]
        columns = [c for c in columns if c not in drop
                   and c.removeprefix("reduction_") not in drop]
    return columns


def _reductions(df, reference: str) -> None:
    """reduction_<m> = 1 - value / uncontrolled value of the same motion and sample."""
    import pandas as pd
    ref = df[df["design"] == reference]
    # each row's reference row, looked up once for all the metrics
    at = pd.MultiIndex.from_frame(ref[["motion_index", "sample"]]).get_indexer(
        pd.MultiIndex.from_frame(df[["motion_index", "sample"]]))
    for m in RESPONSE_METRICS:
        base = np.where(at >= 0, ref[m].to_numpy(dtype=float)[at], math.nan)
        value = df[m].to_numpy(dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            red = 1.0 - value / base
        red[base == 0] = math.nan
        df[f"reduction_{m}"] = red


def study(structure: Structure, designs: Mapping[str, Any], motions: Sequence[GroundMotion],
          *, uncertainty=None, options: StudyOptions | Mapping | None = None,
          metrics: Sequence[str] | None = None, roof: int | None = None,
          scheduler=None, out=None, resume: bool = True, batch_size: int | None = None,
          progress: bool | None = None, noise_seed: int | None = 0):
    """Every (design, motion, structure sample) run as one row of a DataFrame.

    Parameters
    ----------
    structure : Structure
        The nominal structure (the design model of fixed controllers).
    designs : mapping of str to ModalController, None or callable
        Name -> a controller (kept nominal on every sample), None (the
        uncontrolled structure) or a picklable design function
        ``Structure -> ModalController`` re-run on each structure sample.
    motions : RecordSuite or sequence of GroundMotion
        The ground motions (m/s^2); a suite's ``labels`` and
        ``scale_factors`` are used.
    uncertainty : Uncertainty, optional
        Structure samples ``uncertainty.sample(structure, k)``, k = 0, ...,
        ``uncertainty.samples - 1``; default the nominal structure alone
        (sample 0).
    options : StudyOptions or mapping, optional
        Sensors, estimator, actuators, delay, sampling, force limits.
    metrics : sequence of str, optional
        The metric columns to keep (default all of `RESPONSE_METRICS` and
        `FORCE_METRICS`).
    roof : int, optional
        Zero-based DOF of the roof metrics (default n - 1).
    scheduler : {"synchronous", "threads", "processes"} or distributed.Client, optional
        Default: ``"synchronous"`` below `SYNCHRONOUS_LIMIT` run-samples
        (runs x time samples), else Dask's local ``"processes"``.
    out : str or path-like, optional
        Checkpoint folder: every finished task's rows are written as the
        atomic Parquet part ``out/.modalctl-study-<fingerprint>/part-<task>.parquet``
        (the folder must be shared by the workers of a cluster). Publish
        the final DataFrame into `out` with `publish_study`.
    resume : bool, optional
        With `out`: load the parts of an earlier run with the same
        fingerprint and run only the other tasks (default True); False
        deletes them first.
    batch_size : int, optional
        Motions per task (default 256); the partition depends only on it.
    progress : bool, optional
        A progress bar (default: when stderr is a terminal and the study
        is not synchronous).
    noise_seed : int or None, optional
        Root seed of the sensor noise (see `run_noise_seed`); None: no
        noise.

    Returns
    -------
    pandas.DataFrame
        One row per run, sorted by design (in `designs` order, the
        automatic ``"uncontrolled"`` first), motion_index and sample.
        Columns: ``design``, ``motion`` (unique label), ``motion_index``,
        ``sample`` (0 without uncertainty), with an uncertainty
        ``cov_mass``, ``cov_stiffness``; ``peak_roof_displacement`` (m,
        max_t |z_roof|), ``rms_roof_displacement`` (m), ``peak_drift`` (m,
        over stories and time), ``peak_roof_acceleration`` (absolute,
        m/s^2), ``peak_force`` (N, max over actuators and time),
        ``rms_force`` (N, sqrt of the time mean of sum_j u_j^2),
        ``time_saturated`` (s, largest over actuators, 0 without a limit),
        ``stable`` (of the linear loop on the sample), ``spillover_index``
        (of the controller on its design model; NaN without one),
        ``scale_factor``, ``pga`` (m/s^2), ``error`` ("" or "Type:
        message") and ``reduction_<metric>`` = 1 - controlled /
        uncontrolled for the response metrics. An unstable loop has
        ``stable`` False, response and force metrics inf, reductions -inf.
        ``attrs``: ``config`` (the configuration snapshot every task ran
        with), ``fingerprint``, ``modalctl_version``.

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError
        For empty designs or motions, an unknown option, metric or
        scheduler, or a roof out of range.

    Notes
    -----
    *Work units.* One task is one loop (a design on one structure sample,
    or the uncontrolled sample) with up to `batch_size` motions of one time
    grid (motions are grouped by their number of samples and step, never
    padded), simulated together by `batch_time_response`. Task ids
    ``<design>-<sample>-<batch>`` and the partition depend only on the
    inputs and `batch_size`; rows are sorted afterwards, so the DataFrame
    does not depend on the scheduler or the number of workers.

    *Processes.* The ``"processes"`` scheduler and a `distributed` cluster
    start Python processes that import the caller's main module
    (multiprocessing's ``spawn``): call `study` from a script under
    ``if __name__ == "__main__":``, and give design functions that are
    defined at module level (picklable). With `out`, the checkpoint folder
    must be reachable by every worker.

    *Publishing.* The analysis layer may not import ``io``: `study` writes
    only its checkpoint parts; `publish_study` writes ``study.parquet`` and
    ``study.csv`` into the same folder under the report-folder rules.

    See Also
    --------
    publish_study : the final files of a study with `out`.
    StudyOptions : how each run's loop is built.
    simulate : one run (the study's rows equal its statistics).
    batch_time_response : the batched kernel of the tasks.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> gms = [modalctl.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=k)
    ...        for k in range(2)]
    >>> df = modalctl.study(b, {"MIMSC": modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)}, gms)
    >>> df[["design", "motion_index", "stable"]].values.tolist()
    [['uncontrolled', 0, True], ['uncontrolled', 1, True], ['MIMSC', 0, True], ['MIMSC', 1, True]]
    >>> bool((df["reduction_peak_drift"][2:] > 0).all())
    True
    """
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    user = _check_designs(designs)
    items, labels, factors = _check_motions(motions)
    n_samples = _samples(uncertainty)
    if options is None:
        options = StudyOptions()
    elif not isinstance(options, StudyOptions):
        options = StudyOptions.from_mapping(options)
    metrics = _check_metrics(metrics)
    roof = _check_roof(roof, structure.n)
    batch_size, noise_seed = _check_counts(batch_size, noise_seed)
    reference = next((name for name, d in user.items() if d is None), None)
    all_designs = dict(user) if reference is not None else \
        {_UNCONTROLLED: None, **user}
    reference = reference or _UNCONTROLLED
    snapshot = tuple(sorted((k, config.get(k)) for k in config.defaults))
    fp = _fingerprint(structure, all_designs, items, labels, factors, uncertainty,
                      options, roof, noise_seed, batch_size, snapshot)
    folder = None
    if out is not None:
        folder = os.path.join(os.fspath(out), CHECKPOINT_PREFIX + fp)
        os.makedirs(folder, exist_ok=True)
        if not resume:
            for entry in os.listdir(folder):
                if entry.startswith("part-") and entry.endswith(".parquet"):
                    os.remove(os.path.join(folder, entry))
    spec = _Spec(structure, uncertainty, options, tuple(labels),
                 tuple(float(f) for f in factors), tuple(gm.pga for gm in items), roof,
                 noise_seed, snapshot, folder)
    tasks = _partition(all_designs, n_samples, items, batch_size, spec)
    done = _read_parts(folder) if folder is not None else {}
    pending = [t for t in tasks if t.task_id not in done]
    work = sum(len(t.motion_indices) * items[t.motion_indices[0]].n_samples
               for t in pending)
    chosen = _choose_scheduler(scheduler, work, len(pending))
    if progress is None:
        progress = chosen != "synchronous" and bool(getattr(sys.stderr, "isatty",
                                                            lambda: False)())
    results = dict(zip((t.task_id for t in pending), _execute(pending, chosen,
                                                             bool(progress))))
    import pandas as pd
    # the new rows as one frame (one per task costs more than the tasks of a
    # small study); the order does not matter, the rows are sorted next
    fresh = [row for t in tasks if t.task_id not in done for row in results[t.task_id]]
    frames = [done[t.task_id] for t in tasks if t.task_id in done]
    if fresh or not frames:
        frames.append(_frame(fresh))
    df = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    df = df.sort_values(["_design_index", "motion_index", "sample"], kind="stable")
    df = df.drop(columns="_design_index").reset_index(drop=True)
    _reductions(df, reference)
    df = df[_columns(uncertainty is not None, metrics)]
    df["motion_index"] = df["motion_index"].astype("int64")
    df["sample"] = df["sample"].astype("int64")
    df["stable"] = df["stable"].astype("boolean")
    df.attrs["config"] = dict(snapshot)
    df.attrs["fingerprint"] = fp
    df.attrs["modalctl_version"] = __version__
    return df
