"""The swarm replay without a browser: the data the page gets, the thinning, the JSON round
trip of the best design per snapshot, and the wiring into the tab and the snapshot.

References are taken from the run itself (its snapshots and its per-iteration history) and
from the problem's objective, never from the replay's own code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import model.optimise.run as run_module
from dashboard.export import build_snapshot
from dashboard.optimisation import OptimisationView
from dashboard.optimisation_plots import ConvergenceFigure, SwarmFigure
from dashboard.replay import (
    DEFAULT_TRAIL,
    REPLAY_MEMBER_BUDGET,
    TRAIL_ALPHA,
    SwarmReplay,
    frame_columns,
    replay_data,
    replayed_indices,
    thinning_caption,
)
from dashboard.state import AppState
from model.optimise.de import DifferentialEvolution
from model.optimise.ga import GeneticAlgorithm
from model.optimise.problem import SuspensionProblem
from model.optimise.pso import ParticleSwarm
from model.optimise.result import OptimizationResult
from model.optimise.run import SNAPSHOT_BUDGET

PROBLEM = SuspensionProblem()
OBJECTIVE = PROBLEM.objective  # max |DTL| over the bump: N, shown in kN


@pytest.fixture(scope="module")
def pso_result():
    return ParticleSwarm(n_particles=9, n_iterations=23, seed=4, history_stride=5,
        early_snapshots=0).optimize(
        PROBLEM)


def test_every_snapshot_records_the_best_design_so_far(pso_result):
    snapshots = pso_result.history["snapshots"]
    assert [s["iteration"] for s in snapshots] == [0, 5, 10, 15, 20, 23]
    best_by_iteration = dict(zip(pso_result.history["iteration"], pso_result.history["best"],
                                 strict=True))
    for snapshot in snapshots:
        best_x = np.asarray(snapshot["best_x"])
        assert best_x.shape == (3,)
        # The recorded design really has the recorded objective (the problem says so) ...
        value = PROBLEM.objective_values(best_x[None, :])[0]
        assert value == pytest.approx(snapshot["best_fun"], rel=1e-12)
        # ... which is the history's best at that iteration (iteration 0: the initial
        # swarm's best member, as nothing else was evaluated yet).
        if snapshot["iteration"] > 0:
            assert snapshot["best_fun"] == best_by_iteration[snapshot["iteration"]]
        else:
            ranked = sorted(zip(snapshot["violations"], snapshot["values"], strict=True))
            assert snapshot["best_fun"] == ranked[0][1]
    assert np.allclose(snapshots[-1]["best_x"], pso_result.x_array)


def test_best_design_survives_the_json_round_trip_and_old_files_still_read(pso_result):
    back = OptimizationResult.from_json(pso_result.to_json())
    for original, read in zip(pso_result.history["snapshots"], back.history["snapshots"],
                              strict=True):
        assert np.array_equal(read["best_x"], original["best_x"])
        assert read["best_fun"] == original["best_fun"]
    assert back.to_dict() == pso_result.to_dict()
    old = pso_result.to_dict()  # as written before the best was recorded
    for snapshot in old["history"]["snapshots"]:
        del snapshot["best_x"], snapshot["best_fun"]
    legacy = OptimizationResult.from_dict(old)
    assert "best_x" not in legacy.history["snapshots"][0]
    data = replay_data(legacy, OBJECTIVE)
    assert data.n_frames == 6 and np.all(np.isnan(data.frames["best_ks"]))
    assert np.array_equal(data.members["ks"], replay_data(pso_result, OBJECTIVE).members["ks"])


def test_data_layout_holds_every_kept_member_in_display_units(pso_result):
    data = replay_data(pso_result, OBJECTIVE)
    snapshots = pso_result.history["snapshots"]
    frames, members = data.frames, data.members
    assert list(frames["iteration"]) == [s["iteration"] for s in snapshots]
    assert list(frames["count"]) == [9] * 6
    assert list(frames["start"]) == [0, 9, 18, 27, 36, 45]
    assert members["ks"].dtype == np.float32 and members["feasible"].dtype == np.uint8
    for i, snapshot in enumerate(snapshots):
        rows = slice(9 * i, 9 * i + 9)
        positions = np.asarray(snapshot["positions"])  # columns kt, ks, cs in N/m, N s/m
        assert np.allclose(members["kt"][rows], positions[:, 0] / 1e3, rtol=1e-6)
        assert np.allclose(members["ks"][rows], positions[:, 1] / 1e3, rtol=1e-6)
        assert np.allclose(members["cs"][rows], positions[:, 2] / 1e3, rtol=1e-6)
        assert np.allclose(members["value"][rows], np.asarray(snapshot["values"]) / 1e3,
                           rtol=1e-6)
        assert np.array_equal(members["feasible"][rows].astype(bool), snapshot["feasible"])
        assert frames["n_feasible"][i] == int(np.sum(snapshot["feasible"]))
        assert frames["best_ks"][i] == pytest.approx(snapshot["best_x"][1] / 1e3)
        assert frames["best_value"][i] == pytest.approx(snapshot["best_fun"] / 1e3)
    assert (data.stride, data.kept, data.every, data.iterations) == (5, 6, 1, 23)
    assert data.unit == "kN"


def test_a_frame_shows_its_members_split_by_feasibility_and_a_fading_trail(pso_result):
    data = replay_data(pso_result, OBJECTIVE)
    snapshots = pso_result.history["snapshots"]
    shown = frame_columns(data, 4, trail=3)  # iteration 20, trail of 15, 10 and 5
    positions = np.asarray(snapshots[4]["positions"]) / 1e3
    feasible = np.asarray(snapshots[4]["feasible"])
    assert np.allclose(np.sort(shown["feasible"]["ks"]), np.sort(positions[feasible, 1]),
                       rtol=1e-6)
    assert np.allclose(np.sort(shown["infeasible"]["cs"]), np.sort(positions[~feasible, 2]),
                       rtol=1e-6)
    trail = np.concatenate([np.asarray(snapshots[k]["positions"])[:, 1] / 1e3
                            for k in (3, 2, 1)])
    assert np.allclose(shown["trail"]["ks"], trail, rtol=1e-6)
    alphas = [TRAIL_ALPHA, TRAIL_ALPHA * 2 / 3, TRAIL_ALPHA / 3]
    assert np.allclose(shown["trail"]["alpha"], np.repeat(alphas, 9))
    assert len(frame_columns(data, 1, trail=3)["trail"]["ks"]) == 9  # only iteration 0 before
    assert len(frame_columns(data, 0)["trail"]["ks"]) == 0
    assert DEFAULT_TRAIL == 3


def test_page_thinning_keeps_every_kth_snapshot_and_the_last():
    assert replayed_indices([10] * 11, budget=110) == (list(range(11)), 1)
    assert replayed_indices([10] * 11, budget=60) == ([0, 2, 4, 6, 8, 10], 2)
    assert replayed_indices([10] * 11, budget=50) == ([0, 3, 6, 9, 10], 3)
    assert replayed_indices([10] * 11, budget=5) == ([0, 10], 10)  # first and last always
    assert REPLAY_MEMBER_BUDGET * 17 <= 4_000_000  # what a page is sent stays a few MB


def test_run_thinning_is_stated_in_the_caption(monkeypatch):
    # A run that outgrows the snapshot budget drops every other snapshot and doubles its
    # stride (model.optimise.run): 10 members per snapshot, budget 100 members.
    monkeypatch.setattr(run_module, "SNAPSHOT_BUDGET", 100)
    result = ParticleSwarm(n_particles=10, n_iterations=40, seed=1,
                           history_stride=2,
        early_snapshots=0).optimize(PROBLEM)
    iterations = [s["iteration"] for s in result.history["snapshots"]]
    assert result.history["snapshot_stride"] == 8
    assert iterations == [0, 8, 16, 24, 32, 40]
    data = replay_data(result, OBJECTIVE)
    assert list(data.frames["iteration"]) == iterations
    caption = thinning_caption(data)
    assert "6 kept iterations (iteration 0, every 8 iterations and the last (40))" in caption
    assert f"{SNAPSHOT_BUDGET:,} members" in caption and "doubles the stride" in caption
    thinned = replay_data(result, OBJECTIVE, budget=40)  # 4 of the 6 snapshots fit
    assert list(thinned.frames["iteration"]) == [0, 16, 32, 40] and thinned.every == 2
    assert "one kept iteration in 2 is replayed here (4 in all)" in thinning_caption(thinned)


def test_the_caption_states_the_early_snapshots_then_the_stride():
    result = ParticleSwarm(n_particles=4, n_iterations=40, seed=1, history_stride=10,
                           early_snapshots=12).optimize(PROBLEM)
    iterations = [s["iteration"] for s in result.history["snapshots"]]
    assert iterations == [*range(13), 20, 30, 40]
    caption = thinning_caption(replay_data(result, OBJECTIVE))
    assert ("16 kept iterations (every iteration from 0 to 12, then every 10 iterations and "
            "the last (40))") in caption


@pytest.mark.parametrize("optimizer", [
    GeneticAlgorithm(population_size=8, n_generations=6, seed=2, history_stride=1,
        early_snapshots=0),
    DifferentialEvolution(population_size=8, n_generations=6, seed=2, history_stride=1,
        early_snapshots=0),
], ids=["ga", "de"])
def test_a_ga_or_de_replays_generations(optimizer):
    result = optimizer.optimize(PROBLEM)
    convergence = ConvergenceFigure.build(OBJECTIVE, 6)
    swarm = SwarmFigure.build(PROBLEM)
    replay = SwarmReplay.build(convergence, swarm)
    replay.show_result(result, OBJECTIVE)
    assert list(replay.frames.data["iteration"]) == list(range(7))
    assert replay.slider.title == "Replayed generation"
    assert replay.speed.title == "Speed (generations/s)"
    assert swarm.figure.title.text.startswith("Population")
    assert "7 kept generations (every generation from 0 to 6)" in replay.caption.object
    assert replay.status.text.startswith("Generation 6 of 6 · best so far ")
    assert list(convergence.source.data["iteration"]) == list(range(1, 7))


def test_the_tab_replays_its_run_and_hides_the_replay_while_a_run_is_live():
    state = AppState()
    state.pso.param.update(n_particles=7, n_iterations=12, seed=3, history_stride=3,
        early_snapshots=0)
    view = OptimisationView(state=state)
    replay = view.replay
    assert not replay.controls.visible and len(replay.frames.data["iteration"]) == 0
    assert view.start_run(), view.message
    assert view.join(120)
    view.flush()
    assert state.result is not None
    reference = ParticleSwarm(n_particles=7, n_iterations=12, seed=3,
                              history_stride=3,
        early_snapshots=0).optimize(SuspensionProblem())
    kept = [s["iteration"] for s in reference.history["snapshots"]]
    assert list(replay.frames.data["iteration"]) == kept == [0, 3, 6, 9, 12]
    assert replay.controls.visible and replay.caption.visible
    assert replay.slider.end == 4 and replay.slider.value == 4
    assert replay.cursor.location == 12 and replay.cursor.visible
    last = np.asarray(reference.history["snapshots"][-1]["positions"])
    shown = np.concatenate([replay.swarm.sources[k].data["ks"]
                            for k in ("feasible", "infeasible")])
    assert np.allclose(np.sort(shown), np.sort(last[:, 1] / 1e3), rtol=1e-6)
    assert replay.swarm.sources["best"].data["ks"][0] == pytest.approx(reference.x["ks"] / 1e3)
    assert view.start_run()
    assert not replay.controls.visible and not replay.cursor.visible
    assert len(replay.frames.data["iteration"]) == 0 and len(replay.trail.data["ks"]) == 0
    assert view.join(120)
    view.flush()
    assert replay.controls.visible


def test_a_page_opened_with_a_result_shows_its_run_and_replay():
    state = AppState()
    state.result = ParticleSwarm(n_particles=6, n_iterations=8, seed=0,
                                 history_stride=2,
        early_snapshots=0).optimize(state.problem)
    view = OptimisationView(state=state)
    assert list(view.replay.frames.data["iteration"]) == [0, 2, 4, 6, 8]
    assert list(view.convergence.source.data["iteration"]) == list(range(1, 9))
    best = np.asarray(view.convergence.source.data["best"])
    assert np.allclose(best, np.asarray(state.result.history["best"]) / 1e3)
    assert view.replay.controls.visible


def test_the_snapshot_builds_the_same_replay():
    state = AppState()
    state.result = ParticleSwarm(n_particles=6, n_iterations=8, seed=0,
                                 history_stride=2,
        early_snapshots=0).optimize(state.problem)
    layout = build_snapshot(state)
    sources = {}
    for model in layout.select(lambda obj: hasattr(obj, "object")):
        bokeh = getattr(model, "object", None)
        if bokeh is not None and hasattr(bokeh, "select"):
            for source in bokeh.select({"name": "replay:frames"}):
                sources[source.id] = source
    assert len(sources) == 1
    (frames,) = sources.values()
    assert list(frames.data["iteration"]) == [0, 2, 4, 6, 8]
    assert not math.isnan(frames.data["best_ks"][0])


def test_no_swarm_legend_entry_draws_from_the_members_colours():
    """A legend swatch drawn from a renderer with a colour per member reads member 0's
    colour, which BokehJS may not have yet when a source goes from empty to full in the
    update that also re-lays the page out: the read throws and the rest of the update is
    lost in the browser (found on the Trade-off front, issue 12). So every legend entry of the
    swarm figure, the replay's trail included, points at one-colour renderers."""
    swarm = SwarmFigure.build(PROBLEM)
    SwarmReplay.build(ConvergenceFigure.build(OBJECTIVE, 6), swarm)
    items = [item for legend in swarm.figure.legend for item in legend.items]
    labels = [item.label.value for item in items]
    assert {"feasible", "infeasible (frequency)", "global best"} <= set(labels)
    assert any(label.startswith("trail") for label in labels)
    for item in items:
        for renderer in item.renderers:
            for name in ("fill_color", "line_color", "fill_alpha", "line_alpha", "size"):
                value = getattr(renderer.glyph, name, None)
                assert value is None or isinstance(value, str | int | float), (
                    item.label.value, name, value)


def test_loading_a_replay_into_a_served_page_walks_its_models_once(pso_result, monkeypatch):
    """A run's end loads its replay into a page of about a thousand Bokeh models. Each new
    callback argument that refers to models makes the document walk all its models again
    (about 30 ms each on a full page, and six callbacks get new arguments); the load is one
    frozen, held batch, so the walk happens once (it was six times, and each change its own
    message: a third of a second of the web process per run)."""
    import panel as pn
    from bokeh.document import Document
    from bokeh.document.models import DocumentModelManager

    view = OptimisationView(state=AppState())
    doc = Document()
    doc.add_root(pn.panel(view).get_root(doc))
    walks = []
    original = DocumentModelManager.recompute
    monkeypatch.setattr(DocumentModelManager, "recompute",
                        lambda self: (walks.append(1), original(self))[1])
    monkeypatch.setattr(pn.state, "curdoc", doc)
    view.replay.load(pso_result, OBJECTIVE)
    assert view.replay.controls.visible
    assert list(view.replay.frames.data["iteration"]) == [0, 5, 10, 15, 20, 23]
    assert len(walks) == 1
    walks.clear()
    view.swarm.set_bounds(SuspensionProblem(ks_bounds=(2e5, 1e6)))  # a new run's axes
    assert walks == []  # the axes' tickers are reused, not replaced
    assert view.swarm.figure.xaxis[0].ticker.ticks[0] == pytest.approx(200.0)
