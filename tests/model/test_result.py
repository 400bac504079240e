"""Progress records, OptimizationResult (JSON round trip), seeds and Deb's ranking."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from model.optimise.problem import Evaluation, FunctionProblem
from model.optimise.pso import ParticleSwarm
from model.optimise.result import OptimizationResult, Progress
from model.optimise.run import RunRecorder, best_index, generator_from_seed, ranking_keys


def sphere(X):
    return (X**2).sum(axis=1)


def sum_at_least_four(X):
    """Impossible within [-1, 1]^3: x0 + x1 + x2 >= 4."""
    return 4.0 - X.sum(axis=1)


SPHERE = FunctionProblem(sphere, [-1, -1, -1], [1, 1, 1])
IMPOSSIBLE = FunctionProblem(sphere, [-1, -1, -1], [1, 1, 1], constraint=sum_at_least_four)


def nan_equal(a, b) -> bool:
    """Structural equality with NaN == NaN, arrays compared by value."""
    if isinstance(a, dict):
        return (
            isinstance(b, dict) and a.keys() == b.keys() and all(nan_equal(a[k], b[k]) for k in a)
        )
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(nan_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def test_progress_holds_read_only_copies():
    positions = np.zeros((2, 3))
    progress = Progress(
        iteration=1,
        n_evaluations=4,
        best_x={"x0": 0.0},
        best_fun=0.0,
        best_violation=0.0,
        positions=positions,
        values=np.zeros(2),
        feasible=np.ones(2, bool),
        mean_feasible=0.0,
        elapsed=0.0,
    )
    positions[0, 0] = 5.0
    assert progress.positions[0, 0] == 0.0
    with pytest.raises(ValueError):
        progress.positions[0, 0] = 1.0
    with pytest.raises(AttributeError):
        progress.iteration = 2
    assert progress.best_feasible


def test_result_fields_and_history_lengths():
    result = ParticleSwarm(n_particles=6, n_iterations=75, seed=1, history_stride=10).optimize(
        SPHERE
    )
    assert set(result.x) == {"x0", "x1", "x2"}
    assert result.iterations == 75
    assert result.n_evaluations == 6 * 76
    for key in ("iteration", "n_evaluations", "best", "best_violation", "mean_feasible"):
        assert len(result.history[key]) == 75
    # every one of the first EARLY_SNAPSHOTS (50) iterations, then every 10th, and the last
    assert [s["iteration"] for s in result.history["snapshots"]] == [*range(51), 60, 70, 75]
    assert result.history["snapshots"][0]["positions"].shape == (6, 3)
    assert np.all(np.diff(result.history["best"]) <= 0)  # the best never gets worse
    assert result.history["best"][-1] == result.fun
    assert result.settings["seed"] == 1
    assert result.settings["n_particles"] == 6
    assert result.settings["problem"]["type"] == "FunctionProblem"
    assert result.algorithm == "pso"


def test_json_round_trip_is_lossless():
    result = ParticleSwarm(n_particles=5, n_iterations=12, seed=3, history_stride=4).optimize(
        SPHERE
    )
    text = result.to_json()
    back = OptimizationResult.from_json(text)
    assert back.to_dict() == result.to_dict()
    assert nan_equal(back.history, result.history)
    assert back.x == result.x and back.fun == result.fun and back.settings == result.settings
    assert isinstance(back.history["snapshots"][1]["positions"], np.ndarray)
    assert json.loads(text)["x"] == result.x


def test_json_is_strict_even_when_nothing_is_feasible():
    result = ParticleSwarm(n_particles=5, n_iterations=5, seed=0).optimize(IMPOSSIBLE)
    assert not result.feasible and result.violation > 0
    assert all(math.isnan(v) for v in result.history["mean_feasible"])
    text = result.to_json()
    assert "NaN" not in text
    back = OptimizationResult.from_json(text)
    assert all(math.isnan(v) for v in back.history["mean_feasible"])
    assert back.to_dict() == result.to_dict()
    assert not back.feasible


def test_seed_records():
    _, record = generator_from_seed(7)
    assert record == 7
    rng, record = generator_from_seed(None)
    assert isinstance(record, int)
    assert np.random.default_rng(record).random() == rng.random()  # None is repeatable
    generator = np.random.default_rng(5)
    state = generator.bit_generator.state
    same, record = generator_from_seed(generator)
    assert same is generator
    assert record == {"generator": "PCG64", "state": state}
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(ValueError, match="seed"):
            generator_from_seed(bad)


def test_generator_seed_is_recorded_and_reproducible():
    result = ParticleSwarm(n_particles=4, n_iterations=6, seed=np.random.default_rng(11)).optimize(
        SPHERE
    )
    assert result.settings["seed"]["generator"] == "PCG64"
    json.dumps(result.settings)  # the state is JSON-ready
    generator = np.random.default_rng()
    generator.bit_generator.state = result.settings["seed"]["state"]
    again = ParticleSwarm(n_particles=4, n_iterations=6, seed=generator).optimize(SPHERE)
    assert again.x == result.x


def test_none_seed_is_recorded_and_reproduces_the_run():
    first = ParticleSwarm(n_particles=4, n_iterations=8).optimize(SPHERE)
    again = ParticleSwarm(n_particles=4, n_iterations=8, seed=first.settings["seed"]).optimize(
        SPHERE
    )
    assert again.x == first.x


def test_debs_rules():
    # feasible 5 beats feasible 7; feasible beats any infeasible; smaller violation wins
    evaluation = Evaluation.from_values([7.0, 5.0, -100.0, 1.0], [0.0, 0.0, 0.3, 0.1])
    primary, secondary = ranking_keys(evaluation, "feasibility", 0.0)
    order = np.lexsort((secondary, primary))
    assert order.tolist() == [1, 0, 3, 2]
    assert best_index(primary, secondary) == 1
    primary, secondary = ranking_keys(evaluation, "penalty", 100.0)
    np.testing.assert_allclose(primary, [7.0, 5.0, -70.0, 11.0])
    with pytest.raises(ValueError):
        ranking_keys(evaluation, "wishful", 0.0)


def test_recorder_never_trades_a_feasible_best_for_an_infeasible_one():
    recorder = RunRecorder(
        SPHERE, algorithm="test", settings={}, history_stride=1, ftol=0.0, stall_iterations=0
    )
    recorder.observe(np.array([[0.5, 0, 0]]), Evaluation.from_values([0.25], [0.0]))
    recorder.observe(np.array([[0.0, 0, 0]]), Evaluation.from_values([0.0], [0.01]))
    assert recorder.best_fun == 0.25 and recorder.best_violation == 0.0
    recorder.observe(np.array([[0.1, 0, 0]]), Evaluation.from_values([0.01], [0.0]))
    assert recorder.best_fun == 0.01
    assert recorder.result("max_iterations").feasible


def test_recorder_counts_evaluations_and_reads_nan_as_worst():
    problem = FunctionProblem(lambda X: np.where(X[:, 0] > 0, np.nan, X[:, 0]), [-1], [1])
    recorder = RunRecorder(
        problem, algorithm="test", settings={}, history_stride=1, ftol=0.0, stall_iterations=0
    )
    evaluation = recorder.evaluate(np.array([[0.5], [-0.5]]))
    assert recorder.n_evaluations == 2
    assert evaluation.objective.tolist() == [math.inf, -0.5]
    assert recorder.best_x.tolist() == [-0.5]
