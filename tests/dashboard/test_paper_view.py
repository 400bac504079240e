"""The Paper check tab, without a browser."""

import dataclasses
import html
import re

import pytest

from dashboard.paper_view import OUR_BEST_LABEL, TAG_COLORS, PaperCheckView, comparison_designs
from dashboard.state import AppState
from model.paper import CLAIMS, NOT_REPRODUCED, UNDER_INTERPRETATION


@pytest.fixture(scope="module")
def checked_view():
    view = PaperCheckView(state=AppState())
    view._start()
    view.wait()
    return view


def test_table_has_a_coloured_row_per_claim(checked_view):
    table = checked_view.table.object
    for claim in CLAIMS:
        assert f'data-claim="{claim.key}"' in table
    row = table.split('data-claim="bump_ptp_ba_reduction"')[0].rsplit("<tr", 1)[1]
    assert TAG_COLORS[UNDER_INTERPRETATION] in row
    row = table.split('data-claim="random_rms_ba_reduction"')[0].rsplit("<tr", 1)[1]
    assert TAG_COLORS[NOT_REPRODUCED] in row
    assert not checked_view.running and checked_view.state.paper_report is not None


def test_our_best_design_is_plotted_beside_the_papers(checked_view):
    designs = comparison_designs(checked_view.state.paper_report)
    assert OUR_BEST_LABEL in designs
    best = designs[OUR_BEST_LABEL]
    assert 9.8 <= best.unsprung_natural_frequency <= 10.2
    assert len(checked_view.comparison) == 1


def test_switching_the_speed_reading_changes_the_table():
    view = PaperCheckView(state=AppState())
    view.reading.speed_unit = "km/s"
    view.seeds = 1
    view._start()
    view.wait()
    assert view.state.paper_report.by_key("bump_ptp_ba_reduction").tag == NOT_REPRODUCED
    assert "3.08 km/s" in view.table.object


def test_stop_ends_the_check_and_keeps_the_earlier_report(checked_view):
    earlier = checked_view.state.paper_report
    view = PaperCheckView(state=checked_view.state)  # the session's report shown
    table = view.table.object
    view.seeds = 10  # 20 swarms: tens of seconds if it were not stopped
    view._start()
    assert view.running and not view.stop_button.disabled and view.run_button.disabled
    view.stop_check()
    assert view.stop_button.disabled and "Stopping" in view.status.object
    view.wait(30)
    assert not view.running and not view.run_button.disabled and view.stop_button.disabled
    done = int(re.match(r"Stopped after (\d+) of (\d+) claims", view.status.object)[1])
    assert done < len(CLAIMS)  # the swarm claims were not reached, or were cut short
    assert "the earlier check is kept" in view.status.object
    assert view.state.paper_report is earlier and view.table.object == table
    assert not view.stopped_unwatched


def test_table1_heatmaps_show_the_sessions_sweep_beside_the_paper():
    from model.optimise.sweep import PAPER_TABLE1, Table1Sweep

    state = AppState()
    view = PaperCheckView(state=state)
    ours, paper = (view.table1_heatmaps.sources[k].data for k in ("ours", "paper"))
    assert "No sweep in this session yet" in view.table1_caption.object
    assert len(paper["value"]) == len(PAPER_TABLE1) == 28  # the paper's full 4 x 7 grid
    assert all(v != v for v in ours["value"])  # ours: empty (NaN) cells until a sweep
    # the Table 1 tab publishes its sweep in the state; the paper check shows it
    state.sweep_result = Table1Sweep(particles=[30, 70], iterations=[30, 70], n_seeds=1,
                                     workers=1).run()
    ours, paper = (view.table1_heatmaps.sources[k].data for k in ("ours", "paper"))
    assert len(ours["value"]) == 4 and all(6.0 < v < 20.0 for v in ours["value"])  # kN
    cells = zip(paper["particles"], paper["iterations"], strict=True)
    cell = dict(zip(cells, paper["value"], strict=True))
    assert cell[("70", "70")] == PAPER_TABLE1[(70, 70)]
    assert "median over 1 seed(s)" in view.table1_caption.object
    assert "4 runs)" in view.table1_caption.object
    mapper = view.table1_heatmaps.mapper  # one colour scale spanning both maps
    assert mapper.low <= min(ours["value"] + paper["value"]) <= max(
        ours["value"] + paper["value"]) <= mapper.high
    # a stopped sweep says so
    state.sweep_result = dataclasses.replace(state.sweep_result,
                                             runs=state.sweep_result.runs[:1])  # a stopped one
    assert "stopped after 1 of 4 runs" in view.table1_caption.object


# ------------------------------------------------------------- designs by the standard criteria
def _criteria_table(view) -> str:
    panes = [p for p in view.comparison[0].select() if getattr(p, "name", "") == "paper_criteria"]
    assert len(panes) == 1
    return panes[0].object


def _cells(table: str, label: str) -> list[str]:
    import re

    match = re.search(rf"<tr title=\"[^\"]*\"><td>{re.escape(label)}</td>(.*?)</tr>", table)
    assert match, label
    return re.findall(r"<td>(.*?)</td>", match.group(1))


def test_designs_judged_by_the_standard_criteria_match_direct_calls(checked_view):
    from model import Bump, RandomRoad
    from model.assess.random import TRAVEL_LIMIT, assess_random
    from model.assess.road_friendly import road_friendly
    from model.assess.shock import lift_off, max_abs_sws, shock_metrics
    from model.objective import max_abs_dtl

    designs = comparison_designs(checked_view.state.paper_report)
    assert list(designs) == ["Paper GA (Sun 2007)", "Paper PSO", OUR_BEST_LABEL]
    table = _criteria_table(checked_view)
    bump, road = Bump(), RandomRoad()  # the session's bump; the paper's random road
    columns = {label: i + 1 for i, label in enumerate(designs)}  # cell 0 is the unit
    for label, car in designs.items():
        col = columns[label]
        rnd = assess_random(car, road, TRAVEL_LIMIT)
        assert float(_cells(table, "a_w random road")[col]) == pytest.approx(rnd.aw, abs=5e-4)
        assert float(_cells(table, "VDV bump")[col]) == pytest.approx(
            shock_metrics(car, bump).vdv, abs=5e-4)
        peak = max_abs_dtl([[car.kt, car.ks, car.cs]], bump)[0]
        assert float(_cells(table, "max |DTL| bump")[col]) == pytest.approx(peak / 1e3, abs=5e-3)
        assert float(_cells(table, "DLC")[col]) == pytest.approx(100 * rnd.dlc, abs=5e-3)
        assert float(_cells(table, "road stress factor")[col]) == pytest.approx(
            1 + 6 * rnd.dlc**2 + 3 * rnd.dlc**4, abs=5e-4)
        assert float(_cells(table, "travel used")[col]) == pytest.approx(
            100 * max_abs_sws(car, bump) / TRAVEL_LIMIT, abs=0.5)
        assert (_cells(table, "lift-off on bump")[col] == "none") == (
            not lift_off(car, bump).occurs)
        eu = road_friendly(car, "modes")
        for row, criterion in (("sprung-mass frequency ≤ 2.0", eu.frequency),
                               ("damping ratio D &gt; 0.20", eu.damping)):
            cell = _cells(table, row)[col]
            assert float(cell.split()[0]) == pytest.approx(criterion.value, abs=5e-4)
            assert ("PASS" in cell) == criterion.passes
        assert ("PASS" in _cells(table, "all criteria")[col]) == eu.passes
    assert _cells(table, "a_w random road")[0] == "m/s²" and _cells(table, "max |DTL| bump")[
        0] == "kN"


def test_the_verdict_follows_the_numbers(checked_view):
    from dashboard.paper_view import judged_cards, verdict
    from model import Bump, RandomRoad
    from model.assess.random import TRAVEL_LIMIT, assess_random
    from model.assess.road_friendly import road_friendly

    report = checked_view.state.paper_report
    designs = comparison_designs(report)
    table = _criteria_table(checked_view)
    lines = verdict(judged_cards(report, Bump()))
    for line in lines:
        assert html.escape(line) in table
    aw = {label: assess_random(car, RandomRoad(), TRAVEL_LIMIT).aw
          for label, car in designs.items()}
    best = min(aw, key=aw.get)
    ride = next(line for line in lines if line.startswith("Rides best"))
    assert f"{best} at {aw[best]:.2f} m/s²" in ride
    for label, value in aw.items():
        if label != best:
            assert f"{100 * (value - aw[best]) / value:.1f} % below {label} at {value:.2f}" in ride
    eu = lines[0]
    passing = [label for label, car in designs.items() if road_friendly(car).passes]
    failing = [label for label in designs if label not in passing]
    assert "Paper GA (Sun 2007)" in failing  # Sun 2007's D = 0.156 < 0.20
    for label in failing:
        assert f"{label} fails (mean damping ratio D" in eu
    assert eu.split(": ", 1)[1].startswith(" and ".join(passing) + " pass")


def test_the_verdict_is_computed_not_written():
    from dashboard.paper_view import verdict
    from model import Bump, QuarterCar, RandomRoad
    from model.assess.card import assess

    soft = QuarterCar(ks=60000.0, cs=15000.0)  # softer than both: the better ride
    cards = {"A": assess(QuarterCar.preset("sun2007_ga"), Bump(), RandomRoad()),
             "B": assess(soft, Bump(), RandomRoad())}
    a, b = cards["A"].random.aw, cards["B"].random.aw
    assert b < a
    lines = verdict(cards)
    assert f"Rides best on the random road (ISO 2631-1 a_w): B at {b:.2f} m/s², " \
           f"{100 * (a - b) / a:.1f} % below A at {a:.2f} m/s²." in lines[1]
    swapped = verdict({"B": cards["A"], "A": cards["B"]})
    assert "a_w): A at" in swapped[1]
    assert lines[0].endswith("B passes; A fails (mean damping ratio D 0.156, needs > 0.200).")
    only_failing = verdict({"A": cards["A"]})
    assert only_failing == [
        "EU road-friendly suspension test (96/53/EC Annex II): A fails (mean damping ratio D "
        "0.156, needs > 0.200)."]  # one design: nothing to rank
