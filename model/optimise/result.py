"""Progress records and the one result type of every optimiser.

* :class:`Progress` - the immutable record an optimiser hands to its callback (and yields from
  its ``run()`` iterator) after every iteration.
* :class:`OptimizationResult` - what every optimiser returns, with a lossless JSON round trip.

The run that makes them is :mod:`model.optimise.run`; the optimisers' base class is
:mod:`model.optimise.optimizer`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["OptimizationResult", "Progress"]


def _readonly(array: Any, dtype: Any = float) -> np.ndarray:
    array = np.array(array, dtype=dtype, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Progress:
    """State of a run after one iteration (immutable; arrays are read-only copies).

    ``best_x`` (dict, SI), ``best_fun`` (objective unit) and ``best_violation`` describe the
    best design evaluated so far (Deb's rules). ``positions`` (N, d) SI, ``values`` (N,),
    ``violations`` (N,) and ``feasible`` (N,) describe the current swarm or population;
    ``mean_feasible`` is the mean objective of its feasible members (NaN if none).
    ``elapsed`` is in s since the run started.
    """

    iteration: int
    n_evaluations: int
    best_x: dict[str, float]
    best_fun: float
    best_violation: float
    positions: np.ndarray
    values: np.ndarray
    feasible: np.ndarray
    mean_feasible: float
    elapsed: float
    violations: np.ndarray = field(default_factory=lambda: _readonly([]))

    def __post_init__(self) -> None:
        object.__setattr__(self, "best_x", dict(self.best_x))
        object.__setattr__(self, "positions", _readonly(self.positions))
        object.__setattr__(self, "values", _readonly(self.values))
        object.__setattr__(self, "feasible", _readonly(self.feasible, dtype=bool))
        object.__setattr__(self, "violations", _readonly(self.violations))

    @property
    def best_feasible(self) -> bool:
        """Whether the best design so far meets the constraint."""
        return self.best_violation <= 0.0


def _to_jsonable(value: Any) -> Any:
    """Numpy to lists, non-finite floats to None (strict JSON), recursively."""
    if isinstance(value, dict):
        return {str(key): _to_jsonable(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_to_jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return _to_jsonable(value.tolist())
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def _float_or_nan(value: Any) -> float:
    return math.nan if value is None else float(value)


def _float_array(values: Any) -> np.ndarray:
    return _readonly([_float_or_nan(value) for value in values])


def _snapshot_from_dict(snapshot: dict) -> dict:
    positions = [[_float_or_nan(value) for value in row] for row in snapshot["positions"]]
    out = {
        "iteration": int(snapshot["iteration"]),
        "positions": _readonly(positions),
        "values": _float_array(snapshot["values"]),
        "violations": _float_array(snapshot.get("violations", [])),
        "feasible": _readonly(snapshot["feasible"], dtype=bool),
    }
    if "best_x" in snapshot:  # files written before the best was recorded have none
        out["best_x"] = _float_array(snapshot["best_x"])
        out["best_fun"] = _float_or_nan(snapshot.get("best_fun"))
    return out


class JsonRoundTrip:
    """``to_json``/``from_json`` for a result with ``to_dict``/``from_dict`` (strict JSON:
    ``NaN`` never appears)."""

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str):
        return cls.from_dict(json.loads(text))


@dataclass(frozen=True, eq=False)
class OptimizationResult(JsonRoundTrip):
    """The outcome of one optimisation run, whatever the algorithm.

    ``x`` is the best design as a dict keyed by the problem's variable names (SI; for the
    suspension problem ``{"kt", "ks", "cs"}``), ``fun`` its objective (SI, N for max |DTL|),
    ``violation`` its constraint violation (Hz for the suspension problem) and ``feasible``
    ``violation == 0``. ``history`` holds lists per iteration (``iteration``,
    ``n_evaluations``, ``best``, ``best_violation``, ``mean_feasible``) and ``snapshots``
    (dicts with ``iteration``, ``positions`` (N, d), ``values``, ``violations``, ``feasible``,
    and the best design so far, ``best_x`` (d,) and ``best_fun``; results saved before these
    two were recorded read back without them) at iteration 0, every ``snapshot_stride``
    iterations, and the last one. ``settings`` holds every setting of the optimiser, the
    seed (``seed`` is an int, or a dict with the Generator's bit-generator state) and the
    problem's description. ``elapsed`` is in s.
    """

    x: dict[str, float]
    fun: float
    violation: float
    feasible: bool
    n_evaluations: int
    iterations: int
    history: dict[str, Any]
    elapsed: float
    stop_reason: str
    settings: dict[str, Any]
    algorithm: str

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.x)

    @property
    def x_array(self) -> np.ndarray:
        """The best design as a (d,) array in the order of ``names``."""
        return np.array(list(self.x.values()), dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (lists instead of arrays, None for NaN/inf)."""
        return _to_jsonable(
            {
                "algorithm": self.algorithm,
                "x": self.x,
                "fun": self.fun,
                "violation": self.violation,
                "feasible": self.feasible,
                "n_evaluations": self.n_evaluations,
                "iterations": self.iterations,
                "elapsed": self.elapsed,
                "stop_reason": self.stop_reason,
                "settings": self.settings,
                "history": self.history,
            }
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OptimizationResult:
        """Inverse of :meth:`to_dict` (None floats come back as NaN)."""
        history = dict(data["history"])
        for key, values in history.items():
            if key == "snapshots":
                history[key] = [_snapshot_from_dict(snapshot) for snapshot in values]
            elif key in ("iteration", "n_evaluations"):
                history[key] = [int(value) for value in values]
            elif isinstance(values, list):
                history[key] = [_float_or_nan(value) for value in values]
        return cls(
            x={name: _float_or_nan(value) for name, value in data["x"].items()},
            fun=_float_or_nan(data["fun"]),
            violation=_float_or_nan(data["violation"]),
            feasible=bool(data["feasible"]),
            n_evaluations=int(data["n_evaluations"]),
            iterations=int(data["iterations"]),
            history=history,
            elapsed=float(data["elapsed"]),
            stop_reason=str(data["stop_reason"]),
            settings=dict(data["settings"]),
            algorithm=str(data["algorithm"]),
        )
