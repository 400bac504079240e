"""Problems: the paper's suspension problem (bounds, constraint, objectives) and FunctionProblem."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from model.objective import max_abs_dtl
from model.optimise.problem import (
    BOUNDS_PRESETS,
    Evaluation,
    FunctionProblem,
    SuspensionProblem,
    random_road_rms,
)
from model.road import Bump, RandomRoad
from model.vehicle import QuarterCar

PAPER_PSO = QuarterCar.preset("paper_pso")
SUN_GA = QuarterCar.preset("sun2007_ga")


def design_row(car: QuarterCar) -> np.ndarray:
    return np.array([[car.kt, car.ks, car.cs]])


def stiffness_sum_for(frequency_hz: float, mw: float = 550.0) -> float:
    """k_s + k_t giving the unsprung natural frequency ``frequency_hz``."""
    return mw * (2 * math.pi * frequency_hz) ** 2


# ----------------------------------------------------------------------------- Evaluation


def test_evaluation_is_read_only_and_consistent():
    evaluation = Evaluation.from_values([1.0, 2.0], [0.0, 0.5])
    assert evaluation.feasible.tolist() == [True, False]
    with pytest.raises(ValueError):
        evaluation.objective[0] = 3.0
    with pytest.raises(ValueError, match="one value per design"):
        Evaluation(objective=[1.0], violation=[0.0, 0.0], feasible=[True, True])
    with pytest.raises(ValueError, match=">= 0"):
        Evaluation.from_values([1.0], [-0.1])
    with pytest.raises(ValueError, match="cannot be feasible"):
        Evaluation(objective=[1.0], violation=[0.5], feasible=[True])


# ----------------------------------------------------------------------------- FunctionProblem


def test_function_problem_objective_and_summed_violation():
    problem = FunctionProblem(
        lambda X: (X**2).sum(axis=1),
        lower=[-1, -1],
        upper=[1, 1],
        constraint=lambda X: np.column_stack([X[:, 0] - 0.5, 0.2 - X[:, 1]]),
    )
    evaluation = problem.evaluate([[1.0, 0.0], [0.0, 0.5]])
    np.testing.assert_allclose(evaluation.objective, [1.0, 0.25])
    # first: 0.5 over g1 and 0.2 over g2; second: feasible
    np.testing.assert_allclose(evaluation.violation, [0.7, 0.0])
    assert evaluation.feasible.tolist() == [False, True]
    assert problem.names == ("x0", "x1")


def test_function_problem_row_wise_function():
    problem = FunctionProblem(lambda x: float(x.sum()), [0, 0, 0], [1, 1, 1], vectorized=False)
    np.testing.assert_allclose(problem.evaluate(np.eye(3) * 0.5).objective, [0.5] * 3)


def test_function_problem_rejects_bad_bounds_naming_the_variable():
    with pytest.raises(ValueError, match="'b'.*above"):
        FunctionProblem(np.sum, [0, 2], [1, 1], names=["a", "b"])
    with pytest.raises(ValueError, match="finite"):
        FunctionProblem(np.sum, [0, -np.inf], [1, 1])
    with pytest.raises(ValueError, match="shape"):
        FunctionProblem(lambda X: X.sum(1), [0, 0], [1, 1]).evaluate(np.zeros((2, 3)))


# ----------------------------------------------------------------------------- bounds


def test_default_bounds_are_the_swapped_reading_and_admit_the_paper_design():
    problem = SuspensionProblem()
    assert problem.bounds_reading == "swapped"
    np.testing.assert_array_equal(problem.lower, [1.5e6, 1e5, 1e4])
    np.testing.assert_array_equal(problem.upper, [2e6, 3e6, 3e5])
    x = design_row(PAPER_PSO)[0]
    assert np.all((problem.lower <= x) & (x <= problem.upper))
    assert problem.is_feasible(design_row(PAPER_PSO))[0]


def test_printed_preset_excludes_the_paper_design():
    problem = SuspensionProblem.preset("printed")
    assert problem.bounds_reading == "printed"
    np.testing.assert_array_equal(problem.lower, [1e5, 1.5e6, 1e4])
    np.testing.assert_array_equal(problem.upper, [3e6, 2e6, 3e5])
    assert PAPER_PSO.ks < problem.lower[1]
    assert SuspensionProblem(ks_bounds=(1e5, 2e6)).bounds_reading == "custom"
    assert set(BOUNDS_PRESETS) == {"swapped", "printed"}
    with pytest.raises(ValueError, match="unknown bounds preset"):
        SuspensionProblem.preset("upside-down")


def test_lower_bound_above_upper_is_an_error_naming_the_parameter():
    with pytest.raises(ValueError, match="ks_bounds.*above"):
        SuspensionProblem(ks_bounds=(3e6, 1e5))
    problem = SuspensionProblem()
    problem.cs_bounds = (3e5, 1e4)  # set later: caught before any use
    with pytest.raises(ValueError, match="cs_bounds"):
        problem.evaluate(design_row(PAPER_PSO))
    with pytest.raises(ValueError, match="cs_bounds"):
        _ = problem.lower
    with pytest.raises(ValueError, match=r"kt_bounds.*lower end 0 N/m.*admissible range 1e\+04"):
        SuspensionProblem(kt_bounds=(0.0, 2e6))


def test_f_lo_above_f_hi_is_an_error():
    with pytest.raises(ValueError, match="f_lo"):
        SuspensionProblem(f_lo=10.5, f_hi=10.0)


# ----------------------------------------------------------------------------- constraint


def test_unsprung_frequency_matches_the_quarter_car():
    problem = SuspensionProblem()
    for car in (PAPER_PSO, SUN_GA):
        assert problem.unsprung_frequency(design_row(car))[0] == pytest.approx(
            car.unsprung_natural_frequency, rel=1e-14
        )
    assert problem.unsprung_frequency(design_row(PAPER_PSO))[0] == pytest.approx(9.8835, abs=1e-4)


@pytest.mark.parametrize(
    ("frequency", "violation"), [(9.8, 0.0), (10.2, 0.0), (10.0, 0.0), (9.5, 0.3), (10.6, 0.4)]
)
def test_violation_is_the_distance_to_the_band_in_hz(frequency, violation):
    problem = SuspensionProblem()
    kt = 1.8e6
    ks = stiffness_sum_for(frequency) - kt
    got = problem.violation([[kt, ks, 2e4]])[0]
    assert got == pytest.approx(violation, abs=1e-9)
    assert problem.is_feasible([[kt, ks, 2e4]])[0] == (violation == 0.0)


def test_frequency_range_and_satisfiability():
    problem = SuspensionProblem()
    low, high = problem.frequency_range()
    assert low == pytest.approx(math.sqrt((1e5 + 1.5e6) / 550) / (2 * math.pi))
    assert high == pytest.approx(math.sqrt((3e6 + 2e6) / 550) / (2 * math.pi))
    assert problem.constraint_satisfiable()
    assert not SuspensionProblem(f_lo=16.0, f_hi=17.0).constraint_satisfiable()
    assert not SuspensionProblem(f_lo=5.0, f_hi=8.0).constraint_satisfiable()
    # touching the band at a single corner still counts
    assert SuspensionProblem(f_lo=high, f_hi=high + 1).constraint_satisfiable()
    # every corner of an unsatisfiable box is infeasible
    impossible = SuspensionProblem(f_lo=16.0, f_hi=17.0)
    corners = np.array(np.meshgrid(*zip(impossible.lower, impossible.upper, strict=True)))
    assert not impossible.is_feasible(corners.reshape(3, -1).T).any()


# ----------------------------------------------------------------------------- objectives


def test_bump_objective_is_the_compiled_max_abs_dtl_and_the_exact_response():
    problem = SuspensionProblem()
    X = np.vstack([design_row(PAPER_PSO), design_row(SUN_GA)])
    evaluation = problem.evaluate(X)
    np.testing.assert_array_equal(evaluation.objective, max_abs_dtl(X, problem.bump, 4450, 550))
    metric = PAPER_PSO.bump_response(problem.bump).metrics().max_abs_dtl
    assert evaluation.objective[0] == pytest.approx(metric, rel=1e-6)
    # NOTES.md: 8.49 kN (PSO) and 15.99 kN (GA) at a = 0.035 m
    assert evaluation.objective / 1e3 == pytest.approx([8.49, 15.99], abs=0.01)
    assert evaluation.feasible.tolist() == [True, False]


def test_bump_objective_is_linear_in_the_half_height():
    X = np.vstack([design_row(PAPER_PSO), design_row(SUN_GA)])
    low = SuspensionProblem(bump=Bump(half_height=0.035)).evaluate(X).objective
    high = SuspensionProblem(bump=Bump(half_height=0.05)).evaluate(X).objective
    np.testing.assert_allclose(high, low * 0.05 / 0.035, rtol=1e-12)


@pytest.mark.parametrize("car", [PAPER_PSO, SUN_GA], ids=["paper_pso", "sun2007_ga"])
def test_random_road_objectives_agree_with_road_response(car):
    road = RandomRoad()
    rms = car.road_response(road, n_freq=2000).rms
    dtl = SuspensionProblem(objective="rms_dtl_random").evaluate(design_row(car)).objective[0]
    ba = SuspensionProblem(objective="rms_ba_random").evaluate(design_row(car)).objective[0]
    assert dtl == pytest.approx(rms["dtl"], rel=1e-12)
    assert ba == pytest.approx(rms["ba"], rel=1e-12)


def test_random_road_rms_against_state_space_quadrature():
    """Independent check: |C (sI - A)^-1 B + D|^2 S(f) integrated by adaptive quadrature."""
    road = RandomRoad()
    car = PAPER_PSO
    ss = car.state_space()
    rows = {"ba": ss.outputs.index("body_acc"), "dtl": ss.outputs.index("dtl")}

    def power(f: float, row: int) -> float:
        s = 2j * math.pi * f
        h = ss.C[row] @ np.linalg.solve(s * np.eye(4) - ss.A, ss.B[:, 0]) + ss.D[row, 0]
        return abs(h) ** 2 * float(road.psd(f))

    got = random_road_rms(design_row(car), road, car.mb, car.mw, n_freq=4000)
    for key, row in rows.items():
        variance, _ = quad(power, road.f_min, road.f_max, args=(row,), limit=400, epsrel=1e-10)
        assert got[key][0] == pytest.approx(math.sqrt(variance), rel=1e-6)


def test_random_road_batch_matches_single_designs():
    rng = np.random.default_rng(3)
    problem = SuspensionProblem(objective="rms_dtl_random")
    X = problem.lower + rng.random((5, 3)) * (problem.upper - problem.lower)
    batch = problem.evaluate(X).objective
    single = [problem.evaluate(x[None, :]).objective[0] for x in X]
    np.testing.assert_allclose(batch, single, rtol=1e-13)


def test_describe_is_json_ready():
    description = SuspensionProblem.preset("printed", objective="rms_ba_random").describe()
    assert json.loads(json.dumps(description)) == description
    assert description["bounds_reading"] == "printed"
    assert description["bump"]["half_height"] == 0.035


def test_a_description_gives_back_the_same_problem():
    """A result records its problem with describe(); from_description rebuilds it (the page
    describes a kept run on its own problem), with the same objective values."""
    problem = SuspensionProblem(
        objective="rms_ba_random", mb=4000.0, mw=600.0, kt_bounds=(1.4e6, 2.1e6),
        ks_bounds=(2e5, 2e6), cs_bounds=(1.2e4, 2e5), f_lo=9.5, f_hi=10.5,
        bump=Bump(half_height=0.05, length=1.2, speed=3.0, start=0.3),
        road=RandomRoad(G=8e-6, n=2.2, speed=15.0, f_min=0.5, f_max=25.0), n_freq=800,
    )
    described = json.loads(json.dumps(problem.describe()))  # as stored with a result
    rebuilt = SuspensionProblem.from_description(described)
    assert rebuilt.describe() == described
    X = np.array([[1.8e6, 4e5, 2e4], [1.5e6, 1e6, 1.5e5]])
    np.testing.assert_allclose(rebuilt.objective_values(X), problem.objective_values(X),
                               rtol=1e-12)
    with pytest.raises(ValueError, match="not a SuspensionProblem"):
        SuspensionProblem.from_description({"type": "FunctionProblem"})
