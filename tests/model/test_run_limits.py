"""Every run is bounded: Stop reaches it inside an iteration, a wall-clock limit ends it, its
snapshots stay within a memory budget, and settings that would pin a machine are refused."""

from __future__ import annotations

import threading
import time
import tracemalloc

import numpy as np
import pytest

from model.optimise.ga import GeneticAlgorithm
from model.optimise.optimizer import MAX_POPULATION
from model.optimise.pareto import MAX_PARETO_POPULATION, NSGA2
from model.optimise.problem import FunctionProblem, SuspensionProblem
from model.optimise.pso import ParticleSwarm
from model.optimise.run import MAX_RUN_MEMORY, SNAPSHOT_BUDGET


def slow_sphere(X):
    """A sphere that costs ~2 ms per 1000 designs, so one big iteration takes seconds."""
    time.sleep(2e-6 * X.shape[0])
    return np.sum(X * X, axis=1)


SLOW = FunctionProblem(slow_sphere, [-1.0] * 3, [1.0] * 3)


def test_stop_reaches_a_run_inside_one_huge_iteration():
    # 20,000 particles x 2 us each: one iteration is ~40 ms per chunk-of-4096 x 5 chunks;
    # with the whole swarm in one batch a stop would wait for the whole iteration.
    optimizer = ParticleSwarm(n_particles=MAX_POPULATION, n_iterations=1000, seed=0)
    run = optimizer.run(SLOW)
    stopped_at = {}

    def stop_soon():
        time.sleep(0.3)
        stopped_at["t"] = time.perf_counter()
        run.stop()

    threading.Thread(target=stop_soon).start()
    while run.advance():
        pass
    lag = time.perf_counter() - stopped_at["t"]
    assert run.stop_reason == "stopped"
    assert lag < 0.5, f"the run ended {lag:.2f} s after stop()"


def test_time_limit_ends_a_run_with_its_best_so_far():
    result = ParticleSwarm(n_particles=2000, n_iterations=100_000, seed=1,
                           time_limit=0.5).optimize(SLOW)
    assert result.stop_reason == "time_limit"
    assert 0.5 <= result.elapsed < 1.5
    assert result.iterations >= 1 and np.isfinite(result.fun)


def test_snapshots_stay_within_their_budget_and_evenly_spaced():
    problem = FunctionProblem(lambda X: np.sum(X * X, axis=1), [-1.0] * 3, [1.0] * 3)
    result = ParticleSwarm(n_particles=5000, n_iterations=2000, seed=2,
                           history_stride=1).optimize(problem)
    snapshots = result.history["snapshots"]
    members = sum(len(item["values"]) for item in snapshots)
    assert members <= SNAPSHOT_BUDGET + 2 * 5000
    iterations = [item["iteration"] for item in snapshots]
    assert iterations[0] == 0 and iterations[-1] == 2000
    gaps = np.diff(iterations[1:-1])
    assert gaps.min() == gaps.max() == result.history["snapshot_stride"]


def test_a_long_run_keeps_bounded_memory():
    problem = FunctionProblem(lambda X: np.sum(X * X, axis=1), [-1.0] * 3, [1.0] * 3)
    tracemalloc.start()
    ParticleSwarm(n_particles=3000, n_iterations=600, seed=3, history_stride=1).optimize(problem)
    _current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # SNAPSHOT_BUDGET members x ~41 B, plus the swarm's own arrays: well under 100 MB
    assert peak < 100e6, f"peak {peak / 1e6:.0f} MB"


@pytest.mark.parametrize(
    "make",
    [
        lambda: ParticleSwarm(n_particles=MAX_POPULATION + 1),
        lambda: GeneticAlgorithm(population_size=MAX_POPULATION + 1),
        lambda: ParticleSwarm(n_iterations=10_000_000),
        lambda: NSGA2(population_size=MAX_PARETO_POPULATION + 1),
        lambda: NSGA2(n_generations=10_000_000),
        lambda: NSGA2(reference_designs=10**9),
    ],
    ids=["particles", "population", "iterations", "nsga2-population", "nsga2-generations",
         "nsga2-reference"],
)
def test_settings_that_would_pin_a_machine_are_refused(make):
    with pytest.raises(ValueError):
        make()


def test_a_generation_of_the_largest_nsga2_population_fits_the_run_memory_budget():
    # survival sorts pairwise: 20,000 members took 47 s and 6.9 GB for 2 generations
    problem = SuspensionProblem(objectives=("max_dtl_bump", "rms_sws_random"))
    optimizer = NSGA2(population_size=MAX_PARETO_POPULATION, n_generations=1000, seed=0)
    run = optimizer.run(problem)
    tracemalloc.start()
    try:
        next(iter(run))  # generation 0
        next(iter(run))  # generation 1: one whole survival of parents and offspring
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    run.stop()
    assert not run.advance() and run.stop_reason == "stopped"
    assert peak < MAX_RUN_MEMORY, f"{peak / 1e6:.0f} MB for one generation"


def test_elites_beyond_half_the_population_are_refused():
    with pytest.raises(ValueError, match="more than half"):
        GeneticAlgorithm(population_size=1000, n_elites=999).optimize(SuspensionProblem())


def test_every_allowed_setting_fits_the_memory_limit_and_the_estimate_bounds_a_run():
    from model.optimise.optimizer import MAX_ITERATIONS

    problem = SuspensionProblem()
    widest = ParticleSwarm(n_particles=MAX_POPULATION, n_iterations=MAX_ITERATIONS)
    longest = ParticleSwarm(n_particles=1, n_iterations=MAX_ITERATIONS, history_stride=1)
    for optimizer in (widest, longest):
        assert optimizer.memory_estimate(problem) <= MAX_RUN_MEMORY
    sphere = FunctionProblem(lambda X: np.sum(X * X, axis=1), [-1.0] * 3, [1.0] * 3)
    optimizer = ParticleSwarm(n_particles=2000, n_iterations=300, seed=5, history_stride=1)
    tracemalloc.start()
    optimizer.optimize(sphere)
    _current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak <= optimizer.memory_estimate(sphere) * 1.5  # an estimate, not a fantasy
