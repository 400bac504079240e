"""The paper's Table 1: best max |DTL| of the PSO over particle and iteration counts.

Each cell (N_p particles, N_i iterations) is run for several seeds, one independent
:class:`~model.optimise.pso.ParticleSwarm` run per (N_p, N_i, seed) task, in worker processes by
default. :class:`SweepResult` gives min / median / max over the seeds beside the paper's
values (:data:`PAPER_TABLE1`).

Bump height. The paper prints a = 0.035 m (half the bump height), and that is the default
here. But its Table 1 optimum, 12.13 kN, is not reachable at a = 0.035 m: the paper's own
design gives 8.49 kN there, and 12.12 kN at a = 0.05 m (NOTES.md). The objective is linear in
a, so a sweep at a = 0.05 m is the a = 0.035 m sweep scaled by 0.05 / 0.035; choose
``half_height=0.05`` to compare with the printed numbers on their own scale.
"""

from __future__ import annotations

import concurrent.futures
import math
import multiprocessing
import os
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import param

from ..road import Bump
from .optimizer import MAX_ITERATIONS, MAX_POPULATION
from .problem import BOUNDS_PRESETS, SuspensionProblem
from .pso import ParticleSwarm

__all__ = [
    "PAPER_ITERATIONS",
    "PAPER_PARTICLES",
    "PAPER_TABLE1",
    "PAPER_TABLE1_HALF_HEIGHT",
    "SweepResult",
    "SweepRun",
    "Table1Sweep",
]

PAPER_PARTICLES = (30, 70, 100, 300)
"""Table 1's particle counts N_p."""

PAPER_ITERATIONS = (30, 70, 100, 300, 700, 1000, 2000)
"""Table 1's iteration counts N_i."""

_PAPER_ROWS_KN = {
    30: (14.45, 13.50, 13.22, 12.34, 12.55, 12.58, 12.49),
    70: (13.22, 12.82, 12.77, 12.74, 12.16, 12.17, 12.13),
    100: (13.20, 13.90, 13.29, 12.77, 12.22, 12.42, 12.13),
    300: (13.30, 13.14, 13.14, 12.35, 12.14, 12.13, 12.13),
}

PAPER_TABLE1 = MappingProxyType(
    {
        (n_particles, n_iterations): value
        for n_particles, row in _PAPER_ROWS_KN.items()
        for n_iterations, value in zip(PAPER_ITERATIONS, row, strict=True)
    }
)
"""The paper's Table 1, (N_p, N_i) -> minimum max |DTL| in kN, as printed."""

PAPER_TABLE1_HALF_HEIGHT = 0.05
"""Bump half height (m) at which the paper's design reproduces Table 1's 12.13 kN."""


@dataclass(frozen=True)
class SweepRun:
    """One (N_p, N_i, seed) run: best max |DTL| ``fun`` (N), its design (SI) and cost.

    ``elapsed`` is the run's wall time and ``cpu_time`` the CPU time of its process, in s.
    """

    n_particles: int
    n_iterations: int
    replicate: int
    seed: int
    fun: float
    violation: float
    feasible: bool
    x: dict[str, float]
    n_evaluations: int
    elapsed: float
    cpu_time: float = math.nan


def cell_seed(base_seed: int, n_particles: int, n_iterations: int, replicate: int) -> int:
    """The seed of run ``replicate`` of cell (N_p, N_i): independent streams per cell."""
    sequence = np.random.SeedSequence(
        entropy=base_seed, spawn_key=(n_particles, n_iterations, replicate)
    )
    return int(sequence.generate_state(1, dtype=np.uint64)[0])


def run_cell(task: dict[str, Any], should_stop: Callable[[], bool] | None = None
             ) -> SweepRun | None:
    """Run one Table 1 task (a picklable dict); None if ``should_stop()`` turned true
    during the run (it is asked after every iteration; a cut-short run is no Table 1 cell)."""
    problem = SuspensionProblem.preset(task["bounds"], bump=Bump(half_height=task["half_height"]))
    swarm = ParticleSwarm(
        n_particles=task["n_particles"],
        n_iterations=task["n_iterations"],
        seed=task["seed"],
        history_stride=max(task["n_iterations"], 1),
        **task["swarm_settings"],
    )
    cpu_started = time.process_time()
    callback = None if should_stop is None else (lambda _progress: should_stop())
    result = swarm.optimize(problem, callback=callback)
    cpu_time = time.process_time() - cpu_started
    if result.stop_reason == "callback":
        return None
    return SweepRun(
        n_particles=task["n_particles"],
        n_iterations=task["n_iterations"],
        replicate=task["replicate"],
        seed=task["seed"],
        fun=result.fun,
        violation=result.violation,
        feasible=result.feasible,
        x=result.x,
        n_evaluations=result.n_evaluations,
        elapsed=result.elapsed,
        cpu_time=cpu_time,
    )


class _WorkerStop:
    """The sweep's stop signal inside a worker process (a process-shared event, handed to
    each worker once by the pool's initializer: tasks cannot carry it)."""

    event = None

    @classmethod
    def is_set(cls) -> bool:
        return cls.event is not None and cls.event.is_set()


def _start_worker(stop_event=None) -> None:
    """Keep each worker's numba to one thread (parallelism is across processes), load the
    compiled objective before the first task, so its start-up is not in a run's time, and
    keep the sweep's stop signal for the runs."""
    import numba

    _WorkerStop.event = stop_event
    numba.set_num_threads(1)
    SuspensionProblem().evaluate([[1.997216e6, 1.23807e5, 2.1053e4]])


def _run_cell_in_worker(task: dict[str, Any]) -> SweepRun | None:
    return run_cell(task, should_stop=_WorkerStop.is_set)


def _run_cell_on_cluster(task: dict[str, Any], stop_name: str) -> SweepRun | None:
    """One Table 1 run in a Dask worker, stopped by the sweep's Dask Event."""
    from distributed import Event

    from .service import throttled

    return run_cell(task, should_stop=throttled(Event(stop_name).is_set))


def _format_kn(value: float, width: int = 6) -> str:
    return f"{value / 1e3:{width}.2f}" if math.isfinite(value) else " " * (width - 1) + "-"


@dataclass(frozen=True, eq=False)
class SweepResult:
    """All runs of a Table 1 sweep; statistics in N over the feasible seeds of each cell."""

    particles: tuple[int, ...]
    iterations: tuple[int, ...]
    n_seeds: int
    base_seed: int
    half_height: float
    bounds: str
    runs: tuple[SweepRun, ...]
    elapsed: float

    def values(self) -> np.ndarray:
        """(P, I, S) best max |DTL| per run, N; NaN for infeasible or missing runs."""
        out = np.full((len(self.particles), len(self.iterations), self.n_seeds), math.nan)
        index_p = {n: i for i, n in enumerate(self.particles)}
        index_i = {n: i for i, n in enumerate(self.iterations)}
        for run in self.runs:
            if run.feasible:
                out[index_p[run.n_particles], index_i[run.n_iterations], run.replicate] = run.fun
        return out

    def _statistic(self, reduce: Callable) -> np.ndarray:
        values = self.values()
        out = np.full(values.shape[:2], math.nan)
        has_value = np.any(np.isfinite(values), axis=2)
        out[has_value] = reduce(values[has_value], axis=1)
        return out

    def minimum(self) -> np.ndarray:
        """(P, I) best over seeds, N."""
        return self._statistic(np.nanmin)

    def median(self) -> np.ndarray:
        """(P, I) median over seeds, N."""
        return self._statistic(np.nanmedian)

    def maximum(self) -> np.ndarray:
        """(P, I) worst over seeds, N."""
        return self._statistic(np.nanmax)

    def n_feasible(self) -> np.ndarray:
        """(P, I) number of feasible runs per cell."""
        return np.isfinite(self.values()).sum(axis=2)

    def paper(self) -> np.ndarray:
        """(P, I) the paper's Table 1 value of each cell, N (NaN where it has none)."""
        return np.array(
            [
                [PAPER_TABLE1.get((p, i), math.nan) * 1e3 for i in self.iterations]
                for p in self.particles
            ]
        )

    def rows(self) -> list[dict[str, Any]]:
        """One dict per cell (values in kN): for tables in the dashboard or a CSV."""
        minimum, median, maximum, paper = (
            self.minimum(),
            self.median(),
            self.maximum(),
            self.paper(),
        )
        feasible = self.n_feasible()
        rows = []
        for a, n_particles in enumerate(self.particles):
            for b, n_iterations in enumerate(self.iterations):
                rows.append(
                    {
                        "particles": n_particles,
                        "iterations": n_iterations,
                        "min_kN": minimum[a, b] / 1e3,
                        "median_kN": median[a, b] / 1e3,
                        "max_kN": maximum[a, b] / 1e3,
                        "paper_kN": paper[a, b] / 1e3,
                        "feasible_runs": int(feasible[a, b]),
                        "runs": self.n_seeds,
                    }
                )
        return rows

    def side_by_side(self) -> str:
        """Table 1 as text: per cell 'median [min-max] | paper' in kN."""
        minimum, median, maximum, paper = (
            self.minimum(),
            self.median(),
            self.maximum(),
            self.paper(),
        )
        cell_width = 28
        lines = [
            f"Table 1: minimum max |DTL| (kN), bump half height a = {self.half_height:g} m, "
            f"{self.bounds} bounds, {self.n_seeds} seed(s) per cell (base seed {self.base_seed})",
            "cell: ours median [min - max] | paper (a = "
            f"{PAPER_TABLE1_HALF_HEIGHT:g} m reproduces the paper's 12.13 kN; the paper "
            "prints a = 0.035 m)",
            "N_p \\ N_i".ljust(10) + "".join(f"{n:>{cell_width}d}" for n in self.iterations),
        ]
        for a, n_particles in enumerate(self.particles):
            cells = []
            for b in range(len(self.iterations)):
                cell = (
                    f"{_format_kn(median[a, b])} [{_format_kn(minimum[a, b], 5).strip()}-"
                    f"{_format_kn(maximum[a, b], 5).strip()}] |{_format_kn(paper[a, b])}"
                )
                cells.append(cell.rjust(cell_width))
            lines.append(f"{n_particles:<10d}" + "".join(cells))
        infeasible = sum(not run.feasible for run in self.runs)
        if infeasible:
            lines.append(f"{infeasible} run(s) ended infeasible and are left out of the table")
        lines.append(f"{len(self.runs)} runs in {self.elapsed:.1f} s")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {
            "particles": list(self.particles),
            "iterations": list(self.iterations),
            "n_seeds": self.n_seeds,
            "base_seed": self.base_seed,
            "half_height": self.half_height,
            "bounds": self.bounds,
            "elapsed": self.elapsed,
            "runs": [
                {**run.__dict__, "fun": run.fun if math.isfinite(run.fun) else None}
                for run in self.runs
            ],
            "table": [
                {
                    k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in row.items()
                }
                for row in self.rows()
            ],
        }


MAX_GRID_COUNTS = 20
"""Most particle (or iteration) counts of a sweep: its heatmap's rows (columns). The paper's
grid is 4 x 7; 20 x 20 cells still read on a page."""

MAX_SEEDS_PER_CELL = 100
"""Most seeds (runs) per cell: a 20 x 20 grid of them is 40,000 runs, whose task list and
statistics the web process builds at every settings change (an unbounded count was taken,
and 10^9 seeds hung the server building 28 x 10^9 tasks)."""


class CountList(param.List):
    """A non-empty list of at most ``max_length`` whole counts from 1 to ``maximum``
    (particles, iterations): refused when set, with a ValueError naming the parameter, the
    value and the range (repeats are the sweep's to refuse, see :meth:`Table1Sweep.validate`).
    """

    __slots__ = ["maximum", "max_length"]

    def __init__(self, default=None, *, maximum: int, max_length: int = MAX_GRID_COUNTS,
                 **params):
        self.maximum, self.max_length = maximum, max_length
        super().__init__(default=default, **params)

    def _validate(self, val):
        super()._validate(val)
        if val is None:
            return
        bad = [v for v in val if isinstance(v, bool) or not isinstance(v, int | np.integer)
               or not 1 <= v <= self.maximum]
        if not val or bad or len(val) > self.max_length:
            owner = self.owner if isinstance(self.owner, type) else type(self.owner)
            raise ValueError(
                f"{type(self).__name__} parameter '{owner.__name__}.{self.name}' must be a "
                f"list of 1 to {self.max_length} whole counts from 1 to {self.maximum:,}, "
                f"not {_shortened(val)}."
            )


def _shortened(values, shown: int = 8) -> str:
    """``values`` for a message: its first items and how many more (a pasted list of
    thousands must not fill the page)."""
    values = list(values)
    if len(values) <= shown:
        return repr(values)
    return f"[{', '.join(map(str, values[:shown]))}, ... ({len(values):,} counts)]"


def available_cores() -> int:
    """The machine's cores (``os.cpu_count()``, 1 when unknown): the cap on worker processes."""
    return os.cpu_count() or 1


SEED_MAX = 2**128 - 1
"""Largest base seed: numpy's fresh seeds are 128-bit (``SeedSequence().entropy``)."""


class Table1Sweep(param.Parameterized):
    """The paper's Table 1 sweep: one PSO run per (particles, iterations, seed)."""

    particles = CountList(
        default=list(PAPER_PARTICLES), item_type=int, maximum=MAX_POPULATION,
        doc=f"Particle counts N_p (rows): 1 to {MAX_GRID_COUNTS} whole numbers from 1 to "
        f"{MAX_POPULATION:,} (a swarm's largest).",
    )
    iterations = CountList(
        default=list(PAPER_ITERATIONS), item_type=int, maximum=MAX_ITERATIONS,
        doc=f"Iteration counts N_i (columns): 1 to {MAX_GRID_COUNTS} whole numbers from 1 to "
        f"{MAX_ITERATIONS:,} (a run's longest).",
    )
    n_seeds = param.Integer(
        default=3, bounds=(1, MAX_SEEDS_PER_CELL), softbounds=(1, 20),
        doc=f"Seeds (runs) per cell, at most {MAX_SEEDS_PER_CELL}.",
    )
    seed = param.Integer(
        default=0,
        bounds=(0, SEED_MAX),
        doc="Base seed (0 to 2^128 - 1). Every run gets its own seed, derived from (seed, "
        "N_p, N_i, k) by cell_seed, so the cells are independent runs, as in the paper.",
    )
    half_height = param.Number(
        default=0.035,
        bounds=(0.0, None),
        inclusive_bounds=(False, True),
        softbounds=(0.005, 0.1),
        doc="Bump half height a, m. The paper prints 0.035 m; its Table 1 values match "
        "0.05 m (the objective is linear in a).",
    )
    bounds = param.Selector(
        objects=list(BOUNDS_PRESETS), default="swapped", doc="Bounds reading of Eq. (4)."
    )
    workers = param.Integer(
        default=min(2, available_cores()),
        bounds=(1, available_cores()),
        softbounds=(1, available_cores()),
        doc="Worker processes (1 = run in this process), at most the machine's cores "
        "(os.cpu_count()): more processes than cores only share them.",
    )
    start_method = param.Selector(
        objects=["spawn", "forkserver"],
        default="spawn",
        doc="multiprocessing start method of the workers ('spawn' is safe from threaded "
        "servers and from numba's OpenMP threads; fork is not).",
    )
    swarm_settings = param.Dict(
        default={},
        doc="Extra ParticleSwarm settings for every run (e.g. {'inertia': 'linear'}).",
    )

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self._stop_event = threading.Event()

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state.pop("_stop_event", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._stop_event = threading.Event()

    def validate(self) -> None:
        """A ValueError if the grid cannot run (a repeated count, swarm settings that clash
        with the sweep's or that the swarm refuses)."""
        for name in ("particles", "iterations"):
            values = getattr(self, name)
            if not values or any(v < 1 for v in values):
                raise ValueError(f"{name} must be a non-empty list of counts >= 1, not {values}")
            if len(set(values)) != len(values):
                raise ValueError(f"{name} must not repeat a count: {values}")
        fixed = {"n_particles", "n_iterations", "seed"} & set(self.swarm_settings)
        if fixed:
            raise ValueError(f"swarm_settings cannot set {sorted(fixed)}: the sweep sets them")
        ParticleSwarm(**self.swarm_settings)  # reject unknown or invalid settings early

    def n_runs(self) -> int:
        """Runs of the sweep: cells x seeds."""
        return len(self.particles) * len(self.iterations) * self.n_seeds

    def evaluations(self) -> tuple[int, int]:
        """(total, largest single run) objective evaluations, N_p (N_i + 1) per run, counted
        without building the task list; a ValueError as :meth:`validate`."""
        self.validate()
        per_seed = sum(p * (i + 1) for p in self.particles for i in self.iterations)
        return self.n_seeds * per_seed, max(self.particles) * (max(self.iterations) + 1)

    def tasks(self) -> list[dict[str, Any]]:
        """The (N_p, N_i, seed) tasks, largest first (better load balance)."""
        self.validate()
        tasks = [
            {
                "n_particles": int(n_particles),
                "n_iterations": int(n_iterations),
                "replicate": k,
                "seed": cell_seed(self.seed, n_particles, n_iterations, k),
                "half_height": float(self.half_height),
                "bounds": self.bounds,
                "swarm_settings": dict(self.swarm_settings),
            }
            for n_particles in self.particles
            for n_iterations in self.iterations
            for k in range(self.n_seeds)
        ]
        return sorted(tasks, key=lambda task: -task["n_particles"] * task["n_iterations"])

    def stop(self) -> None:
        """Thread-safe: runs in progress end after their current iteration and are dropped
        with those not yet started; the result holds the finished ones."""
        self._stop_event.set()

    def run(self, progress: Callable[[int, int, SweepRun], Any] | None = None,
            service=None) -> SweepResult:
        """Run every task; ``progress(done, total, run)`` after each finished run.

        ``service``: a ``model.optimise.service.RunService`` to run the tasks on its Dask
        cluster (``workers`` is then ignored: the cluster's workers share them, in turn with
        other requests); None: this process (``workers == 1``) or a process pool."""
        self._stop_event.clear()
        tasks = self.tasks()
        started = time.perf_counter()
        runs: list[SweepRun] = []

        def finished(run: SweepRun | None) -> None:
            if run is None:  # cut short by stop()
                return
            runs.append(run)
            if progress is not None:
                progress(len(runs), len(tasks), run)

        if service is not None:
            self._run_on_cluster(tasks, finished, service)
        elif self.workers == 1:
            for task in tasks:
                if self._stop_event.is_set():
                    break
                finished(run_cell(task, should_stop=self._stop_event.is_set))
        else:
            self._run_in_workers(tasks, finished)
        return SweepResult(
            particles=tuple(self.particles),
            iterations=tuple(self.iterations),
            n_seeds=self.n_seeds,
            base_seed=self.seed,
            half_height=float(self.half_height),
            bounds=self.bounds,
            runs=tuple(runs),
            elapsed=time.perf_counter() - started,
        )

    def _run_on_cluster(self, tasks: Sequence[dict], finished: Callable, service) -> None:
        """The tasks as Dask tasks of one request; Stop sets a Dask Event every run looks at
        (at most every 50 ms) and cancels the runs not yet started."""
        from distributed import Event

        client = service.client
        stop_cluster = Event(f"sweep-{uuid.uuid4().hex}:stop", client=client)
        priority = service.next_priority()
        pending = {
            client.submit(_run_cell_on_cluster, task, stop_cluster.name, pure=False,
                          priority=priority)
            for task in tasks
        }
        try:
            while pending:
                done = {future for future in pending if future.done()}
                pending -= done
                for future in done:
                    if future.status == "finished":
                        finished(future.result())
                if self._stop_event.is_set():
                    break
                if not done:
                    time.sleep(0.05)
        finally:
            if pending:
                stop_cluster.set()
                client.cancel(list(pending))

    def _run_in_workers(self, tasks: Sequence[dict], finished: Callable) -> None:
        context = multiprocessing.get_context(self.start_method)
        stop_workers = context.Event()
        with concurrent.futures.ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)),
            mp_context=context,
            initializer=_start_worker,
            initargs=(stop_workers,),
        ) as pool:
            pending = {pool.submit(_run_cell_in_worker, task) for task in tasks}
            try:
                while pending:
                    done, pending = concurrent.futures.wait(
                        pending, timeout=0.2, return_when=concurrent.futures.FIRST_COMPLETED
                    )
                    for future in done:
                        finished(future.result())
                    if self._stop_event.is_set():
                        break
            finally:
                stop_workers.set()  # runs still in a worker end after their iteration
                for future in pending:
                    future.cancel()
