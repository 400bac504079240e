"""The Table 1 tab without a browser: the sweep's runs reach the heatmaps and the table."""

from __future__ import annotations

import numpy as np
import pytest

from dashboard.state import AppState
from dashboard.table1 import (
    Table1View,
    color_limits,
    comparison_frame,
    heatmap_data,
)
from model.optimise.sweep import PAPER_ITERATIONS, PAPER_PARTICLES, PAPER_TABLE1, Table1Sweep


def tiny_view(**settings) -> Table1View:
    sweep = Table1Sweep(particles=[6, 12], iterations=[4, 8], n_seeds=2, seed=3, workers=1,
                        **settings)
    return Table1View(state=AppState(), sweep=sweep)


def run_to_end(view: Table1View) -> None:
    assert view.start_sweep(), view.message
    assert view.join(120)
    view.flush()


def labels(source) -> dict[tuple[str, str], str]:
    data = source.data
    return dict(zip(zip(data["particles"], data["iterations"], strict=True), data["label"],
                    strict=True))


def test_a_finished_sweep_fills_our_heatmap_and_the_table():
    view = tiny_view()
    run_to_end(view)
    result = view.result
    assert not view.running and len(result.runs) == 2 * 2 * 2
    median_kn = result.median() * 1e-3
    shown = labels(view.heatmaps.sources["ours"])
    for a, n_particles in enumerate(result.particles):
        for b, n_iterations in enumerate(result.iterations):
            assert shown[str(n_particles), str(n_iterations)] == f"{median_kn[a, b]:.2f}"
    # Off the paper's grid there is no paper value to show.
    assert set(labels(view.heatmaps.sources["paper"]).values()) == {"–"}
    table = view.table.value
    assert len(table) == 4
    np.testing.assert_allclose(table["ours median (kN)"], np.round(median_kn.ravel(), 3))
    assert view.progress_bar.value == view.progress_bar.max == 8
    assert view.status_text.object.startswith("Finished: 8 / 8 runs")


def test_the_statistic_selector_switches_between_median_best_and_worst():
    view = tiny_view()
    run_to_end(view)
    view.statistic = "minimum"
    best = labels(view.heatmaps.sources["ours"])
    view.statistic = "maximum"
    worst = labels(view.heatmaps.sources["ours"])
    minimum, maximum = view.result.minimum() * 1e-3, view.result.maximum() * 1e-3
    assert best["6", "4"] == f"{minimum[0, 0]:.2f}" and worst["6", "4"] == f"{maximum[0, 0]:.2f}"
    assert all(float(best[k]) <= float(worst[k]) for k in best)


def test_the_paper_heatmap_holds_table_1_on_the_paper_grid_before_any_run():
    view = Table1View(state=AppState())
    shown = labels(view.heatmaps.sources["paper"])
    assert len(shown) == len(PAPER_PARTICLES) * len(PAPER_ITERATIONS)
    for (n_particles, n_iterations), value in PAPER_TABLE1.items():
        assert shown[str(n_particles), str(n_iterations)] == f"{value:.2f}"
    mapper = view.heatmaps.mapper
    assert (mapper.low, mapper.high) == pytest.approx((12.13, 14.45))


def test_the_bump_height_scales_the_table_linearly():
    """The model is linear: the same seeds at a = 0.05 m give the a = 0.035 m loads x 10/7."""
    low, high = tiny_view(half_height=0.035), tiny_view(half_height=0.05)
    run_to_end(low)
    run_to_end(high)
    np.testing.assert_allclose(high.result.median(), low.result.median() * 0.05 / 0.035,
                               rtol=1e-9)


def test_both_heatmaps_share_one_colour_scale():
    ours = np.array([[7.5, 8.0], [np.nan, 7.6]])
    paper = np.array([[12.1, 14.5], [13.0, np.nan]])
    assert color_limits(ours, paper) == (7.5, 14.5)
    data = heatmap_data(ours, [1, 2], [3, 4], 7.5, 14.5)
    assert data["label"] == ["7.50", "8.00", "–", "7.60"]
    assert data["text_color"][0] == "#ffffff"  # dark end of Viridis: white text


def test_a_sweep_above_the_cap_does_not_start():
    view = Table1View(state=AppState(), sweep=Table1Sweep(n_seeds=20, workers=1))
    total, largest = view.sweep.evaluations()
    assert largest == 300 * 2001
    assert total == 20 * sum(p * (i + 1) for p in PAPER_PARTICLES for i in PAPER_ITERATIONS)
    assert not view.start_sweep()
    assert "cap" in view.message and f"{total:,}" in view.message
    view.state.max_evaluations = 100_000
    view.sweep.n_seeds = 1
    assert not view.start_sweep()
    assert "largest run" in view.message and "600,300" in view.message


def test_an_invalid_grid_gives_a_message():
    view = tiny_view()
    view.sweep.particles = [6, 6]
    assert not view.start_sweep()
    assert view.message == "Cannot run: particles must not repeat a count: [6, 6]."
    assert view.cost_text.object.startswith("Invalid grid")


def test_stop_keeps_the_finished_runs():
    view = Table1View(state=AppState(), sweep=Table1Sweep(
        particles=[5, 10, 20], iterations=[50, 100, 200], n_seeds=3, workers=1))
    assert view.start_sweep()
    view.stop_sweep()
    assert view.join(120)
    view.flush()
    assert view.result is not None and len(view.result.runs) < 27
    assert view.status_text.object.startswith("Stopped")


def test_comparison_frame_difference_against_the_paper():
    sweep = Table1Sweep(particles=[30], iterations=[30], n_seeds=1, workers=1)
    result = sweep.run()
    frame = comparison_frame(result)
    ours, paper = result.median()[0, 0] / 1e3, frame["paper (kN)"][0]
    assert paper == 14.45 and frame["ours median (kN)"][0] == round(ours, 3)
    assert frame["Δ median vs paper (%)"][0] == round(100 * (ours - paper) / paper, 3)


def test_a_sweep_whose_page_is_gone_stops_and_the_next_page_hears_of_it():
    """A closed or reloaded tab's sweep stops at the next poll once the session has had no
    connection for the grace period (as the optimisation run does), instead of running on
    until the session is cleaned up; the view remembers it for the page that replaces it."""

    from dashboard.optimisation import AbandonedSessionWatch

    class Gone(AbandonedSessionWatch):
        def abandoned(self):
            return True

    view = Table1View(state=AppState(), sweep=Table1Sweep(
        particles=[5, 6, 7], iterations=[400, 500], n_seeds=3, seed=1, workers=1))
    assert view.start_sweep(), view.message
    view._watch = Gone()
    view.flush()
    assert not view.running and view.stopped_unwatched
    assert view.join(120)  # the sweep's thread ends
    assert view.state.sweep_result is None  # nothing half-done is published
