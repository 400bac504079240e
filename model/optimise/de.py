"""scipy's differential evolution behind the optimisers' common interface (a cross-check).

``scipy.optimize.differential_evolution`` runs with ``vectorized=True`` (one batch call of the
problem per generation, ``updating="deferred"``), ``workers=1`` and our Generator as ``rng``.
The initial population (``population_size`` members, Latin hypercube) is drawn from the same
Generator and passed as ``init``, so the population size is exact rather than scipy's
multiple of the dimension. Constraints: ``"feasibility"`` passes the violation as a
``NonlinearConstraint`` (scipy applies Lampinen's rules, equivalent to Deb's);
``"penalty"`` minimises ``objective + penalty_factor * violation``.

scipy's loop is blocking, so a run steps it from a helper thread in lockstep: the solver's
``callback(intermediate_result)`` records the generation, hands over, and waits until the
consumer asks for the next one (or stops the run). Every design is evaluated once: the
constraint and objective wrappers share a memo of the current generation.
"""

from __future__ import annotations

import queue
import threading
from typing import Any

import numpy as np
import param
from scipy.optimize import NonlinearConstraint, differential_evolution

from .optimizer import Optimizer
from .problem import Evaluation
from .run import RunRecorder

__all__ = ["DifferentialEvolution", "latin_hypercube"]

SCIPY_STRATEGIES = [
    "best1bin",
    "best1exp",
    "rand1bin",
    "rand1exp",
    "rand2bin",
    "rand2exp",
    "randtobest1bin",
    "randtobest1exp",
    "currenttobest1bin",
    "currenttobest1exp",
    "best2bin",
    "best2exp",
]


def latin_hypercube(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """(n, d) Latin-hypercube sample of [0, 1]^d: one point per 1/n stratum per variable."""
    strata = np.argsort(rng.random((d, n)), axis=1).T
    return (strata + rng.random((n, d))) / n


class _Lockstep:
    """Hand-over between scipy's solver thread and the run's consumer."""

    def __init__(self) -> None:
        self.to_consumer: queue.Queue = queue.Queue(maxsize=1)
        self.to_solver: queue.Queue = queue.Queue(maxsize=1)
        self.cancelled = threading.Event()

    def generation_done(self) -> bool:
        """Solver side: hand over one generation; True means stop."""
        if self.cancelled.is_set():
            return True
        self.to_consumer.put(("generation", None))
        return self.to_solver.get() == "stop"


class _Memo:
    """Evaluations of the current generation, keyed by the design rounded to 1e-12 of range.

    scipy rescales designs to and from [0, 1], which moves them by an ulp or so; the
    rounding lets those copies find the evaluation of the design they stand for.
    """

    def __init__(self, recorder: RunRecorder, lower: np.ndarray, upper: np.ndarray) -> None:
        self.recorder = recorder
        self.lower = lower
        self.span = np.where(upper > lower, upper - lower, 1.0)
        self.values: dict[bytes, tuple[float, float]] = {}

    def keys(self, X: np.ndarray) -> list[bytes]:
        grid = np.rint((X - self.lower) / self.span * 1e12).astype(np.int64)
        return [row.tobytes() for row in grid]

    def lookup(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X = np.ascontiguousarray(X, dtype=float)
        keys = self.keys(X)
        missing = [i for i, key in enumerate(keys) if key not in self.values]
        if missing:
            evaluation = self.recorder.evaluate(X[missing])
            for i, objective, violation in zip(
                missing, evaluation.objective, evaluation.violation, strict=True
            ):
                self.values[keys[i]] = (float(objective), float(violation))
        values = np.array([self.values[key] for key in keys], dtype=float).reshape(-1, 2)
        return values[:, 0], values[:, 1]

    def keep_only(self, X: np.ndarray) -> None:
        keys = set(self.keys(np.asarray(X, dtype=float)))
        self.values = {key: value for key, value in self.values.items() if key in keys}


def _as_rows(x: np.ndarray) -> np.ndarray:
    """scipy's vectorised (d, S) or single (d,) argument as (S, d) rows."""
    x = np.asarray(x, dtype=float)
    return x.T if x.ndim == 2 else x[None, :]


class DifferentialEvolution(Optimizer):
    """scipy's differential evolution with our seed, constraints, progress, stop and result."""

    algorithm = "de"

    population_size = param.Integer(
        default=45, bounds=(5, None), softbounds=(10, 300), doc="Members per generation."
    )
    n_generations = param.Integer(
        default=1000, bounds=(1, None), softbounds=(10, 3000), doc="Generations (maxiter)."
    )
    strategy = param.Selector(
        objects=SCIPY_STRATEGIES, default="best1bin", doc="scipy's mutation strategy."
    )
    mutation = param.Range(
        default=(0.5, 1.0),
        bounds=(0.0, 2.0),
        doc="Differential weight F: dithered uniformly in this range each generation "
        "(equal ends = constant F).",
    )
    recombination = param.Number(default=0.7, bounds=(0.0, 1.0), doc="Crossover probability CR.")
    tol = param.Number(
        default=0.0,
        bounds=(0.0, None),
        doc="scipy's relative convergence tolerance on the population's spread of "
        "objective values (0 = run every generation); a converged run ends as 'stall'.",
    )
    atol = param.Number(
        default=0.0, bounds=(0.0, None), doc="scipy's absolute convergence tolerance."
    )
    polish = param.Boolean(
        default=False,
        doc="Polish the best member with scipy.optimize.minimize at the end (its "
        "evaluations are counted).",
    )

    def iteration_budget(self) -> int:
        return self.n_generations

    def _solve(self, problem: Any, rng: np.random.Generator, recorder, lockstep, outcome):
        lower = np.asarray(problem.lower, dtype=float)
        upper = np.asarray(problem.upper, dtype=float)
        memo = _Memo(recorder, lower, upper)
        penalised = self.constraint_handling == "penalty"
        penalty_factor = self.penalty_factor

        def objective(x: np.ndarray) -> np.ndarray:
            values, violations = memo.lookup(_as_rows(x))
            return values + penalty_factor * violations if penalised else values

        def violation(x: np.ndarray) -> np.ndarray:
            violations = memo.lookup(_as_rows(x))[1]
            return violations if np.ndim(x) == 1 else violations[None, :]

        def callback(intermediate_result) -> bool:
            population = np.asarray(intermediate_result.population, dtype=float)
            values, violations = memo.lookup(population)
            memo.keep_only(population)
            recorder.end_iteration(population, Evaluation.from_values(values, violations))
            return lockstep.generation_done()

        low, high = self.mutation
        init = lower + latin_hypercube(self.population_size, lower.shape[0], rng) * (upper - lower)
        fixed = lower == upper
        try:
            initial_values, initial_violations = memo.lookup(init)
            recorder.start(init, Evaluation.from_values(initial_values, initial_violations))
            if np.any(fixed):
                raise ValueError(
                    "scipy's differential_evolution cannot fix a variable (lower == upper): "
                    + ", ".join(np.asarray(problem.names)[fixed])
                )
            solution = differential_evolution(
                objective,
                bounds=list(zip(lower, upper, strict=True)),
                strategy=self.strategy,
                maxiter=self.n_generations,
                init=init,
                mutation=low if low == high else (low, high),
                recombination=self.recombination,
                tol=self.tol,
                atol=self.atol,
                rng=rng,
                callback=callback,
                polish=self.polish,
                updating="deferred",
                workers=1,
                vectorized=True,
                constraints=() if penalised else (NonlinearConstraint(violation, -np.inf, 0.0),),
            )
            # Ended on its own before the last generation: scipy's tol criterion held.
            outcome["converged"] = (
                recorder.iteration < self.n_generations and not lockstep.cancelled.is_set()
            )
            outcome["message"] = str(solution.message)
        except BaseException as error:  # handed to the consumer thread
            outcome["error"] = error
        finally:
            lockstep.to_consumer.put(("finished", None))

    def _search(self, problem: Any, rng: np.random.Generator, recorder: RunRecorder):
        lockstep = _Lockstep()
        outcome: dict[str, Any] = {}
        solver = threading.Thread(
            target=self._solve,
            args=(problem, rng, recorder, lockstep, outcome),
            name="differential-evolution",
            daemon=True,
        )
        solver.start()
        waiting = False
        try:
            while True:
                kind, _ = lockstep.to_consumer.get()
                if kind == "finished":
                    if "error" in outcome:
                        raise outcome["error"]
                    return "stall" if outcome.get("converged") else "max_iterations"
                waiting = True
                yield
                waiting = False
                lockstep.to_solver.put("go")
        finally:
            lockstep.cancelled.set()
            if waiting:
                lockstep.to_solver.put("stop")
            while solver.is_alive():
                try:
                    kind, _ = lockstep.to_consumer.get(timeout=0.05)
                except queue.Empty:
                    continue
                if kind == "finished":
                    break
                lockstep.to_solver.put("stop")
            solver.join()
