"""The run machinery every optimiser shares: the seed's generator, the ranking of designs,
the recorder of one run (evaluations, best design, history, snapshots) and the steppable
:class:`Run`.

Constraint handling (shared by every optimiser)
-----------------------------------------------
``"feasibility"`` (Deb's rules): a feasible design beats an infeasible one; of two feasible
designs the smaller objective wins; of two infeasible designs the smaller violation wins.
Equivalently designs are ordered lexicographically by (violation, objective).
``"penalty"``: designs are ordered by ``objective + penalty_factor * violation``.

Whatever guides the search, the reported best design (``Progress.best_x``,
``OptimizationResult.x``) is the best of *every* design evaluated under Deb's rules, so a
feasible design, once seen, is never replaced by an infeasible one, and ``feasible`` is
``violation == 0`` of that design: an infeasible design is never reported as feasible.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from .problem import Evaluation, as_design_batch, check_bounds
from .result import OptimizationResult, Progress, _readonly

if TYPE_CHECKING:
    from .optimizer import Optimizer

__all__ = [
    "STOP_REASONS",
    "Run",
    "generator_from_seed",
    "ranking_keys",
]

#: Why a finished run ended. A run whose result is taken before it ends says "running".
STOP_REASONS = ("max_iterations", "stall", "callback", "stopped", "time_limit")

EVALUATION_CHUNK = 4096
"""Designs evaluated between two looks at the stop flag and the clock. The compiled objective
does about 150,000-300,000 designs/s on one core, so a chunk is 15-30 ms of work: ``stop()``
and the time limit reach a run within one chunk, even inside one huge iteration."""

SNAPSHOT_BUDGET = 1_000_000
"""Most population members kept over all snapshots of one run (about 41 B each, so 41 MB).
When a run would exceed it, every other snapshot is dropped (the first and the newest kept)
and the snapshot stride doubles: a long or wide run keeps fewer, evenly spaced snapshots."""


MAX_RUN_MEMORY = 512_000_000
"""Bytes one run may keep (``Optimizer.memory_estimate``, checked before it starts). Within
the caps (``MAX_POPULATION``, ``MAX_ITERATIONS``, ``SNAPSHOT_BUDGET``) a run stays near 250 MB
at most; the check is what a new optimiser or a raised cap would meet first."""


class RunInterrupted(Exception):
    """Raised inside an iteration when the run was stopped or ran out of time (internal)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def _design_dict(names: tuple[str, ...], x: np.ndarray) -> dict[str, float]:
    return {name: float(value) for name, value in zip(names, x, strict=True)}


def _mean_feasible(values: np.ndarray, feasible: np.ndarray) -> float:
    selected = values[feasible]
    return float(np.add.reduce(selected)) / selected.size if selected.size else math.nan


def generator_from_seed(seed: Any) -> tuple[np.random.Generator, Any]:
    """A Generator for ``seed`` and what to record so the run can be repeated.

    ``None`` draws a fresh 128-bit seed from the OS (recorded as that int); an int >= 0 is
    recorded as is; a Generator is used as is and its bit generator's state at the start of
    the run is recorded (``{"generator": name, "state": ...}``).
    """
    if isinstance(seed, np.random.Generator):
        state = seed.bit_generator.state
        return seed, {"generator": type(seed.bit_generator).__name__, "state": state}
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, a numpy Generator or None, not {seed!r}")
    return np.random.default_rng(int(seed)), int(seed)


def ranking_keys(
    evaluation: Evaluation, constraint_handling: str, penalty_factor: float
) -> tuple[np.ndarray, np.ndarray]:
    """(primary, secondary) keys: smaller is better, lexicographically.

    ``"feasibility"``: (violation, objective) = Deb's rules. ``"penalty"``:
    (objective + penalty_factor * violation, 0).
    """
    if constraint_handling == "feasibility":
        return evaluation.violation, evaluation.objective
    if constraint_handling == "penalty":
        penalised = evaluation.objective + penalty_factor * evaluation.violation
        return penalised, np.zeros_like(penalised)
    raise ValueError(f"unknown constraint handling {constraint_handling!r}")


def is_better(
    primary: np.ndarray, secondary: np.ndarray, ref_primary: np.ndarray, ref_secondary: np.ndarray
) -> np.ndarray:
    """Elementwise: is (primary, secondary) lexicographically smaller than the reference?"""
    return (primary < ref_primary) | ((primary == ref_primary) & (secondary < ref_secondary))


def best_index(primary: np.ndarray, secondary: np.ndarray) -> int:
    """Index of the lexicographically smallest (primary, secondary) pair (first on ties)."""
    return int(np.lexsort((secondary, primary))[0])


class RunRecorder:
    """Counts evaluations, keeps the best design (Deb's rules) and the history of one run."""

    def __init__(
        self,
        problem: Any,
        *,
        algorithm: str,
        settings: dict[str, Any],
        history_stride: int,
        ftol: float,
        stall_iterations: int,
        early_snapshots: int = 0,
    ) -> None:
        self.problem = problem
        self.names = tuple(problem.names)
        self.algorithm = algorithm
        self.settings = settings
        self.history_stride = int(history_stride)
        self.early_snapshots = int(early_snapshots)
        self.ftol = float(ftol)
        self.stall_iterations = int(stall_iterations)
        self.n_evaluations = 0
        self.iteration = 0
        self.best_x = np.full(len(self.names), math.nan)
        self.best_fun = math.inf
        self.best_violation = math.inf
        self.history: dict[str, list] = {
            "iteration": [],
            "n_evaluations": [],
            "best": [],
            "best_violation": [],
            "mean_feasible": [],
            "snapshots": [],
        }
        self._latest: tuple | None = None
        self._progress: Progress | None = None
        batch_evaluator = getattr(problem, "batch_evaluator", None)
        self._evaluate = batch_evaluator() if callable(batch_evaluator) else problem.evaluate
        self._started = time.perf_counter()
        self._reference = (math.inf, math.inf)
        self._last_improvement = 0
        self._snapshot_members = 0
        self.stop_event: threading.Event | None = None
        self.time_limit: float | None = None

    def check_interrupt(self) -> None:
        """Raise :class:`RunInterrupted` if the run was stopped or its time limit is spent."""
        if self.stop_event is not None and self.stop_event.is_set():
            raise RunInterrupted("stopped")
        if self.time_limit is not None and self.elapsed >= self.time_limit:
            raise RunInterrupted("time_limit")

    def restart_clock(self) -> None:
        self._started = time.perf_counter()

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self._started

    def evaluate(self, X: np.ndarray) -> Evaluation:
        """Evaluate a batch (counted), with NaN objectives read as +inf; update the best."""
        X = as_design_batch(X, len(self.names))
        self.check_interrupt()
        if X.shape[0] <= EVALUATION_CHUNK:
            evaluation = self._evaluate(X)
        else:  # in chunks, looking at the stop flag and the clock between them
            parts = []
            for start in range(0, X.shape[0], EVALUATION_CHUNK):
                if start:
                    self.check_interrupt()
                parts.append(self._evaluate(X[start : start + EVALUATION_CHUNK]))
            evaluation = Evaluation(
                objective=np.concatenate([part.objective for part in parts]),
                violation=np.concatenate([part.violation for part in parts]),
                feasible=np.concatenate([part.feasible for part in parts]),
            )
        if len(evaluation) != X.shape[0]:
            raise ValueError(
                f"the problem returned {len(evaluation)} values for {X.shape[0]} designs"
            )
        self.n_evaluations += X.shape[0]
        if np.any(np.isnan(evaluation.objective)):
            evaluation = Evaluation(
                objective=np.where(np.isnan(evaluation.objective), np.inf, evaluation.objective),
                violation=evaluation.violation,
                feasible=evaluation.feasible,
            )
        self.observe(X, evaluation)
        return evaluation

    def observe(self, X: np.ndarray, evaluation: Evaluation) -> None:
        """Keep the best of the designs seen so far under Deb's rules."""
        if len(evaluation) == 0:
            return
        i = best_index(evaluation.violation, evaluation.objective)
        violation, objective = float(evaluation.violation[i]), float(evaluation.objective[i])
        if (violation, objective) < (self.best_violation, self.best_fun) or math.isnan(
            self.best_x[0]
        ):
            self.best_violation, self.best_fun = violation, objective
            self.best_x = np.array(X[i], dtype=float)

    def snapshot(self, X: np.ndarray, evaluation: Evaluation) -> None:
        snapshots = self.history["snapshots"]
        if snapshots and self._snapshot_members + X.shape[0] > SNAPSHOT_BUDGET:
            kept = snapshots[:1] + snapshots[2::2]  # the first, then every other one
            snapshots[:] = kept
            self._snapshot_members = sum(len(item["values"]) for item in kept)
            self.history_stride *= 2
        self._snapshot_members += X.shape[0]
        snapshots.append(
            {
                "iteration": self.iteration,
                "positions": _readonly(X),
                "values": evaluation.objective,
                "violations": evaluation.violation,
                "feasible": evaluation.feasible,
                "best_x": _readonly(self.best_x),
                "best_fun": float(self.best_fun),
            }
        )

    def start(self, X: np.ndarray, evaluation: Evaluation) -> None:
        """Record the initial population (iteration 0, a snapshot only)."""
        self.iteration = 0
        self.snapshot(X, evaluation)
        self._reference = (self.best_violation, self.best_fun)

    def end_iteration(self, X: np.ndarray, evaluation: Evaluation) -> Progress:
        """Record one finished iteration with the current population ``X`` and its values."""
        self.iteration += 1
        mean_feasible = _mean_feasible(evaluation.objective, evaluation.feasible)
        history = self.history
        history["iteration"].append(self.iteration)
        history["n_evaluations"].append(self.n_evaluations)
        history["best"].append(self.best_fun)
        history["best_violation"].append(self.best_violation)
        history["mean_feasible"].append(mean_feasible)
        if self.iteration <= self.early_snapshots or self.iteration % self.history_stride == 0:
            self.snapshot(X, evaluation)
        self._track_stall()
        # The Progress record is built only if someone asks for it (see ``progress``).
        self._latest = (
            self.iteration,
            self.n_evaluations,
            self.best_x.copy(),
            self.best_fun,
            self.best_violation,
            X,
            evaluation,
            mean_feasible,
            self.elapsed,
        )
        self._progress = None

    @property
    def progress(self) -> Progress | None:
        """The Progress record of the last finished iteration (None before the first)."""
        if self._progress is None and self._latest is not None:
            (iteration, n_evaluations, best_x, best_fun, best_violation, X, evaluation,
             mean_feasible, elapsed) = self._latest  # fmt: skip
            self._progress = Progress(
                iteration=iteration,
                n_evaluations=n_evaluations,
                best_x=_design_dict(self.names, best_x),
                best_fun=best_fun,
                best_violation=best_violation,
                positions=X,
                values=evaluation.objective,
                feasible=evaluation.feasible,
                mean_feasible=mean_feasible,
                elapsed=elapsed,
                violations=evaluation.violation,
            )
        return self._progress

    def _track_stall(self) -> None:
        ref_violation, ref_fun = self._reference
        if ref_violation > 0.0:
            improved = self.best_violation < ref_violation
        else:
            improved = ref_fun - self.best_fun > self.ftol
        if improved:
            self._reference = (self.best_violation, self.best_fun)
            self._last_improvement = self.iteration

    @property
    def stalled(self) -> bool:
        """No improvement above ``ftol`` for ``stall_iterations`` iterations (0 = never)."""
        return (
            self.stall_iterations > 0
            and self.iteration - self._last_improvement >= self.stall_iterations
        )

    def result(self, stop_reason: str) -> OptimizationResult:
        snapshots = self.history["snapshots"]
        progress = self.progress
        if progress is not None and (
            not snapshots or snapshots[-1]["iteration"] != progress.iteration
        ):
            snapshots.append(
                {
                    "iteration": progress.iteration,
                    "positions": progress.positions,
                    "values": progress.values,
                    "violations": progress.violations,
                    "feasible": progress.feasible,
                    "best_x": _readonly(self.best_x),
                    "best_fun": float(self.best_fun),
                }
            )
        history = {key: list(values) for key, values in self.history.items()}
        history["snapshot_stride"] = self.history_stride
        return OptimizationResult(
            x=_design_dict(self.names, self.best_x),
            fun=float(self.best_fun),
            violation=float(self.best_violation),
            feasible=bool(self.best_violation <= 0.0),
            n_evaluations=int(self.n_evaluations),
            iterations=int(self.iteration),
            history=history,
            elapsed=float(self.elapsed),
            stop_reason=stop_reason,
            settings=self.settings,
            algorithm=self.algorithm,
        )


class Run:
    """One run of an optimiser on a problem, stepped one iteration per ``next()``.

    Iterating yields one :class:`Progress` per iteration until the iteration budget is
    spent, the stall criterion holds, or :meth:`stop` is called (from any thread);
    :meth:`result` gives the :class:`OptimizationResult` so far.
    """

    def __init__(self, optimizer: Optimizer, problem: Any) -> None:
        names = tuple(problem.names)
        check_bounds(names, problem.lower, problem.upper)
        optimizer.check_settings(problem)
        estimate = optimizer.memory_estimate(problem)
        if estimate > MAX_RUN_MEMORY:
            raise ValueError(
                f"this run would keep about {estimate / 1e6:,.0f} MB, above the limit of "
                f"{MAX_RUN_MEMORY / 1e6:,.0f} MB per run: use fewer iterations or members"
            )
        rng, seed_record = generator_from_seed(optimizer.seed)
        settings = optimizer.settings(seed_record)
        describe = getattr(problem, "describe", None)
        if callable(describe):
            settings["problem"] = describe()
        self.optimizer = optimizer
        self.problem = problem
        self.max_iterations = optimizer.iteration_budget()
        self._recorder = RunRecorder(
            problem,
            algorithm=optimizer.algorithm,
            settings=settings,
            history_stride=optimizer.history_stride,
            early_snapshots=optimizer.early_snapshots,
            ftol=optimizer.ftol,
            stall_iterations=optimizer.stall_iterations,
        )
        self._stop_event = threading.Event()
        self._recorder.stop_event = self._stop_event
        self._recorder.time_limit = optimizer.time_limit
        self._steps: Iterator[None] = optimizer._search(problem, rng, self._recorder)
        self._stop_reason: str | None = None
        self._begun = False
        optimizer._register(self)

    def __iter__(self) -> Run:
        return self

    def __next__(self) -> Progress:
        if not self.advance():
            raise StopIteration
        return self._recorder.progress

    def advance(self) -> bool:
        """Run one iteration; False (and the run finished) if there is none to run."""
        if self._stop_reason is not None:
            return False
        if self._stop_event.is_set():
            self.finish("stopped")
            return False
        if self._recorder.stalled:
            self.finish("stall")
            return False
        if self._recorder.iteration >= self.max_iterations:
            self.finish("max_iterations")
            return False
        if not self._begun:
            self._begun = True
            self._recorder.restart_clock()
        try:
            self._recorder.check_interrupt()
            next(self._steps)
        except StopIteration as ended:
            self.finish(ended.value or "max_iterations")
            return False
        except RunInterrupted as interrupted:
            self.finish(interrupted.reason)
            return False
        except BaseException:
            self.finish("stopped")
            raise
        return True

    @property
    def finished(self) -> bool:
        return self._stop_reason is not None

    @property
    def progress(self) -> Progress | None:
        """The Progress record of the last finished iteration (None before the first)."""
        return self._recorder.progress

    @property
    def history(self) -> dict[str, list]:
        """The run's history so far (live lists: ``iteration``, ``best``, ...; read only)."""
        return self._recorder.history

    @property
    def stop_reason(self) -> str:
        return self._stop_reason or "running"

    def stop(self) -> None:
        """Thread-safe: the run ends within one evaluation chunk (``EVALUATION_CHUNK``
        designs, milliseconds), even in the middle of an iteration; an interrupted
        iteration is not recorded."""
        self._stop_event.set()

    def finish(self, reason: str) -> None:
        """End the run (idempotent) for ``reason`` in :data:`STOP_REASONS`."""
        if self._stop_reason is not None:
            return
        if reason not in STOP_REASONS:
            raise ValueError(f"stop reason must be one of {STOP_REASONS}, not {reason!r}")
        self._stop_reason = reason
        close = getattr(self._steps, "close", None)
        if callable(close):
            close()
        self.optimizer._unregister(self)

    def result(self) -> OptimizationResult:
        return self._recorder.result(self.stop_reason)
