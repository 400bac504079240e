"""The Paper check tab, without a browser."""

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
