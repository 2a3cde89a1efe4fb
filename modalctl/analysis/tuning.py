"""Weights chosen from a force budget, and the response-force trade-off, over a suite.

- `tune`: the control weight (R of IMSC, R1 of MIMSC) whose force
  statistic over a suite of ground motions meets a budget, by bisection on
  a log scale of the weight;
- `tradeoff`: the response and the force of a sweep of that weight, for
  IMSC and MIMSC (what `plot_tradeoff` draws);
- `instability_sweep`: studies over a sweep of the coefficient of
  variation of the structure, with their ``cov`` column (what
  `plot_instability_rate` draws).

Every run is made by `study`, so a run here is the run of a study with the
same options (sensors, estimator, actuator, delay, sampling) and its
forces are study's ``peak_force`` and ``rms_force`` columns.
"""

from __future__ import annotations

import html
import inspect
import math
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._core.exceptions import DesignError, MonotonicityWarning
from ..design.controller import ModalController
from ..design.imsc import imsc
from ..design.mimsc import mimsc

__all__ = ["tune", "TuneResult", "tradeoff", "instability_sweep"]

#: The designer of each kind, the name of its tuned weight and the other
#: weights used when `weights` leaves them out (the paper's examples 1 and 2).
_KINDS = {"imsc": (imsc, "R", {"modes": 1, "Q": [57.2, 1.0]}),
          "mimsc": (mimsc, "R1", {"modes": 1, "Q1": 1e5, "Q2": 1e5})}

#: Where the automatic bracket search starts (the paper's weights) and how
#: many decades it may go either way from there.
_START = {"imsc": 2.0, "mimsc": 0.1}
_DECADES = 12

#: Forces that grow with the weight by less than this (relative) are
#: round-off, not a loss of monotonicity.
_MONOTONE_RTOL = 1e-9

_STATISTICS = ("peak", "rms")

_RESPONSES = ("peak_roof_displacement", "rms_roof_displacement", "peak_drift",
              "peak_roof_acceleration")


# -- arguments -----------------------------------------------------------------

def _kind(kind: Any) -> str:
    if not isinstance(kind, str) or kind.lower() not in _KINDS:
        raise ValueError(f"kind must be 'imsc' or 'mimsc', got {kind!r}")
    return kind.lower()


def _statistic(statistic: Any) -> str:
    if statistic not in _STATISTICS:
        raise ValueError(f"statistic must be 'peak' (peak_force of each run) or "
                         f"'rms' (rms_force), got {statistic!r}")
    return statistic


def _fraction(value: Any, name: str, *, open_low: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                         np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    low_ok = value > 0 if open_low else value >= 0
    if not (low_ok and value <= 1.0):
        interval = "(0, 1]" if open_low else "[0, 1]"
        raise ValueError(f"{name} must lie in {interval}, got {value:g}")
    return value


def _positive(value: Any, name: str, unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                         np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and positive{unit}, got {value:g}")
    return value


def _design_weights(kind: str, weights: Any) -> dict:
    """The other weights of a kind: `weights` over the defaults, checked."""
    designer, tuned, defaults = _KINDS[kind]
    if weights is None:
        return dict(defaults)
    if not isinstance(weights, Mapping):
        raise TypeError(f"weights must be a mapping of {designer.__name__}'s "
                        f"arguments (e.g. {{'modes': 1, ...}}), got "
                        f"{type(weights).__name__}")
    allowed = [p for p in inspect.signature(designer).parameters
               if p not in ("structure", tuned)]
    for key in weights:
        if key == tuned:
            raise ValueError(f"weights must not give {tuned}: it is the weight "
                             f"that tune chooses")
        if key not in allowed:
            raise ValueError(f"weights has the key {key!r}, which is not an "
                             f"argument of {designer.__name__} (one of {allowed})")
    return {**defaults, **weights}


def _designer(structure, kind: str, weights: Any) -> Callable[[float], ModalController]:
    designer, tuned, _ = _KINDS[kind]
    fixed = _design_weights(kind, weights)
    return lambda w: designer(structure, **fixed, **{tuned: w})


def _no_force_limit(options: Any) -> None:
    if isinstance(options, Mapping):
        limit = options.get("force_limit")
    else:
        limit = getattr(options, "force_limit", None)
    if limit is not None:
        raise ValueError(f"tune applies no saturation, but options give "
                         f"force_limit = {limit!r}: remove it (a force budget is "
                         f"met by the weight, not by clipping the forces)")


def _quantile(values: np.ndarray, q: float) -> float:
    """The q-quantile (linear interpolation, numpy's default) allowing inf."""
    x = np.sort(np.asarray(values, dtype=float))
    h = (x.size - 1) * q
    i = int(math.floor(h))
    frac = h - i
    if frac == 0.0 or i + 1 >= x.size:
        return float(x[i])
    if math.isinf(x[i + 1]) or math.isinf(x[i]):
        return math.inf
    return float(x[i] + frac * (x[i + 1] - x[i]))


# -- the runs ------------------------------------------------------------------

def _study_rows(structure, designs: Mapping[str, ModalController], motions,
                options, scheduler, uncertainty=None):
    """The study of `designs` (rows of the uncontrolled runs included)."""
    from .study import study
    return study(structure, dict(designs), motions, options=options,
                 scheduler=scheduler, uncertainty=uncertainty)


def _failed(rows, what: str) -> None:
    """Raise for the first run of `rows` that failed (its ``error`` is set)."""
    failed = rows[rows["error"].astype(str) != ""]
    if len(failed):
        first = failed.iloc[0]
        raise ValueError(f"the run of {what} on motion {first['motion']!r} failed: "
                         f"{first['error']}")


# -- tune ----------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class TuneResult:
    """The weight that meets a force budget over a suite, found by `tune`.

    Attributes
    ----------
    weight : float
        The tuned control weight: R of IMSC, R1 of MIMSC (``weight_name``).
    force : float
        The force statistic the weight achieves (N): the `quantile` of the
        runs' ``peak_force`` or ``rms_force`` (`statistic`); at most
        `budget`, and at least ``budget * (1 - rtol)`` when `converged`.
    budget : float
        The force budget (N).
    kind : {"imsc", "mimsc"}
        The design.
    statistic : {"peak", "rms"}
        The force statistic of each run.
    quantile : float
        The quantile over the runs (1.0: the largest).
    evaluations : tuple of (float, float)
        Every (weight, force statistic in N) evaluated, in the order of
        evaluation.
    converged : bool
        Whether `force` lies within `rtol` of the budget.
    controller : ModalController
        The controller designed with `weight`.
    rtol : float
        The relative tolerance on the force.

    See Also
    --------
    tune : makes it.
    """

    weight: float
    force: float
    budget: float
    kind: str
    statistic: str
    quantile: float
    evaluations: tuple
    converged: bool
    controller: ModalController
    rtol: float = 1e-3

    def __post_init__(self):
        object.__setattr__(self, "evaluations", tuple(
            (float(w), float(f)) for w, f in self.evaluations))

    @property
    def weight_name(self) -> str:
        """``"R"`` (IMSC) or ``"R1"`` (MIMSC)."""
        return _KINDS[self.kind][1]

    def _what(self) -> str:
        q = "largest" if self.quantile == 1.0 else f"quantile {self.quantile:g}"
        return f"{self.statistic} force ({q} over the runs)"

    def __repr__(self) -> str:
        state = "converged" if self.converged else "not converged"
        return (f"TuneResult(kind={self.kind!r}, {self.weight_name}={self.weight:.6g}, "
                f"{self._what()} {self.force:.6g} N for a budget of "
                f"{self.budget:.6g} N, {state} after {len(self.evaluations)} "
                f"evaluations)")

    def _repr_html_(self) -> str:
        rows = [("kind", self.kind.upper()),
                (self.weight_name, f"{self.weight:.6g}"),
                (self._what(), f"{self.force:.6g} N"),
                ("budget", f"{self.budget:.6g} N (rtol {self.rtol:g})"),
                ("evaluations", str(len(self.evaluations))),
                ("converged", "yes" if self.converged else "no")]
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td>{html.escape(v)}</td></tr>" for k, v in rows)
        return f"<table><caption>tuned weight</caption>{body}</table>"


def _monotone_check(points: Mapping[float, float], label: str, what: str) -> None:
    """Warn when the force rises with the weight between evaluated points."""
    ws = sorted(points)
    for a, b in zip(ws, ws[1:]):
        fa, fb = points[a], points[b]
        if fb > fa * (1.0 + _MONOTONE_RTOL) and not math.isinf(fa):
            warnings.warn(f"the {what} is not monotone in {label}: it rises from "
                          f"{fa:.6g} N at {label} = {a:.6g} to {fb:.6g} N at "
                          f"{label} = {b:.6g}; the budget may be met at more than "
                          f"one weight (tune returns one of them)",
                          MonotonicityWarning, stacklevel=3)
            return


class _Search:
    """Bisection on log(weight) for the weight whose force meets a budget.

    `evaluate` maps a list of weights to their forces; the force is taken
    to decrease as the weight grows. The result meets the budget
    (force <= budget) and is converged when force >= budget (1 - rtol).
    """

    def __init__(self, evaluate: Callable[[list], list], budget: float, rtol: float,
                 label: str, what: str):
        self.evaluate, self.budget, self.rtol = evaluate, budget, rtol
        self.label, self.what = label, what
        self.points: dict[float, float] = {}

    def force(self, ws: list) -> list:
        new = [w for w in ws if w not in self.points]
        if new:
            for w, f in zip(new, self.evaluate(new)):
                if math.isnan(f):
                    raise ValueError(f"the {self.what} at {self.label} = {w:.6g} "
                                     f"is NaN")
                self.points[w] = f
        return [self.points[w] for w in ws]

    def within(self, f: float) -> bool:
        return self.budget * (1.0 - self.rtol) <= f <= self.budget

    def _cannot(self, text: str) -> DesignError:
        return DesignError(f"the force budget {self.budget:.6g} N cannot be met{text}")

    def given(self, lo: float, hi: float) -> tuple[float, float, bool]:
        """(lo, hi, done): the bracket of the bounds (done: lo is the answer)."""
        f_lo, f_hi = self.force([lo, hi])
        if f_hi > self.budget:
            raise self._cannot(f" inside the bounds: the {self.what} is {f_hi:.6g} N "
                               f"even at the largest weight {self.label} = {hi:.6g}")
        if f_lo <= self.budget:
            if self.within(f_lo):
                return lo, lo, True
            raise self._cannot(f" inside the bounds: the {self.what} stays below "
                               f"it, {f_lo:.6g} N at the smallest weight "
                               f"{self.label} = {lo:.6g}; lower the bound")
        return lo, hi, False

    def _step(self, w: float) -> float:
        try:
            (f,) = self.force([w])
        except DesignError as err:
            raise self._cannot(f": the design fails at {self.label} = {w:.6g} "
                               f"({err})") from err
        return f

    def automatic(self, start: float) -> tuple[float, float, bool]:
        """(lo, hi, done): a bracket by decades from `start`."""
        w = start
        (f,) = self.force([w])
        if self.within(f):
            return w, w, True
        up = f > self.budget
        lo = hi = w
        for _ in range(_DECADES):
            f_before = self.points[w]
            w = w * 10.0 if up else w / 10.0
            f = self._step(w)
            lo, hi = (hi, w) if up else (w, lo)
            if self.within(f):
                return w, w, True
            if (f <= self.budget) == up:        # the budget is crossed: bracketed
                return lo, hi, False
            if not up and f <= f_before * (1.0 + self.rtol):
                # stronger control no longer costs force: the force tends to
                # that which holds the structure to the ground, below the budget
                raise self._cannot(f": the {self.what} stops growing as the weight "
                                   f"decreases ({f_before:.6g} N at {self.label} = "
                                   f"{w * 10.0:.6g}, {f:.6g} N at {w:.6g}), below "
                                   f"the budget")
        side = ("exceeds it even at", "weakest") if up else \
            ("stays below it down to", "strongest")
        raise self._cannot(f": the {self.what} {side[0]} {self.label} = {w:.6g} "
                           f"({_DECADES} decades from {start:g}, the {side[1]} "
                           f"control tried); give bounds=...")

    def bisect(self, lo: float, hi: float, max_evaluations: int) -> tuple[float, bool]:
        """(weight, converged) by halving log(hi / lo)."""
        _, f_hi = self.force([lo, hi])
        while not self.within(f_hi):
            if len(self.points) >= max_evaluations:
                return hi, False
            if math.log(hi / lo) < 1e-3 * self.rtol:
                warnings.warn(f"the {self.what} jumps from {self.points[lo]:.6g} N "
                              f"to {f_hi:.6g} N between {self.label} = {lo:.10g} and "
                              f"{hi:.10g}: the budget {self.budget:.6g} N lies in "
                              f"the jump (the loop may change stability there); the "
                              f"weight returned meets the budget but is not "
                              f"converged", MonotonicityWarning, stacklevel=3)
                return hi, False
            mid = math.sqrt(lo * hi)
            (f_mid,) = self.force([mid])
            if f_mid > self.budget:
                lo = mid
            else:
                hi, f_hi = mid, f_mid
        return hi, True


def tune(structure, kind: str, *, force_budget: float, motions: Sequence,
         statistic: str = "peak", quantile: float = 1.0,
         weights: Mapping[str, Any] | None = None,
         bounds: tuple[float, float] | None = None, rtol: float = 1e-3,
         options: Any = None, scheduler: Any = None,
         max_evaluations: int = 60, uncertainty: Any = None) -> TuneResult:
    """The control weight whose force over a suite of motions meets a budget.

    The weight tuned is R of IMSC (the weight on the modal force) or R1 of
    MIMSC (the scale of R = R1 M^-1); the other weights are fixed by
    `weights`. For a weight w the controller is designed, every motion of
    the suite is run by `study` (with `options`: sensors, estimator,
    actuator, delay, sampling) and the force statistic is the `quantile`
    over the runs of each run's ``peak_force`` (``statistic="peak"``) or
    ``rms_force`` (``"rms"``). The force decreases as the control weight
    grows, so the weight is found by bisection on log w: the result is the
    weight whose force statistic F meets the budget within `rtol`,
    ``force_budget * (1 - rtol) <= F <= force_budget``. A run whose loop
    is unstable (``stable`` False) counts as an infinite force.

    No saturation is applied: the budget is met by the weight, so options
    with a ``force_limit`` are refused.

    Parameters
    ----------
    structure : Structure
        The structure (the design model and the structure of every run).
    kind : {"imsc", "mimsc"}
        The design.
    force_budget : float
        The force budget (N), finite and positive.
    motions : RecordSuite or sequence of GroundMotion
        The suite (ground accelerations in m/s^2).
    statistic : {"peak", "rms"}, optional
        The force of a run: ``"peak"`` (default) its largest applied force
        over actuators and time, ``"rms"`` its RMS force (study's
        ``peak_force``, ``rms_force``).
    quantile : float, optional
        Quantile over the runs, in (0, 1] (linear interpolation between
        runs, numpy's default); 1.0 (default) is the largest run.
    weights : mapping, optional
        The other arguments of `imsc` (``modes``, ``Q``, ``allocation``,
        ...) or `mimsc` (``modes``, ``Q1``, ``Q2``, ...); keys left out are
        those of the paper's examples (``modes=1``, ``Q=[57.2, 1.0]`` for
        IMSC; ``modes=1``, ``Q1=Q2=1e5`` for MIMSC). Not R / R1.
    bounds : (float, float), optional
        The weights (lowest, highest) between which the weight is searched,
        0 < lowest < highest; the budget must be met inside them. Default:
        a search by decades from the paper's weight (R = 2, R1 = 0.1), up
        to 12 decades either way.
    rtol : float, optional
        Relative tolerance on the force, in (0, 1); default 1e-3.
    options : StudyOptions or mapping, optional
        The runs' options, as `study`'s (without ``force_limit``).
    scheduler : optional
        `study`'s scheduler.
    max_evaluations : int, optional
        Weights evaluated at most (default 60); the result is then not
        converged.
    uncertainty : Uncertainty, optional
        Structure samples, as `study`'s: the runs are every (motion,
        sample), the controller designed on the nominal structure.

    Returns
    -------
    TuneResult
        The weight, its force statistic and controller, and every weight
        evaluated.

    Raises
    ------
    TypeError
        For arguments of the wrong type.
    ValueError
        For an unknown kind or statistic, a budget, quantile, rtol or
        bounds out of range, `weights` giving the tuned weight or unknown
        keys, options with a force limit, or a run that fails (its error
        is given).
    DesignError
        If the budget cannot be met inside the bounds (the force exceeds
        it at the largest weight or stays below it at the smallest), or a
        design fails during the automatic search.

    Warns
    -----
    MonotonicityWarning
        When the force statistic is not monotone in the weight over the
        evaluated weights (the budget may be met at more than one weight),
        or jumps across the budget (then not converged).

    See Also
    --------
    tradeoff : response against force over a sweep of the weight.
    study : the runs.

    Notes
    -----
    Each evaluation is one `study` of the suite (its uncontrolled runs
    included); with `bounds`, the two ends are one study. The bisection
    halves log(w) until the force is within `rtol`: about log2(ln(10) /
    rtol) evaluations after a decade's bracket, 10 to 12 at 1e-3.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> motions = [modalctl.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=k)
    ...            for k in range(2)]
    >>> r = modalctl.tune(b, "mimsc", force_budget=2e4, motions=motions,
    ...                   bounds=(0.01, 10.0), rtol=1e-2)
    >>> r.converged, 0.99 * 2e4 <= r.force <= 2e4
    (True, True)
    >>> r.controller.kind
    'MIMSC'
    """
    kind = _kind(kind)
    budget = _positive(force_budget, "force_budget", " (N)")
    statistic = _statistic(statistic)
    quantile = _fraction(quantile, "quantile", open_low=True)
    rtol = _fraction(rtol, "rtol", open_low=True)
    if rtol >= 1.0:
        raise ValueError(f"rtol must lie in (0, 1), got {rtol:g}")
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations,
                                                            (int, np.integer)):
        raise TypeError(f"max_evaluations must be an int, got "
                        f"{type(max_evaluations).__name__}")
    if max_evaluations < 2:
        raise ValueError(f"max_evaluations must be at least 2, got {max_evaluations}")
    if bounds is not None:
        try:
            lo, hi = bounds
        except (TypeError, ValueError):
            raise TypeError(f"bounds must be a pair (lowest, highest) of weights, "
                            f"got {bounds!r}") from None
        lo, hi = _positive(lo, "bounds[0]"), _positive(hi, "bounds[1]")
        if not lo < hi:
            raise ValueError(f"bounds must be increasing, got ({lo:g}, {hi:g})")
        bounds = (lo, hi)
    _no_force_limit(options)
    design = _designer(structure, kind, weights)
    label = _KINDS[kind][1]
    column = f"{statistic}_force"
    what = (f"{statistic} force"
            + ("" if quantile == 1.0 else f" (quantile {quantile:g} over the runs)"))
    controllers: dict[float, ModalController] = {}

    def evaluate(ws: list) -> list:
        designs = {}
        for w in ws:
            controllers[w] = design(w)
            designs[f"{kind} {label}={w!r}"] = controllers[w]
        df = _study_rows(structure, designs, motions, options, scheduler, uncertainty)
        out = []
        for name in designs:
            rows = df[df["design"] == name]
            _failed(rows, f"{kind.upper()} with {name.split(' ', 1)[1]}")
            values = rows[column].to_numpy(dtype=float, copy=True)
            if "stable" in rows.columns:
                # an unstable loop's force grows without bound
                values[~rows["stable"].to_numpy(dtype=bool)] = math.inf
            out.append(_quantile(values, quantile))
        return out

    search = _Search(evaluate, budget, rtol, label, what)
    lo, hi, done = (search.given(*bounds) if bounds is not None
                    else search.automatic(_START[kind]))
    weight, converged = (lo, True) if done else search.bisect(lo, hi,
                                                              int(max_evaluations))
    points = search.points
    _monotone_check(points, label, what)
    return TuneResult(weight, points[weight], budget, kind, statistic, quantile,
                      tuple(points.items()), converged, controllers[weight], rtol)


# -- tradeoff ------------------------------------------------------------------

def _sweep(kinds: list, weights: Any) -> dict[str, list[float]]:
    if isinstance(weights, Mapping):
        missing = [k for k in kinds if k not in {str(x).lower() for x in weights}]
        if missing:
            raise ValueError(f"weights has no sweep for kind {missing[0]!r}")
        by_kind = {str(k).lower(): v for k, v in weights.items()}
    else:
        by_kind = {k: weights for k in kinds}
    out = {}
    for k in kinds:
        try:
            values = list(np.asarray(by_kind[k], dtype=float).ravel()) \
                if not isinstance(by_kind[k], (str, bytes)) else None
        except (TypeError, ValueError):
            values = None
        if not values:
            raise TypeError(f"weights must be a non-empty sequence of positive "
                            f"weights (or a mapping kind -> sequence), got "
                            f"{by_kind[k]!r}")
        out[k] = [_positive(float(w), f"weights[{i}] of the {k} sweep")
                  for i, w in enumerate(values)]
    return out


def tradeoff(structure, kinds: str | Sequence[str], weights: Any, motions: Sequence,
             *, statistic: str = "peak", options: Any = None, scheduler: Any = None,
             design_weights: Mapping[str, Mapping[str, Any]] | None = None,
             quantile: float | None = None, uncertainty: Any = None):
    """Response against force over a sweep of the control weight, per kind.

    For each kind and each weight w of its sweep (R of IMSC, R1 of MIMSC)
    the controller is designed and every motion run, all in one `study`;
    each (kind, weight) is one row of the result with the statistic over
    the runs of the response and force columns.

    Parameters
    ----------
    structure : Structure
        The structure.
    kinds : {"imsc", "mimsc"} or sequence of them
        The designs swept.
    weights : sequence of float or mapping kind -> sequence of float
        The weights of the sweep (positive), shared by the kinds or one
        sweep per kind (R and R1 weigh different quantities).
    motions : RecordSuite or sequence of GroundMotion
        The suite.
    statistic : {"peak", "rms"}, optional
        The force of a run that ``force`` summarises: ``peak_force``
        (default) or ``rms_force``.
    options : StudyOptions or mapping, optional
        The runs' options, as `study`'s.
    scheduler : optional
        `study`'s scheduler.
    design_weights : mapping kind -> mapping, optional
        The other weights of each kind, as `tune`'s `weights` (default the
        paper's examples).
    quantile : float, optional
        The statistic over the runs: None (default) the mean, else this
        quantile in [0, 1].
    uncertainty : Uncertainty, optional
        Structure samples, as `study`'s (each run is a motion and sample).

    Returns
    -------
    pandas.DataFrame
        One row per (kind, weight), in the order given, with the columns

        - ``kind`` ("imsc" or "mimsc"), ``weight`` (R or R1), ``design``
          (the design's name in the study);
        - ``runs``: the number of runs, ``errors``: how many failed (left
          out of the statistics);
        - ``force`` (N): the statistic over the runs of ``peak_force`` or
          ``rms_force`` (`statistic`), and both of these;
        - ``peak_roof_displacement``, ``rms_roof_displacement``,
          ``peak_drift`` (m), ``peak_roof_acceleration`` (m/s^2) and their
          ``reduction_<metric>`` (1 - controlled / uncontrolled of each
          run): the statistic over the runs;
        - ``unstable_fraction``: the fraction of runs with ``stable``
          False.

        ``attrs``: ``statistic``, ``quantile`` (None for the mean) and the
        study's ``config``, ``fingerprint`` and ``modalctl_version``.

    Raises
    ------
    TypeError
        For arguments of the wrong type.
    ValueError
        For an unknown kind or statistic, a weight that is not positive, a
        quantile out of range, or `design_weights` as `tune`'s `weights`.

    See Also
    --------
    plot_tradeoff : draws it.
    tune : the weight of one force budget.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> motions = [modalctl.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)]
    >>> df = modalctl.tradeoff(b, ["imsc", "mimsc"], {"imsc": [1.0, 10.0],
    ...                        "mimsc": [0.1, 1.0]}, motions)
    >>> df[["kind", "weight"]].values.tolist()
    [['imsc', 1.0], ['imsc', 10.0], ['mimsc', 0.1], ['mimsc', 1.0]]
    >>> bool((df["force"].diff()[[1, 3]] < 0).all())   # weaker control, less force
    True
    """
    import pandas as pd
    kind_list = [kinds] if isinstance(kinds, str) else list(kinds)
    if not kind_list:
        raise ValueError("kinds must name at least one of 'imsc', 'mimsc'")
    kind_list = [_kind(k) for k in kind_list]
    if len(set(kind_list)) != len(kind_list):
        raise ValueError(f"kinds must not repeat a kind, got {kind_list}")
    statistic = _statistic(statistic)
    if quantile is not None:
        quantile = _fraction(quantile, "quantile", open_low=False)
    if design_weights is not None and not isinstance(design_weights, Mapping):
        raise TypeError(f"design_weights must be a mapping kind -> weights, got "
                        f"{type(design_weights).__name__}")
    given = {str(k).lower(): v for k, v in (design_weights or {}).items()}
    unknown = [k for k in given if k not in kind_list]
    if unknown:
        raise ValueError(f"design_weights has the kind {unknown[0]!r}, which is not "
                         f"among kinds {kind_list}")
    sweep = _sweep(kind_list, weights)
    designs, index = {}, []
    for kind in kind_list:
        design = _designer(structure, kind, given.get(kind))
        label = _KINDS[kind][1]
        for w in sweep[kind]:
            name = f"{kind} {label}={w!r}"
            if name not in designs:
                designs[name] = design(w)
                index.append((kind, w, name))
    df = _study_rows(structure, designs, motions, options, scheduler, uncertainty)

    def summary(values: np.ndarray) -> float:
        values = values[~np.isnan(values)]
        if values.size == 0:
            return math.nan
        if quantile is None:
            return float(np.mean(values))
        return _quantile(values, quantile)

    columns = ["peak_force", "rms_force", *_RESPONSES,
               *[f"reduction_{m}" for m in _RESPONSES]]
    rows = []
    for kind, w, name in index:
        runs = df[df["design"] == name]
        ok = runs[runs["error"].astype(str) == ""]
        row = {"kind": kind, "weight": w, "design": name, "runs": len(runs),
               "errors": len(runs) - len(ok)}
        for c in columns:
            if c in ok.columns:
                row[c] = summary(ok[c].to_numpy(dtype=float))
        row["force"] = row[f"{statistic}_force"]
        stable = ok["stable"].to_numpy(dtype=bool) if len(ok) else np.ones(0, bool)
        row["unstable_fraction"] = float(np.mean(~stable)) if stable.size else math.nan
        rows.append(row)
    order = ["kind", "weight", "design", "runs", "errors", "force"] + \
        [c for c in columns if c in df.columns] + ["unstable_fraction"]
    out = pd.DataFrame(rows, columns=order)
    out.attrs.update({"statistic": statistic, "quantile": quantile,
                      **{k: df.attrs[k] for k in ("config", "fingerprint",
                                                  "modalctl_version")
                         if k in df.attrs}})
    return out


# -- instability sweep -----------------------------------------------------------

_UNCERTAIN = ("stiffness", "mass", "both")


def instability_sweep(structure, designs: Mapping[str, Any], motions: Sequence,
                      covs: Sequence[float], *, kind: str = "stiffness",
                      samples: int = 10, seed: int = 0, options: Any = None,
                      scheduler: Any = None):
    """Studies over a sweep of the coefficient of variation of the structure.

    For each coefficient of variation c of `covs` the structure's
    stiffnesses (or masses, or both) are perturbed by `uncertainty` with
    that c (`samples` samples from `seed`, so sample k is the same draw at
    every level, scaled) and `study` runs every design, motion and sample;
    the studies are concatenated with a ``cov`` column, the data of
    `plot_instability_rate`.

    Parameters
    ----------
    structure : Structure
        The nominal structure (the design model of the controllers).
    designs : mapping
        As `study`'s: name -> controller, None or design function.
    motions : RecordSuite or sequence of GroundMotion
        The suite.
    covs : sequence of float
        Coefficients of variation (>= 0), e.g. ``[0.0, 0.1, 0.2]``.
    kind : {"stiffness", "mass", "both"}, optional
        What is perturbed (default the story stiffnesses).
    samples : int, optional
        Structure samples per level (default 10).
    seed : int, optional
        Seed of the samples (default 0).
    options : StudyOptions or mapping, optional
        As `study`'s.
    scheduler : optional
        `study`'s scheduler.

    Returns
    -------
    pandas.DataFrame
        The rows of every study, in the order of `covs`, with the column
        ``cov`` (the level; the study's ``cov_mass`` and ``cov_stiffness``
        say what was perturbed); ``attrs`` those of the first study and
        ``covs``.

    Raises
    ------
    TypeError, ValueError
        For a kind other than those above, covs that are empty or
        negative, or as `study` and `uncertainty`.

    See Also
    --------
    plot_instability_rate : draws it.
    study, uncertainty : one level.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> motions = [modalctl.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)]
    >>> df = modalctl.instability_sweep(b, {"MIMSC": modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)},
    ...                                 motions, [0.0, 0.1], samples=2)
    >>> sorted(set(df["cov"])), bool(df["stable"].all())
    ([0.0, 0.1], True)
    """
    if kind not in _UNCERTAIN:
        raise ValueError(f"kind must be one of {_UNCERTAIN}, got {kind!r}")
    try:
        levels = [float(c) for c in covs]
    except (TypeError, ValueError):
        raise TypeError(f"covs must be a sequence of coefficients of variation, "
                        f"got {covs!r}") from None
    if not levels:
        raise ValueError("covs must give at least one coefficient of variation")
    bad = [c for c in levels if not (math.isfinite(c) and c >= 0)]
    if bad:
        raise ValueError(f"covs must be finite and >= 0, got {bad[0]:g}")
    import pandas as pd
    from ..model.uncertainty import uncertainty
    from .study import study
    frames = []
    for c in levels:
        spread = {"mass": c, "stiffness": c} if kind == "both" else {kind: c}
        df = study(structure, designs, motions, options=options, scheduler=scheduler,
                   uncertainty=uncertainty(**spread, samples=samples, seed=seed))
        frames.append(df.assign(cov=c))
    out = pd.concat(frames, ignore_index=True)
    out.attrs = {**frames[0].attrs, "covs": levels}
    return out
