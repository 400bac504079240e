"""Multi-objective design: the objective vector against independent references, NSGA-II on the
optimiser contract (front, hypervolume, seed, stop, callback), decision support and export."""

from __future__ import annotations

import json
import math
import threading

import numpy as np
import pytest
from scipy.integrate import quad

from model.optimise.front import ParetoFront
from model.optimise.objectives import MultiEvaluation, default_objectives
from model.optimise.pareto import MAX_PARETO_POPULATION, NSGA2, ParetoResult
from model.optimise.problem import SuspensionProblem
from model.optimise.pso import ParticleSwarm
from model.optimise.road_kernel import road_variances
from model.road import RandomRoad
from tests.model.optimiser_cases import stop_from_another_thread

MB, MW, G = 4450.0, 550.0, 9.81
DEFAULTS = ("max_dtl_bump", "aw_random", "rms_sws_random")
PAPER = np.array([1997216.0, 123807.0, 21053.0])

# ISO 2631-1:1997 Table A.2, W_k (typed here from the standard, not imported)
F1, F2, Q1, F3, F4, Q4 = 0.4, 100.0, 2**-0.5, 12.5, 12.5, 0.63
F5, Q5, F6, Q6 = 2.37, 0.91, 3.35, 0.91


def wk(f):
    s = 2j * np.pi * f
    w = {k: 2 * np.pi * v for k, v in dict(w1=F1, w2=F2, w3=F3, w4=F4, w5=F5, w6=F6).items()}
    hh = s**2 / (s**2 + w["w1"] * s / Q1 + w["w1"] ** 2)
    hl = w["w2"] ** 2 / (s**2 + w["w2"] * s / Q1 + w["w2"] ** 2)
    ht = (1 + s / w["w3"]) / (1 + s / (Q4 * w["w4"]) + (s / w["w4"]) ** 2)
    hs = (1 + s / (Q5 * w["w5"]) + (s / w["w5"]) ** 2) / (
        1 + s / (Q6 * w["w6"]) + (s / w["w6"]) ** 2)
    return hh * hl * ht * hs * (w["w5"] / w["w6"]) ** 2


def responses(f, kt, ks, cs):
    """Per metre of road: body acceleration, SWS and DTL from the two equations of motion."""
    s = 2j * np.pi * f
    p = cs * s + ks
    # [mb s^2 + p, -p; -p, mw s^2 + p + kt] [xb, xw] = [0, kt]
    det = (MB * s**2 + p) * (MW * s**2 + p + kt) - p * p
    xb = p * kt / det
    xw = (MB * s**2 + p) * kt / det
    return {"ba": s**2 * xb, "sws": xb - xw, "dtl": kt * (xw - 1.0)}


def quad_rms(design, output, road, weighted=False):
    """RMS by scipy quad over the band, split at the damped modal frequencies."""
    kt, ks, cs = design
    roots = np.roots([MB * MW, cs * (MB + MW), ks * (MB + MW) + kt * MB, cs * kt, ks * kt])
    lo, hi = road.f_min, road.f_max
    if weighted:
        lo, hi = max(lo, 0.5), min(hi, 80.0)
    peaks = sorted(abs(r.imag) / (2 * np.pi) for r in roots if r.imag > 0)
    points = sorted({lo, hi, *[p for p in peaks if lo < p < hi]})

    def integrand(f):
        h = responses(f, kt, ks, cs)[output]
        value = abs(h) ** 2 * road.G * road.speed ** (road.n - 1) / f**road.n
        return value * abs(wk(f)) ** 2 if weighted else value

    total = sum(quad(integrand, a, b, epsabs=0, epsrel=1e-13, limit=500)[0]
                for a, b in zip(points[:-1], points[1:], strict=False))
    return math.sqrt(total)


DESIGNS = [PAPER, np.array([1705449.0, 622180.0, 26582.0]), np.array([1.5e6, 3e6, 1e4]),
           np.array([2e6, 1e5, 3e5]), np.array([1.8e6, 4e5, 500.0])]


@pytest.mark.parametrize("design", DESIGNS, ids=lambda d: f"kt{d[0]:.0f}-ks{d[1]:.0f}-cs{d[2]:.0f}")
def test_random_road_objectives_match_quad(design):
    road = RandomRoad()
    variances = road_variances(design[None, :], road, MB, MW)
    for output in ("ba", "sws", "dtl"):
        reference = quad_rms(design, output, road)
        assert math.sqrt(variances[output][0]) == pytest.approx(reference, rel=1e-9)
    assert math.sqrt(variances["aw"][0]) == pytest.approx(quad_rms(design, "ba", road, True),
                                                          rel=1e-9)


def test_objective_vector_columns_and_dlc():
    problem = SuspensionProblem(
        objectives=("aw_random", "rms_sws_random", "rms_dtl_random", "dlc_random"))
    values = problem.evaluate_objectives(PAPER[None, :]).objectives[0]
    road = RandomRoad()
    assert values[0] == pytest.approx(quad_rms(PAPER, "ba", road, True), rel=1e-9)
    assert values[1] == pytest.approx(quad_rms(PAPER, "sws", road), rel=1e-9)
    assert values[3] == pytest.approx(values[2] / ((MB + MW) * G), rel=1e-12)


def test_problem_accepts_objective_tuples_and_refuses_unknown_names():
    assert SuspensionProblem(objectives=DEFAULTS).objective_names == DEFAULTS
    assert SuspensionProblem(objectives="max_dtl_bump,dlc_random").objectives == [
        "max_dtl_bump", "dlc_random"]
    assert SuspensionProblem().objective_names == ("max_dtl_bump",)
    with pytest.raises(ValueError, match="comfort"):
        SuspensionProblem(objectives=["comfort"])
    assert default_objectives() == DEFAULTS


def test_multi_evaluation_refuses_a_feasible_flag_on_a_violation():
    with pytest.raises(ValueError, match="feasible"):
        MultiEvaluation(("a",), [[1.0]], [0.5], [True])


# ----------------------------------------------------------------------------- NSGA-II


def small_run(seed=3, population=24, generations=12, objectives=DEFAULTS):
    problem = SuspensionProblem(objectives=objectives)
    return problem, NSGA2(population_size=population, n_generations=generations,
                          seed=seed).optimize(problem)


def dominates(a, b):
    """(k,) bool: row i of a dominates b (a: (k, m), b: (m,))."""
    return np.all(a <= b, axis=1) & np.any(a < b, axis=1)


@pytest.mark.parametrize(
    "objectives", [DEFAULTS, ("rms_ba_random", "rms_dtl_random", "rms_sws_random")]
)
def test_front_is_non_dominated_feasible_and_re_evaluates_on_the_single_objective_path(
    objectives,
):
    # rms_ba/rms_dtl's single-objective path is RandomRoadGrid (model.spectral, numpy), not the
    # compiled kernel of the objective vector: two implementations of the band integral
    problem, result = small_run(objectives=objectives)
    front = result.front
    assert len(front) > 3 and result.feasible
    assert np.all(front.violation == 0) and np.all(problem.is_feasible(front.X))
    for i in range(len(front)):
        assert not dominates(np.delete(front.F, i, axis=0), front.F[i]).any()
    for k, name in enumerate(front.objectives):
        single = SuspensionProblem(objective=name).evaluate(front.X).objective
        np.testing.assert_allclose(front.F[:, k], single, rtol=1e-9, atol=0)
    assert result.n_evaluations == 24 * 13
    assert result.iterations == 12 and result.stop_reason == "max_iterations"


def test_hypervolume_never_decreases_and_is_reproducible_with_a_seed():
    _, first = small_run(seed=5)
    _, again = small_run(seed=5)
    _, other = small_run(seed=6)
    hv = np.array(first.history["hypervolume"])
    assert len(hv) == 13 and np.all(np.diff(hv) >= 0) and hv[-1] > hv[0]
    assert first.history["hypervolume"] == again.history["hypervolume"]
    np.testing.assert_array_equal(first.front.X, again.front.X)
    assert first.hv_reference == other.hv_reference  # fixed by the problem, not the seed
    assert first.history["hypervolume"] != other.history["hypervolume"]


def test_hypervolume_of_a_known_front():
    # two points in the unit box [ideal 0, reference 1]: 0.5 x 1 + 0.5 x 0.5 = 0.75 (2-D)
    from model.optimise.pareto import HypervolumeReference

    reference = HypervolumeReference((0.0, 0.0), (2.0, 4.0))
    assert reference.hypervolume(np.array([[0.0, 2.0], [1.0, 0.0]])) == pytest.approx(0.75)


def test_generator_seed_is_used_and_recorded():
    problem = SuspensionProblem(objectives=DEFAULTS)
    a = NSGA2(population_size=16, n_generations=4, seed=np.random.default_rng(9)).optimize(problem)
    b = NSGA2(population_size=16, n_generations=4, seed=np.random.default_rng(9)).optimize(problem)
    assert a.settings["seed"]["generator"] == "PCG64"
    np.testing.assert_array_equal(a.front.F, b.front.F)


def test_stop_from_another_thread_ends_at_that_generation():
    problem = SuspensionProblem(objectives=DEFAULTS)
    result = stop_from_another_thread(NSGA2(population_size=16, n_generations=50, seed=1),
                                      problem, at_iteration=3)
    assert result.iterations == 3 and result.stop_reason == "stopped"
    assert len(result.history["hypervolume"]) == 4


def test_callback_returning_true_stops():
    problem = SuspensionProblem(objectives=DEFAULTS)
    seen = []

    def callback(progress):
        seen.append((progress.iteration, progress.hypervolume, len(progress.front)))
        return progress.iteration == 2

    result = NSGA2(population_size=16, n_generations=50, seed=1).optimize(problem, callback)
    assert [s[0] for s in seen] == [1, 2]
    assert result.iterations == 2 and result.stop_reason == "callback"
    assert seen[-1][1] == result.hypervolume


class SlowProblem:
    """Two objectives; every evaluation call is counted and can block (for the stop test)."""

    names = ("x0", "x1")
    lower = np.zeros(2)
    upper = np.ones(2)
    objective_names = ("f1", "f2")

    def __init__(self):
        self.calls = 0
        self.block = False
        self.entered = threading.Event()
        self.release = threading.Event()

    def objectives_evaluator(self):
        def evaluate(X):
            if self.block:
                self.calls += 1
                self.entered.set()
                self.release.wait(30)
            F = np.column_stack([X[:, 0], 1 - np.sqrt(X[:, 0]) + X[:, 1]])
            return MultiEvaluation.from_values(self.objective_names, F, np.zeros(len(X)))

        return evaluate


def test_stop_is_checked_between_evaluation_chunks_of_one_generation():
    problem = SlowProblem()
    optimizer = NSGA2(population_size=MAX_PARETO_POPULATION, n_generations=5, seed=0)
    run = optimizer.run(problem)
    run._chunk = 100  # the first step: the reference set, then generation 0, in chunks of 100
    problem.block = True
    thread = threading.Thread(target=run.advance)
    thread.start()
    assert problem.entered.wait(30)
    optimizer.stop()
    problem.release.set()
    thread.join(30)
    assert problem.calls == 1  # the first chunk finished, no second one started
    assert run.finished and run.stop_reason == "stopped"
    result = run.result()
    assert result.iterations == 0 and result.hv_reference is None
    assert ParetoResult.from_json(result.to_json()).hv_reference is None


@pytest.mark.slow
def test_default_run_reaches_the_single_objective_optimum_and_no_random_design_dominates():
    problem = SuspensionProblem(objectives=DEFAULTS)
    result = NSGA2(seed=1).optimize(problem)  # 100 x 200
    pso = ParticleSwarm(n_particles=70, n_iterations=2000, seed=0).optimize(
        SuspensionProblem(objective="max_dtl_bump"))
    assert pso.fun == pytest.approx(7467.6, rel=2e-4)
    best = result.front.best_for("max_dtl_bump")["max_dtl_bump"]
    assert pso.fun <= best * (1 + 1e-9) and best <= pso.fun * 1.005
    # a large random feasible sample: kt and cs uniform, the frequency uniform in the band
    rng = np.random.default_rng(123)
    n = 20000
    kt = rng.uniform(1.5e6, 2e6, n)
    f = rng.uniform(9.8, 10.2, n)
    ks = MW * (2 * np.pi * f) ** 2 - kt
    keep = (ks >= 1e5) & (ks <= 3e6)
    X = np.column_stack([kt, ks, rng.uniform(1e4, 3e5, n)])[keep]
    sample = problem.evaluate_objectives(X)
    assert sample.feasible.all()
    # The archive front of 100 x 200 is converged to about 0.1-1 %: some random designs
    # dominate members by that little (measured: at most 1.5 %, median 0.15 %, seed 1), none
    # by 2 % in every objective.
    for member in result.front.F:
        assert not dominates(sample.objectives, member * (1 - 0.02)).any()
    assert np.all(np.diff(result.history["hypervolume"]) >= 0)


# ----------------------------------------------------------------------------- decisions


def line_front(n=101):
    t = np.linspace(0.0, 1.0, n)
    return ParetoFront(("x",), ("f1", "f2"), t[:, None], np.column_stack([t, 1 - t]),
                       np.zeros(n), np.ones(n, bool))


def test_compromise_of_a_linear_front_is_its_middle_and_weights_move_it():
    front = line_front()
    assert front.compromise()["f1"] == pytest.approx(0.5)
    # pseudo-weight of f1 is 1 - f1: weight 0.8 on f1 picks f1 = 0.2
    assert front.compromise([0.8, 0.2])["f1"] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="weights"):
        front.compromise([1.0])


def test_knee_of_a_front_with_a_corner_is_the_corner():
    # f2 = 1 - 4 f1 down to (0.2, 0.2), then f2 = 0.2 - 0.25 (f1 - 0.2): a sharp corner
    a = np.linspace(0.0, 0.2, 41)
    b = np.linspace(0.2, 1.0, 161)[1:]
    F = np.vstack([np.column_stack([a, 1 - 4 * a]), np.column_stack([b, 0.2 - 0.25 * (b - 0.2)])])
    front = ParetoFront(("x",), ("f1", "f2"), F[:, :1], F, np.zeros(len(F)), np.ones(len(F), bool))
    knee = front.knee()
    assert knee["f1"] == pytest.approx(0.2) and knee["f2"] == pytest.approx(0.2)


def test_best_for_members_and_exports_round_trip(tmp_path):
    problem, result = small_run(population=16, generations=4)
    front = result.front
    for k, name in enumerate(front.objectives):
        assert front.best_for(name)[name] == front.F[:, k].min()
    member = front.members()[0]
    assert list(member) == ["kt", "ks", "cs", *DEFAULTS, "violation", "feasible"]
    text = front.to_csv(tmp_path / "front.csv")
    lines = text.splitlines()
    assert lines[0] == "kt,ks,cs,max_dtl_bump,aw_random,rms_sws_random,violation,feasible"
    assert len(lines) == len(front) + 1
    assert float(lines[1].split(",")[0]) == member["kt"]
    again = ParetoResult.from_json(result.to_json())
    np.testing.assert_array_equal(again.front.F[np.lexsort(again.front.F.T[::-1])],
                                  front.F[front.order()])
    assert again.history == result.history and again.hv_reference == result.hv_reference
    assert json.loads(front.to_json())["members"][0] == member
    with pytest.raises(ValueError, match="not on this front"):
        front.best_for("rms_dtl_random")


def test_cli_pareto_writes_the_front_and_refuses_an_unknown_objective(tmp_path, capsys):
    from model.cli import main

    json_path, csv_path = tmp_path / "front.json", tmp_path / "front.csv"
    status = main(["pareto", "--population", "12", "--generations", "3", "--seed", "2",
                   "--no-progress", "--json", str(json_path), "--csv", str(csv_path)])
    assert status == 0
    out = capsys.readouterr().out
    assert "knee" in out and "paper PSO design" in out and "48 evaluations" in out
    result = ParetoResult.from_json(json_path.read_text())
    assert result.iterations == 3 and result.objectives == DEFAULTS
    assert len(csv_path.read_text().splitlines()) == len(result.front) + 1
    with pytest.raises(SystemExit):
        main(["pareto", "--objectives", "max_dtl_bump,comfort"])
    assert "unknown objective 'comfort'" in capsys.readouterr().err


def test_cli_sensitivity_writes_indices_and_tornado(tmp_path, capsys):
    from model.cli import main

    path = tmp_path / "s.json"
    assert main(["sensitivity", "--n-base", "64", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert set(data["sobol"]["indices"]) == set(DEFAULTS)
    assert data["tornado"]["step"] == 0.1
    assert "Tornado around paper_pso" in capsys.readouterr().out
