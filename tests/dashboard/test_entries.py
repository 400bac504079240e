"""Every number box means what it says: strict parsing, plain refusals, the kept value shown.

No browser: the widgets' values are set as the browser would set them (the text typed).
Each refusal names the parameter, the value typed, the valid range and the value kept, and
is ONE warning line in the log, without a traceback.
"""

from __future__ import annotations

import logging
import math
import os
import warnings

import param
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dashboard.controls import ControlsView
from dashboard.entries import ParamEntry, parse_count_list, parse_number
from dashboard.frequency_view import FrequencyDomainView
from dashboard.messages import number_text, readable_exception
from dashboard.optimisation import OptimisationView
from dashboard.state import AppState
from dashboard.table1 import Table1View
from dashboard.time_view import TimeDomainView
from model.optimise.ga import GeneticAlgorithm
from model.optimise.pareto import NSGA2
from model.optimise.pso import ParticleSwarm
from model.optimise.sweep import Table1Sweep

CORES = os.cpu_count() or 1


def box(view_widgets, css_class):
    """The TextInput carrying ``css_class`` among ``view_widgets`` (nested layouts)."""
    stack = list(view_widgets)
    while stack:
        item = stack.pop()
        if css_class in (getattr(item, "css_classes", None) or []) and hasattr(item, "value"):
            return item
        stack.extend(getattr(item, "objects", []) or [])
    raise LookupError(css_class)


def refusals(caplog) -> list[logging.LogRecord]:
    return [r for r in caplog.records if r.name == "dashboard" and "refused" in r.getMessage()]


def said(record: logging.LogRecord) -> str:
    """The refusal's sentence, without the log line's "refused entry: " prefix."""
    return record.getMessage().removeprefix("refused entry: ")


@pytest.fixture
def caplog_dashboard(caplog):
    caplog.set_level(logging.WARNING, logger="dashboard")
    return caplog


# ------------------------------------------------------------------------ the parser
@pytest.mark.parametrize("text, value", [("12.5", 12.5), (" -3 ", -3.0), (".5", 0.5),
                                         ("1e-3", 1e-3), ("2E6", 2e6), ("+7.", 7.0)])
def test_numbers_read_as_written(text, value):
    assert parse_number(text) == value


@pytest.mark.parametrize("text", ["12,5", "1,000", "abc", "nan", "inf", "1e400", "", "1.2.3",
                                  "12.5kg", "0x10"])
def test_not_numbers_are_refused_never_guessed(text):
    with pytest.raises(ValueError):
        parse_number(text)


def test_a_decimal_comma_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="point"):
        parse_number("12,5")


@pytest.mark.parametrize("text", ["2.5", "1e30", "70.0", "1e3", "7 0", "abc"])
def test_integers_are_digits_only(text):
    with pytest.raises(ValueError):
        parse_number(text, integer=True)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_a_shown_float_reads_back_as_itself(x):
    """What a box shows (``number_text``) parses back to the value (10 significant digits),
    and tiny values are not shown as 0."""
    back = parse_number(number_text(x))
    assert math.isclose(back, x, rel_tol=1e-9, abs_tol=0.0)
    assert (back == 0.0) == (x == 0.0)


@given(st.integers(min_value=-(2**130), max_value=2**130))
def test_a_shown_integer_reads_back_exactly(n):
    assert parse_number(number_text(n), integer=True) == n


def test_count_lists():
    assert parse_count_list("30, 70, 100") == [30, 70, 100]
    assert parse_count_list("[6, 12]") == [6, 12]
    for text in ("-5, 0", "2.5", "30, 30", "", "30,, 70", "1e3"):
        with pytest.raises(ValueError):
            parse_count_list(text)


# ------------------------------------------------------------------------ sidebar
def test_sidebar_refuses_a_decimal_comma_and_shows_the_kept_value(caplog_dashboard):
    state = AppState()
    controls = ControlsView(state=state)
    cs = controls.sliders["vehicle"]["cs"]
    cs.box.value = "12,5"
    assert state.car.cs == 21053.0  # never 125
    assert cs.box.value == "21053" and cs.value == 21053.0
    message = controls.error
    for part in ("Damping c_s (N·s/m)", "12,5", "point", "Valid: 0 to", "Kept 21053."):
        assert part in message
    cs.box.value = "-500"
    assert controls.error == (
        "Damping c_s (N·s/m): -500 refused: out of range. Valid: 0 to 10,000,000. Kept 21053.")
    cs.box.value = "12.5"  # the point is taken
    assert state.car.cs == 12.5 and controls.error == ""
    records = refusals(caplog_dashboard)  # one line per refusal, none for the accepted 12.5
    assert len(records) == 2 and all(r.levelno == logging.WARNING for r in records)
    assert all(r.exc_info is None and r.exc_text is None for r in records)


def test_sidebar_shows_a_tiny_value_as_itself_and_scaled_units():
    state = AppState()
    controls = ControlsView(state=state)
    height = controls.sliders["bump"]["half_height"]
    assert height.box.value == "35"  # mm
    height.box.value = "12.5"
    assert state.bump.half_height == pytest.approx(0.0125)
    cs = controls.sliders["vehicle"]["cs"]
    cs.box.value = "1e-3"
    assert state.car.cs == 1e-3 and cs.box.value == "0.001"  # not "0"


def test_sidebar_refusal_from_the_model_names_range_and_kept_value():
    state = AppState()
    controls = ControlsView(state=state)
    mass = controls.sliders["vehicle"]["mb"]
    mass.box.value = "0"
    assert state.car.mb == 4450.0 and mass.box.value == "4450"
    low, high = state.car.param.mb.bounds
    assert f"Valid: {low:,g} to {high:,g}." in controls.error
    assert controls.error.startswith("Body mass m_b (kg): 0 refused: ")
    assert "Valid: " in controls.error and controls.error.endswith("Kept 4450.")
    mass.value = -1.0  # the slider path (a number, not text) is judged the same way
    assert state.car.mb == 4450.0 and mass.value == 4450.0
    assert "Body mass m_b (kg): -1 refused" in controls.error


# ------------------------------------------------------------------------ optimisation settings
@pytest.fixture(scope="module")
def optimisation_view():
    return OptimisationView(state=AppState())


@pytest.mark.parametrize("typed", ["2.5", "1e30", "abc", "0", "12,5"])
def test_particles_refuse_non_integers_and_out_of_range(optimisation_view, typed,
                                                        caplog_dashboard):
    view = optimisation_view
    particles = box(view._settings["pso"], "pso-n_particles")
    particles.value = typed
    assert view.state.pso.n_particles == 70 and particles.value == "70"
    (record,) = refusals(caplog_dashboard)
    message = said(record)
    for part in ("Particles", typed, "Valid: 1 to", "Kept 70."):
        assert part in message
    assert record.levelno == logging.WARNING and record.exc_info is None


def test_particles_take_a_plain_integer(optimisation_view):
    particles = box(optimisation_view._settings["pso"], "pso-n_particles")
    particles.value = "30"
    assert optimisation_view.state.pso.n_particles == 30
    particles.value = "70"


@pytest.mark.parametrize("typed", ["abc", "-1", "1.5", "1e30", str(2**128)])
def test_seeds_are_checked_when_typed(optimisation_view, typed, caplog_dashboard):
    view = optimisation_view
    seed = box(view._settings["pso"], "pso-seed")
    view.state.pso.seed = 5
    seed.value = typed
    assert view.state.pso.seed == 5 and seed.value == "5"
    (record,) = refusals(caplog_dashboard)
    message = said(record)
    assert message.startswith(f"Seed (whole number; empty = fresh): {typed} refused: ")
    assert "0 to 2^128 - 1" in message and message.endswith("Kept 5.")


def test_seed_empty_means_fresh_and_a_128_bit_seed_is_taken(optimisation_view):
    view = optimisation_view
    seed = box(view._settings["pso"], "pso-seed")
    seed.value = ""
    assert view.state.pso.seed is None
    big = 2**128 - 1  # numpy's fresh seeds are this wide: a recorded one can be typed back
    seed.value = str(big)
    assert view.state.pso.seed == big and seed.value == str(big)


@pytest.mark.parametrize("optimizer", [ParticleSwarm, GeneticAlgorithm, NSGA2],
                         ids=lambda cls: cls.__name__)
def test_the_model_refuses_bad_seeds_too(optimizer):
    settings = optimizer()
    for bad in (-1, 1.5, 1e30, "abc", True, 2**128):
        with pytest.raises(ValueError, match=f"{optimizer.__name__}.seed' must be a whole "
                           "number from 0 to 2\\^128 - 1"):
            settings.seed = bad
    settings.seed = 2**128 - 1  # the widest a fresh seed is


def test_problem_bounds_and_frequencies_are_strict(optimisation_view, caplog_dashboard):
    problem = optimisation_view.state.problem
    before = problem.ks_bounds
    low = box([optimisation_view.problem_widgets], "problem-ks_bounds-lowest")
    low.value = "1,5"
    assert problem.ks_bounds == before and low.value == number_text(before[0])
    assert "k_s (N/m) lowest: 1,5 refused" in said(refusals(caplog_dashboard)[0])
    low.value = "2e5"
    assert problem.ks_bounds == (2e5, before[1])
    problem.ks_bounds = before
    f_lo = box([optimisation_view.problem_widgets], "problem-f_lo")
    f_lo.value = "9.7"
    assert problem.f_lo == 9.7
    problem.f_lo = 9.8


# ------------------------------------------------------------------------ Table 1
@pytest.fixture
def table1_view():
    return Table1View(state=AppState(), sweep=Table1Sweep(workers=1))


@pytest.mark.parametrize("typed", ["1000", str(CORES + 1), "-3", "0", "2.5", "1e30"])
def test_workers_are_capped_at_the_cores(table1_view, typed, caplog_dashboard):
    workers = box(table1_view.settings, "table1-workers")
    workers.value = typed
    assert table1_view.sweep.workers == 1 and workers.value == "1"
    (record,) = refusals(caplog_dashboard)
    message = said(record)
    assert message.startswith(f"Worker processes: {typed} refused: ")
    assert f"Valid: 1 to {CORES}." in message and message.endswith("Kept 1.")


def test_the_model_caps_workers_at_the_cores():
    assert Table1Sweep(workers=CORES).workers == CORES
    with pytest.raises(ValueError, match=f"at most {CORES}"):
        Table1Sweep(workers=CORES + 1)
    with pytest.raises(ValueError):
        Table1Sweep(workers=0)


@pytest.mark.parametrize("typed", ["-5, 0", "2.5", "30, 30", "", "abc", "20001",
                                   ", ".join(map(str, range(1, 22)))])
def test_particle_lists_are_checked_when_typed(table1_view, typed, caplog_dashboard):
    particles = box(table1_view.settings, "table1-particles")
    kept = particles.value
    particles.value = typed
    assert table1_view.sweep.particles == [30, 70, 100, 300] and particles.value == kept
    (record,) = refusals(caplog_dashboard)
    message = said(record)
    assert message.startswith("Particle counts N_p (rows): ")
    assert "1 to 20 whole numbers from 1 to 20,000" in message
    assert message.endswith(f"Kept {kept}.")


@pytest.mark.parametrize(("name", "typed"), [("n_seeds", "101"), ("n_seeds", "1000000000"),
                                             ("iterations", "1000001")])
def test_a_sweep_too_large_to_list_is_refused_when_typed(table1_view, name, typed,
                                                        caplog_dashboard):
    entry = box(table1_view.settings, f"table1-{name}")
    kept = entry.value
    entry.value = typed
    assert entry.value == kept and len(refusals(caplog_dashboard)) == 1
    assert table1_view.sweep.n_runs() <= 20 * 20 * 100


def test_particle_lists_take_counts_and_the_model_refuses_bad_items():
    view = Table1View(state=AppState(), sweep=Table1Sweep(workers=1))
    particles = box(view.settings, "table1-particles")
    particles.value = "[6, 12]"
    assert view.sweep.particles == [6, 12] and particles.value == "6, 12"
    with pytest.raises(ValueError, match="whole counts from 1 to 20,000"):
        view.sweep.particles = [-5, 0]
    with pytest.raises(TypeError) as error:
        view.sweep.particles = [2.5]
    assert readable_exception(error.value) == (
        "Table1Sweep.particles every item must be a whole number, not a number.")


def test_table1_base_seed(table1_view):
    seed = box(table1_view.settings, "table1-seed")
    seed.value = "-1"
    assert table1_view.sweep.seed == 0 and seed.value == "0"
    seed.value = "123456789012345678901234567890"
    assert table1_view.sweep.seed == 123456789012345678901234567890


# ------------------------------------------------------------------------ the log
def test_one_warning_per_refusal_and_an_error_only_for_faults(caplog_dashboard):
    from dashboard.app import show_error

    try:
        Table1Sweep().particles = [2.5]
    except TypeError as error:
        show_error(error)
    try:
        ParticleSwarm().n_particles = 0
    except ValueError as error:
        show_error(error)
    show_error(RuntimeError("a fault"))
    records = [r for r in caplog_dashboard.records if r.name == "dashboard"]
    assert [r.levelno for r in records] == [logging.WARNING, logging.WARNING, logging.ERROR]
    assert records[0].exc_info is None and records[1].exc_info is None
    assert "every item must be a whole number" in records[0].getMessage()
    assert "<class" not in records[0].getMessage()
    assert records[2].exc_info is not None  # a fault keeps its traceback


def test_enter_after_a_refused_text_is_not_a_second_refusal(caplog_dashboard):
    """The browser sends the text on its change event, then Panel's Enter event carries the
    typed text again: one refusal, one log line, and the kept value stays shown."""
    from panel.models.widgets import EnterEvent

    sweep = Table1Sweep(workers=1)
    entry = ParamEntry(sweep, "n_seeds", label="Seeds per cell")
    entry.widget.value = "2.5"  # the change event
    entry.widget._process_event(EnterEvent(model=None, value_input="2.5"))  # then Enter
    assert len(refusals(caplog_dashboard)) == 1
    assert sweep.n_seeds == 3 and entry.widget.value == "3"


def test_an_entry_reports_through_its_callback():
    seen = []
    sweep = Table1Sweep(workers=1)
    entry = ParamEntry(sweep, "n_seeds", label="Seeds per cell", on_refused=seen.append)
    entry.widget.value = "0"
    assert sweep.n_seeds == 3 and entry.widget.value == "3"
    assert seen == ["Seeds per cell: 0 refused: out of range. Valid: 1 to 100. Kept 3."]


# ------------------------------------------------------------------------ quiet numerics
def extremes():
    """Every sidebar parameter at each end of its admissible range (the model's bounds)."""
    state = AppState()
    for obj_name in ("car", "bump", "road"):
        obj = getattr(state, obj_name)
        for name in obj.param:
            parameter = obj.param[name]
            if name == "name" or not isinstance(parameter, param.Number):
                continue
            for end in parameter.bounds or ():
                if end is not None and end != 0.0:
                    yield pytest.param(obj_name, name, end, id=f"{name}={end:g}")


@pytest.fixture(scope="module")
def shown_views():
    state = AppState()
    views = [TimeDomainView(state=state), FrequencyDomainView(state=state)]
    for view in views:
        view.active = True
    return state, views


@pytest.mark.parametrize("obj_name, name, value", list(extremes()))
def test_admissible_extremes_raise_no_numpy_warnings(shown_views, obj_name, name, value):
    """The hostile session's 99 overflow RuntimeWarnings came from absurd values (1e30 mm,
    1e-30 km/h: scipy's expm in the exact solver, float-to-int casts of the plots); those
    are refused now. At the ends of the admissible ranges the views compute in silence."""
    state, views = shown_views
    obj = getattr(state, obj_name)
    old = getattr(obj, name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        try:
            obj.param.update(**{name: value})
        finally:
            obj.param.update(**{name: old})
    assert [str(w.message) for w in caught if w.category is RuntimeWarning] == []


def test_a_vanishing_damping_is_computed_in_silence(shown_views):
    """1e-15 N s/m is admissible and below double precision next to the modes: computed as
    undamped (model.spectral.UNDAMPED_RATIO), without a warning and without a NaN."""
    state, _views = shown_views
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        try:
            state.car.cs = 1e-15
        finally:
            state.car.cs = 21053.0
    assert [str(w.message) for w in caught if w.category is RuntimeWarning] == []
