"""Optimisation problems: the paper's suspension design problem and any test function.

A *problem* has ``names`` (tuple of str), ``lower`` and ``upper`` ((d,) arrays, SI) and
``evaluate(X) -> Evaluation`` for a batch ``X`` of shape (N, d). Every optimiser in this
package works against that small interface only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import param

from ..limits import DAMPING, FREQUENCY_CONSTRAINT, MASS, SUSPENSION_STIFFNESS, TYRE_STIFFNESS
from ..objective import max_abs_dtl
from ..road import Bump, RandomRoad
from ..spectral import BandIntegrator
from ..vehicle import PhysicalNumber, PhysicalRange
from .objectives import OBJECTIVE_INFO, MultiEvaluation, objective_evaluator

__all__ = [
    "BOUNDS_PRESETS",
    "OBJECTIVES",
    "Evaluation",
    "FunctionProblem",
    "SuspensionProblem",
    "check_bounds",
    "BumpValues",
    "RandomRoadGrid",
    "random_road_rms",
    "unsprung_natural_frequency",
]


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Objective values and constraint violations of a batch of N designs.

    ``objective`` (N,) is in the problem's unit (N for max |DTL|), ``violation`` (N,) >= 0 is
    in the constraint's unit (Hz for the suspension problem; 0 means feasible) and
    ``feasible`` (N,) is ``violation == 0``. The arrays are read-only copies.
    """

    objective: np.ndarray
    violation: np.ndarray
    feasible: np.ndarray

    def __post_init__(self) -> None:
        objective = np.asarray(self.objective, dtype=float).reshape(-1)
        violation = np.asarray(self.violation, dtype=float).reshape(-1)
        feasible = np.asarray(self.feasible, dtype=bool).reshape(-1)
        if not objective.shape == violation.shape == feasible.shape:
            raise ValueError(
                "Evaluation arrays must have one value per design: got shapes "
                f"{objective.shape}, {violation.shape}, {feasible.shape}"
            )
        if not (violation >= 0.0).all():  # also catches NaN
            raise ValueError("constraint violations must be >= 0 (0 = feasible), not NaN")
        if np.any(feasible & (violation > 0)):
            raise ValueError("a design with a positive violation cannot be feasible")
        object.__setattr__(self, "objective", _readonly(objective))
        object.__setattr__(self, "violation", _readonly(violation))
        object.__setattr__(self, "feasible", _readonly(feasible))

    @classmethod
    def from_values(cls, objective: np.ndarray, violation: np.ndarray) -> Evaluation:
        """An evaluation whose feasibility is ``violation == 0``."""
        violation = np.asarray(violation, dtype=float)
        return cls(objective=objective, violation=violation, feasible=violation <= 0.0)

    def __len__(self) -> int:
        return self.objective.shape[0]


def check_bounds(names: Sequence[str], lower: np.ndarray, upper: np.ndarray) -> None:
    """Raise a ValueError naming the first variable whose bounds are unusable.

    Bounds must be finite and ``lower <= upper`` (equal bounds fix a variable).
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if lower.shape != upper.shape or lower.ndim != 1 or len(names) != lower.shape[0]:
        raise ValueError(
            f"bounds must be two 1-D arrays with one value per variable {tuple(names)}: "
            f"got shapes {lower.shape} and {upper.shape}"
        )
    for name, low, high in zip(names, lower, upper, strict=True):
        if not (np.isfinite(low) and np.isfinite(high)):
            raise ValueError(f"bounds of {name!r} must be finite, got ({low}, {high})")
        if low > high:
            raise ValueError(
                f"lower bound of {name!r} ({low:g}) is above its upper bound ({high:g})"
            )


def as_design_batch(X: np.ndarray, dimension: int) -> np.ndarray:
    """``X`` as a float (N, d) array, raising a ValueError for any other shape."""
    X = np.asarray(X, dtype=float)
    if X.ndim == 1 and X.shape[0] == dimension:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != dimension:
        raise ValueError(f"designs must be an (N, {dimension}) array, got shape {X.shape}")
    return X


class FunctionProblem:
    """Any objective ``func`` over a box, with an optional inequality constraint.

    Parameters
    ----------
    func
        ``func(X) -> (N,)`` for a batch ``X`` of shape (N, d) when ``vectorized`` (default),
        else ``func(x) -> float`` for one (d,) design (it is then applied row by row).
    lower, upper
        (d,) bounds of the box, ``lower <= upper``.
    constraint
        Optional ``g(X) -> (N,)`` or (N, m) (or ``g(x) -> float | (m,)`` row-wise) with
        ``g <= 0`` feasible. The violation of a design is ``sum_j max(0, g_j)``.
    names
        Variable names, default ``("x0", "x1", ...)``.
    """

    def __init__(
        self,
        func: Callable[[np.ndarray], np.ndarray],
        lower: Sequence[float] | np.ndarray,
        upper: Sequence[float] | np.ndarray,
        constraint: Callable[[np.ndarray], np.ndarray] | None = None,
        names: Sequence[str] | None = None,
        vectorized: bool = True,
    ) -> None:
        lower = np.asarray(lower, dtype=float).reshape(-1)
        upper = np.asarray(upper, dtype=float).reshape(-1)
        names = tuple(names) if names is not None else tuple(f"x{i}" for i in range(len(lower)))
        check_bounds(names, lower, upper)
        if len(set(names)) != len(names):
            raise ValueError(f"variable names must be distinct, got {names}")
        self.func = func
        self.constraint = constraint
        self.vectorized = bool(vectorized)
        self._names = names
        self._lower = _readonly(lower)
        self._upper = _readonly(upper)

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def lower(self) -> np.ndarray:
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        return self._upper

    def _apply(self, function: Callable, X: np.ndarray) -> np.ndarray:
        if self.vectorized:
            return np.asarray(function(X), dtype=float)
        return np.asarray([function(x) for x in X], dtype=float)

    def violation(self, X: np.ndarray) -> np.ndarray:
        """(N,) constraint violation, ``sum_j max(0, g_j(x))`` (0 = feasible)."""
        X = as_design_batch(X, len(self.names))
        if self.constraint is None:
            return np.zeros(X.shape[0])
        g = self._apply(self.constraint, X).reshape(X.shape[0], -1)
        if np.any(np.isnan(g)):
            raise ValueError("the constraint function returned NaN")
        return np.maximum(g, 0.0).sum(axis=1)

    def evaluate(self, X: np.ndarray) -> Evaluation:
        X = as_design_batch(X, len(self.names))
        objective = self._apply(self.func, X).reshape(-1)
        if objective.shape[0] != X.shape[0]:
            raise ValueError(
                f"the objective returned {objective.shape[0]} values for {X.shape[0]} designs"
            )
        return Evaluation.from_values(objective, self.violation(X))

    def is_feasible(self, X: np.ndarray) -> np.ndarray:
        return self.violation(X) <= 0.0

    def batch_evaluator(self) -> Callable[[np.ndarray], Evaluation]:
        """The function a run evaluates batches with."""
        return self.evaluate

    def describe(self) -> dict:
        """JSON-ready description, recorded in a result's settings."""
        return {
            "type": "FunctionProblem",
            "func": getattr(self.func, "__name__", repr(self.func)),
            "constraint": None
            if self.constraint is None
            else getattr(self.constraint, "__name__", repr(self.constraint)),
            "names": list(self.names),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
        }


#: Bounds presets (N/m, N/m, N s/m). "swapped": the reading that admits the paper's own
#: design (NOTES.md); "printed": Eq. (4) as printed (it excludes k_s = 123,807 N/m).
BOUNDS_PRESETS = MappingProxyType(
    {
        "swapped": MappingProxyType(
            {"kt_bounds": (1.5e6, 2e6), "ks_bounds": (1e5, 3e6), "cs_bounds": (1e4, 3e5)}
        ),
        "printed": MappingProxyType(
            {"kt_bounds": (1e5, 3e6), "ks_bounds": (1.5e6, 2e6), "cs_bounds": (1e4, 3e5)}
        ),
    }
)

OBJECTIVES = MappingProxyType(
    {
        "max_dtl_bump": "max |dynamic tyre load| over the bump, N (the paper's Eq. 4)",
        "rms_dtl_random": "RMS dynamic tyre load on the random road, N (Sun et al. 2007)",
        "rms_ba_random": "RMS body acceleration on the random road, m/s^2",
    }
)


def unsprung_natural_frequency(ks: np.ndarray, kt: np.ndarray, mw: float) -> np.ndarray:
    """The paper's constraint quantity sqrt((k_s + k_t) / m_w) / 2 pi, Hz."""
    return np.sqrt((np.asarray(ks) + np.asarray(kt)) / mw) / (2.0 * math.pi)


class RandomRoadGrid:
    """Random-road RMS values of batches of designs, with the road's integrator precomputed.

    The RMS values are exact band integrals of |H(j 2 pi f)|^2 S(f) over [f_min, f_max]
    (``model.spectral.BandIntegrator``: <= 1e-9 relative for every damped design, ``inf``
    for an undamped one with a mode in the band).  ``f``, ``n_freq`` log-spaced frequencies
    over the band (Hz), is only the grid of ``road_response``'s PSD plots: it does not enter
    the RMS values.
    """

    def __init__(self, road: RandomRoad, n_freq: int = 2000) -> None:
        f_min, f_max = road.check_band()
        self.f = np.geomspace(f_min, f_max, int(n_freq))
        self.integrator = BandIntegrator.of(road)

    def rms(self, designs: np.ndarray, mb: float, mw: float) -> dict[str, np.ndarray]:
        """(N,) RMS body acceleration "ba" (m/s^2), suspension working space "sws" (m) and
        dynamic tyre load "dtl" (N) of ``designs`` (N, 3) rows [kt, ks, cs]."""
        variances = self.integrator.variances(
            as_design_batch(designs, 3), mb, mw, ("ba", "sws", "dtl")
        )
        return {key: np.sqrt(value) for key, value in variances.items()}


def random_road_rms(
    designs: np.ndarray, road: RandomRoad, mb: float, mw: float, n_freq: int = 2000
) -> dict[str, np.ndarray]:
    """(N,) RMS body acceleration "ba" (m/s^2), suspension working space "sws" (m) and
    dynamic tyre load "dtl" (N) on ``road``, per design (exact band integrals).

    The batch form of ``QuarterCar.road_response``'s RMS values (see :class:`RandomRoadGrid`);
    ``designs`` rows are [kt, ks, cs]; ``n_freq`` does not affect the values.
    """
    return RandomRoadGrid(road, n_freq).rms(as_design_batch(designs, 3), mb, mw)


@dataclass(frozen=True)
class BumpValues:
    """A plain snapshot of a Bump's parameters (m, m, m/s, s) for the compiled objective."""

    half_height: float
    length: float
    speed: float
    start: float

    @classmethod
    def of(cls, bump: Bump) -> BumpValues:
        return cls(
            float(bump.half_height), float(bump.length), float(bump.speed), float(bump.start)
        )


class SuspensionProblem(param.Parameterized):
    """The paper's design problem (Eq. 4): find (k_t, k_s, c_s) minimising an objective.

    Design rows are ``[kt, ks, cs]`` (N/m, N/m, N s/m). The constraint is
    ``f_lo <= sqrt((k_s + k_t) / m_w) / 2 pi <= f_hi`` (Hz); the violation of a design is
    ``max(0, f_lo - f) + max(0, f - f_hi)`` in Hz. Default bounds are the "swapped" reading
    of Eq. (4) (see ``BOUNDS_PRESETS`` and NOTES.md).
    """

    kt_bounds = PhysicalRange(
        default=BOUNDS_PRESETS["swapped"]["kt_bounds"],
        limit=TYRE_STIFFNESS,
        doc=TYRE_STIFFNESS.doc("Tyre stiffness k_t bounds (lower, upper), N/m; each end"),
    )
    ks_bounds = PhysicalRange(
        default=BOUNDS_PRESETS["swapped"]["ks_bounds"],
        limit=SUSPENSION_STIFFNESS,
        doc=SUSPENSION_STIFFNESS.doc(
            "Suspension stiffness k_s bounds (lower, upper), N/m; each end"
        ),
    )
    cs_bounds = PhysicalRange(
        default=BOUNDS_PRESETS["swapped"]["cs_bounds"],
        limit=DAMPING,
        doc=DAMPING.doc("Suspension damping c_s bounds (lower, upper), N s/m; each end"),
    )
    mb = PhysicalNumber(
        default=4450.0,
        limit=MASS,
        softbounds=(1000.0, 10000.0),
        doc=MASS.doc("Sprung (body) mass m_b, kg."),
    )
    mw = PhysicalNumber(
        default=550.0,
        limit=MASS,
        softbounds=(100.0, 1500.0),
        doc=MASS.doc("Unsprung (wheel) mass m_w, kg."),
    )
    bump = param.ClassSelector(class_=Bump, doc="The bump of the 'max_dtl_bump' objective.")
    road = param.ClassSelector(
        class_=RandomRoad, doc="The random road of the 'rms_*_random' objectives."
    )
    objective = param.Selector(
        objects=list(OBJECTIVE_INFO),
        default="max_dtl_bump",
        doc="What to minimise: max |DTL| over the bump (N, the paper's), RMS DTL on the "
        "random road (N) or RMS body acceleration on the random road (m/s^2); any name of "
        "model.optimise.objectives.OBJECTIVE_INFO.",
    )
    objectives = param.ListSelector(
        default=[],
        objects=list(OBJECTIVE_INFO),
        doc="Several objectives, all minimised, for a multi-objective optimiser "
        "(evaluate_objectives); empty: just `objective`. Names as OBJECTIVE_INFO.",
    )
    f_lo = PhysicalNumber(
        default=9.8,
        limit=FREQUENCY_CONSTRAINT,
        softbounds=(5.0, 15.0),
        doc=FREQUENCY_CONSTRAINT.doc("Lowest admissible unsprung natural frequency, Hz."),
    )
    f_hi = PhysicalNumber(
        default=10.2,
        limit=FREQUENCY_CONSTRAINT,
        softbounds=(5.0, 15.0),
        doc=FREQUENCY_CONSTRAINT.doc("Highest admissible unsprung natural frequency, Hz."),
    )
    n_freq = param.Integer(
        default=2000,
        bounds=(3, None),
        softbounds=(100, 5000),
        doc="Log-spaced frequencies of the random-road objectives (as road_response).",
    )

    names = ("kt", "ks", "cs")
    units = MappingProxyType({"kt": "N/m", "ks": "N/m", "cs": "N s/m"})

    def __init__(self, **params: Any) -> None:
        params.setdefault("bump", Bump())
        params.setdefault("road", RandomRoad())
        if isinstance(params.get("objectives"), tuple | str):
            objectives = params["objectives"]
            params["objectives"] = objectives.split(",") if isinstance(objectives, str) else list(
                objectives
            )
        super().__init__(**params)
        self.validate()

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> SuspensionProblem:
        """The problem with bounds preset ``name`` ("swapped" or "printed")."""
        if name not in BOUNDS_PRESETS:
            raise ValueError(f"unknown bounds preset {name!r}; presets are {tuple(BOUNDS_PRESETS)}")
        return cls(**{**BOUNDS_PRESETS[name], **overrides})

    @property
    def bounds_reading(self) -> str:
        """'swapped', 'printed' or 'custom': which reading of Eq. (4)'s bounds is active."""
        current = {key: tuple(getattr(self, key)) for key in BOUNDS_PRESETS["swapped"]}
        for name, preset in BOUNDS_PRESETS.items():
            if all(np.allclose(current[key], preset[key], rtol=1e-12) for key in preset):
                return name
        return "custom"

    def validate(self) -> None:
        """Raise a ValueError naming the parameter if the bounds or constraint are unusable.

        Each end of every ``*_bounds`` must lie in the variable's admissible range
        (``model.limits``, the ranges of ``QuarterCar``), as must ``mb``, ``mw``, ``f_lo``
        and ``f_hi`` (their params check that on assignment already).
        """
        limits = {"kt": TYRE_STIFFNESS, "ks": SUSPENSION_STIFFNESS, "cs": DAMPING}
        for name in self.names:
            low, high = getattr(self, f"{name}_bounds")
            if not (math.isfinite(low) and math.isfinite(high)):
                raise ValueError(f"{name}_bounds must be finite, got ({low}, {high})")
            for end, value in (("lower", low), ("upper", high)):
                if not limits[name].contains(value):
                    raise ValueError(
                        f"SuspensionProblem.{name}_bounds: the {end} end "
                        f"{limits[name].message('', value).removeprefix(' = ')}"
                    )
            if low > high:
                raise ValueError(
                    f"{name}_bounds: lower bound {low:g} {self.units[name]} is above the "
                    f"upper bound {high:g} {self.units[name]}"
                )
        for name in ("kt", "ks"):
            if getattr(self, f"{name}_bounds")[0] <= 0.0:
                raise ValueError(f"{name}_bounds: the lower bound must be > 0 N/m")
        if self.f_lo > self.f_hi:
            raise ValueError(
                f"f_lo ({self.f_lo:g} Hz) is above f_hi ({self.f_hi:g} Hz): no frequency "
                "can satisfy the constraint"
            )

    @property
    def lower(self) -> np.ndarray:
        """(3,) lower bounds [kt, ks, cs], SI."""
        self.validate()
        return np.array([getattr(self, f"{name}_bounds")[0] for name in self.names], dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """(3,) upper bounds [kt, ks, cs], SI."""
        self.validate()
        return np.array([getattr(self, f"{name}_bounds")[1] for name in self.names], dtype=float)

    def unsprung_frequency(self, X: np.ndarray) -> np.ndarray:
        """(N,) unsprung natural frequency sqrt((k_s + k_t) / m_w) / 2 pi of each design, Hz."""
        X = as_design_batch(X, 3)
        return unsprung_natural_frequency(X[:, 1], X[:, 0], self.mw)

    def violation(self, X: np.ndarray) -> np.ndarray:
        """(N,) ``max(0, f_lo - f) + max(0, f - f_hi)``, Hz (0 = feasible)."""
        f = self.unsprung_frequency(X)
        return np.maximum(self.f_lo - f, 0.0) + np.maximum(f - self.f_hi, 0.0)

    def is_feasible(self, X: np.ndarray) -> np.ndarray:
        """(N,) bool: the design meets the frequency constraint (bounds are not checked)."""
        return self.violation(X) <= 0.0

    def frequency_range(self) -> tuple[float, float]:
        """(lowest, highest) unsprung natural frequency of any design in the bounds, Hz.

        f grows with k_s + k_t, so the extremes are at the (lower, lower) and (upper, upper)
        corners of the (k_t, k_s) box.
        """
        lower, upper = self.lower, self.upper
        low = unsprung_natural_frequency(lower[1], lower[0], self.mw)
        high = unsprung_natural_frequency(upper[1], upper[0], self.mw)
        return float(low), float(high)

    def constraint_satisfiable(self) -> bool:
        """Whether any design within the bounds meets ``f_lo <= f <= f_hi``."""
        self.validate()
        low, high = self.frequency_range()
        return low <= self.f_hi and high >= self.f_lo

    def batch_evaluator(self) -> Callable[[np.ndarray], Evaluation]:
        """``evaluate`` with the current settings validated and frozen (what a run uses).

        Reading param values costs microseconds each; a run evaluates thousands of batches,
        so it takes this snapshot once. Changing the problem later does not affect it.
        """
        self.validate()
        mb, mw, f_lo, f_hi = float(self.mb), float(self.mw), float(self.f_lo), float(self.f_hi)
        objective = self.objective
        if objective == "max_dtl_bump":
            bump = BumpValues.of(self.bump)

            def objective_values(X: np.ndarray) -> np.ndarray:
                return max_abs_dtl(X, bump, mb=mb, mw=mw)

        elif objective in ("rms_dtl_random", "rms_ba_random"):
            grid = RandomRoadGrid(self.road, self.n_freq)
            key = "dtl" if objective == "rms_dtl_random" else "ba"

            def objective_values(X: np.ndarray) -> np.ndarray:
                return grid.rms(X, mb, mw)[key]

        else:
            values = objective_evaluator(
                (objective,), bump=self.bump, road=self.road, mb=mb, mw=mw, n_freq=self.n_freq
            )

            def objective_values(X: np.ndarray) -> np.ndarray:
                return values(X)[:, 0]

        def evaluate(X: np.ndarray) -> Evaluation:
            X = as_design_batch(X, 3)
            frequency = unsprung_natural_frequency(X[:, 1], X[:, 0], mw)
            violation = np.maximum(f_lo - frequency, 0.0) + np.maximum(frequency - f_hi, 0.0)
            return Evaluation.from_values(objective_values(X), violation)

        return evaluate

    @property
    def objective_names(self) -> tuple[str, ...]:
        """The multi-objective names: ``objectives``, or ``(objective,)`` when it is empty."""
        return tuple(self.objectives) or (self.objective,)

    def objectives_evaluator(self) -> Callable[[np.ndarray], MultiEvaluation]:
        """``evaluate_objectives`` with the settings frozen (what a multi-objective run uses)."""
        self.validate()
        mw, f_lo, f_hi = float(self.mw), float(self.f_lo), float(self.f_hi)
        names = self.objective_names
        values = objective_evaluator(
            names, bump=self.bump, road=self.road, mb=self.mb, mw=mw, n_freq=self.n_freq
        )

        def evaluate(X: np.ndarray) -> MultiEvaluation:
            X = as_design_batch(X, 3)
            frequency = unsprung_natural_frequency(X[:, 1], X[:, 0], mw)
            violation = np.maximum(f_lo - frequency, 0.0) + np.maximum(frequency - f_hi, 0.0)
            return MultiEvaluation.from_values(names, values(X), violation)

        return evaluate

    def evaluate_objectives(self, X: np.ndarray) -> MultiEvaluation:
        """(N, m) values of ``objective_names`` and the violations of a batch ``X`` (N, 3)."""
        return self.objectives_evaluator()(X)

    def objective_values(self, X: np.ndarray) -> np.ndarray:
        """(N,) objective of each design (N, or m/s^2 for 'rms_ba_random')."""
        return self.evaluate(X).objective

    def evaluate(self, X: np.ndarray) -> Evaluation:
        """Objective values and constraint violations of a batch ``X`` (N, 3) of [kt, ks, cs]."""
        return self.batch_evaluator()(X)

    @classmethod
    def from_description(cls, described: dict[str, Any]) -> SuspensionProblem:
        """The problem :meth:`describe` described (e.g. a result's ``settings["problem"]``);
        ``describe()`` of the new problem equals ``described``. KeyError, TypeError or
        ValueError for another kind of description."""
        if described.get("type") != "SuspensionProblem":
            raise ValueError(f"not a SuspensionProblem description: {described.get('type')!r}")
        return cls(
            objective=described["objective"], objectives=list(described["objectives"]),
            kt_bounds=tuple(described["kt_bounds"]), ks_bounds=tuple(described["ks_bounds"]),
            cs_bounds=tuple(described["cs_bounds"]), mb=described["mb"], mw=described["mw"],
            f_lo=described["f_lo"], f_hi=described["f_hi"], bump=Bump(**described["bump"]),
            road=RandomRoad(**described["road"]), n_freq=described["n_freq"],
        )

    def describe(self) -> dict[str, Any]:
        """JSON-ready description, recorded in a result's settings (read back by
        :meth:`from_description`)."""
        return {
            "type": "SuspensionProblem",
            "objective": self.objective,
            "objectives": list(self.objectives),
            "bounds_reading": self.bounds_reading,
            "kt_bounds": list(self.kt_bounds),
            "ks_bounds": list(self.ks_bounds),
            "cs_bounds": list(self.cs_bounds),
            "mb": self.mb,
            "mw": self.mw,
            "f_lo": self.f_lo,
            "f_hi": self.f_hi,
            "bump": {
                key: getattr(self.bump, key) for key in ("half_height", "length", "speed", "start")
            },
            "road": {key: getattr(self.road, key) for key in ("G", "n", "speed", "f_min", "f_max")},
            "n_freq": self.n_freq,
        }
