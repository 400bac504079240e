"""The pure figure/table builders: display units, in-place updates, metrics vs the model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bokeh.models import Legend

from dashboard import plots
from dashboard.state import REFERENCE_PRESETS
from model.road import Bump, RandomRoad
from model.vehicle import QuarterCar


@pytest.fixture(scope="module")
def cars():
    return {
        plots.CURRENT_LABEL: QuarterCar(cs=15000.0),
        plots.GA_LABEL: QuarterCar.preset("sun2007_ga"),
        plots.PSO_LABEL: QuarterCar.preset("paper_pso"),
    }


@pytest.fixture(scope="module")
def time_responses(cars):
    bump = Bump()
    return {label: car.bump_response(bump) for label, car in cars.items()}


@pytest.fixture(scope="module")
def frequency_responses(cars):
    road = RandomRoad()
    return {label: car.road_response(road, n_freq=400) for label, car in cars.items()}


def test_labels_match_the_state_reference_designs():
    assert plots.GA_LABEL in REFERENCE_PRESETS and plots.PSO_LABEL in REFERENCE_PRESETS
    assert len({plots.design_color(x) for x in plots.DESIGN_COLORS}) == len(plots.DESIGN_COLORS)
    assert plots.design_color("anything else") == plots.design_color("anything else")


def test_time_history_data_is_in_display_units(time_responses):
    response = time_responses[plots.CURRENT_LABEL]
    data = plots.time_history_data(response)
    np.testing.assert_allclose(data["dtl"], response.dtl / 1e3, rtol=1e-6)  # kN, float32
    np.testing.assert_allclose(data["sws"], response.sws * 1e3, rtol=1e-6)  # mm
    np.testing.assert_allclose(data["ba"], response.body_acc, rtol=1e-6)
    assert data["dtl"].dtype == np.float32 and data["t"].dtype == np.float64
    np.testing.assert_allclose(plots.road_history_data(response)["road"], response.road * 1e3)
    # the bump peaks at 2a = 70 mm
    assert plots.road_history_data(response)["road"].max() == pytest.approx(70.0, rel=1e-3)


def test_time_history_figures_update_sources_in_place(time_responses, cars):
    bundle = plots.time_history_figures(time_responses)
    assert set(bundle.figures) == {"road", "ba", "sws", "dtl"}
    assert len(bundle.cursors) == 4
    source = bundle.sources[plots.CURRENT_LABEL]
    assert source.name == "time:Current design"
    renderers_before = len(bundle.figures["dtl"].renderers)
    stiffer = QuarterCar(cs=40000.0).bump_response(Bump())
    bundle.set_response(plots.CURRENT_LABEL, stiffer)
    assert bundle.sources[plots.CURRENT_LABEL] is source  # same source, new data
    np.testing.assert_allclose(source.data["dtl"], stiffer.dtl / 1e3, rtol=1e-6)
    assert len(bundle.figures["dtl"].renderers) == renderers_before
    # a new design adds one line per panel and a legend entry
    bundle.set_response(plots.OPTIMUM_LABEL, stiffer)
    assert len(bundle.figures["dtl"].renderers) == renderers_before + 1
    legend = bundle.figures["ba"].select_one({"type": Legend})
    assert [item.label.value for item in legend.items][-1] == plots.OPTIMUM_LABEL
    assert legend.click_policy == "hide"
    bundle.remove(plots.OPTIMUM_LABEL)
    assert len(bundle.sources[plots.OPTIMUM_LABEL].data["t"]) == 0
    # the panels share one time axis
    assert len({id(fig.x_range) for fig in bundle.figures.values()}) == 1
    # hiding a design in one panel hides it in the others (client-side)
    ba, sws, dtl = bundle.renderers[plots.GA_LABEL]
    (mirror,) = ba.js_property_callbacks["change:visible"]
    assert set(mirror.args["others"]) == {sws, dtl}


def test_psd_figures_are_log_log_in_display_units(frequency_responses):
    bundle = plots.psd_figures(frequency_responses)
    for fig in bundle.figures.values():
        assert type(fig.x_scale).__name__ == "LogScale"
        assert type(fig.y_scale).__name__ == "LogScale"
    response = frequency_responses[plots.GA_LABEL]
    data = bundle.sources[plots.GA_LABEL].data
    np.testing.assert_allclose(data["dtl"], response.psd["dtl"] * 1e-6)  # kN^2/Hz
    np.testing.assert_allclose(data["sws"], response.psd["sws"] * 1e6)  # mm^2/Hz
    # the road PSD column is the paper's Eq. 3, G V^(n-1) / f^n, in mm^2/Hz
    f = data["f"]
    np.testing.assert_allclose(data["road"], 5e-6 * 20.0**1.5 / f**2.5 * 1e6, rtol=1e-9)


def test_rms_bars_show_each_design(frequency_responses):
    bars = plots.rms_bars(frequency_responses)
    data = bars.source.data
    assert data["label"] == list(frequency_responses)
    assert data["dtl"][1] == pytest.approx(frequency_responses[plots.GA_LABEL].rms["dtl"] / 1e3)
    fewer = dict(list(frequency_responses.items())[:2])
    bars.update(fewer)
    assert list(bars.figures["ba"].x_range.factors) == [plots.short_label(x) for x in fewer]
    assert len(bars.source.data["ba"]) == 2


def test_design_metrics_match_the_model(cars, time_responses):
    car, response = cars[plots.PSO_LABEL], time_responses[plots.PSO_LABEL]
    row = plots.design_metrics(car, response, f_lo=9.8, f_hi=10.2)
    metrics = response.metrics()
    assert row["max_abs_dtl"] == pytest.approx(metrics.max_abs_dtl / 1e3)
    assert row["ptp_sws"] == pytest.approx(metrics.ptp_sws * 1e3)
    assert row["settling_time"] == pytest.approx(metrics.settling_time)
    # the paper's constraint quantity: sqrt((ks + kt) / mw) / 2 pi = 9.88 Hz for its design
    f_w = math.sqrt((123807.0 + 1997216.0) / 550.0) / (2 * math.pi)
    assert row["unsprung_frequency"] == pytest.approx(f_w)
    assert row["constraint_holds"] is True
    ga = plots.design_metrics(cars[plots.GA_LABEL], time_responses[plots.GA_LABEL])
    assert ga["unsprung_frequency"] == pytest.approx(
        math.sqrt((622180.0 + 1705449.0) / 550.0) / (2 * math.pi)
    )
    assert ga["constraint_holds"] is False  # 10.36 Hz is outside 9.8-10.2 Hz


def test_metrics_frame_reproduces_the_papers_peak_to_peak_reductions(cars, time_responses):
    rows = {label: plots.design_metrics(cars[label], time_responses[label]) for label in cars}
    frame = plots.metrics_frame(rows, reference=plots.GA_LABEL)
    change = plots.change_column(plots.PSO_LABEL)
    assert list(frame.index) == list(plots.METRIC_ROWS.values())
    assert change in frame.columns and plots.change_column(plots.GA_LABEL) not in frame.columns
    ptp_ba = plots.METRIC_ROWS["ptp_body_acc"]
    ptp_dtl = plots.METRIC_ROWS["ptp_dtl"]
    expected = 100 * (rows[plots.PSO_LABEL]["ptp_body_acc"] / rows[plots.GA_LABEL]["ptp_body_acc"]
                      - 1)
    assert float(frame.loc[ptp_ba, change]) == pytest.approx(expected)
    # Section 4.1 of the paper: p-p BA falls by 57.4 %, p-p DTL by 58.3 % (GA -> PSO)
    assert float(frame.loc[ptp_ba, change]) == pytest.approx(-57.4, abs=0.06)
    assert float(frame.loc[ptp_dtl, change]) == pytest.approx(-58.3, abs=0.06)
    formatted = plots.format_metrics_frame(frame)
    assert formatted.loc[ptp_dtl, change] == f"{float(frame.loc[ptp_dtl, change]):+.1f} %"
    constraint = plots.METRIC_ROWS["constraint_holds"]
    assert formatted.loc[constraint, plots.PSO_LABEL].startswith("yes")
    assert formatted.loc[constraint, plots.GA_LABEL].startswith("NO")


def test_percent_change_guards_a_zero_reference():
    assert plots.percent_change(3.0, 2.0) == pytest.approx(50.0)
    assert math.isnan(plots.percent_change(1.0, 0.0))


def test_road_friendliness_frame_uses_the_fourth_power_law(frequency_responses):
    frame = plots.road_friendliness_frame(frequency_responses)
    for label, response in frequency_responses.items():
        static = (4450.0 + 550.0) * 9.81
        dlc = response.rms["dtl"] / static
        assert frame.loc[label, "dynamic load coefficient (%)"] == pytest.approx(100 * dlc)
        assert frame.loc[label, "road damage factor (4th power)"] == pytest.approx(
            1 + 6 * dlc**2 + 3 * dlc**4
        )
        assert frame.loc[label, "static tyre load (kN)"] == pytest.approx(49.05)
