"""The optimisation tab without a browser: requests, runs, what the figures receive, Apply.

Outside a server nothing polls, so each test runs the worker to its end (``join``) and then
calls ``flush()`` itself, exactly what the page's periodic callback does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dashboard.optimisation import (
    OptimisationView,
    log_ticks,
    objective_axis_label,
    paper_design_objective,
    request_problem,
    requested_evaluations,
    result_markdown,
)
from dashboard.state import AppState
from model.optimise.ga import GeneticAlgorithm
from model.optimise.problem import BOUNDS_PRESETS, SuspensionProblem, unsprung_natural_frequency
from model.optimise.pso import ParticleSwarm


def small_view(algorithm="pso", **settings) -> OptimisationView:
    state = AppState(algorithm=algorithm)
    if algorithm == "pso":
        state.pso.param.update(n_particles=12, n_iterations=25, seed=5, **settings)
    else:
        state.ga.param.update(population_size=12, n_generations=25, seed=5, **settings)
    return OptimisationView(state=state)


def run_to_end(view: OptimisationView) -> None:
    assert view.start_run(), view.message
    assert view.join(120)
    view.flush()


def test_run_then_stop_changes_the_state():
    view = small_view()
    view.state.max_evaluations = 10**8
    view.state.pso.n_iterations = 10**6  # a run that only Stop ends
    assert view.state.result is None and not view.running
    assert view.start_run()
    assert view.running and view.stop_button.disabled is False and view.run_button.disabled
    assert not view.start_run()  # a second Run while running is ignored
    view.stop_run()
    assert view.join(30)
    view.flush()
    result = view.state.result
    assert not view.running and view.run_button.disabled is False and view.stop_button.disabled
    assert result is not None and result.stop_reason == "stopped"
    assert result.iterations < 10**6
    assert view.apply_button.disabled is False
    assert "stopped by the user" in view.status_text.object


def test_progress_fills_the_convergence_and_swarm_data_in_display_units():
    view = small_view()
    run_to_end(view)
    result = view.state.result
    data = view.convergence.source.data
    assert list(data["iteration"]) == list(range(1, 26))
    best = np.asarray(data["best"])
    np.testing.assert_allclose(best, np.asarray(result.history["best"]) * 1e-3)  # kN
    assert np.all(np.diff(best) <= 0.0)  # the best so far never gets worse
    mean = np.asarray(data["mean_feasible"], dtype=float)
    finite = np.isfinite(mean)
    assert np.all(mean[finite] >= best[finite] - 1e-12)
    assert best[-1] == pytest.approx(result.fun * 1e-3)
    assert "max |DTL|" in view.convergence.figure.yaxis[0].axis_label
    assert "(kN)" in view.convergence.figure.yaxis[0].axis_label
    swarm = view.swarm.sources
    n_shown = len(swarm["feasible"].data["ks"]) + len(swarm["infeasible"].data["ks"])
    assert n_shown == 12
    assert swarm["best"].data["ks"][0] == pytest.approx(result.x["ks"] * 1e-3)  # kN/m
    assert swarm["best"].data["cs"][0] == pytest.approx(result.x["cs"] * 1e-3)  # kN s/m
    assert view.progress_bar.value == 25 and view.progress_bar.max == 25
    assert f"{result.n_evaluations:,} evaluations" in view.status_text.object


def test_the_swarm_split_follows_the_frequency_constraint():
    view = small_view()
    run_to_end(view)
    progress = view.latest_progress
    assert progress.iteration == 25
    mw = view.state.problem.mw
    for kind, expected in (("feasible", True), ("infeasible", False)):
        data = view.swarm.sources[kind].data
        ks, kt = np.asarray(data["ks"]) * 1e3, np.asarray(data["kt"]) * 1e3
        f = unsprung_natural_frequency(ks, kt, mw)
        assert np.all(((f >= 9.8 - 1e-9) & (f <= 10.2 + 1e-9)) == expected)
    assert len(view.swarm.sources["feasible"].data["ks"]) == int(np.sum(progress.feasible))
    np.testing.assert_allclose(
        view.swarm.sources["feasible"].data["value"],
        np.asarray(progress.values)[np.asarray(progress.feasible)] * 1e-3,
    )


def test_a_run_above_the_evaluation_cap_does_not_start():
    view = small_view()
    view.state.max_evaluations = 1000
    view.state.pso.param.update(n_particles=70, n_iterations=2000)
    assert not view.start_run()
    assert not view.running and view.state.result is None
    assert "140,070" in view.message and "1,000" in view.message and "cap" in view.message
    assert view.alert.visible and view.alert.alert_type == "danger"
    assert "above the cap" in view.budget_text.object


def test_crossed_bounds_give_a_message_not_a_traceback():
    view = small_view()
    view.state.problem.ks_bounds = (3e6, 1e5)
    assert not view.start_run()
    assert view.message.startswith("Cannot run: ks_bounds: lower bound")
    assert "above the upper bound" in view.message
    view.state.problem.ks_bounds = (1e5, 3e6)
    view.state.problem.param.update(f_lo=10.5, f_hi=10.0)
    assert not view.start_run()
    assert "f_lo (10.5 Hz) is above f_hi (10 Hz)" in view.message


def test_bounds_without_a_feasible_design_give_the_frequency_range():
    view = small_view()
    problem = view.state.problem
    problem.param.update(ks_bounds=(1e5, 2e5), kt_bounds=(1.5e6, 1.6e6))
    assert not view.start_run()
    highest = math.sqrt((2e5 + 1.6e6) / 550.0) / (2 * math.pi)  # 9.11 Hz < 9.8 Hz
    assert "No design within these bounds" in view.message
    assert f"-{highest:.2f} Hz" in view.message
    assert view.state.result is None


def test_apply_copies_the_optimum_into_the_car():
    view = small_view()
    run_to_end(view)
    result = view.state.result
    before = view.state.car.design
    view.apply_result()
    after = view.state.car.design
    assert after == pytest.approx(result.x) and after != pytest.approx(before)
    assert view.alert.alert_type == "success"


def test_a_ga_run_shows_its_population_and_costs_what_the_budget_says():
    view = small_view(algorithm="ga")
    run_to_end(view)
    result = view.state.result
    assert result.algorithm == "ga"
    assert result.n_evaluations == requested_evaluations(view.state.ga) == 12 + 25 * (12 - 2)
    n_shown = sum(len(view.swarm.sources[k].data["ks"]) for k in ("feasible", "infeasible"))
    assert n_shown == 12
    assert view.swarm.figure.title.text.startswith("Population in the k_s-c_s plane")
    assert "Finished after 25 generations" in view.status_text.object


def test_requested_evaluations_match_a_finished_pso_run():
    swarm = ParticleSwarm(n_particles=7, n_iterations=9, seed=2)
    result = swarm.optimize(SuspensionProblem())
    assert result.n_evaluations == requested_evaluations(swarm) == 7 * 10


def test_changing_the_settings_during_a_run_does_not_change_the_run():
    view = small_view()
    assert view.start_run()
    view.state.pso.n_particles = 200
    assert view.join(120)
    view.flush()
    assert view.state.result.n_evaluations == 12 * 26
    assert "2,412" not in view.budget_text.object and "5,200" in view.budget_text.object


def test_the_bounds_reading_selector_applies_the_presets():
    view = small_view()
    problem = view.state.problem
    assert view.reading_widget.value == "swapped"
    view.reading_widget.value = "printed"
    assert problem.ks_bounds == BOUNDS_PRESETS["printed"]["ks_bounds"]
    assert problem.kt_bounds == BOUNDS_PRESETS["printed"]["kt_bounds"]
    assert "As printed" in view.reading_text.object
    problem.cs_bounds = (2e4, 3e5)
    assert view.reading_widget.value == "custom" and "Custom" in view.reading_text.object


def test_the_swarm_axes_span_the_bounds_in_kn():
    view = small_view()
    x_range = view.swarm.figure.x_range
    assert x_range.start < 100.0 < 3000.0 < x_range.end  # k_s 1e5..3e6 N/m in kN/m
    assert (view.swarm.color_mapper.low, view.swarm.color_mapper.high) == (1500.0, 2000.0)
    view.state.problem.ks_bounds = (2e5, 1e6)
    assert view.swarm.figure.x_range.start == pytest.approx(200.0 / (5.0 ** 0.04))


def test_objective_axis_units():
    assert objective_axis_label("max_dtl_bump") == "max |DTL| over the bump (kN)"
    assert objective_axis_label("rms_dtl_random").endswith("(kN)")
    assert objective_axis_label("rms_ba_random").endswith("(m/s²)")


def test_the_result_card_reports_the_design_with_units_and_the_paper_design():
    view = small_view()
    run_to_end(view)
    result = view.state.result
    card = result_markdown(result, view.state.problem)
    assert f"{result.x['ks'] * 1e-3:,.1f} kN/m" in card
    assert f"{result.x['cs'] * 1e-3:,.3f} kN·s/m" in card
    assert f"**{result.fun * 1e-3:.2f} kN**" in card
    assert "max \\|DTL\\|" in card  # the pipes are escaped, the table stays a table
    assert f"{result.n_evaluations:,} in 25 iterations" in card
    # NOTES.md: the paper's PSO design has max |DTL| = 8.49 kN over the printed bump.
    assert paper_design_objective(view.state.problem) == pytest.approx(8490.0, abs=10.0)


def test_request_problem_accepts_the_paper_problem():
    assert request_problem(ParticleSwarm(), SuspensionProblem(), 2_000_000) is None
    assert request_problem(GeneticAlgorithm(), SuspensionProblem(), 2_000_000) is None
    message = request_problem(GeneticAlgorithm(n_elites=80), SuspensionProblem(), 2_000_000)
    assert "n_elites = 80 is more than half of population_size (70)" in message


def test_log_ticks_are_a_1_2_5_sequence_inside_the_range():
    assert log_ticks(90.0, 3500.0) == [100.0, 200.0, 500.0, 1000.0, 2000.0]
    assert log_ticks(5.0, 5.0) == []


def test_switching_the_algorithm_switches_the_settings_shown():
    view = small_view()
    assert view._settings["pso"].visible and not view._settings["ga"].visible
    view.state.algorithm = "ga"
    assert view._settings["ga"].visible and not view._settings["pso"].visible
    assert f"{requested_evaluations(view.state.ga):,}" in view.budget_text.object


def test_a_run_optimises_over_the_sidebars_bump_and_masses_and_says_so():
    """The optimisers work on what the page shows: the sidebar's bump (here 20 km/h, ten times
    the paper's speed: about twice the tyre load) and body mass, not the paper's defaults
    (a reviewer's run at 20 km/h reported the 3.08 km/h optimum, 7.47 kN)."""
    from model.objective import max_abs_dtl
    from model.road import Bump

    view = small_view()
    state = view.state
    state.bump.speed = 20.0 / 3.6
    state.car.mb = 4000.0
    assert "20.00 km/h" in view.problem_text.object and "m_b = 4,000 kg" in view.problem_text.object
    run_to_end(view)
    result = state.result
    x = result.x
    reference = max_abs_dtl([[x["kt"], x["ks"], x["cs"]]], Bump(speed=20.0 / 3.6),
                            mb=4000.0, mw=state.car.mw)[0]
    assert result.fun == pytest.approx(reference, rel=1e-9)
    paper_bump = max_abs_dtl([[x["kt"], x["ks"], x["cs"]]], Bump(), mb=4450.0, mw=550.0)[0]
    assert reference > 1.5 * paper_bump  # the run really saw the faster bump
