"""A theme switch's reload keeps the session's results (dashboard/carry.py): the token rules,
and pages built with a session's results showing them (the optimisation run, the sweep)."""

from __future__ import annotations

import numpy as np
import pytest

import dashboard.carry as carry_module
from dashboard.carry import Claimed, ResultCarry, results_of, switch_url_js, take_over
from dashboard.optimisation import OptimisationView
from dashboard.state import AppState
from dashboard.table1 import Table1View
from dashboard.theme import theme_controls
from model.optimise.pso import ParticleSwarm
from model.optimise.sweep import Table1Sweep


@pytest.fixture(scope="module")
def run_result():
    state = AppState()
    return ParticleSwarm(n_particles=6, n_iterations=8, seed=1).optimize(state.problem)


def test_a_live_sessions_results_are_claimed_once_by_its_token(run_result):
    carry = ResultCarry()
    old = AppState()
    token = carry.register(old)
    other = carry.register(AppState())
    assert len(token) >= 20 and token != other  # random, unguessable
    old.result = run_result
    new = AppState()
    assert take_over(new, carry, token) == Claimed({"result": run_result})
    assert new.result is run_result and new.sweep_result is None
    assert carry.claim(token) == Claimed()  # used: a second page gets nothing
    assert carry.claim("not-a-token") == Claimed() and carry.claim(None) == Claimed()


def test_the_new_page_learns_what_the_reload_stopped():
    carry = ResultCarry()
    token = carry.register(AppState(), running=lambda: ["the optimisation run"])
    assert carry.claim(token) == Claimed({}, ("the optimisation run",))


def test_a_destroyed_session_keeps_only_results_and_only_for_a_while(run_result, monkeypatch):
    clock = [1000.0]
    monkeypatch.setattr(carry_module.time, "monotonic", lambda: clock[0])
    carry = ResultCarry()
    empty = carry.register(AppState())
    carry.release(empty)  # nothing to keep: a class opening and closing pages keeps nothing
    assert carry.live == {} and carry.kept == {}
    with_run = AppState(result=run_result)
    token = carry.register(with_run)
    carry.release(token)
    assert carry.live == {} and list(carry.kept) == [token]
    assert carry.kept[token][1] == {"result": run_result}  # the results alone, not the state
    clock[0] += carry_module.KEEP_S - 1
    late = carry.register(AppState())  # any use sweeps the expired ones
    assert token in carry.kept
    assert carry.claim(token) == Claimed({"result": run_result})
    token = carry.register(with_run)
    carry.release(token)
    clock[0] += carry_module.KEEP_S + 1
    assert carry.claim(token) == Claimed()  # expired
    carry.release(late)
    assert carry.kept == {}


def _switch_code(widget) -> str:
    """The browser-side code of ``widget``'s jscallback (Panel keeps it in its registry)."""
    from panel.links import Callback

    (callback,) = [c for c in Callback.registry.get(widget, []) if c.source is widget]
    return next(iter(callback.code.values()))


def test_the_theme_switch_sends_the_token_with_the_reload():
    assert switch_url_js(None) == ""
    select, large = theme_controls("light", False, "abc-123_XY")
    for widget in (select, large):
        code = _switch_code(widget)
        assert "url.searchParams.set('carry', 'abc-123_XY');" in code
        assert code.index("searchParams.set('carry'") < code.index("location.assign")
    assert "and result is kept" in select.description
    select, _large = theme_controls("light", False)
    assert "carry" not in _switch_code(select)
    assert "result" not in select.description


def test_results_of_names_every_result_a_state_has(run_result):
    state = AppState(result=run_result)
    assert results_of(state) == {"result": run_result}
    assert set(carry_module.RESULT_NAMES) <= set(AppState.param)


def test_an_optimisation_tab_built_with_the_sessions_run_describes_it(run_result):
    view = OptimisationView(state=AppState(result=run_result))
    assert "This session's last run: 8 iterations" in view.status_text.object
    best = run_result.fun / 1e3
    assert f"{best:.2f} kN" in view.status_text.object
    assert view.result_pane.object  # the optimum's table
    assert view.replay.controls.visible
    assert np.allclose(view.convergence.source.data["best"],
                       np.asarray(run_result.history["best"]) / 1e3)


def test_a_table1_tab_built_with_the_sessions_sweep_shows_it():
    sweep = Table1Sweep(particles=[5, 6], iterations=[3, 4], n_seeds=1, workers=1)
    result = sweep.run()
    view = Table1View(state=AppState(sweep_result=result))
    assert view.result is result
    assert "This session's sweep: 4 runs" in view.status_text.object
    shown = view.table.value
    assert len(shown) == 4


def test_a_second_reload_with_the_old_token_gets_the_new_sessions_results(run_result):
    """F5 twice quickly: the second reload presents the first page's token again (the page
    between had not kept its own yet); it gives the results of the session that claimed it."""
    carry = ResultCarry()
    first = AppState()
    first.result = run_result
    old = carry.register(first)
    between = AppState()
    assert take_over(between, carry, old).results == {"result": run_result}
    carry.register(between, replaces=old)
    last = AppState()
    assert take_over(last, carry, old) == Claimed({"result": run_result})
    assert last.result is run_result
    assert carry.claim(old) == Claimed()  # once, as any token


def test_a_kept_run_is_described_on_its_own_problem(run_result):
    """The settings may change before a reload (another objective): the kept run's card
    uses the problem the run was computed on, rebuilt from its settings."""
    from dashboard.optimisation import problem_of, result_markdown

    state = AppState()
    state.problem.objective = "rms_ba_random"
    rebuilt = problem_of(run_result, state.problem)
    assert rebuilt.describe() == run_result.settings["problem"]
    card = result_markdown(run_result, rebuilt)
    assert f"{run_result.fun / 1e3:.2f} kN" in card and "m/s²" not in card.split("Unsprung")[0]


def test_the_old_page_says_whether_its_run_was_going_or_waiting_in_line():
    from types import SimpleNamespace

    from dashboard.page import DashboardApp

    app = DashboardApp()
    view = app.optimisation_view
    assert app._running() == []
    view.running = True
    view._show_position(SimpleNamespace(position=2))  # a full cluster: 2nd in line
    assert "2nd in line" in view.status_text.object
    assert app._running() == ["the optimisation run was waiting in line"]
    view._show_position(SimpleNamespace(position=0))  # a worker took it
    assert app._running() == ["the optimisation run was going"]
    # a run seen waiting whose progress then arrives (flushes with progress do not ask for
    # the position again: the CI run of a theme switch mid-run caught "was waiting in line")
    view._show_position(SimpleNamespace(position=1))
    empty = np.array([], dtype=float)
    progress = SimpleNamespace(empty=False, iterations=empty, latest=None, finished=False)
    view._run = SimpleNamespace(drain=lambda: progress, stop=lambda: None)
    view.flush()
    assert app._running() == ["the optimisation run was going"]


def test_the_reload_notice_goes_when_the_work_starts_again():
    from dashboard.page import DashboardApp

    app = DashboardApp()
    view = app.optimisation_view  # built before the notice
    app.carried = Claimed({}, ("the optimisation run was going",))
    app._say_carried()
    notice = ("The page reloaded while the optimisation run was going, which stopped it: "
              "press Run to start it again.")
    assert app.state.message == notice
    app.table1_view.running = True  # a tab built after the notice: another tab's work
    assert app.state.message == ""
    app.state.message = notice  # (the notice again, for the tab built before it)
    view.running = True
    assert app.state.message == ""
