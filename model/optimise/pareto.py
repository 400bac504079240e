"""Multi-objective optimisation: pymoo's NSGA-II on this package's steppable optimiser contract.

:class:`NSGA2` (a :class:`ParetoOptimizer`) runs pymoo's NSGA-II (Deb et al. 2002) through
its ask-and-tell interface: pymoo proposes each generation, *this* loop evaluates it with the
problem's own batch evaluator (``problem.objectives_evaluator()``, in chunks, checking the
stop flag between chunks so a stop takes effect within about ``chunk_seconds`` of work) and
tells pymoo the objective vectors ``F`` and the constraint ``G = violation`` (pymoo's
constraint domination: a feasible design beats an infeasible one, of two infeasible ones the
smaller violation wins - the single-objective optimisers' feasibility rules).

Like :class:`~model.optimise.optimizer.Optimizer`: ``run(problem)`` is an iterator yielding one
:class:`ParetoProgress` per generation, ``optimize(problem, callback)`` runs to the end
(``callback(progress)`` returning True stops), ``stop()`` is thread-safe, ``seed`` is an int
>= 0, a ``numpy.random.Generator`` or None (recorded). Generation 0 is the initial random
population (evaluated in the first step, not yielded); a run of G generations evaluates about
``population_size * (G + 1)`` designs (pymoo may propose fewer when it drops duplicates).

The front
---------
The reported front is the non-dominated set of *every feasible design evaluated* in the run
(an archive, not only the population: NSGA-II's crowding truncation can drop front members),
so the hypervolume never decreases from one generation to the next. Before any feasible
design is found it is the single least-violating design.

Hypervolume and its fixed reference point
-----------------------------------------
At the start of a run (its first step, in stoppable chunks) the first ``reference_designs``
(default 1024) points of an unscrambled Sobol sequence over the bounds are evaluated (not
counted in ``n_evaluations``); of their feasible designs (all, if fewer
than 2 m are feasible) the per-objective minimum is the *ideal* and the maximum the *nadir*.
The reference point is ``nadir + 0.1 (nadir - ideal)``. The hypervolume (pymoo's ``HV``
indicator's backend, ``moocore.hypervolume``) is computed on the objectives normalised as
``(F - ideal) / (reference - ideal)`` against the point (1, ..., 1): the volume the front
dominates below the reference point, in units of the box [ideal, reference] (dimensionless;
above 1 when the front reaches beyond the reference set's ideal). Both points depend only on
the problem, so they are constant over a run and equal for every seed. For the default
problem (swapped bounds, a = 0.035 m) the reference point is 19.37 kN, 6.936 m/s^2, 39.31 mm.
"""

from __future__ import annotations

import threading
import time
import warnings
from typing import Any, ClassVar

import numpy as np
import param

from .front import ParetoFront, non_dominated
from .optimizer import MAX_ITERATIONS, RunControl, Seed
from .pareto_result import HypervolumeReference, ParetoProgress, ParetoResult
from .problem import as_design_batch, check_bounds
from .run import STOP_REASONS, generator_from_seed

MAX_PARETO_POPULATION = 3_000
"""Largest NSGA-II population. Rank-and-crowding survival sorts parents and offspring
pairwise, so a generation's time and memory grow with the square of the population; measured
(2 cores): 1,000 / 2,000 / 3,000 / 5,000 / 20,000 members took 0.08 / 0.17 / 0.33 / 0.8-1.2 /
~15 s per generation and +23 / +77 / +188 / +435 / +6,600 MB. A run stops between
generations, so 3,000 keeps Stop within about 0.3 s and a run within the 512 MB budget;
20,000 x 2 generations took 47 s and 6.9 GB."""

MAX_REFERENCE_DESIGNS = 100_000
"""Most Sobol points for the hypervolume reference (one batch of evaluations at the start)."""

__all__ = ["NSGA2", "ParetoOptimizer", "ParetoProgress", "ParetoResult", "ParetoRun",
           "HypervolumeReference"]



class _Stopped(Exception):
    """Raised between evaluation chunks when a stop was requested."""


class ParetoRun:
    """One run of a :class:`ParetoOptimizer`, one generation per ``next()``."""

    def __init__(self, optimizer: ParetoOptimizer, problem: Any) -> None:
        self.names = tuple(problem.names)
        self.lower = np.asarray(problem.lower, dtype=float)
        self.upper = np.asarray(problem.upper, dtype=float)
        check_bounds(self.names, self.lower, self.upper)
        self.objectives = tuple(problem.objective_names)
        rng, seed_record = generator_from_seed(optimizer.seed)
        settings = optimizer.settings(seed_record)
        describe = getattr(problem, "describe", None)
        if callable(describe):
            settings["problem"] = describe()
        settings["objectives"] = list(self.objectives)
        self.optimizer = optimizer
        self.problem = problem
        self.settings = settings
        self.max_iterations = int(optimizer.n_generations)
        self._chunk_seconds = float(optimizer.chunk_seconds)
        self._evaluate = problem.objectives_evaluator()
        self._algorithm = optimizer._make_algorithm(len(self.names), len(self.objectives), rng)
        self._stop_event = threading.Event()
        self._stop_reason: str | None = None
        self._chunk = 8  # grows to about chunk_seconds of work after the first chunk
        self.iteration = 0
        self.n_evaluations = 0
        self._started = time.perf_counter()
        self._begun = False
        self._reference_count = int(optimizer.reference_designs)
        self.hv_reference: HypervolumeReference | None = None
        self._archive_X = np.empty((0, len(self.names)))
        self._archive_F = np.empty((0, len(self.objectives)))
        self._archive_violation = np.empty(0)
        self.history: dict[str, list] = {key: [] for key in
                                         ("iteration", "n_evaluations", "hypervolume",
                                          "front_size", "n_feasible")}
        self._progress: ParetoProgress | None = None
        optimizer._register(self)

    # ------------------------------------------------------------------ evaluation

    def _to_si(self, U: np.ndarray) -> np.ndarray:
        return self.lower + np.asarray(U, dtype=float) * (self.upper - self.lower)

    def _reference(self) -> HypervolumeReference:
        from scipy.stats import qmc

        with warnings.catch_warnings():  # a count that is not a power of 2 is fine here
            warnings.simplefilter("ignore", UserWarning)
            U = qmc.Sobol(len(self.names), scramble=False).random(self._reference_count)
        F, violation = self._evaluate_chunked(self._to_si(U))
        return HypervolumeReference.from_objectives(F, violation <= 0.0)

    def _evaluate_chunked(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F, violation) of X in chunks of about ``chunk_seconds`` of work each; raises
        _Stopped between chunks once a stop was requested."""
        X = as_design_batch(X, len(self.names))
        F = np.empty((X.shape[0], len(self.objectives)))
        violation = np.empty(X.shape[0])
        start = 0
        while start < X.shape[0]:
            if self._stop_event.is_set():
                raise _Stopped
            stop = min(X.shape[0], start + self._chunk)
            began = time.perf_counter()
            evaluation = self._evaluate(X[start:stop])
            seconds = time.perf_counter() - began
            F[start:stop] = evaluation.objectives
            violation[start:stop] = evaluation.violation
            rate = (stop - start) / max(seconds, 1e-6)
            self._chunk = int(min(max(rate * self._chunk_seconds, 1), 65536))
            start = stop
        return F, violation

    def _generation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from pymoo.core.evaluator import Evaluator
        from pymoo.problems.static import StaticProblem

        algorithm = self._algorithm
        population = algorithm.ask()
        U = np.clip(population.get("X"), 0.0, 1.0)
        X = self._to_si(U)
        F, violation = self._evaluate_chunked(X)
        F_guided = np.where(np.isfinite(F), F, 1e300)  # a non-finite design ranks last
        static = StaticProblem(algorithm.problem, F=F_guided, G=violation[:, None])
        Evaluator().eval(static, population)
        algorithm.tell(infills=population)
        self.n_evaluations += X.shape[0]
        self._update_archive(X, F, violation)
        return X, F, violation

    def _update_archive(self, X: np.ndarray, F: np.ndarray, violation: np.ndarray) -> None:
        usable = np.isfinite(F).all(axis=1)
        feasible = usable & (violation <= 0.0)
        if feasible.any():
            if self._archive_violation.size and self._archive_violation.max() > 0.0:
                self._archive_X = self._archive_X[:0]
                self._archive_F = self._archive_F[:0]
                self._archive_violation = self._archive_violation[:0]
            X_all = np.vstack([self._archive_X, X[feasible]])
            F_all = np.vstack([self._archive_F, F[feasible]])
            v_all = np.concatenate([self._archive_violation, violation[feasible]])
            keep = non_dominated(F_all)
            self._archive_X, self._archive_F = X_all[keep], F_all[keep]
            self._archive_violation = v_all[keep]
        elif not self._archive_violation.size or self._archive_violation.max() > 0.0:
            candidates = np.flatnonzero(usable) if usable.any() else np.arange(len(violation))
            if candidates.size:
                i = candidates[np.argmin(violation[candidates])]
                if not self._archive_violation.size or violation[i] < self._archive_violation[0]:
                    self._archive_X, self._archive_F = X[i:i + 1].copy(), F[i:i + 1].copy()
                    self._archive_violation = violation[i:i + 1].copy()

    def front(self) -> ParetoFront:
        """The non-dominated set of the feasible designs evaluated so far."""
        return ParetoFront(self.names, self.objectives, self._archive_X, self._archive_F,
                           self._archive_violation, self._archive_violation <= 0.0)

    def _hypervolume(self) -> float:
        if (self.hv_reference is None or not self._archive_violation.size
                or self._archive_violation.max() > 0.0):
            return 0.0
        return self.hv_reference.hypervolume(self._archive_F)

    def _record(self, X: np.ndarray, F: np.ndarray, violation: np.ndarray) -> None:
        hypervolume = self._hypervolume()
        history = self.history
        history["iteration"].append(self.iteration)
        history["n_evaluations"].append(self.n_evaluations)
        history["hypervolume"].append(hypervolume)
        history["front_size"].append(int(self._archive_violation.size))
        history["n_feasible"].append(int((violation <= 0.0).sum()))
        self._progress = ParetoProgress(
            iteration=self.iteration, n_evaluations=self.n_evaluations, front=self.front(),
            hypervolume=hypervolume, positions=X, values=F, violations=violation,
            feasible=violation <= 0.0, elapsed=self.elapsed,
        )

    # ------------------------------------------------------------------ stepping

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self._started

    def __iter__(self) -> ParetoRun:
        return self

    def __next__(self) -> ParetoProgress:
        if not self.advance():
            raise StopIteration
        return self._progress

    @property
    def progress(self) -> ParetoProgress | None:
        return self._progress

    def advance(self) -> bool:
        """Run one generation; False (and the run finished) if there is none to run."""
        if self._stop_reason is not None:
            return False
        if self._stop_event.is_set():
            self.finish("stopped")
            return False
        if self.iteration >= self.max_iterations:
            self.finish("max_iterations")
            return False
        try:
            if not self._begun:
                self._begun = True
                self._started = time.perf_counter()
                self.hv_reference = self._reference()
                self._record(*self._generation())  # generation 0: the initial population
            X, F, violation = self._generation()
        except _Stopped:
            self.finish("stopped")
            return False
        except BaseException:
            self.finish("stopped")
            raise
        self.iteration += 1
        self._record(X, F, violation)
        return True

    @property
    def finished(self) -> bool:
        return self._stop_reason is not None

    @property
    def stop_reason(self) -> str:
        return self._stop_reason or "running"

    def stop(self) -> None:
        """Thread-safe: the run ends before its next chunk of evaluations."""
        self._stop_event.set()

    def finish(self, reason: str) -> None:
        if self._stop_reason is not None:
            return
        if reason not in STOP_REASONS:
            raise ValueError(f"stop reason must be one of {STOP_REASONS}, not {reason!r}")
        self._stop_reason = reason
        self.optimizer._unregister(self)

    def result(self) -> ParetoResult:
        return ParetoResult(
            front=self.front(), hypervolume=self._hypervolume(), hv_reference=self.hv_reference,
            n_evaluations=int(self.n_evaluations), iterations=int(self.iteration),
            history={key: list(values) for key, values in self.history.items()},
            elapsed=float(self.elapsed), stop_reason=self.stop_reason, settings=self.settings,
            algorithm=self.optimizer.algorithm,
        )


class ParetoOptimizer(RunControl, param.Parameterized):
    """Run machinery of the multi-objective optimisers (abstract; see :class:`NSGA2`).

    A problem needs ``names``, ``lower``, ``upper``, ``objective_names`` and
    ``objectives_evaluator()`` -> a function X (N, d) -> an evaluation with ``objectives``
    (N, m), ``violation`` (N,) and ``feasible`` (N,), as
    :class:`~model.optimise.problem.SuspensionProblem` has.
    """

    __abstract = True

    algorithm: ClassVar[str] = "pareto"

    seed = Seed(
        default=None,
        doc="Random seed: an int 0..2^128 - 1, a numpy.random.Generator (used as is; its state is "
        "recorded), or None (a fresh seed is drawn and recorded in the result's settings).",
    )
    n_generations = param.Integer(
        default=200, bounds=(1, MAX_ITERATIONS), softbounds=(10, 1000),
        doc=f"Generations after the first (at most {MAX_ITERATIONS:,}, as any run).",
    )
    reference_designs = param.Integer(
        default=1024, bounds=(2, MAX_REFERENCE_DESIGNS), softbounds=(64, 4096),
        doc="Sobol points over the bounds whose feasible objectives fix the hypervolume's "
        f"ideal and reference points (evaluated once at the start, not counted; at most "
        f"{MAX_REFERENCE_DESIGNS:,}).",
    )
    chunk_seconds = param.Number(
        default=0.05, bounds=(0.001, 1.0), softbounds=(0.01, 0.1),
        doc="Work per evaluation chunk, s: the stop flag is checked between chunks.",
    )

    def iteration_budget(self) -> int:
        return int(self.n_generations)

    def _make_algorithm(self, n_var: int, n_obj: int, rng: np.random.Generator):
        raise NotImplementedError

    def run(self, problem: Any) -> ParetoRun:
        """A steppable run: iterate it for one :class:`ParetoProgress` per generation."""
        return ParetoRun(self, problem)


class NSGA2(ParetoOptimizer):
    """pymoo's NSGA-II (Deb et al. 2002): random initial population, binary tournament,
    SBX crossover (eta 15, p 0.9) and polynomial mutation (eta 20) - pymoo's defaults -
    rank-and-crowding survival, duplicates eliminated; in normalised coordinates
    ``u = (x - lower) / (upper - lower)`` (SBX and polynomial mutation scale with the bounds,
    so this only keeps the numbers well scaled)."""

    algorithm = "nsga2"

    population_size = param.Integer(
        default=100, bounds=(4, MAX_PARETO_POPULATION), softbounds=(20, 500),
        doc=f"Population size (and offspring per generation), 4..{MAX_PARETO_POPULATION:,} "
        "(the survival's sorting grows with its square).",
    )

    def _make_algorithm(self, n_var: int, n_obj: int, rng: np.random.Generator):
        from pymoo.algorithms.moo.nsga2 import NSGA2 as PymooNSGA2
        from pymoo.core.problem import Problem
        from pymoo.core.termination import NoTermination

        problem = Problem(n_var=n_var, n_obj=n_obj, n_ieq_constr=1, xl=0.0, xu=1.0)
        algorithm = PymooNSGA2(pop_size=int(self.population_size), eliminate_duplicates=True,
                               seed=rng)
        algorithm.setup(problem, termination=NoTermination())
        return algorithm
