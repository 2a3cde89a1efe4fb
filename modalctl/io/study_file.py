"""A study in a small TOML file: ``modalctl study STUDY.toml --out DIR``.

The format is documented, with a complete example, in ``docs/study-file.md``
(example file ``docs/six_story_study.toml``). In short::

    format_version = 2
    name = "six-story building: IMSC vs MIMSC"
    scheduler = "synchronous"   # "threads", "processes", "tcp://host:8786"

    [structure]                 # as in a design file (docs/design-file.md),
    masses = 3.456e5            # with [damping] and [actuators]
    stiffnesses = 3.405e8
    floors = 6

    [designs.IMSC]              # one table per named design
    method = "imsc"
    Q = [57.2, 1.0]
    R = 2.0

    [designs.MIMSC]
    method = "mimsc"
    Q1 = 1e5
    Q2 = 1e5
    R1 = 0.1

    [motions]                   # a folder of records, or a synthetic suite
    synthetic = "white_noise"
    count = 20
    seed = 0
    duration = 20.0
    dt = 0.01

    [uncertainty]               # optional
    stiffness = 0.1             # coefficient of variation (or a list: a sweep)
    samples = 10

    [options]                   # optional: output feedback, implementation
    force_limit = 5e5

The structure tables are read by `modalctl.io.design_file` itself, so they
mean the same as in a design file, and every problem is a `DesignFileError`
naming the file, the table and the key, e.g.
``STUDY.toml: [designs.MIMSC] R1 must be > 0, got -1``. Paths in the file
(the records folder, matrix files) are relative to the file's folder.
Running the study is not this module's job (the I/O layer does not import
the analysis): `modalctl study` (``modalctl.cli``) runs it.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..design.controller import ModalController
from ..model.structure import Structure
from .design_file import (DesignFileError, _imsc_Q, _modes, _Reader, _read_toml,
                          _show, _structure)

__all__ = ["StudyFile", "load_study_file", "MAX_MOTIONS", "MAX_SAMPLES",
           "MAX_RUNS", "SCHEDULERS"]

#: Format version of study files (zero-based indices, as design files v2).
FORMAT_VERSION = 2
#: Most motions a synthetic suite of a study file may ask for
#: (`modalctl.excitation.suite.MAX_SUITE_FILES`).
MAX_MOTIONS = 10_000
#: Most structure samples ``[uncertainty] samples`` may ask for.
MAX_SAMPLES = 10_000
#: Most runs (designs x motions x samples x uncertainty levels) of a file.
MAX_RUNS = 1_000_000
#: Most named designs, tradeoff weights and uncertainty levels.
MAX_DESIGNS = 100
#: Schedulers a study file may name (besides a ``tcp://host:port`` address).
SCHEDULERS = ("synchronous", "threads", "processes")
#: Kinds of synthetic suites (`modalctl.synthetic_suite`).
SYNTHETIC_KINDS = ("white_noise", "kanai_tajimi", "near_fault")
#: Most seconds of a synthetic motion, and the smallest time step (s).
MAX_DURATION = 3600.0
MIN_DT = 1e-5
#: Statistics of a tradeoff sweep (`modalctl.tradeoff`).
STATISTICS = ("peak", "rms")

#: Keys allowed in each table of a study file.
KNOWN_KEYS = {
    "": {"format_version", "name", "description", "scheduler", "batch_size",
         "noise_seed", "structure", "damping", "actuators", "designs", "motions",
         "uncertainty", "options", "metrics", "tradeoff"},
    "design": {"method", "modes", "normalization", "Q", "R", "allocation", "Q1",
               "Q2", "R1", "solver", "redesign"},
    "motions": {"records", "units", "dt", "scale", "synthetic", "count", "seed",
                "duration", "params"},
    "scale": {"pga", "sa", "period", "damping"},
    "uncertainty": {"mass", "stiffness", "samples", "seed"},
    "options": {"sensors", "sensor_noise", "estimator", "S0", "process_noise",
                "actuator_tau", "delay", "pade_order", "sample_time",
                "computation_delay", "force_limit", "method"},
    "metrics": {"roof", "keep"},
    "tradeoff": {"kinds", "weights", "statistic"},
}
#: Design methods of ``[designs.NAME] method``.
DESIGN_METHODS = ("imsc", "mimsc", "uncontrolled")
#: Times of ``[options]`` above this are typos (ms written as s), as in design files.
MAX_OPTION_TIME = 10.0


@dataclass(frozen=True, eq=False)
class StudyFile:
    """A parsed study file: the structure, designs, motions and options.

    Attributes
    ----------
    path : Path
        The file, as given to `load_study_file`.
    name, description : str
        ``name`` (default the file name) and ``description``.
    structure : Structure
        The nominal structure (SI units), from ``[structure]``,
        ``[damping]`` and ``[actuators]`` as in a design file.
    designs : dict
        ``{name: {"method": "imsc" | "mimsc" | "uncontrolled", "modes":
        tuple, "normalization": str, "solver": str, "weights": dict,
        "redesign": bool}}`` in the file's order.
    motions : dict
        ``{"records": Path, "units", "dt", "scale"}`` (a records folder,
        resolved against the file's folder) or ``{"synthetic": kind,
        "count", "seed", "duration", "dt", "params"}``.
    uncertainty : dict or None
        ``{"mass": tuple, "stiffness": tuple, "samples": int, "seed": int}``:
        one coefficient of variation per level (one level unless a list
        sweeps it); None without ``[uncertainty]``.
    options : dict
        The ``[options]`` of every run, in the keys of `modalctl.study`'s
        ``options`` (``actuator_tau`` becomes ``actuator``).
    metrics : dict
        ``{"roof": int or None, "keep": tuple of str or None}``: the roof's
        DOF and the metric columns to keep (None: all).
    tradeoff : dict or None
        ``{"kinds": tuple, "weights": dict kind -> tuple, "statistic": str}``.
    scheduler : str
        ``"synchronous"``, ``"threads"``, ``"processes"`` or a scheduler
        address ``"tcp://host:port"`` (a `distributed.Client` is made).
    batch_size : int or None
    noise_seed : int

    See Also
    --------
    load_study_file : reads one.
    """

    path: Path
    name: str
    description: str
    structure: Structure
    designs: dict = field(repr=False)
    motions: dict = field(repr=False)
    uncertainty: dict | None = field(default=None, repr=False)
    options: dict = field(default_factory=dict, repr=False)
    metrics: dict = field(default_factory=dict, repr=False)
    tradeoff: dict | None = field(default=None, repr=False)
    scheduler: str = "synchronous"
    batch_size: int | None = None
    noise_seed: int = 0

    def controllers(self) -> dict[str, ModalController | None | Callable]:
        """The ``designs`` argument of `modalctl.study`.

        A design with ``redesign = true`` is a picklable design function
        (re-made on each structure sample), the others a `ModalController`
        designed on the nominal structure, ``"uncontrolled"`` None.

        Raises
        ------
        DesignFileError
            If a design is infeasible; the message names the file and the
            design's table.
        """
        out: dict = {}
        for name, spec in self.designs.items():
            if spec["method"] == "uncontrolled":
                out[name] = None
                continue
            fun = _design_function(spec)
            if spec["redesign"]:
                out[name] = fun
                continue
            try:
                out[name] = fun(self.structure)
            except (ValueError, TypeError) as exc:
                raise DesignFileError(f"{self.path}: [designs.{name}] the "
                                      f"{spec['method'].upper()} design failed: "
                                      f"{exc}") from exc
        return out

    def suite(self):
        """The motions: a `RecordSuite` (`record_suite` or `synthetic_suite`).

        Raises
        ------
        DesignFileError
            If the records folder (or a record in it) cannot be read, or the
            suite cannot be made; the message names the file, ``[motions]``
            and the key, and the record file `record_suite` names.
        """
        from ..excitation.suite import record_suite, synthetic_suite
        m = self.motions
        try:
            if "records" in m:
                return record_suite(m["records"], scale=m["scale"], units=m["units"],
                                    dt=m["dt"])
            return synthetic_suite(m["synthetic"], m["count"], seed=m["seed"],
                                   duration=m["duration"], dt=m["dt"], scale=m["scale"],
                                   **m["params"])
        except (ValueError, TypeError, OSError) as exc:
            key = "records" if "records" in m else "synthetic"
            raise DesignFileError(f"{self.path}: [motions] {key}: {exc}") from exc

    def uncertainties(self) -> list:
        """One `modalctl.Uncertainty` per level of ``[uncertainty]`` (empty without it)."""
        from ..model.uncertainty import uncertainty
        u = self.uncertainty
        if u is None:
            return []
        return [uncertainty(mass=cm, stiffness=ck, samples=u["samples"], seed=u["seed"])
                for cm, ck in zip(u["mass"], u["stiffness"])]

    def tradeoff_weights(self) -> dict:
        """The fixed weights of each ``[tradeoff]`` kind (`modalctl.tradeoff`'s
        ``design_weights``): those of the file's first design of that method,
        all but the swept R (IMSC) or R1 (MIMSC); a kind without a design in
        the file is left out (the paper's examples' weights)."""
        out: dict = {}
        kinds = () if self.tradeoff is None else self.tradeoff["kinds"]
        for spec in self.designs.values():
            kind = spec["method"]
            if kind in kinds and kind not in out:
                fixed = {k: v for k, v in spec["weights"].items() if k not in ("R", "R1")}
                out[kind] = {"modes": list(spec["modes"]), **fixed,
                             "normalization": spec["normalization"],
                             "method": spec["solver"]}
        return out

    @property
    def swept_cov(self) -> str | None:
        """``"stiffness"`` or ``"mass"`` when ``[uncertainty]`` sweeps it, else None."""
        u = self.uncertainty
        if u is None or len(u["mass"]) < 2:
            return None
        return "stiffness" if len(set(u["stiffness"])) > 1 else "mass"

    def runs(self) -> int:
        """Number of runs the study makes (uncontrolled runs of the reductions
        included), from the counts alone (the motions are not read)."""
        motions = self.motions.get("count")
        if motions is None:
            motions = 1
        levels = 1 if self.uncertainty is None else len(self.uncertainty["mass"])
        samples = 1 if self.uncertainty is None else self.uncertainty["samples"]
        designs = len(self.designs) + (0 if any(
            d["method"] == "uncontrolled" for d in self.designs.values()) else 1)
        return designs * motions * samples * levels


def _design_function(spec: dict) -> Callable[[Structure], ModalController]:
    """A picklable ``f(structure) -> ModalController`` of a design's table."""
    from ..design.imsc import imsc
    from ..design.mimsc import mimsc
    fun = imsc if spec["method"] == "imsc" else mimsc
    return functools.partial(fun, modes=list(spec["modes"]),
                             normalization=spec["normalization"],
                             method=spec["solver"], **spec["weights"])


def _sub(path: Path, data: dict, name: str, known: set, required: bool = False,
         section: str | None = None) -> _Reader:
    """A table of the study file (``data[name]``), its keys checked."""
    section = name if section is None else section
    if name not in data:
        if required:
            raise DesignFileError(f"{path}: [{section}] table is required")
        return _Reader(path, section, {}, known)
    value = data[name]
    if not isinstance(value, dict):
        raise DesignFileError(f"{path}: {section} must be a table [{section}], "
                              f"got {_show(value)}")
    return _Reader(path, section, value, known)


def _integer(r: _Reader, key: str, *, low: int, high: int, default: int | None) -> int | None:
    if not r.has(key):
        return default
    value = r.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise r.error(f"must be an integer in {low}..{high}, got {_show(value)}", key)
    return value


def _design(path: Path, name: str, table: Any, n: int) -> dict:
    """``[designs.NAME]``: the method, the controlled modes and the weights."""
    section = f"designs.{name}"
    if not isinstance(table, dict):
        raise DesignFileError(f"{path}: [designs] {name} must be a table "
                              f"[{section}], got {_show(table)}")
    de = _Reader(path, section, table, KNOWN_KEYS["design"])
    method = de.string("method", choices=DESIGN_METHODS)
    if method is None:
        raise de.error(f"is required ({', '.join(DESIGN_METHODS)})", "method")
    if method == "uncontrolled":
        extra = sorted(set(table) - {"method"})
        if extra:
            raise de.error("is not used by method 'uncontrolled'", extra[0])
        return {"method": method, "modes": (), "normalization": "unit",
                "solver": "closed-form", "weights": {}, "redesign": False}
    modes = _modes(de, n)
    weights: dict = {}
    own, other = (("Q", "R"), ("Q1", "Q2", "R1")) if method == "imsc" \
        else (("Q1", "Q2", "R1"), ("Q", "R", "allocation"))
    for key in other:
        if de.has(key):
            raise de.error(f"is not used by method {method!r}", key)
    for key in own:
        de.require(key, f" for method {method!r}")
    if method == "imsc":
        weights["Q"] = _imsc_Q(de, len(modes))
        weights["R"] = de.numbers("R", positive=True)
        weights["allocation"] = de.string("allocation", choices=("pinv", "mass"),
                                          default="pinv")
    else:
        weights["Q1"] = de.numbers("Q1", nonneg=True)
        weights["Q2"] = de.numbers("Q2", nonneg=True)
        weights["R1"] = de.number("R1", positive=True)
    for key in ("R", "Q1", "Q2"):
        val = weights.get(key)
        if isinstance(val, np.ndarray) and val.size != len(modes):
            raise de.error(f"must be one number or one per controlled mode "
                           f"({len(modes)}), got {val.size}", key)
    redesign = de.get("redesign", False)
    if not isinstance(redesign, bool):
        raise de.error(f"must be true or false, got {_show(redesign)}", "redesign")
    return {"method": method, "modes": tuple(modes),
            "normalization": de.string("normalization", choices=("unit", "mass", "max"),
                                       default="unit"),
            "solver": de.string("solver", choices=("closed-form", "lqr"),
                                default="closed-form"),
            "weights": weights, "redesign": redesign}


def _designs(path: Path, data: dict, n: int) -> dict:
    if "designs" not in data:
        raise DesignFileError(f"{path}: [designs] table is required (one "
                              f"[designs.NAME] table per design)")
    table = data["designs"]
    if not isinstance(table, dict) or not table:
        raise DesignFileError(f"{path}: [designs] must hold at least one "
                              f"[designs.NAME] table, got {_show(table)}")
    if len(table) > MAX_DESIGNS:
        raise DesignFileError(f"{path}: [designs] lists {len(table)} designs; a "
                              f"study file may have at most {MAX_DESIGNS}")
    return {name: _design(path, name, value, n) for name, value in table.items()}


def _scale(mo: _Reader) -> tuple | None:
    """``[motions.scale]``: ``pga = a`` or ``sa = a, period = T`` (``damping``)."""
    if not mo.has("scale"):
        return None
    value = mo.get("scale")
    if not isinstance(value, dict):
        raise mo.error(f"must be a table such as {{pga = 3.0}} or {{sa = 2.0, "
                       f"period = 1.0}} (m/s^2, s), got {_show(value)}", "scale")
    sc = _Reader(mo.path, "motions.scale", value, KNOWN_KEYS["scale"])
    if sc.has("pga") == sc.has("sa"):
        raise sc.error("needs exactly one of pga (m/s^2) and sa (m/s^2, with "
                       "period)", key=None)
    if sc.has("pga"):
        for key in ("period", "damping"):
            if sc.has(key):
                raise sc.error("is used only with sa", key)
        return ("pga", sc.number("pga", positive=True))
    sc.require("period", " with sa (the period of the spectral acceleration, s)")
    out = ("sa", sc.number("period", positive=True), sc.number("sa", positive=True))
    if sc.has("damping"):
        xi = sc.number("damping", positive=True)
        if xi >= 1:
            raise sc.error(f"must be a damping ratio in (0, 1) (5 % = 0.05), got "
                           f"{xi:g}", "damping")
        out = out + (xi,)
    return out


def _motions(path: Path, data: dict) -> dict:
    mo = _sub(path, data, "motions", KNOWN_KEYS["motions"], required=True)
    if mo.has("records") == mo.has("synthetic"):
        raise mo.error("needs exactly one of records (a folder of record files) "
                       "and synthetic (a kind of synthetic suite)", key=None)
    dt = mo.number("dt", positive=True)
    if dt is not None and not dt >= MIN_DT:
        raise mo.error(f"must be at least {MIN_DT:g} s, got {dt:g}", "dt")
    if mo.has("records"):
        for key in ("count", "seed", "duration", "params"):
            if mo.has(key):
                raise mo.error("is used only with synthetic", key)
        folder = mo.string("records")
        if not folder:
            raise mo.error("must name a folder of record files", "records")
        where = Path(folder)
        if not where.is_absolute():
            where = path.parent / where
        units = mo.string("units")
        return {"records": where, "units": units, "dt": dt, "scale": _scale(mo)}
    if mo.has("units"):
        raise mo.error("is used only with records", "units")
    kind = mo.string("synthetic", choices=SYNTHETIC_KINDS)
    for key in ("count", "duration", "dt"):
        mo.require(key, f" with synthetic {kind!r}")
    count = _integer(mo, "count", low=1, high=MAX_MOTIONS, default=None)
    seed = _integer(mo, "seed", low=0, high=2 ** 63 - 1, default=0)
    duration = mo.number("duration", positive=True)
    if duration > MAX_DURATION:
        raise mo.error(f"must be at most {MAX_DURATION:g} s, got {duration:g}",
                       "duration")
    if dt >= duration:
        raise mo.error(f"must be shorter than duration ({duration:g} s), got "
                       f"{dt:g}", "dt")
    params = mo.get("params", {})
    if not isinstance(params, dict) or not all(map(_number_or_numbers, params.values())):
        raise mo.error(f"must be a table of numbers or lists of numbers (keyword "
                       f"arguments of the {kind} generator, SI units), got "
                       f"{_show(params)}", "params")
    return {"synthetic": kind, "count": count, "seed": seed, "duration": duration,
            "dt": dt, "scale": _scale(mo),
            "params": {k: float(v) if not isinstance(v, list) else tuple(map(float, v))
                       for k, v in params.items()}}


def _number_or_numbers(value) -> bool:
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    return number(value) or (isinstance(value, list) and all(map(number, value)))


def _levels(un: _Reader, key: str) -> tuple:
    if not un.has(key):
        return (0.0,)
    value = un.numbers(key, nonneg=True)
    levels = tuple(float(v) for v in np.atleast_1d(value))
    if len(levels) > MAX_DESIGNS:
        raise un.error(f"lists {len(levels)} levels; at most {MAX_DESIGNS}", key)
    if max(levels) >= 1:
        raise un.error(f"must be coefficients of variation below 1 (10 % = 0.1), "
                       f"got {max(levels):g}", key)
    return levels


def _uncertainty(path: Path, data: dict) -> dict | None:
    if "uncertainty" not in data:
        return None
    un = _sub(path, data, "uncertainty", KNOWN_KEYS["uncertainty"])
    mass, stiffness = _levels(un, "mass"), _levels(un, "stiffness")
    if len(mass) > 1 and len(stiffness) > 1 and len(mass) != len(stiffness):
        raise un.error(f"and stiffness must sweep the same number of levels, got "
                       f"{len(mass)} and {len(stiffness)}", "mass")
    levels = max(len(mass), len(stiffness))
    mass = mass * levels if len(mass) == 1 else mass
    stiffness = stiffness * levels if len(stiffness) == 1 else stiffness
    return {"mass": mass, "stiffness": stiffness,
            "samples": _integer(un, "samples", low=1, high=MAX_SAMPLES, default=1),
            "seed": _integer(un, "seed", low=0, high=2 ** 63 - 1, default=0)}


def _per_actuator(op: _Reader, key: str, m: int, nonneg: bool = False):
    value = op.numbers(key, positive=not nonneg, nonneg=nonneg)
    if isinstance(value, np.ndarray):
        if value.size != m:
            raise op.error(f"must be one number or one per actuator ({m}), got "
                           f"{value.size}", key)
        return value.tolist()
    return value


def _time(op: _Reader, key: str, value):
    top = float(np.max(value))
    if top > MAX_OPTION_TIME:
        raise op.error(f"must be at most {MAX_OPTION_TIME:g} s (a time in s, not "
                       f"ms), got {top:g}", key)
    return value


def _sensor_options(op: _Reader, structure: Structure, out: dict) -> None:
    """``sensors``, ``sensor_noise``, ``estimator``, ``S0``, ``process_noise``."""
    from ..loop.sensors import sensors as make_sensors
    if not op.has("sensors"):
        extra = sorted(set(op.table) & {"sensor_noise", "estimator", "process_noise"})
        if extra:
            raise op.error("needs sensors (output feedback)", extra[0])
        return
    value = op.get("sensors")
    if not isinstance(value, list) or not value:
        raise op.error(f"must be a non-empty list of plant outputs such as "
                       f"\"a[2]\", got {_show(value)}", "sensors")
    for i, c in enumerate(value):
        if not isinstance(c, str):
            raise op.error(f"entry {i} must be a plant output name such as "
                           f"\"a[2]\", got {_show(c)}", "sensors")
        try:
            make_sensors(structure, [c], 0.0)
        except ValueError as exc:
            raise op.error(f"entry {i}: {exc}", "sensors") from None
    out["sensors"] = list(value)
    if op.has("sensor_noise"):
        noise = op.numbers("sensor_noise", nonneg=True)
        if isinstance(noise, np.ndarray):
            if noise.size != len(value):
                raise op.error(f"must be one number or one per sensor "
                               f"({len(value)}), got {noise.size}", "sensor_noise")
            noise = noise.tolist()
        out["sensor_noise"] = noise
    else:
        raise op.error("is required with sensors (two-sided PSD per rad/s of each "
                       "sensor)", "sensor_noise")
    estimator = op.string("estimator", choices=("kalman", "modal"), default="kalman")
    out["estimator"] = estimator
    if estimator == "kalman" and not np.all(np.asarray(out["sensor_noise"]) > 0):
        raise op.error("must be > 0 for a Kalman filter (estimator 'kalman'): the "
                       "measurement noise covariance must be positive definite",
                       "sensor_noise")
    if estimator == "kalman" and not op.has("S0"):
        raise op.error("is required for a Kalman filter (estimator 'kalman'): the "
                       "ground-acceleration PSD of its model, m^2/s^3 per rad/s", "S0")
    if op.has("process_noise"):
        if estimator != "kalman":
            raise op.error("is used only with estimator 'kalman'", "process_noise")
        pn = op.numbers("process_noise", nonneg=True)
        out["process_noise"] = pn.tolist() if isinstance(pn, np.ndarray) else pn


def _options(path: Path, data: dict, structure: Structure) -> dict:
    """``[options]`` in the keys of `modalctl.study`'s ``options``."""
    op = _sub(path, data, "options", KNOWN_KEYS["options"])
    out: dict = {}
    _sensor_options(op, structure, out)
    if op.has("S0"):
        out["S0"] = op.number("S0", positive=True)
    m = structure.m
    if op.has("actuator_tau"):
        out["actuator"] = _time(op, "actuator_tau", _per_actuator(op, "actuator_tau", m))
    if op.has("delay"):
        out["delay"] = _time(op, "delay", op.number("delay", nonneg=True))
    if op.has("pade_order"):
        if "delay" not in out:
            raise op.error("needs delay (the order of the delay's Pade "
                           "approximation)", "pade_order")
        out["pade_order"] = _integer(op, "pade_order", low=1, high=10, default=5)
    if op.has("sample_time"):
        out["sample_time"] = _time(op, "sample_time", op.number("sample_time",
                                                                positive=True))
    if op.has("computation_delay"):
        cd = op.get("computation_delay")
        if not isinstance(cd, bool):
            raise op.error(f"must be true or false, got {_show(cd)}",
                           "computation_delay")
        if "sample_time" not in out:
            raise op.error("needs sample_time (one sample of computation delay of "
                           "a sampled controller)", "computation_delay")
        out["computation_delay"] = cd
    if op.has("force_limit"):
        out["force_limit"] = _per_actuator(op, "force_limit", m)
    if op.has("method"):
        out["method"] = op.string("method", choices=("auto", "direct", "modal"))
    return out


def _metrics(path: Path, data: dict, n: int) -> dict:
    me = _sub(path, data, "metrics", KNOWN_KEYS["metrics"])
    roof = _integer(me, "roof", low=0, high=n - 1, default=None)
    keep = me.get("keep")
    if keep is not None and (not isinstance(keep, list) or not keep
                             or not all(isinstance(e, str) for e in keep)):
        raise me.error(f"must be a non-empty list of metric names, got {_show(keep)}",
                       "keep")
    return {"roof": roof, "keep": None if keep is None else tuple(keep)}


def _tradeoff(path: Path, data: dict) -> dict | None:
    """``[tradeoff]``: a weight sweep of `modalctl.tradeoff`."""
    if "tradeoff" not in data:
        return None
    tr = _sub(path, data, "tradeoff", KNOWN_KEYS["tradeoff"])
    kinds = tr.get("kinds", ["imsc", "mimsc"])
    if not isinstance(kinds, list) or not kinds or not all(
            isinstance(k, str) and k.lower() in ("imsc", "mimsc") for k in kinds):
        raise tr.error(f"must be a list of 'imsc' and 'mimsc', got {_show(kinds)}",
                       "kinds")
    kinds = tuple(dict.fromkeys(k.lower() for k in kinds))
    tr.require("weights", " (R of IMSC and R1 of MIMSC to sweep)")
    value = tr.get("weights")
    if isinstance(value, list):
        table = {k: value for k in kinds}
    elif isinstance(value, dict):
        missing = [k for k in kinds if k not in value]
        if missing or set(value) - set(kinds):
            raise tr.error(f"must give one list per kind ({', '.join(kinds)}), "
                           f"got {', '.join(map(str, value)) or 'none'}", "weights")
        table = value
    else:
        raise tr.error(f"must be a list of weights, or a table of one list per "
                       f"kind, got {_show(value)}", "weights")
    weights = {}
    for k in kinds:
        w = _Reader(path, "tradeoff", {"weights": table[k]},
                    {"weights"}).numbers("weights", positive=True, scalar_ok=False)
        if w.size > MAX_DESIGNS:
            raise tr.error(f"lists {w.size} weights; at most {MAX_DESIGNS}", "weights")
        weights[k] = tuple(float(x) for x in w)
    return {"kinds": kinds, "weights": weights,
            "statistic": tr.string("statistic", choices=STATISTICS, default="peak")}


def _scheduler(top: _Reader) -> str:
    value = top.get("scheduler", "synchronous")
    if not isinstance(value, str) or not (
            value.lower() in SCHEDULERS or value.startswith("tcp://")):
        raise top.error(f"must be one of {', '.join(repr(s) for s in SCHEDULERS)} "
                        f"or a scheduler address 'tcp://host:port', got "
                        f"{_show(value)}", "scheduler")
    return value.lower() if value.lower() in SCHEDULERS else value


def load_study_file(path: str | os.PathLike) -> StudyFile:
    """Read and check a study file (format: ``docs/study-file.md``).

    Parameters
    ----------
    path : str or path-like
        The TOML file (UTF-8; a regular file of at most 128 MiB, as a
        design file). A records folder and matrix files it names are found
        relative to its folder.

    Returns
    -------
    StudyFile
        The structure, the designs and the run's inputs;
        ``.controllers()``, ``.suite()`` and ``.uncertainties()`` make
        the arguments of `modalctl.study`.

    Raises
    ------
    DesignFileError
        (a ValueError) for a missing, unreadable or invalid file: the
        message names the file (as given), the table and the key, as for
        design files.

    Examples
    --------
    >>> from pathlib import Path
    >>> import modalctl.io.study_file as sf
    >>> f = Path(sf.__file__).parents[2] / "docs" / "six_story_study.toml"
    >>> study = sf.load_study_file(f)                       # doctest: +SKIP
    >>> list(study.designs)                                 # doctest: +SKIP
    ['IMSC', 'MIMSC']
    """
    path, data = _read_toml(path, "study file")
    top = _Reader(path, "", data, KNOWN_KEYS[""])
    version = top.get("format_version")
    if version != FORMAT_VERSION or isinstance(version, bool):
        raise top.error(f"must be {FORMAT_VERSION} (study files count indices from "
                        f"0), got {_show(version) if version is not None else 'none'}"
                        f"; add format_version = {FORMAT_VERSION} at the top of the "
                        f"file", "format_version")
    structure = _structure(path, data)
    n = structure.n
    study = StudyFile(
        path=path, name=top.string("name", default=path.stem),
        description=top.string("description", default=""),
        structure=structure, designs=_designs(path, data, n),
        motions=_motions(path, data), uncertainty=_uncertainty(path, data),
        options=_options(path, data, structure), metrics=_metrics(path, data, n),
        tradeoff=_tradeoff(path, data), scheduler=_scheduler(top),
        batch_size=_integer(top, "batch_size", low=1, high=MAX_RUNS, default=None),
        noise_seed=_integer(top, "noise_seed", low=0, high=2 ** 63 - 1, default=0))
    if study.runs() > MAX_RUNS:
        raise DesignFileError(f"{path}: the study asks for {study.runs()} runs; a "
                              f"study file may ask for at most {MAX_RUNS}")
    return study
