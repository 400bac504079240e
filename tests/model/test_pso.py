"""Particle swarm: Eq. (5) by hand, known minima, constraints, seeds, callback and stop."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from optimiser_cases import (
    CONSTRAINED,
    CONSTRAINED_OPTIMUM,
    RASTRIGIN,
    ROSENBROCK,
    SPHERE,
    sphere,
    stop_from_another_thread,
)

from model.optimise.problem import FunctionProblem, SuspensionProblem
from model.optimise.pso import (
    ParticleSwarm,
    apply_boundary,
    inertia_weight,
    velocity_position_update,
)
from model.vehicle import QuarterCar

# ----------------------------------------------------------------------------- Eq. (5)


def test_one_velocity_and_position_update_by_hand():
    """Three particles in normalised coordinates, W = 0.5, c1 = 1, c2 = 2, clamp 0.2.

    p0: v = (0.5*0 + 0.5*(0.2-0.1) + 2*0.1*(0.5-0.1), 0.5*0.1 + 0.25*0 + 2*0.2*(0.6-0.2))
          = (0.13, 0.21 -> clamped 0.2);               y = (0.23, 0.40)
    p1: v = (-0.05 + 1*0 + 0.6*0, 0 + 0.5*0.1 + 0)  = (-0.05, 0.05);  y = (0.45, 0.55)
    p2: v = (0.025 + 0 + 0.5*(0.5-0.9), -0.025 + 1*0 + 1*(0.6-0.4))
          = (-0.175, 0.175);                           y = (0.725, 0.575)
    """
    y = np.array([[0.1, 0.2], [0.5, 0.5], [0.9, 0.4]])
    v = np.array([[0.0, 0.1], [-0.1, 0.0], [0.05, -0.05]])
    pbest = np.array([[0.2, 0.2], [0.5, 0.6], [0.8, 0.4]])
    gbest = np.array([0.5, 0.6])
    r1 = np.array([[0.5, 0.25], [1.0, 0.5], [0.0, 1.0]])
    r2 = np.array([[0.1, 0.2], [0.3, 0.0], [0.25, 0.5]])
    y_new, v_new = velocity_position_update(y, v, pbest, gbest, r1, r2, 0.5, 1.0, 2.0, 0.2)
    np.testing.assert_allclose(v_new, [[0.13, 0.2], [-0.05, 0.05], [-0.175, 0.175]], atol=1e-15)
    np.testing.assert_allclose(y_new, [[0.23, 0.4], [0.45, 0.55], [0.725, 0.575]], atol=1e-15)


def test_first_iteration_of_a_run_is_eq5_with_the_documented_draws():
    """The run's first step recomputed from the same Generator, in SI via the normalisation."""
    lower, upper = np.array([0.0, 10.0]), np.array([2.0, 30.0])
    span = upper - lower
    problem = FunctionProblem(lambda X: (X[:, 0] - 1.0) ** 2 + (X[:, 1] - 20.0) ** 2, lower, upper)
    W, c1, c2, clamp = 0.7298, 1.49618, 1.49618, 0.2
    run = ParticleSwarm(n_particles=3, n_iterations=1, seed=42, velocity_clamp=clamp).run(problem)
    progress = next(run)

    rng = np.random.default_rng(42)
    u = rng.random((3, 2))
    v = rng.uniform(-clamp, clamp, (3, 2))
    values = problem.evaluate(lower + u * span).objective
    gbest = u[np.argmin(values)]
    r1, r2 = rng.random((3, 2)), rng.random((3, 2))
    v = np.clip(W * v + c1 * r1 * (u - u) + c2 * r2 * (gbest - u), -clamp, clamp)
    u_new = np.clip(u + v, 0.0, 1.0)

    np.testing.assert_allclose(progress.positions, lower + u_new * span, rtol=1e-14)
    assert progress.n_evaluations == 6
    assert progress.iteration == 1


def test_boundary_handling():
    rng = np.random.default_rng(0)
    u = np.array([[-0.25, 0.5, 1.5], [2.5, 1.0, 0.0]])
    v = np.ones_like(u)
    clipped, v_clip = apply_boundary(u, v, "clip", rng)
    np.testing.assert_array_equal(clipped, [[0.0, 0.5, 1.0], [1.0, 1.0, 0.0]])
    np.testing.assert_array_equal(v_clip, [[0.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    reflected, v_ref = apply_boundary(u, v, "reflect", rng)
    np.testing.assert_allclose(reflected, [[0.25, 0.5, 0.5], [0.5, 1.0, 0.0]])
    np.testing.assert_array_equal(v_ref, [[-1.0, 1.0, -1.0], [-1.0, 1.0, 1.0]])
    reseeded, _ = apply_boundary(u, v, "random", rng)
    assert np.all((reseeded >= 0) & (reseeded <= 1))
    np.testing.assert_array_equal(reseeded[:, 1], u[:, 1])
    with pytest.raises(ValueError):
        apply_boundary(u, v, "teleport", rng)


def test_inertia_weight_schedules():
    assert inertia_weight(5, 100, "constant", 0.7298, 0.9, 0.4) == 0.7298
    assert inertia_weight(1, 11, "linear", 0.7, 0.9, 0.4) == pytest.approx(0.9)
    assert inertia_weight(6, 11, "linear", 0.7, 0.9, 0.4) == pytest.approx(0.65)
    assert inertia_weight(11, 11, "linear", 0.7, 0.9, 0.4) == pytest.approx(0.4)


def test_velocity_clamp_limits_each_step():
    swarm = ParticleSwarm(
        n_particles=10, n_iterations=30, seed=2, history_stride=1, velocity_clamp=0.05
    )
    result = swarm.optimize(SPHERE)
    positions = np.array([s["positions"] for s in result.history["snapshots"]])
    steps = np.abs(np.diff(positions, axis=0)) / (SPHERE.upper - SPHERE.lower)
    assert steps.max() <= 0.05 + 1e-12
    assert steps.max() > 0.04  # the clamp is reached, so the check can fail


# ----------------------------------------------------------------------------- minima


@pytest.mark.parametrize("boundary", ["clip", "reflect", "random"])
def test_sphere_minimum(boundary):
    result = ParticleSwarm(n_particles=30, n_iterations=300, seed=0, boundary=boundary).optimize(
        SPHERE
    )
    assert result.fun < 1e-10
    np.testing.assert_allclose(result.x_array, 0.0, atol=1e-5)


def test_rosenbrock_minimum():
    result = ParticleSwarm(n_particles=40, n_iterations=1500, seed=0).optimize(ROSENBROCK)
    assert result.fun < 1e-8
    np.testing.assert_allclose(result.x_array, 1.0, atol=1e-3)


@pytest.mark.parametrize("inertia", ["constant", "linear"])
def test_rastrigin_global_minimum(inertia):
    result = ParticleSwarm(n_particles=40, n_iterations=400, seed=0, inertia=inertia).optimize(
        RASTRIGIN
    )
    assert result.fun < 1e-8  # the nearest local minima are at f ~ 1
    np.testing.assert_allclose(result.x_array, 0.0, atol=1e-4)


@pytest.mark.parametrize("handling", ["feasibility", "penalty"])
def test_constrained_optimum(handling):
    result = ParticleSwarm(
        n_particles=40, n_iterations=500, seed=0, constraint_handling=handling
    ).optimize(CONSTRAINED)
    assert result.feasible and result.violation == 0.0
    np.testing.assert_allclose(result.x_array, CONSTRAINED_OPTIMUM, atol=2e-3)
    assert result.fun == pytest.approx(1.0, abs=5e-3)
    assert CONSTRAINED.is_feasible(result.x_array[None, :])[0]


# ----------------------------------------------------------------------------- seeds, counts


def test_same_seed_same_path_different_seed_different_path():
    def path(seed):
        run = ParticleSwarm(n_particles=8, n_iterations=20, seed=seed).run(RASTRIGIN)
        return np.array([progress.positions for progress in run])

    np.testing.assert_array_equal(path(5), path(5))
    assert not np.allclose(path(5), path(6))


def test_evaluations_are_counted_exactly():
    calls = []

    def counted(X):
        calls.append(X.shape[0])
        return sphere(X)

    problem = FunctionProblem(counted, [-1] * 3, [1] * 3)
    result = ParticleSwarm(n_particles=7, n_iterations=9, seed=0).optimize(problem)
    assert result.n_evaluations == sum(calls) == 7 * (9 + 1)
    assert result.history["n_evaluations"] == [7 * (j + 1) for j in range(1, 10)]


def test_run_is_steppable():
    run = ParticleSwarm(n_particles=5, n_iterations=4, seed=0).run(SPHERE)
    assert run.result().stop_reason == "running"
    iterations = [progress.iteration for progress in run]
    assert iterations == [1, 2, 3, 4]
    assert run.result().stop_reason == "max_iterations"
    assert list(run) == []


# ----------------------------------------------------------------------------- stopping


def test_callback_returning_true_stops_after_that_iteration():
    seen = []

    def callback(progress):
        seen.append(progress.iteration)
        return progress.iteration == 5

    result = ParticleSwarm(n_particles=5, n_iterations=100, seed=0).optimize(SPHERE, callback)
    assert seen == [1, 2, 3, 4, 5]
    assert result.iterations == 5 and result.stop_reason == "callback"
    assert result.n_evaluations == 5 * 6


def test_stop_from_another_thread_at_a_known_iteration():
    swarm = ParticleSwarm(n_particles=5, n_iterations=10_000, seed=0)
    result = stop_from_another_thread(swarm, SPHERE, at_iteration=7)
    assert result.iterations == 7 and result.stop_reason == "stopped"


def test_stop_from_another_thread_while_running():
    swarm = ParticleSwarm(n_particles=20, n_iterations=1_000_000, seed=0)
    last_seen = [0]
    seen_at_stop = []

    def stopper():
        while last_seen[0] < 50:
            threading.Event().wait(0.001)
        swarm.stop()
        seen_at_stop.append(last_seen[0])

    thread = threading.Thread(target=stopper)
    thread.start()

    def callback(progress):
        last_seen[0] = progress.iteration

    result = swarm.optimize(RASTRIGIN, callback)
    thread.join()
    assert result.stop_reason == "stopped"
    assert 50 <= result.iterations <= seen_at_stop[0] + 1


def test_stall_stop():
    result = ParticleSwarm(
        n_particles=20, n_iterations=5000, seed=0, stall_iterations=25, ftol=1e-6
    ).optimize(SPHERE)
    assert result.stop_reason == "stall"
    assert result.iterations < 5000
    best = np.array(result.history["best"])
    # no improvement above ftol during the last 25 iterations, and the run did improve
    assert best[-26] - best[-1] <= 1e-6
    assert result.fun < 1e-5


# ----------------------------------------------------------------------------- bad input


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="n_particles"):
        ParticleSwarm(n_particles=0)
    with pytest.raises(ValueError, match="velocity_clamp"):
        ParticleSwarm(velocity_clamp=0.0)
    with pytest.raises(ValueError, match="seed"):
        ParticleSwarm(seed=-3).optimize(SPHERE)


def test_lower_bound_above_upper_is_rejected():
    problem = SuspensionProblem()
    problem.kt_bounds = (2e6, 1.5e6)
    with pytest.raises(ValueError, match="kt_bounds"):
        ParticleSwarm(n_particles=5, n_iterations=5).optimize(problem)


def test_impossible_constraint_gives_an_infeasible_result():
    problem = SuspensionProblem(f_lo=16.0, f_hi=17.0)
    assert not problem.constraint_satisfiable()
    result = ParticleSwarm(n_particles=10, n_iterations=30, seed=0).optimize(problem)
    assert not result.feasible
    assert result.violation > 0.8  # 16 Hz - 15.17 Hz at the stiffest corner
    # the least-violating design is the stiffest corner
    np.testing.assert_allclose([result.x["kt"], result.x["ks"]], [2e6, 3e6], rtol=1e-6)


# ----------------------------------------------------------------------------- the paper


def test_printed_bounds_reach_the_better_of_two_basins():
    """The printed reading has two basins, ~18.8 kN (kt ~ 0.76e6, ks at its lower bound) and
    ~10.18 kN (kt at its lower bound, f at 9.8 Hz); the default swarm finds the better one."""
    problem = SuspensionProblem.preset("printed")
    for seed in range(4):
        result = ParticleSwarm(n_particles=70, n_iterations=300, seed=seed).optimize(problem)
        assert result.feasible
        assert result.fun < 10_200.0
        assert result.x["kt"] == pytest.approx(1e5)
        frequency = QuarterCar.from_design(result.x).unsprung_natural_frequency
        assert frequency == pytest.approx(9.8, abs=1e-6)


@pytest.mark.slow
def test_paper_problem_70_by_2000_beats_the_paper_design():
    problem = SuspensionProblem()
    paper = QuarterCar.preset("paper_pso")
    paper_value = problem.evaluate([[paper.kt, paper.ks, paper.cs]]).objective[0]
    result = ParticleSwarm(n_particles=70, n_iterations=2000, seed=0).optimize(problem)
    assert result.feasible
    assert result.n_evaluations == 70 * 2001
    assert result.fun <= paper_value
    frequency = QuarterCar.from_design(result.x).unsprung_natural_frequency
    assert 9.8 <= frequency <= 10.2
    # the reported value is the design's exact max |DTL|
    metric = QuarterCar.from_design(result.x).bump_response(problem.bump).metrics().max_abs_dtl
    assert result.fun == pytest.approx(metric, rel=1e-6)
    for name in ("kt", "ks", "cs"):
        low, high = getattr(problem, f"{name}_bounds")
        assert low <= result.x[name] <= high


@pytest.mark.parametrize("name, value", [("W", 1e30), ("W", 2.01), ("W_start", 1e30),
                                         ("W_end", 3.0), ("c1", 1e30), ("c2", 4.5)])
def test_absurd_swarm_coefficients_are_refused_with_their_range(name, value):
    """A careless W = 1e30 or c1 = 1e30 ran, its swarm pinned to the corners of the box
    (found by a reviewer); the largest sensible values are refused above, by name."""
    with pytest.raises(ValueError, match=rf"ParticleSwarm\.{name}' must be at most"):
        ParticleSwarm(**{name: value})
    ParticleSwarm(**{name: 2.0 if name.startswith("W") else 4.0})  # the limits themselves


@pytest.mark.parametrize("name, value", [("eta_crossover", 1e30), ("eta_mutation", 1001.0),
                                         ("blend_alpha", 1e30), ("mutation_sigma", 11.0)])
def test_absurd_ga_operator_settings_are_refused(name, value):
    from model.optimise.ga import GeneticAlgorithm

    with pytest.raises(ValueError, match=rf"GeneticAlgorithm\.{name}' must be at most"):
        GeneticAlgorithm(**{name: value})
