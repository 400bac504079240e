"""The background-run machinery: a worker thread, a lock-protected buffer, stop, drain."""

from __future__ import annotations

import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from dashboard.runner import BackgroundRun, BackgroundSweep, clone_settings
from model.optimise.problem import FunctionProblem, SuspensionProblem
from model.optimise.pso import ParticleSwarm
from model.optimise.sweep import Table1Sweep


def sphere(X):
    return np.sum((X - 0.25) ** 2, axis=1)


def sphere_problem() -> FunctionProblem:
    return FunctionProblem(sphere, lower=[-1.0, -1.0], upper=[1.0, 1.0])


class FakeIterator:
    """Yields scripted progress records; ``stop()`` ends it before the next one."""

    def __init__(self, records, gate: threading.Event | None = None):
        self._records = list(records)
        self._gate = gate
        self.stopped = threading.Event()

    def __iter__(self):
        return self

    def __next__(self):
        if self._gate is not None:
            self._gate.wait(5)
        if self.stopped.is_set() or not self._records:
            raise StopIteration
        return self._records.pop(0)

    def stop(self):
        self.stopped.set()

    def result(self):
        return SimpleNamespace(stop_reason="stopped" if self.stopped.is_set() else "done")


def record(iteration, best, mean):
    return SimpleNamespace(iteration=iteration, best_fun=best, mean_feasible=mean)


def test_drain_hands_over_each_iteration_once_and_the_result_at_the_end():
    records = [record(1, 3.0, 5.0), record(2, 2.0, math.nan), record(3, 1.0, 4.0)]
    run = BackgroundRun(lambda: FakeIterator(records))
    run.start()
    assert run.join(10)
    update = run.drain()
    assert update.iterations.tolist() == [1, 2, 3]
    assert update.best.tolist() == [3.0, 2.0, 1.0]
    assert update.mean_feasible[0] == 5.0 and math.isnan(update.mean_feasible[1])
    assert update.latest.iteration == 3
    assert update.finished and update.result.stop_reason == "done" and update.error is None
    again = run.drain()
    assert again.empty and again.iterations.size == 0 and again.result is None


def test_stop_from_another_thread_ends_the_iterator():
    gate = threading.Event()
    records = [record(i, 10.0 - i, 10.0) for i in range(1, 100)]
    iterator = FakeIterator(records, gate=gate)
    run = BackgroundRun(lambda: iterator)
    run.start()
    run.stop()
    gate.set()
    assert run.join(10)
    update = run.drain()
    assert iterator.stopped.is_set()
    assert update.finished and update.result.stop_reason == "stopped"
    assert update.iterations.size < len(records)


def test_an_exception_in_the_run_becomes_a_readable_error():
    def broken():
        raise ValueError("ks_bounds: lower bound above upper bound")

    run = BackgroundRun(broken)
    run.start()
    assert run.join(10)
    update = run.drain()
    assert update.finished and update.result is None
    assert update.error == "ValueError: ks_bounds: lower bound above upper bound"


def test_a_real_swarm_stopped_mid_run_reports_stopped_and_fewer_iterations():
    swarm = ParticleSwarm(n_particles=20, n_iterations=10**6, seed=3)
    run = BackgroundRun.for_optimizer(swarm, sphere_problem())
    run.start()
    seen = 0
    while seen == 0:  # wait until the swarm has really iterated
        time.sleep(0.01)
        seen = run.drain().iterations.size
    run.stop()
    assert run.join(10)
    drained = run.drain()
    result = drained.result
    assert result.stop_reason == "stopped"
    assert 1 <= result.iterations < 10**6
    # Stopped between iterations, the run is the same seed's run of that many iterations
    # (constant inertia: nothing depends on the budget). How close to the sphere's minimum
    # it got depends on when Stop came: 2 iterations on a loaded machine are 0.076 away.
    whole = ParticleSwarm(n_particles=20, n_iterations=result.iterations, seed=3).optimize(
        sphere_problem()
    )
    assert result.fun == whole.fun and result.x == whole.x
    assert result.n_evaluations == whole.n_evaluations == 20 * (result.iterations + 1)


def test_the_run_uses_a_snapshot_of_the_settings():
    swarm = ParticleSwarm(n_particles=10, n_iterations=30, seed=1)
    run = BackgroundRun.for_optimizer(swarm, sphere_problem())
    swarm.n_iterations = 5  # edited on the page after Run: the run keeps its 30
    run.start()
    assert run.join(30)
    result = run.drain().result
    assert result.iterations == 30
    assert result.n_evaluations == 10 * (30 + 1)


def test_clone_settings_copies_values_and_sub_objects_but_not_watchers():
    problem = SuspensionProblem()
    calls = []
    problem.param.watch(calls.append, "f_lo")
    clone = clone_settings(problem)
    assert clone is not problem and clone.bump is not problem.bump
    assert clone.param.values().keys() == problem.param.values().keys()
    assert clone.ks_bounds == problem.ks_bounds and clone.bump.half_height == 0.035
    clone.f_lo = 9.0
    problem.bump.half_height = 0.05
    assert calls == [] and problem.f_lo == 9.8 and clone.bump.half_height == 0.035


class FakeSweep:
    def __init__(self, n):
        self.n = n
        self.stopped = threading.Event()

    def tasks(self):
        return list(range(self.n))

    def stop(self):
        self.stopped.set()

    def run(self, progress):
        for i in range(self.n):
            if self.stopped.is_set():
                break
            progress(i + 1, self.n, f"run{i}")
        return SimpleNamespace(runs=self.n)


def test_background_sweep_drains_finished_runs_and_counts():
    task = BackgroundSweep(FakeSweep(4))
    task.start()
    assert task.join(10)
    update = task.drain()
    assert update.runs == ("run0", "run1", "run2", "run3")
    assert (update.done, update.total) == (4, 4)
    assert update.finished and update.result.runs == 4
    assert task.drain().empty


def test_background_sweep_of_a_real_grid_and_a_bad_grid():
    sweep = Table1Sweep(particles=[5], iterations=[3, 6], n_seeds=1, workers=1)
    task = BackgroundSweep(sweep)
    task.start()
    assert task.join(60)
    update = task.drain()
    assert update.total == 2 and len(update.result.runs) == 2
    with pytest.raises(ValueError,
                       match="list of 1 to 20 whole counts from 1 to 20,000, not \\[\\]"):
        Table1Sweep(particles=[], iterations=[3], workers=1)  # refused when set

    class FailingSweep(FakeSweep):
        def run(self, progress):
            raise ValueError("the grid is empty")

    bad = BackgroundSweep(FailingSweep(2))
    bad.start()
    assert bad.join(10)
    assert bad.drain().error == "ValueError: the grid is empty"


def test_join_before_start_does_not_block():
    run = BackgroundRun(lambda: FakeIterator([record(1, 1.0, 1.0)]))
    assert run.join(0.01)  # never started: nothing to wait for
