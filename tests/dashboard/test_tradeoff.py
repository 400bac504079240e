"""The Trade-off tab without a browser.

Outside a server nothing polls: each test runs the worker to its end (``join``) and calls
``flush()`` itself, exactly what the page's periodic callback does. Objective values are
checked against an independent max |DTL| written here (scipy's solve_ivp on the quarter
car's ODE over the raised-cosine bump, rtol 1e-10, the peak refined on the dense output).
"""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from bokeh.models import ColumnDataSource
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from dashboard.export import build_snapshot
from dashboard.state import AppState
from dashboard.tradeoff_plots import front_csv
from dashboard.tradeoff_view import TradeoffView
from model.road import Bump

MB, MW = 4450.0, 550.0


def reference_max_abs_dtl(kt, ks, cs, bump: Bump, t_free: float = 10.0) -> float:
    """max |k_t (x_w - x_r)| over the bump and ``t_free`` s after it (N), by solve_ivp."""
    a, duration = bump.half_height, bump.length / bump.speed
    omega = 2.0 * np.pi / duration
    A = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [-ks / MB, ks / MB, -cs / MB, cs / MB],
                  [ks / MW, -(ks + kt) / MW, cs / MW, -cs / MW]])

    def road(t):
        return a * (1.0 - np.cos(omega * t))

    def on_bump(t, x):
        dx = A @ x
        dx[3] += kt / MW * road(t)
        return dx

    options = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-13, "dense_output": True}
    first = solve_ivp(on_bump, (0.0, duration), np.zeros(4), **options)
    second = solve_ivp(lambda t, x: A @ x, (0.0, t_free), first.y[:, -1], **options)

    def peak(load, span: float) -> float:
        grid = np.linspace(0.0, span, 40_001)
        values = np.abs(load(grid))
        i = int(np.argmax(values))
        low, high = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        refined = minimize_scalar(lambda t: -abs(float(load(t))), bounds=(low, high),
                                  method="bounded", options={"xatol": 1e-12})
        return max(float(values[i]), -float(refined.fun))

    return max(peak(lambda t: kt * (first.sol(t)[1] - road(t)), duration),
               peak(lambda t: kt * second.sol(t)[1], t_free))


@pytest.fixture(scope="module")
def finished():
    """One small run (population 20, 10 generations) and its view, shared by the tests."""
    state = AppState()
    view = TradeoffView(state=state)
    view.optimizer.param.update(population_size=20, n_generations=10, seed=5)
    assert view.start_run(), view.message
    assert view.join(300)
    view.flush()
    assert not view.running
    return state, view


def test_a_small_run_fills_the_front_and_hypervolume_sources_in_display_units(finished):
    state, view = finished
    result = state.pareto_result
    assert result is not None and result.iterations == 10 and result.feasible
    front = result.front
    data = view.front_figure.source.data
    assert len(data["o0"]) == len(front) > 5
    np.testing.assert_allclose(data["o0"], front.F[:, 0] / 1e3)  # max |DTL| in kN
    np.testing.assert_allclose(data["o1"], front.F[:, 1])  # a_w in m/s^2
    np.testing.assert_allclose(data["o2"], front.F[:, 2] * 1e3)  # RMS SWS in mm
    np.testing.assert_allclose(data["kt"], front.X[:, 0] / 1e3)  # kN/m
    mapper = view.front_figure.color_mapper
    assert mapper.low == pytest.approx(data["o2"].min())
    assert mapper.high == pytest.approx(data["o2"].max())
    # every front member is non-dominated among the drawn ones
    F = front.F
    for i in range(len(F)):
        dominated = np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1)
        assert not dominated.any()
    hv = view.hypervolume_figure.source.data
    assert list(hv["generation"]) == list(range(0, 11))
    assert np.all(np.diff(hv["hypervolume"]) >= 0.0)  # an archive never loses volume
    assert hv["hypervolume"][-1] == pytest.approx(result.hypervolume)
    # the markers: the best max |DTL| member and the knee
    best = front.best_for("max_dtl_bump")
    assert view.front_figure.best.data["o0"][0] == pytest.approx(best["max_dtl_bump"] / 1e3)
    assert best["max_dtl_bump"] == pytest.approx(F[:, 0].min())
    knee = front.knee()
    assert view.front_figure.knee.data["o1"][0] == pytest.approx(knee["aw_random"])
    # the parallel coordinates: one line per member over 3 designs + 3 objectives in [0, 1]
    lines = view.parallel_figure.lines.data
    assert len(lines["ys"]) == len(front)
    ys = np.array([list(y) for y in lines["ys"]])
    assert ys.shape == (len(front), 6) and ys.min() == 0.0 and ys.max() == 1.0
    assert "Finished after 10 generations" in view.status_text.object


def test_clicking_a_member_inspects_that_design(finished):
    state, view = finished
    front = state.pareto_result.front
    source = view.front_figure.source
    i = int(np.argmax(source.data["o2"]))  # the member with the largest RMS SWS
    source.selected.indices = [i]  # what the TapTool sends
    member = front.member(int(source.data["member"][i]))
    assert state.car.design == {"kt": member["kt"], "ks": member["ks"], "cs": member["cs"]}
    # the front's max |DTL| of that member is the design's, by an independent solver
    car = state.car
    reference = reference_max_abs_dtl(car.kt, car.ks, car.cs, state.bump)
    assert member["max_dtl_bump"] == pytest.approx(reference, rel=1e-6)
    assert "Inspected: k_t" in view.inspect_text.object
    source.selected.indices = []  # clearing the selection leaves the design alone
    assert state.car.design["kt"] == member["kt"]


def test_the_csv_parses_with_units_in_the_column_names_and_equals_the_front(finished):
    state, view = finished
    front = state.pareto_result.front
    text = view._csv_file().getvalue()
    assert text == front_csv(front)
    rows = list(csv.DictReader(io.StringIO(text)))
    assert list(rows[0]) == ["kt (N/m)", "ks (N/m)", "cs (N s/m)", "max_dtl_bump (N)",
                             "aw_random (m/s^2)", "rms_sws_random (m)", "violation (Hz)",
                             "feasible"]
    assert len(rows) == len(front)
    order = front.order()
    X = np.array([[float(r["kt (N/m)"]), float(r["ks (N/m)"]), float(r["cs (N s/m)"])]
                  for r in rows])
    F = np.array([[float(r["max_dtl_bump (N)"]), float(r["aw_random (m/s^2)"]),
                   float(r["rms_sws_random (m)"])] for r in rows])
    np.testing.assert_array_equal(X, front.X[order])  # full precision, exactly
    np.testing.assert_array_equal(F, front.F[order])
    assert {r["feasible"] for r in rows} == {"true"}
    assert view.download.filename == "pareto_front.csv" and not view.download.disabled


def test_sensitivity_bars_one_per_input_per_objective_and_the_tornado(finished):
    state, view = finished
    assert view.start_sensitivity()
    assert view.join_sensitivity(300)
    view.flush_sensitivity()
    indices = state.sensitivity_result
    assert indices is not None and indices.outputs == ("max_dtl_bump", "aw_random",
                                                       "rms_sws_random")
    bars = view.sobol_figure.source.data
    for kind in ("S1", "ST"):
        pairs = [(o, v) for o, v, k in zip(bars["objective"], bars["variable"], bars["kind"],
                                           strict=True) if k == kind]
        assert len(pairs) == len(set(pairs)) == 3 * 3
    np.testing.assert_allclose(np.subtract(bars["value"], bars["lower"]), bars["conf"])
    np.testing.assert_allclose(np.subtract(bars["upper"], bars["value"]), bars["conf"])
    assert np.all(np.asarray(bars["conf"]) > 0.0)
    # the tornado's max |DTL| bar for k_t at +10 %, against the independent solver
    car, bump = state.car, state.bump
    rows = view.tornado_figure.source.data
    k = rows["factor"].index(("max |DTL| bump", "k_t"))
    high_kt = min(car.kt * 1.1, state.problem.kt_bounds[1])
    base = reference_max_abs_dtl(car.kt, car.ks, car.cs, bump)
    moved = reference_max_abs_dtl(high_kt, car.ks, car.cs, bump)
    assert rows["high"][k] == pytest.approx(100.0 * (moved - base) / base, abs=1e-4)
    # the tornado follows the design
    before = list(rows["low"])
    car.param.update(ks=car.ks * 0.8)
    assert list(view.tornado_figure.source.data["low"]) != before


def _sources(layout) -> dict[str, ColumnDataSource]:
    out = {}
    for pane in layout.select(lambda obj: hasattr(obj, "object")):
        figure = getattr(pane, "object", None)
        if figure is not None and hasattr(figure, "select"):
            for source in figure.select({"type": ColumnDataSource}):
                if source.name:
                    out[source.name] = source
    return out


def test_the_snapshot_carries_the_front_and_the_sensitivity_bars(finished):
    state, view = finished
    if state.sensitivity_result is None:  # this test alone: compute them here
        assert view.start_sensitivity() and view.join_sensitivity(300)
        view.flush_sensitivity()
    snapshot = build_snapshot(state)
    headings = [getattr(p, "object", "") for p in snapshot.objects]
    assert any("Trade-off" in str(text) for text in headings)
    sources = _sources(snapshot)
    front = state.pareto_result.front
    assert len(sources["tradeoff:front"].data["o0"]) == len(front)
    assert list(sources["tradeoff:hypervolume"].data["generation"]) == list(range(11))
    assert len(sources["sensitivity:sobol"].data["kind"]) == 2 * 3 * 3


def test_no_section_without_a_front_or_sensitivity_and_bad_choices_are_refused():
    state = AppState()
    snapshot = build_snapshot(state)
    assert not any("Trade-off" in str(getattr(p, "object", "")) for p in snapshot.objects)
    view = TradeoffView(state=state)
    state.tradeoff.y = state.tradeoff.x
    assert not view.start_run()
    assert "different objectives" in view.message
    state.tradeoff.param.update(y="rms_sws_random", colour="")
    view.optimizer.param.update(population_size=2000, n_generations=1000)
    assert not view.start_run()
    assert "above this server's cap" in view.message
    # two objectives: new figures without a colour bar
    view.optimizer.param.update(population_size=8, n_generations=2, seed=1)
    assert view.start_run(), view.message
    assert view.join(300)
    view.flush()
    assert view.front_figure.color_mapper is None
    assert state.pareto_result.objectives == ("max_dtl_bump", "rms_sws_random")
    assert "colour" not in view.front_figure.figure.title.text
