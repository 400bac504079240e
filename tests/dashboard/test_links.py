"""Links that restore a state (dashboard.links), without a browser.

The expected values are written here by hand (the link format is a contract: old links
must keep working), not read back from the production tables.
"""

from __future__ import annotations

import urllib.parse

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from panel.io.location import Location

from dashboard.links import (
    FIELDS,
    LINK_VERSION,
    apply_query,
    parse_query_string,
    query_string,
    reset_state,
    state_query,
    tab_key,
)
from dashboard.state import AppState

CHANGED = {
    # every listed value, each different from its default, all admissible together
    ("car", "mb"): 5000.0, ("car", "mw"): 600.0, ("car", "ks"): 150000.0,
    ("car", "cs"): 15000.0, ("car", "kt"): 1800000.0,
    ("bump", "half_height"): 0.05, ("bump", "length"): 1.2, ("bump", "speed"): 2.5,
    ("bump", "start"): 0.25,
    ("road", "G"): 2.56e-4, ("road", "n"): 2.0, ("road", "speed"): 25.0,
    ("road", "f_min"): 0.5, ("road", "f_max"): 30.0,
    ("problem", "objective"): "rms_dtl_random",
    ("problem", "kt_bounds"): (1.6e6, 1.9e6), ("problem", "ks_bounds"): (2e5, 2e6),
    ("problem", "cs_bounds"): (2e4, 1e5), ("problem", "f_lo"): 9.5,
    ("problem", "f_hi"): 10.5,
    ("", "algorithm"): "ga",
    ("pso", "n_particles"): 40, ("pso", "n_iterations"): 300, ("pso", "W"): 0.6,
    ("pso", "c1"): 1.2, ("pso", "c2"): 1.8, ("pso", "seed"): 1234,
    ("ga", "population_size"): 50, ("ga", "n_generations"): 400,
    ("ga", "crossover_probability"): 0.8, ("ga", "n_elites"): 3, ("ga", "seed"): 99,
    ("tradeoff", "x"): "rms_dtl_random", ("tradeoff", "y"): "rms_ba_random",
    ("tradeoff", "colour"): "", ("nsga", "population_size"): 40,
    ("nsga", "n_generations"): 30, ("nsga", "seed"): 5,
    ("sweep", "particles"): [10, 20], ("sweep", "iterations"): [30, 70],
    ("sweep", "n_seeds"): 2, ("sweep", "seed"): 7, ("sweep", "half_height"): 0.05,
    ("sweep", "bounds"): "printed",
    ("reading", "speed_unit"): "km/s", ("reading", "bounds"): "printed",
    ("reading", "table1_half_height"): 0.035, ("", "paper_seeds"): 4,
}


def owner(state, name):
    return state if name == "" else getattr(state, name)


def changed_state() -> AppState:
    state = AppState()
    for (obj, name), value in CHANGED.items():
        setattr(owner(state, obj), name, value)
    return state


def values_of(state) -> dict:
    return {key: getattr(owner(state, obj), name) for (obj, name) in CHANGED
            for key in [(obj, name)]}


def test_every_field_of_the_contract_is_covered_here():
    linked = {(spec.owner, spec.name) for spec in FIELDS}
    assert linked == set(CHANGED)


def test_a_state_round_trips_through_its_query_string():
    state = changed_state()
    search = query_string(state_query(state, tab="optimisation", intro_closed=True))
    # through the browser's own encoding: what a copied address holds
    url = "http://host/app" + search
    query = parse_query_string(urllib.parse.urlsplit(url).query)
    restored = AppState()
    result = apply_query(restored, query)
    assert result.refused == []
    assert values_of(restored) == values_of(state)
    assert result.tab == "optimisation" and result.intro == "closed"
    assert restored.problem.kt_bounds == (1.6e6, 1.9e6)  # both ends of a range
    assert restored.bump.speed == 2.5 and restored.car.cs == 15000.0  # exact floats


def test_defaults_write_nothing():
    state = AppState()
    assert state_query(state) == {}
    assert query_string(state_query(state)) == ""


def test_one_change_writes_the_version_and_every_value():
    state = AppState()
    state.car.cs = 30000.0
    query = state_query(state)
    assert query["v"] == LINK_VERSION == "1"
    assert set(query) == {"v"} | {spec.key for spec in FIELDS}
    # the defaults are written too: a later default cannot change this link
    assert query["ks"] == "123807.0" and query["a"] == "0.035" and query["flo"] == "9.8"
    assert query["cs"] == "30000.0" and query["pso_seed"] == "none"


def test_a_page_value_alone_counts_as_a_change():
    query = state_query(AppState(), tab="table-1")
    assert query["v"] == "1" and query["tab"] == "table-1" and query["cs"] == "21053.0"
    assert tab_key("Frequency domain") == "frequency-domain"


def test_a_version_1_link_restores_its_values():
    link = ("?v=1&cs=15000.0&a=0.05&bv=1.5&G=0.000256&n=2.0&fmin=30&fmax=40&obj=rms_ba_random"
            "&cs_lo=20000&cs_hi=50000&alg=ga&ga_n=30&ga_seed=7&pso_seed=none&tab=table-1")
    state = AppState()
    result = apply_query(state, parse_query_string(link))
    assert result.refused == []
    assert state.car.cs == 15000.0 and state.bump.half_height == 0.05
    assert state.bump.speed == 1.5
    assert (state.road.G, state.road.n) == (2.56e-4, 2.0)
    # moved as a whole: f_min = 30 alone would be above the default f_max = 20
    assert (state.road.f_min, state.road.f_max) == (30.0, 40.0)
    assert state.problem.objective == "rms_ba_random"
    assert state.problem.cs_bounds == (20000.0, 50000.0)
    assert state.algorithm == "ga" and state.ga.population_size == 30 and state.ga.seed == 7
    assert state.pso.seed is None
    assert result.tab == "table-1"
    # what the link did not name keeps the current value
    assert state.car.ks == 123807.0


def test_the_tabs_settings_are_written_in_their_own_words_and_restored():
    state = AppState()
    state.sweep.particles = [10, 20, 30]
    state.tradeoff.colour = ""  # two objectives
    state.paper_seeds = 3
    query = state_query(state)
    assert query["t1_np"] == "10,20,30" and query["t1_ni"] == "30,70,100,300,700,1000,2000"
    assert query["to_c"] == "" and query["to_x"] == "max_dtl_bump" and query["pc_runs"] == "3"
    assert query["t1_a"] == "0.035" and query["pc_a"] == "0.05" and query["pc_speed"] == "km/h"
    link = "?t1_np=[5;7]&t1_ni=40&to_c=&t1_a=0.05&pc_speed=km/s&pc_runs=2"
    restored = AppState()
    result = apply_query(restored, parse_query_string(link))
    assert result.refused == []
    assert restored.sweep.particles == [5, 7] and restored.sweep.iterations == [40]
    assert restored.tradeoff.names == ("max_dtl_bump", "aw_random")
    assert restored.sweep.half_height == 0.05 and restored.reading.speed_unit == "km/s"
    assert restored.paper_seeds == 2


@pytest.mark.parametrize(("key", "text", "reason"), [
    ("t1_np", "10,10", "t1_np=10,10: a count is repeated; kept 30,70,100,300"),
    ("t1_ni", "0", "t1_ni=0: every count must be at least 1 (got 0)"),
    ("t1_a", "0.04", "t1_a=0.04: not one of 0.035, 0.05; kept 0.035"),
    ("pc_a", "1e30", "pc_a=1e30: not one of 0.035, 0.05; kept 0.05"),
    ("pc_runs", "11", "pc_runs=11: must be at most 10, not 11; kept 1"),
    ("to_y", "comfort", "to_y=comfort: does not accept 'comfort'"),
    ("to_seed", "-1", "to_seed=-1"),
    # grids the web process would hang listing (10^9 seeds: 28 x 10^9 tasks), or never run
    ("t1_seeds", "1000000000", "t1_seeds=1000000000: must be at most 100"),
    ("t1_np", "99999999999", "t1_np=99999999999: must be a list of 1 to 20 whole counts from "
     "1 to 20,000, not [99999999999]; kept 30,70,100,300"),
    ("t1_ni", ",".join(map(str, range(1, 2001))),
     "t1_ni=1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,1... (8,892 characters): must be a list of "
     "1 to 20 whole counts from 1 to 1,000,000, not [1, 2, 3, 4, 5, 6, 7, 8, ... (2,000 "
     "counts)]; kept 30,70,100,300,700,1000,2000"),
])
def test_a_tab_setting_the_page_does_not_offer_is_refused_by_name(key, text, reason):
    state = AppState()
    result = apply_query(state, {key: text})
    assert len(result.refused) == 1 and result.refused[0].startswith(reason)
    assert state_query(state) == {}  # nothing changed


def test_a_hand_written_link_without_a_version_is_read_as_version_1():
    state = AppState()
    result = apply_query(state, parse_query_string("?cs=30000"))
    assert state.car.cs == 30000.0 and result.refused == [] and result.restored == ["cs"]


@pytest.mark.parametrize(("key", "text", "reason"), [
    ("ks", "abc", "not a number"),
    ("ks", "1e30", "outside the admissible range"),
    ("ks", "12,5", "point"),
    ("ks", "", "empty"),
    ("cs", "-5", "outside"),
    ("pso_n", "2.5", "whole number"),
    ("pso_seed", "-1", "seed"),
    ("obj", "fastest", "fastest"),
    ("alg", "annealing", "annealing"),
])
def test_a_bad_value_is_refused_by_name_and_the_rest_restored(key, text, reason):
    state = AppState()
    query = {"v": "1", "a": "0.05", "cs": "15000.0", "tab": "table-1", key: text}
    before = {spec.key: getattr(owner(state, spec.owner), spec.name) for spec in FIELDS}
    result = apply_query(state, query)
    assert len(result.refused) == 1
    message = result.refused[0]
    assert message.startswith(f"{key}={text}:")
    assert reason.lower() in message.lower()
    spec = next(s for s in FIELDS if s.key == key)
    if key != "cs":
        assert getattr(owner(state, spec.owner), spec.name) == before[key]
        assert state.car.cs == 15000.0
    assert state.bump.half_height == 0.05 and result.tab == "table-1"


def test_a_pair_refused_together_names_both_ends_and_keeps_the_others():
    state = AppState()
    result = apply_query(state, {"kt_lo": "2e6", "kt_hi": "1e6", "fmin": "30", "cs": "2e4"})
    assert state.problem.kt_bounds == (1.5e6, 2e6)
    assert state.road.f_min == 0.25  # 30 Hz is above f_max = 20 Hz: refused
    assert state.car.cs == 20000.0
    assert any(m.startswith("kt_lo=2e6, kt_hi=1e6:") for m in result.refused)
    assert any(m.startswith("fmin=30:") and "f_min < f_max" in m for m in result.refused)


def test_an_unknown_version_is_read_as_version_1_with_a_message():
    state = AppState()
    result = apply_query(state, {"v": "7", "cs": "15000"})
    assert state.car.cs == 15000.0
    assert result.refused == ["v=7: unknown link version, read as version 1"]


def test_reset_returns_every_setting_to_the_defaults():
    state = changed_state()
    state.pso.inertia = "linear"  # not in a link, still reset
    state.sweep.workers = 1
    car, sweep = state.car, state.sweep
    reset_state(state)
    assert state_query(state) == {}
    assert state.pso.inertia == "constant" and state.sweep.workers == AppState().sweep.workers
    assert state.car is car and state.sweep is sweep  # in place: bound widgets stay bound


def test_the_page_restores_and_rewrites_its_url():
    from dashboard.page import DashboardApp

    location = Location(search="?cs=15000&a=0.05&tab=frequency-domain&ks=abc")
    app = DashboardApp(location=location)
    assert app.state.car.cs == 15000.0 and app.state.bump.half_height == 0.05
    assert app.tabs._names[app.tabs.active] == "Frequency domain"
    assert "ks=abc" in app.state.message
    written = parse_query_string(location.search)
    assert written["v"] == "1" and written["cs"] == "15000.0"
    assert written["ks"] == "123807.0" and written["tab"] == "frequency-domain"
    app.state.car.cs = 25000.0
    assert parse_query_string(location.search)["cs"] == "25000.0"
    app.tabs.active = 0
    app.reset()
    assert location.search == ""  # back at the defaults: the bare address
    app.intro.collapsed = True
    assert parse_query_string(location.search)["intro"] == "closed"


@settings(max_examples=40, deadline=None)
@given(
    cs=st.floats(0.0, 1e7), ks=st.floats(1e3, 1e9), a=st.floats(1e-4, 0.5),
    speed=st.floats(0.01, 1e4), seed=st.one_of(st.none(), st.integers(0, 2**64)),
)
def test_admissible_values_round_trip_exactly(cs, ks, a, speed, seed):
    state = AppState()
    state.car.param.update(cs=cs, ks=ks)
    state.bump.param.update(half_height=a, speed=speed)
    state.pso.seed = seed
    restored = AppState()
    result = apply_query(restored, parse_query_string(query_string(state_query(state))))
    assert result.refused == []
    assert (restored.car.cs, restored.car.ks) == (cs, ks)
    assert (restored.bump.half_height, restored.bump.speed) == (a, speed)
    assert restored.pso.seed == seed
