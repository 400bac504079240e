"""The optimisation tab: settings, Run / Stop, live convergence and swarm, the result card.

Served, the run executes on the server's Dask cluster (``model.optimise.service``), never in
the web process; while it waits for a free worker the page says where it stands in line.
Its progress is gathered on a thread (:class:`dashboard.runner.BackgroundRun`); the page polls
it about ten times a second with a periodic callback and pushes what arrived in one held
batch (``pn.io.hold``): new convergence points are *streamed* into a Bokeh
``ColumnDataSource``, the swarm's positions replace the swarm sources. Bokeh models are only
ever touched on the session's event loop (``pn.state.execute``), never from the worker.
A tab that is closed or reloaded stops its run within about a second: the poll sees that the
session has no browser connection left (``DISCONNECT_GRACE_S``).

Display units: stiffnesses in kN/m, damping in kN s/m, tyre loads in kN (the objective of
the RMS body-acceleration problem stays in m/s^2).
"""

from __future__ import annotations

import math
import time
from functools import partial

import numpy as np
import panel as pn
import param
from panel.io.callbacks import PeriodicCallback

from dashboard.entries import param_widgets
from dashboard.optimisation_plots import (  # noqa: F401 (log_ticks: imported from here too)
    KN_PER_N,
    OBJECTIVE_AXES,
    ConvergenceFigure,
    SwarmFigure,
    format_objective,
    log_ticks,
    objective_axis_label,
)
from dashboard.plots import wrapping_row
from dashboard.replay import SwarmReplay, result_objective
from dashboard.runner import BackgroundRun, RunUpdate
from dashboard.state import AppState
from model.optimise.problem import SuspensionProblem, unsprung_natural_frequency
from model.vehicle import QuarterCar

POLL_PERIOD_MS = 100
"""How often the page takes what the run produced (ms): at most ~10 plot updates per second."""

STOP_WAIT_S = 0.25
"""How long Stop waits for the run's thread before leaving the end to the next poll (s)."""

DISCONNECT_GRACE_S = 0.5
"""A run whose session has had no browser connection for this long is stopped (s)."""

ALGORITHM_LABELS = {"PSO (particle swarm)": "pso", "GA (genetic algorithm)": "ga"}

MAIN_SETTINGS = {
    "pso": ("n_particles", "n_iterations", "seed", "W", "c1", "c2"),
    "ga": ("population_size", "n_generations", "seed", "crossover_probability", "n_elites"),
}
"""Settings shown first; every other setting of the optimiser is under 'Advanced'."""

SETTING_WIDGETS = {
    # Labels of the settings boxes. Numbers, counts and the seed are typed into text boxes
    # read by our strict parser (dashboard.entries: Bokeh's numeric boxes drop keystrokes,
    # "2.5" became 25); the optimiser's params judge the value, and a refusal names the
    # setting, the value, the range and the value kept (no limit in the box itself).
    "n_particles": {"name": "Particles"},
    "n_iterations": {"name": "Iterations"},
    "population_size": {"name": "Population size"},
    "n_generations": {"name": "Generations"},
    "seed": {"name": "Seed (whole number; empty = fresh)"},
    "W": {"name": "Inertia weight W (constant)"},
    "c1": {"name": "c1 (pull to own best)"},
    "c2": {"name": "c2 (pull to swarm best)"},
    "ftol": {"name": "Stall tolerance ftol (objective units, N)"},
    "mutation_probability": {"name": "Mutation probability per gene (empty: 1/3)"},
    "penalty_factor": {"name": "Penalty factor (N per Hz)"},
}

BOUNDS_WIDGETS = {
    "kt_bounds": "k_t (N/m)",
    "ks_bounds": "k_s (N/m)",
    "cs_bounds": "c_s (N s/m)",
}
"""Labels of the problem's bounds: two boxes each, "<label> lowest" and "<label> highest"."""

BOUNDS_LABELS = {"swapped": "k_s/k_t-swapped", "printed": "as-printed", "custom": "custom"}
"""The bounds readings of Eq. (4) as words for a sentence ("... 'as-printed' bounds")."""

BOUNDS_READINGS = {
    "swapped": "Swapped labels: 1e5 ≤ k_s ≤ 3e6, 1.5e6 ≤ k_t ≤ 2e6 N/m (admits the paper's design)",
    "printed": "As printed: 1e5 ≤ k_t ≤ 3e6, 1.5e6 ≤ k_s ≤ 2e6 N/m (excludes the paper's design)",
    "custom": "Custom bounds (edited)",
}

STOP_REASONS = {
    "max_iterations": "iteration budget spent",
    "stall": "no improvement for the stall window",
    "stopped": "stopped by the user",
    "time_limit": "time limit of the run reached",
    "callback": "stopped by a callback",
    "running": "still running",
}


# ------------------------------------------------------------------------ pure helpers
def on_page(callback) -> None:
    """Run ``callback`` where the session's Bokeh models may change.

    Widget callbacks and periodic callbacks run on Panel's thread pool when the server has
    one (``--num-threads``); Bokeh models (our figures' sources and ranges) may only change
    on the session's event loop, holding the document lock. ``pn.state.execute`` runs the
    callback at once when that already holds (and outside a server), else schedules it as
    the document's next tick.
    """
    pn.state.execute(callback)


def objective_options() -> dict[str, str]:
    """The objective select's plain labels (what each measures) for the names
    ``SuspensionProblem.objective`` takes."""
    from model.optimise.objectives import OBJECTIVE_INFO

    labels = {name: info.description.split(",")[0] for name, info in OBJECTIVE_INFO.items()}
    return {label[:1].upper() + label[1:]: name for name, label in labels.items()}


def steps_word(algorithm: str) -> str:
    """What one step of ``algorithm`` is called: a GA's generations, a swarm's iterations."""
    return "generations" if algorithm == "ga" else "iterations"


def requested_evaluations(optimizer) -> int:
    """Objective evaluations a run of ``optimizer`` will cost at most.

    PSO: ``n_particles * (n_iterations + 1)`` (the initial swarm, then every iteration);
    GA: ``P + G (P - n_elites)`` (elites keep their values). See model/optimise/pso.py and
    model/optimise/ga.py.
    """
    if hasattr(optimizer, "n_particles"):
        return int(optimizer.n_particles) * (int(optimizer.n_iterations) + 1)
    if hasattr(optimizer, "population_size"):
        size = int(optimizer.population_size)
        return size + int(optimizer.n_generations) * (size - int(optimizer.n_elites))
    raise TypeError(f"unknown optimiser {type(optimizer).__name__}")


def request_problem(optimizer, problem, max_evaluations: int) -> str | None:
    """Why this run must not start (a readable sentence), or None when it can."""
    requested = requested_evaluations(optimizer)
    if requested > max_evaluations:
        return (
            f"This run would cost {requested:,} objective evaluations, above this server's cap "
            f"of {max_evaluations:,}. Use fewer particles or iterations."
        )
    try:
        problem.validate()
        optimizer.check_settings(problem)
    except ValueError as error:
        return f"Cannot run: {error}."
    if not problem.constraint_satisfiable():
        low, high = problem.frequency_range()
        return (
            "No design within these bounds can meet the constraint: the unsprung natural "
            f"frequency spans {low:.2f}-{high:.2f} Hz there, but must lie in "
            f"{problem.f_lo:g}-{problem.f_hi:g} Hz. Widen the k_s or k_t bounds or the "
            "frequency band."
        )
    return None



class PagePoller:
    """Calls ``callback`` on the session's event loop every ``period_ms`` until stopped.

    A Panel periodic callback (marked as background work, so the page's busy indicator
    does not flicker) whose tick hands ``callback`` to :func:`on_page`. Outside a server
    (tests, scripts) nothing ticks: call ``callback`` yourself.
    """

    def __init__(self, callback, period_ms: int = POLL_PERIOD_MS):
        self._callback = callback
        self._period_ms = period_ms
        self._periodic: PeriodicCallback | None = None

    @property
    def active(self) -> bool:
        return self._periodic is not None

    def start(self) -> None:
        self.stop()
        self._periodic = PeriodicCallback(
            callback=self._tick, period=self._period_ms, background=True
        )
        self._periodic.start()

    def stop(self) -> None:
        periodic, self._periodic = self._periodic, None
        if periodic is not None:
            try:
                periodic.stop()
            except Exception:  # the session may already be gone
                pass

    def _tick(self) -> None:
        on_page(self._callback)


class AbandonedSessionWatch:
    """Tells when this session has had no browser connection for ``DISCONNECT_GRACE_S`` (its
    tab was closed or reloaded): asked on every poll of a running run, which then stops."""

    def __init__(self, doc=None):
        self._doc = doc if doc is not None else pn.state.curdoc
        self._since: float | None = None
        self.stopped_a_run = False
        """Whether the last run was stopped for want of a page (a page that replaces this
        one says so); cleared by :meth:`reset` at the next run's start."""

    def connections(self) -> int | None:
        """Browser connections of the session (None outside a server)."""
        context = getattr(self._doc, "session_context", None)
        session = getattr(context, "_session", None)
        return None if session is None else int(session.connection_count)

    def reset(self) -> None:
        self._since = None
        self.stopped_a_run = False

    def stop_if_abandoned(self, stop, poller) -> bool:
        """Call ``stop()`` (the run's) and stop the page's ``poller`` if the session is
        abandoned; True if so."""
        if not self.abandoned():
            return False
        stop()
        poller.stop()
        self.stopped_a_run = True
        return True

    def abandoned(self) -> bool:
        if self.connections() != 0:
            self._since = None
            return False
        now = time.monotonic()
        if self._since is None:
            self._since = now
        return now - self._since >= DISCONNECT_GRACE_S


STATUS_PERIOD_S = 0.5
"""Seconds between two redraws of a run's status line (a Markdown render costs the loop)."""



# ------------------------------------------------------------------------ the view
class OptimisationView(pn.viewable.Viewer):
    """Run PSO or GA on the session's problem and watch it converge, then apply the optimum."""

    state = param.ClassSelector(class_=AppState, doc="The session's shared state.")

    running = param.Boolean(default=False, doc="True while a run is in progress.")
    message = param.String(default="", doc="Readable status or error of the last request.")
    message_type = param.Selector(
        objects=["info", "success", "warning", "danger"], default="info", doc="Alert style."
    )

    def __init__(self, **params):
        params.setdefault("state", AppState())
        super().__init__(**params)
        self._run: BackgroundRun | None = None
        self._watch = AbandonedSessionWatch()
        self._status_shown_at = -math.inf
        self._shown_position = 0
        self._run_objective = self.state.problem.objective
        self._run_iterations = self.state.optimizer.iteration_budget()
        self._poller = PagePoller(self.flush)
        self.latest_progress = None  # the newest Progress shown (model.optimise.result.Progress)
        self.convergence = ConvergenceFigure.build(self._run_objective, self._run_iterations)
        self.swarm = SwarmFigure.build(self.state.problem)
        self.replay = SwarmReplay.build(self.convergence, self.swarm)
        self._own_result = None  # the last result this view's run published
        self._build_widgets()
        self._layout = self._build_layout()
        self.state.problem.param.watch(self._on_problem_change, list(self.state.problem.param))
        for optimizer in (self.state.pso, self.state.ga):
            optimizer.param.watch(self._on_settings_change, list(optimizer.param))
        self.state.param.watch(self._on_algorithm_change, "algorithm")
        self.state.param.watch(self._on_result_change, "result")
        self._on_settings_change()
        if self.state.result is not None:  # the session has a run already: replay it
            self._on_result_change()
            self._show_session_result(self.state.result)
        if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
            pn.state.on_session_destroyed(self._on_session_destroyed)

    @property
    def stopped_unwatched(self) -> bool:
        """Whether the last run was stopped because its page went away (a closed or
        reloaded tab; ``AbandonedSessionWatch``)."""
        return self._watch.stopped_a_run

    # -- widgets ------------------------------------------------------------------------
    def _settings_panel(self, optimizer) -> pn.Column:
        main = list(MAIN_SETTINGS[optimizer.algorithm])
        advanced = [name for name in optimizer.param if name not in main and name != "name"]
        # Each widget carries a CSS class "<algorithm>-<setting>" (e.g. "pso-seed"): a stable
        # handle for browser tests and scripts, as labels repeat between PSO and GA.
        common = {"widgets": SETTING_WIDGETS, "css_prefix": optimizer.algorithm}
        return pn.Column(
            *param_widgets(optimizer, main, **common),
            pn.Card(
                *param_widgets(optimizer, advanced, **common),
                title="Advanced settings",
                collapsed=True,
                sizing_mode="stretch_width",
            ),
            sizing_mode="stretch_width",
        )

    def _build_widgets(self) -> None:
        state = self.state
        self.algorithm_widget = pn.widgets.RadioButtonGroup.from_param(
            state.param.algorithm, options=ALGORITHM_LABELS, label="", color="primary",
            variant="outline", sizing_mode="stretch_width",
            orientation="vertical",  # the two long labels overlapped side by side in large type
        )
        self._settings = {
            "pso": self._settings_panel(state.pso),
            "ga": self._settings_panel(state.ga),
        }
        self._settings["ga"].visible = state.algorithm == "ga"
        self._settings["pso"].visible = state.algorithm == "pso"
        self.budget_text = pn.pane.Markdown("", margin=(0, 10), styles={"font-size": "0.9em"})

        self.reading_widget = pn.widgets.Select(
            label="Bounds reading of Eq. (4)",
            options={"Swapped k_s/k_t labels (default)": "swapped", "As printed": "printed",
                     "Custom": "custom"},
            value=state.problem.bounds_reading,
            sizing_mode="stretch_width",
        )
        self.reading_widget.param.watch(self._on_reading_selected, "value")
        self.reading_text = pn.pane.Markdown("", margin=(0, 10), styles={"font-size": "0.9em"})
        problem = state.problem
        self.problem_text = pn.pane.Markdown(
            pn.bind(lambda *_: self._problem_caption(),
                    *[problem.bump.param[n] for n in ("half_height", "length", "speed", "start")],
                    *[problem.road.param[n] for n in ("G", "n", "speed")],
                    problem.param.mb, problem.param.mw),
            margin=(0, 10), styles={"font-size": "0.9em"}, css_classes=["problem-text"],
        )
        problem_widgets = {name: {"name": label} for name, label in BOUNDS_WIDGETS.items()}
        problem_widgets.update(
            objective={"name": "Objective (minimised)", "options": objective_options()},
            f_lo={"name": "Unsprung frequency, lowest (Hz)"},
            f_hi={"name": "Unsprung frequency, highest (Hz)"},
        )
        self.problem_widgets = pn.Column(
            *param_widgets(state.problem, ["objective", *BOUNDS_WIDGETS, "f_lo", "f_hi"],
                           widgets=problem_widgets, css_prefix="problem"),
            sizing_mode="stretch_width",
        )

        self.run_button = pn.widgets.Button(label="▶ Run", color="success", width=110)
        self.stop_button = pn.widgets.Button(
            label="■ Stop", color="danger", width=110, disabled=True
        )
        self.apply_button = pn.widgets.Button(
            label="Apply to model", color="primary", disabled=True, width=160
        )
        self.run_button.on_click(lambda _event: self.start_run())
        self.stop_button.on_click(lambda _event: self.stop_run())
        self.apply_button.on_click(lambda _event: self.apply_result())
        self.progress_bar = pn.indicators.Progress(
            value=0, max=max(self._run_iterations, 1), sizing_mode="stretch_width",
            bar_color="success", height=20, margin=(12, 10),
        )
        self.status_text = pn.pane.Markdown("Ready.", margin=(0, 10))
        self.alert = pn.pane.Alert("", alert_type="info", visible=False, margin=(5, 10))
        self.result_pane = pn.pane.Markdown(
            "No result yet: press **Run**.", sizing_mode="stretch_width"
        )
        self._on_reading_changed()

    def _problem_caption(self) -> str:
        """What a run optimises over: the sidebar's bump, road and masses (the problem's)."""
        problem = self.state.problem
        bump, road = problem.bump, problem.road
        return (
            f"Over the sidebar's bump (a = {bump.half_height * 1e3:.1f} mm, d = "
            f"{bump.length:g} m, {bump.speed * 3.6:.2f} km/h, t0 = {bump.start:g} s) and "
            f"random road (G = {road.G * 1e6:.4g}·10⁻⁶ m^(3−n), n = {road.n:g}, "
            f"{road.speed * 3.6:.0f} km/h), m_b = {problem.mb:,.0f} kg, m_w = "
            f"{problem.mw:,.0f} kg."
        )

    def _build_layout(self) -> pn.viewable.Viewable:
        controls = pn.Column(
            pn.pane.Markdown("#### Algorithm", margin=(0, 10)),
            self.algorithm_widget,
            self._settings["pso"],
            self._settings["ga"],
            self.budget_text,
            pn.pane.Markdown("#### Problem", margin=(0, 10)),
            self.problem_text,
            self.reading_widget,
            self.reading_text,
            self.problem_widgets,
            width=340,
            scroll=True,
            styles={"border-right": "1px solid #ddd"},
        )
        result_card = pn.Card(
            self.result_pane,
            self.apply_button,
            title="Result",
            collapsible=False,
            sizing_mode="stretch_width",
        )
        main = pn.Column(
            pn.Row(self.run_button, self.stop_button, self.progress_bar,
                   sizing_mode="stretch_width"),
            self.status_text,
            self.alert,
            wrapping_row(self.convergence.figure, self.swarm.figure),
            self.replay.layout,
            result_card,
            sizing_mode="stretch_width",
        )
        return pn.Row(controls, main, sizing_mode="stretch_width")

    def __panel__(self) -> pn.viewable.Viewable:
        return self._layout

    # -- reactions to the settings ------------------------------------------------------
    def _on_algorithm_change(self, _event=None) -> None:
        for name, panel in self._settings.items():
            panel.visible = name == self.state.algorithm
        self._on_settings_change()

    def _on_settings_change(self, *_events) -> None:
        optimizer = self.state.optimizer
        requested = requested_evaluations(optimizer)
        cap = self.state.max_evaluations
        over = " — **above the cap**" if requested > cap else ""
        self.budget_text.object = (
            f"Budget: {requested:,} evaluations (cap {cap:,}){over}"
        )

    def _on_problem_change(self, *_events) -> None:
        self._on_reading_changed()
        if not self.running:
            on_page(lambda: self.swarm.set_bounds(self.state.problem))

    def _on_reading_changed(self) -> None:
        reading = self.state.problem.bounds_reading
        if self.reading_widget.value != reading:
            self.reading_widget.value = reading
        self.reading_text.object = f"Active: {BOUNDS_READINGS[reading]}"

    def _on_reading_selected(self, event) -> None:
        problem = self.state.problem
        if event.new == "custom" or event.new == problem.bounds_reading:
            return
        preset = type(problem).preset(event.new)
        problem.param.update(**{name: getattr(preset, name) for name in BOUNDS_WIDGETS})

    def _on_result_change(self, _event=None) -> None:
        result = self.state.result
        self.apply_button.disabled = result is None
        if result is None or self.running:
            return
        if result is self._own_result:  # the figures already show the run: add its replay
            on_page(partial(self.replay.load, result, self._run_objective))
        else:  # a result this page did not watch (e.g. the session's, when the page loads)
            on_page(partial(self.replay.show_result, result,
                            result_objective(result, self.state.problem.objective)))

    def _show_session_result(self, result) -> None:
        """Describe a result the session had before this page (a theme switch's reload), on
        its own problem (the settings may have changed since the run)."""
        self.result_pane.object = result_markdown(result, problem_of(result, self.state.problem))
        objective = result_objective(result, self.state.problem.objective)
        self.status_text.object = (
            f"This session's last run: {result.iterations:,} {steps_word(result.algorithm)}, "
            f"{result.n_evaluations:,} evaluations, {result.elapsed:.1f} s ("
            f"{STOP_REASONS.get(result.stop_reason, result.stop_reason)}): best "
            f"**{format_objective(result.fun, objective)}**."
        )

    # -- messages -----------------------------------------------------------------------
    def _say(self, message: str, kind: str = "info") -> None:
        self.message, self.message_type = message, kind
        self.alert.param.update(object=message, alert_type=kind, visible=bool(message))

    # -- run control --------------------------------------------------------------------
    def start_run(self) -> bool:
        """Start a run of the selected optimiser; False (and a message) if it cannot start."""
        if self.running:
            return False
        state = self.state
        optimizer, problem = state.optimizer, state.problem
        reason = request_problem(optimizer, problem, state.max_evaluations)
        if reason is not None:
            self._say(reason, "danger")
            return False
        self._run_objective = problem.objective
        self._run_iterations = optimizer.iteration_budget()
        self._run_problem = problem
        on_page(partial(self._reset_figures, problem))
        self.progress_bar.param.update(value=0, max=max(self._run_iterations, 1))
        self._say("")
        self._run = BackgroundRun.for_optimizer(optimizer, problem,
                                                service=state.run_service)
        self._run.start()
        self.running = True
        self._watch.reset()
        self._status_shown_at = -math.inf
        self._shown_position = 0
        self.run_button.disabled, self.stop_button.disabled = True, False
        self.status_text.object = f"Running {optimizer.algorithm.upper()}…"
        self._poller.start()
        return True

    def _reset_figures(self, problem) -> None:
        with pn.io.hold():
            self.convergence.reset(self._run_objective, self._run_iterations)
            self.swarm.clear()
            self.swarm.set_bounds(problem)
            self.swarm.set_algorithm(self.state.algorithm)
            self.replay.clear()

    def stop_run(self) -> None:
        """Ask the current run to stop (it ends within one iteration)."""
        run = self._run
        if run is None or not self.running:
            return
        run.stop()
        self.stop_button.disabled = True
        self.status_text.object = "Stopping…"
        # The thread ends within one iteration (milliseconds): show the end now rather
        # than at the next poll.
        if run.join(STOP_WAIT_S):
            on_page(self.flush)

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the run's thread to end (tests and scripts); True once it has."""
        return True if self._run is None else self._run.join(timeout)

    def apply_result(self) -> None:
        """Copy the last optimum into the session's car: every other view follows."""
        self.state.apply_result()
        if self.state.result is not None:
            self._say(
                "Applied: the time and frequency views now show the optimum as the current "
                "design.",
                "success",
            )

    @property
    def waiting_in_line(self) -> bool:
        """Whether the last run was waiting for a free worker when its page last looked
        (so a run stopped unstarted, for a closed page, is named as waiting); a run that
        has sent progress is not."""
        return self._shown_position > 0

    def _show_position(self, run: BackgroundRun) -> None:
        position = run.position
        if position == self._shown_position:
            return
        self._shown_position = position
        if position > 0:
            self.status_text.object = (
                f"Waiting for a free worker: **{ordinal(position)} in line** (the server runs "
                "every class member's runs in turn; Stop leaves the line)."
            )
        else:
            self.status_text.object = f"Running {self.state.algorithm.upper()}…"

    def flush(self) -> None:
        """Push what the run produced since the last flush into the page (one batch)."""
        run = self._run
        if run is None:
            return
        if self.running and self._watch.stop_if_abandoned(run.stop, self._poller):
            self.running = False  # a closed or reloaded tab
            return
        update = run.drain()
        if update.empty:
            if self.running:
                self._show_position(run)
            return
        self._shown_position = 0  # it has produced something: it is out of the line
        with pn.io.hold():
            if update.iterations.size:
                self.convergence.stream(update, self._run_objective)
            if update.latest is not None:
                self.latest_progress = update.latest
                self.swarm.show(update.latest, self._run_objective)
                self._show_progress(update.latest)
            if update.finished:
                self._finish(update)

    def _show_progress(self, progress) -> None:
        self.progress_bar.value = min(int(progress.iteration), self.progress_bar.max)
        now = time.monotonic()
        if now - self._status_shown_at < STATUS_PERIOD_S:
            return  # the bar moves every poll, the status line twice a second
        self._status_shown_at = now
        feasible = "" if progress.best_feasible else " (infeasible)"
        self.status_text.object = (
            f"Iteration **{progress.iteration:,}** / {self._run_iterations:,} · "
            f"{progress.n_evaluations:,} evaluations · best "
            f"**{format_objective(progress.best_fun, self._run_objective)}**{feasible} · "
            f"{progress.elapsed:.1f} s"
        )

    def _finish(self, update: RunUpdate) -> None:
        self._poller.stop()
        self.running = False
        self.run_button.disabled, self.stop_button.disabled = False, True
        if update.error is not None:
            self._say(f"The run failed: {update.error}", "danger")
            self.status_text.object = "Failed."
            return
        result = update.result
        if result is None:
            self.status_text.object = "Stopped before it started: nothing was computed."
            return
        self.result_pane.object = result_markdown(result, self._run_problem)
        self.status_text.object = (
            f"Finished after {result.iterations:,} {steps_word(result.algorithm)}, "
            f"{result.n_evaluations:,} "
            f"evaluations, {result.elapsed:.1f} s "
            f"({STOP_REASONS.get(result.stop_reason, result.stop_reason)}): best "
            f"**{format_objective(result.fun, self._run_objective)}**."
        )
        # Publishing the result makes the other views compute the optimum's responses
        # (a second or so): do it on the next tick, after the page has been told the run
        # ended, so Stop shows at once. Outside a server this runs immediately.
        pn.state.execute(partial(self._publish_result, result), schedule=True)

    def _publish_result(self, result) -> None:
        self._own_result = result
        self.state.result = result

    def _on_session_destroyed(self, _session_context) -> None:
        if self._run is not None:
            self._run.stop()
        self._poller.stop()


def ordinal(number: int) -> str:
    """1 -> '1st', 2 -> '2nd', 3 -> '3rd', 11 -> '11th', 22 -> '22nd'."""
    if 10 <= number % 100 <= 20:
        suffix = "th"
    else:
        suffix = {1: "st", 2: "nd", 3: "rd"}.get(number % 10, "th")
    return f"{number}{suffix}"


def result_markdown(result, problem) -> str:
    """The result card: best design with units, objective, constraint, cost, stop reason."""
    x = result.x
    objective = problem.objective
    frequency = float(unsprung_natural_frequency(x["ks"], x["kt"], problem.mw))
    constraint = "met" if result.feasible else "**not met**"
    seed = result.settings.get("seed")
    seed_text = str(seed) if isinstance(seed, int) else "a Generator (state recorded)"
    rows = [
        ("Tyre stiffness k_t", f"{x['kt'] * KN_PER_N:,.1f} kN/m"),
        ("Suspension stiffness k_s", f"{x['ks'] * KN_PER_N:,.1f} kN/m"),
        ("Damping c_s", f"{x['cs'] * KN_PER_N:,.3f} kN·s/m"),
        (OBJECTIVE_AXES[objective][0], f"**{format_objective(result.fun, objective)}**"),
    ]
    paper = paper_design_objective(problem)
    if paper is not None and math.isfinite(result.fun):
        change = 100.0 * (result.fun - paper) / paper
        rows.append(
            ("Paper's PSO design, same problem", f"{format_objective(paper, objective)} "
             f"(optimum {change:+.1f} %)")
        )
    rows += [
        ("Unsprung natural frequency", f"{frequency:.2f} Hz "
         f"(band {problem.f_lo:g}-{problem.f_hi:g} Hz: {constraint})"),
        ("Feasible", "yes" if result.feasible else "no"),
        ("Evaluations", f"{result.n_evaluations:,} in {result.iterations:,} "
         f"{steps_word(result.algorithm)}"),
        ("Elapsed", f"{result.elapsed:.2f} s"),
        ("Stop reason", STOP_REASONS.get(result.stop_reason, result.stop_reason)),
        ("Algorithm", result.algorithm.upper()),
        ("Seed (to reproduce the run)", seed_text),
    ]
    cells = ((name.replace("|", "\\|"), value.replace("|", "\\|")) for name, value in rows)
    lines = ["| Best design | |", "|---|---|", *(f"| {name} | {value} |" for name, value in cells)]
    return "\n".join(lines)


def problem_of(result, default):
    """The ``SuspensionProblem`` ``result`` was computed on (rebuilt from its recorded
    settings), else ``default`` (a result recorded without them, or of another problem)."""
    described = (result.settings or {}).get("problem")
    if not isinstance(described, dict):
        return default
    try:
        return SuspensionProblem.from_description(described)
    except (KeyError, TypeError, ValueError):  # an older or foreign description
        return default


def paper_design_objective(problem) -> float | None:
    """The objective of the paper's PSO design (Table 2) on ``problem`` (SI), or None."""
    design = QuarterCar.preset("paper_pso").design
    try:
        values = problem.objective_values(np.array([[design["kt"], design["ks"], design["cs"]]]))
    except Exception:
        return None
    return float(values[0])
