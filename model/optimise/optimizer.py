"""The base of every optimiser.

* :class:`Optimizer` - the base class of :class:`~model.optimise.pso.ParticleSwarm`,
  :class:`~model.optimise.ga.GeneticAlgorithm` and
  :class:`~model.optimise.de.DifferentialEvolution`: the seed,
  the constraint handling, stall stopping, ``optimize``/``run``/``stop`` and the history.
* :class:`RunControl` - the run control it shares with
  :class:`~model.optimise.pareto.ParetoOptimizer`; :class:`Seed` - the seed parameter.
* The caps on an optimiser's settings (``MAX_POPULATION``, ``MAX_ITERATIONS``) and the default
  ``early_snapshots``.

The runs themselves are :mod:`model.optimise.run`.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
import param

from .result import _to_jsonable
from .run import SNAPSHOT_BUDGET, Run, RunRecorder

__all__ = ["Optimizer"]

MAX_POPULATION = 20_000
"""Largest swarm or population an optimiser accepts. Every member is drawn on the page's
swarm view and kept in the run's snapshots; above a few ten thousand the browser cannot
redraw the view ten times a second and a snapshot costs more than 1 MB."""

MAX_ITERATIONS = 1_000_000
"""Most iterations (generations) of one run: the history keeps five numbers per iteration
(about 200 B), so a run's per-iteration history stays under 200 MB."""

EARLY_SNAPSHOTS = 50
"""The default ``early_snapshots``: every one of a run's first 50 iterations keeps a snapshot,
whatever its ``history_stride``. A default swarm collapses onto the optimum by iteration 20,
and a replay of that phase needs every iteration (the stride applies after it)."""


SEED_MAX = 2**128 - 1
"""Largest int seed: numpy's fresh seeds are 128-bit (``SeedSequence().entropy``)."""


class Seed(param.Parameter):
    """A random seed: None (fresh), a ``numpy.random.Generator``, or an int 0..2^128 - 1.

    Refused when set (not first at a run) with a ValueError naming the parameter, the value
    and the range; a float such as 1.5 or 1e30 is refused, never rounded.
    """

    def __init__(self, default=None, **params):
        super().__init__(default=default, **params)

    def _validate(self, val):
        super()._validate(val)
        if val is None or isinstance(val, np.random.Generator):
            return
        if (isinstance(val, bool) or not isinstance(val, int | np.integer)
                or not 0 <= int(val) <= SEED_MAX):
            owner = self.owner if isinstance(self.owner, type) else type(self.owner)
            raise ValueError(
                f"Seed parameter '{owner.__name__}.{self.name}' must be a whole number from "
                f"0 to 2^128 - 1, a numpy Generator or None, not {val!r}."
            )


class RunControl:
    """What every optimiser's run control shares (a mixin before ``param.Parameterized``):
    the registry of its live runs, a thread-safe ``stop()`` of all of them, ``optimize()``
    (a run to the end with an optional callback), the JSON-ready ``settings`` and pickling
    without the locks. A subclass defines ``algorithm`` and ``run(problem)``.
    """

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self._init_run_registry()

    def _init_run_registry(self) -> None:
        self._runs_lock = threading.Lock()
        self._active_runs: weakref.WeakSet = weakref.WeakSet()

    def __getstate__(self) -> dict[str, Any]:
        # Locks and live runs are per process: pickled / deep-copied settings start clean.
        state = super().__getstate__()
        state.pop("_runs_lock", None)
        state.pop("_active_runs", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._init_run_registry()

    def settings(self, seed_record: Any) -> dict[str, Any]:
        """Every setting (JSON-ready) with the seed replaced by its record."""
        values = {key: value for key, value in self.param.values().items() if key != "name"}
        values["seed"] = seed_record
        values["algorithm"] = self.algorithm
        return _to_jsonable(values)

    def optimize(
        self, problem: Any, callback: Callable[[Any], bool | None] | None = None
    ):
        """Run to the end; ``callback(progress)`` after every iteration (or generation) may
        return True to stop."""
        run = self.run(problem)
        if callback is None:
            while run.advance():
                pass
        else:
            for progress in run:
                if callback(progress):
                    run.finish("callback")
        return run.result()

    def stop(self) -> None:
        """Thread-safe: every run of this optimiser ends within one evaluation chunk."""
        with self._runs_lock:
            runs = list(self._active_runs)
        for run in runs:
            run.stop()

    def _register(self, run) -> None:
        with self._runs_lock:
            self._active_runs.add(run)

    def _unregister(self, run) -> None:
        with self._runs_lock:
            self._active_runs.discard(run)


class Optimizer(RunControl, param.Parameterized):
    """Settings and run machinery shared by every optimiser (abstract).

    Subclasses define ``algorithm``, :meth:`iteration_budget` and :meth:`_search`, a generator
    that evaluates through the recorder (so evaluations are counted exactly) and yields once
    after each iteration, having called ``recorder.end_iteration``.
    """

    __abstract = True

    algorithm: ClassVar[str] = "optimizer"

    seed = Seed(
        default=None,
        doc="Random seed: an int >= 0, a numpy.random.Generator (used as is; its state is "
        "recorded), or None (a fresh seed is drawn and recorded in the result's settings).",
    )
    constraint_handling = param.Selector(
        objects=["feasibility", "penalty"],
        default="feasibility",
        doc="'feasibility': Deb's rules (feasible beats infeasible, smaller violation wins "
        "among infeasible); 'penalty': objective + penalty_factor * violation.",
    )
    penalty_factor = param.Number(
        default=1e6,
        bounds=(0.0, None),
        softbounds=(1e2, 1e8),
        doc="Penalty per unit of violation, in objective units per constraint unit "
        "(N per Hz for the suspension problem). Used when constraint_handling='penalty'.",
    )
    ftol = param.Number(
        default=0.0,
        bounds=(0.0, None),
        doc="Stall stop: an improvement of the best objective (objective units, N for max "
        "|DTL|) must exceed this to count.",
    )
    stall_iterations = param.Integer(
        default=0,
        bounds=(0, None),
        softbounds=(0, 500),
        doc="Stop after this many iterations without an improvement above ftol (0 = off).",
    )
    history_stride = param.Integer(
        default=10,
        bounds=(1, None),
        softbounds=(1, 200),
        doc="Keep a snapshot of all positions every this many iterations after the first "
        "early_snapshots (each kept), and the last; thinned when a run would keep more "
        "than SNAPSHOT_BUDGET members.",
    )
    early_snapshots = param.Integer(
        default=EARLY_SNAPSHOTS,
        bounds=(0, None),
        softbounds=(0, 200),
        doc="Keep a snapshot of every one of the first this many iterations (the swarm's "
        "collapse, for a replay), then every history_stride.",
    )
    time_limit = param.Number(
        default=300.0,
        bounds=(0.0, None),
        inclusive_bounds=(False, True),
        allow_None=True,
        softbounds=(1.0, 3600.0),
        doc="Wall-clock limit of one run, s (None: no limit). A run that reaches it ends "
        "with stop_reason 'time_limit' and its best design so far.",
    )

    def iteration_budget(self) -> int:
        raise NotImplementedError

    def population(self) -> int:
        """Members evaluated per iteration (the swarm or population size)."""
        for name in ("n_particles", "population_size"):
            if name in self.param:
                return int(getattr(self, name))
        return 1

    def memory_estimate(self, problem: Any) -> int:
        """Bytes a run on ``problem`` keeps at most (an upper estimate, checked at start).

        The per-iteration history (five numbers, ~200 B per iteration), the snapshots (at
        most ``SNAPSHOT_BUDGET`` members of ~(8 d + 17) B), and the working arrays of the
        population (~16 arrays of d numbers per member: positions, velocities, bests, ...).
        """
        dimension = len(tuple(problem.names))
        members = self.population()
        history = 200 * self.iteration_budget()
        snapshot_members = min(SNAPSHOT_BUDGET,
                               members * (self.iteration_budget() // self.history_stride
                                          + self.early_snapshots + 2))
        snapshots = snapshot_members * (8 * dimension + 17)
        working = 16 * 8 * dimension * members + 64 * members
        return int(history + snapshots + working)

    def check_settings(self, problem: Any) -> None:
        """Raise a ValueError for settings that cannot run on ``problem``."""

    def _search(self, problem: Any, rng: np.random.Generator, recorder: RunRecorder):
        raise NotImplementedError

    def run(self, problem: Any) -> Run:
        """A steppable run: iterate it for one :class:`Progress` per iteration."""
        return Run(self, problem)
