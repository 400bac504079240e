"""The Trade-off tab: watch NSGA-II find the Pareto front, click a point to inspect it.

Two or three objectives of :data:`model.optimise.objectives.OBJECTIVE_INFO` are chosen; Run
starts an :class:`~model.optimise.pareto.NSGA2` run on the session's problem with those
objectives. Like the Optimisation tab, the run goes through ``state.run_service`` (the Dask
cluster when served, a thread of this process in tests) and is gathered by a
:class:`~dashboard.runner.BackgroundRun`; a :class:`~dashboard.optimisation.PagePoller` drains
it about ten times a second on the session's event loop and redraws the front, the
hypervolume and the parallel coordinates in one held batch (``pn.io.hold``), however fast
the generations come. The knee is marked when the run ends (its neighbour search costs about
0.25 s for 2,000 members); the best max |DTL| member (the paper's single objective) at once.

Clicking a member of the front (a Bokeh ``TapTool``; the Python callback on the source's
``selected.indices`` runs on the session's event loop) makes it the inspected design:
``state.car.param.update(kt=, ks=, cs=)``, as "Apply to model" does, so the sidebar, the time
and frequency plots, the metrics table and the animation follow.

Sensitivity: Sobol first- and total-order indices (SALib, ``SOBOL_BASE`` (d + 2) = 5,120 model
runs, about 1.6 s, on a thread of this process: the objective kernels release the GIL) with
confidence whiskers, and the one-at-a-time tornado around the current design (re-computed,
10 ms, whenever the design changes).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import panel as pn
import param

from dashboard.entries import param_widgets
from dashboard.optimisation import (
    OBJECTIVE_AXES,
    STOP_REASONS,
    STOP_WAIT_S,
    AbandonedSessionWatch,
    PagePoller,
    on_page,
)
from dashboard.plots import wrapping_row
from dashboard.runner import BackgroundRun, clone_settings
from dashboard.state import NO_OBJECTIVE, AppState
from dashboard.tradeoff_plots import (
    FrontFigure,
    HypervolumeFigure,
    ParallelFigure,
    SobolFigure,
    TornadoFigure,
    front_csv,
    objective_short,
)
from model.optimise.objectives import OBJECTIVE_INFO, available_objectives
from model.optimise.sensitivity import design_sensitivity, tornado
from model.optimise.service import ProgressBatch

SOBOL_BASE = 1024
"""SALib's N for the Sobol indices: N (d + 2) = 5,120 model runs for k_t, k_s, c_s."""

SOBOL_SEED = 0

SETTING_WIDGETS = {
    "population_size": {"name": "Population size"},
    "n_generations": {"name": "Generations"},
    "seed": {"name": "Seed (whole number; empty = fresh)"},
}


def objective_options(with_none: bool = False) -> dict[str, str]:
    """Selector options: plain label with the display unit -> objective name."""
    options = {objective_short(name): name for name in available_objectives()}
    if with_none:
        options = {"(none: two objectives)": NO_OBJECTIVE, **options}
    return options


def problem_with_objectives(problem, objectives):
    """A copy of ``problem`` asking for ``objectives`` (its bounds, masses, bump, road)."""
    values = {key: value for key, value in problem.param.values().items() if key != "name"}
    values["objectives"] = list(objectives)
    return type(problem)(**values)


class BatchedRun:
    """A local :class:`~model.optimise.pareto.ParetoRun` seen as a remote run is: one
    :class:`ProgressBatch` per generation carrying the ``ParetoProgress`` in ``latest`` (a
    multi-objective run has no single best, so ``best`` and ``mean_feasible`` are NaN), so
    the page consumes a local and a served run alike."""

    def __init__(self, run):
        self._run = run

    def __iter__(self):
        return self

    def __next__(self) -> ProgressBatch:
        progress = next(self._run)
        return ProgressBatch((progress.iteration,), (np.nan,), (np.nan,), progress,
                             len(progress.values))

    def stop(self) -> None:
        self._run.stop()

    def result(self):
        return self._run.result()


def pareto_background_run(optimizer, problem, service=None) -> BackgroundRun:
    """A :class:`BackgroundRun` of ``optimizer`` on ``problem`` (clones of both): on the
    cluster through ``service`` as the Optimisation tab runs, else on the run's thread."""
    if service is not None:
        return BackgroundRun.for_optimizer(optimizer, problem, service=service)
    optimizer, problem = clone_settings(optimizer), clone_settings(problem)
    return BackgroundRun(lambda: BatchedRun(optimizer.run(problem)))


@dataclass
class SensitivityOutcome:
    indices: Any = None
    error: str | None = None


def front_summary(result) -> str:
    """A finished front in words: its size and hypervolume (Markdown)."""
    return (f"**{len(result.front):,}** designs, hypervolume **{result.hypervolume:.4f}** of "
            "the reference box (normalised objectives)")


class TradeoffView(pn.viewable.Viewer):
    """Multi-objective design: the front found live, a click inspects a design, Sobol bars."""

    state = param.ClassSelector(class_=AppState, doc="The session's shared state.")
    running = param.Boolean(default=False, doc="True while a run is in progress.")
    sensitivity_running = param.Boolean(default=False, doc="True while Sobol is computed.")
    message = param.String(default="", doc="Readable status or error of the last request.")
    message_type = param.Selector(objects=["info", "success", "warning", "danger"],
                                  default="info", doc="Alert style.")

    def __init__(self, **params):
        params.setdefault("state", AppState())
        super().__init__(**params)
        self.optimizer = self.state.nsga  # the session's settings (held in its link)
        self._run: BackgroundRun | None = None
        self._front = None  # the ParetoFront drawn in the scatter
        self._run_objectives = self.objectives
        self._run_generations = int(self.optimizer.n_generations)
        self._poller = PagePoller(self.flush)
        self._watch = AbandonedSessionWatch()
        self._sensitivity_thread: threading.Thread | None = None
        self._sensitivity_outcome: SensitivityOutcome | None = None
        self._sensitivity_poller = PagePoller(self.flush_sensitivity)
        self.front_figure = FrontFigure.build(self._run_objectives)
        self.front_figure.source.selected.on_change("indices", self._on_tap)
        self.hypervolume_figure = HypervolumeFigure.build(self._run_generations)
        self.parallel_figure = ParallelFigure.build(self._run_objectives)
        self.sobol_figure: SobolFigure | None = None
        self.tornado_figure: TornadoFigure | None = None
        self._build_widgets()
        self._layout = self._build_layout()
        self.state.car.param.watch(self._on_design_change, ["kt", "ks", "cs", "mb", "mw"])
        if self.state.pareto_result is not None:  # the session's front (a reloaded page)
            result = self.state.pareto_result
            self.show_result(result)
            self.status_text.object = (
                f"This session's last front: {result.iterations:,} generations, "
                f"{result.n_evaluations:,} evaluations: {front_summary(result)}.")
        if self.state.sensitivity_result is not None:
            self.show_sensitivity(self.state.sensitivity_result)
        if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
            pn.state.on_session_destroyed(self._on_session_destroyed)

    # -- widgets --------------------------------------------------------------------------
    @property
    def objectives(self) -> tuple[str, ...]:
        return self.state.tradeoff.names

    def _build_widgets(self) -> None:
        select = {"sizing_mode": "stretch_width"}
        self.objective_widgets = pn.Column(
            pn.widgets.Select.from_param(self.state.tradeoff.param.x, name="x axis",
                                         options=objective_options(), **select),
            pn.widgets.Select.from_param(self.state.tradeoff.param.y, name="y axis",
                                         options=objective_options(), **select),
            pn.widgets.Select.from_param(self.state.tradeoff.param.colour, name="colour",
                                         options=objective_options(with_none=True), **select),
            sizing_mode="stretch_width",
        )
        self.settings_widgets = pn.Column(
            *param_widgets(self.optimizer, ["population_size", "n_generations", "seed"],
                           widgets=SETTING_WIDGETS, css_prefix="nsga2"),
            sizing_mode="stretch_width",
        )
        self.budget_text = pn.pane.Markdown("", margin=(0, 10), styles={"font-size": "0.9em"})
        self.optimizer.param.watch(self._on_settings_change, ["population_size",
                                                              "n_generations"])
        self._on_settings_change()
        self.run_button = pn.widgets.Button(label="▶ Run front", color="success", width=130)
        self.stop_button = pn.widgets.Button(label="■ Stop front", color="danger", width=130,
                                             disabled=True)
        self.run_button.on_click(lambda _event: self.start_run())
        self.stop_button.on_click(lambda _event: self.stop_run())
        self.progress_bar = pn.indicators.Progress(
            value=0, max=self._run_generations, sizing_mode="stretch_width",
            bar_color="success", height=20, margin=(12, 10))
        self.status_text = pn.pane.Markdown("Ready: choose the objectives and press **Run**.",
                                            margin=(0, 10))
        self.alert = pn.pane.Alert("", alert_type="info", visible=False, margin=(5, 10))
        self.inspect_text = pn.pane.Markdown(
            "Click a point of the front to make it the inspected design (the sidebar, the "
            "time and frequency plots, the metrics and the animation follow).",
            sizing_mode="stretch_width", margin=(0, 10))
        self.download = pn.widgets.FileDownload(
            callback=self._csv_file, filename="pareto_front.csv", label="Download front (CSV)",
            color="primary", disabled=True, width=220)
        self.sensitivity_button = pn.widgets.Button(label="Compute sensitivity",
                                                    color="primary", width=200)
        self.sensitivity_button.on_click(lambda _event: self.start_sensitivity())
        self.sensitivity_text = pn.pane.Markdown(
            f"Sobol indices of the chosen objectives to k_t, k_s, c_s over the problem's "
            f"bounds ({SOBOL_BASE * 5:,} model runs, about 2 s), and the tornado around the "
            "current design.", sizing_mode="stretch_width", margin=(0, 10))
        self.sensitivity_plots = pn.Column(sizing_mode="stretch_width")
        self.front_row = self._front_panes()

    def _front_panes(self):
        return wrapping_row(self.front_figure.figure, self.parallel_figure.figure, min_width=360)

    def _build_layout(self) -> pn.viewable.Viewable:
        controls = pn.Column(
            pn.pane.Markdown("#### Objectives (all minimised)", margin=(0, 10)),
            self.objective_widgets,
            pn.pane.Markdown("#### NSGA-II", margin=(0, 10)),
            self.settings_widgets,
            self.budget_text,
            width=320, styles={"border-right": "1px solid #ddd"},
        )
        main = pn.Column(
            pn.Row(self.run_button, self.stop_button, self.progress_bar,
                   sizing_mode="stretch_width"),
            self.status_text,
            self.alert,
            self.front_row,
            self.inspect_text,
            wrapping_row(self.hypervolume_figure.figure, min_width=360),
            self.download,
            pn.Card(self.sensitivity_text, self.sensitivity_button, self.sensitivity_plots,
                    title="Sensitivity", collapsible=False, sizing_mode="stretch_width"),
            sizing_mode="stretch_width",
        )
        return pn.Row(controls, main, sizing_mode="stretch_width")

    def __panel__(self) -> pn.viewable.Viewable:
        return self._layout

    def requested_evaluations(self) -> int:
        """Designs a run evaluates: the initial population and one per generation (plus the
        hypervolume's reference set, evaluated once and not counted)."""
        optimizer = self.optimizer
        return int(optimizer.population_size) * (int(optimizer.n_generations) + 1)

    def _on_settings_change(self, *_events) -> None:
        requested, cap = self.requested_evaluations(), self.state.max_evaluations
        over = " — **above the cap**" if requested > cap else ""
        self.budget_text.object = f"Budget: {requested:,} evaluations (cap {cap:,}){over}"

    def _say(self, message: str, kind: str = "info") -> None:
        self.message, self.message_type = message, kind
        self.alert.param.update(object=message, alert_type=kind, visible=bool(message))

    # -- run control ----------------------------------------------------------------------
    def request_problem(self, objectives) -> str | None:
        """Why this run must not start (a readable sentence), or None."""
        if len(set(objectives)) != len(objectives):
            return "Choose different objectives for the axes and the colour."
        problem = self.state.problem
        requested = self.requested_evaluations()
        cap = self.state.max_evaluations
        if requested > cap:
            return (f"This run would cost {requested:,} objective evaluations, above this "
                    f"server's cap of {cap:,}. Use a smaller population or fewer generations.")
        try:
            problem.validate()
        except ValueError as error:
            return f"Cannot run: {error}."
        if not problem.constraint_satisfiable():
            low, high = problem.frequency_range()
            return ("No design within these bounds can meet the constraint: the unsprung "
                    f"natural frequency spans {low:.2f}-{high:.2f} Hz there, but must lie in "
                    f"{problem.f_lo:g}-{problem.f_hi:g} Hz.")
        return None

    def start_run(self) -> bool:
        """Start an NSGA-II run; False (and a message) if it cannot start."""
        if self.running:
            return False
        objectives = self.objectives
        reason = self.request_problem(objectives)
        if reason is not None:
            self._say(reason, "danger")
            return False
        self._say("")
        problem = problem_with_objectives(self.state.problem, objectives)
        self._run_generations = int(self.optimizer.n_generations)
        if objectives != self._run_objectives:
            self._rebuild_figures(objectives)
        else:
            on_page(self._reset_figures)
        self.progress_bar.param.update(value=0, max=max(self._run_generations, 1))
        self._run = pareto_background_run(self.optimizer, problem, self.state.run_service)
        self._run.start()
        self.running = True
        self._watch.reset()
        self.run_button.disabled, self.stop_button.disabled = True, False
        self.status_text.object = "Running NSGA-II…"
        self._poller.start()
        return True

    def _reset_figures(self) -> None:
        with pn.io.hold():
            self._front = None
            self.front_figure.clear()
            self.parallel_figure.clear()
            self.hypervolume_figure.reset(self._run_generations)

    def _rebuild_figures(self, objectives) -> None:
        """New figures for other objectives (axes, colour bar and hover change)."""
        self._run_objectives = tuple(objectives)
        self._front = None
        self.front_figure = FrontFigure.build(objectives)
        self.front_figure.source.selected.on_change("indices", self._on_tap)
        self.parallel_figure = ParallelFigure.build(objectives)
        self.hypervolume_figure.reset(self._run_generations)
        self.front_row[:] = self._front_panes().objects

    def stop_run(self) -> None:
        run = self._run
        if run is None or not self.running:
            return
        run.stop()
        self.stop_button.disabled = True
        self.status_text.object = "Stopping…"
        if run.join(STOP_WAIT_S):
            on_page(self.flush)

    @property
    def stopped_unwatched(self) -> bool:
        """Whether the last run was stopped because its page went away (a closed or
        reloaded tab; ``AbandonedSessionWatch``)."""
        return self._watch.stopped_a_run

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the run's thread (tests and scripts); True once it has ended."""
        return True if self._run is None else self._run.join(timeout)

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
            return
        with pn.io.hold():
            progress = update.latest
            if progress is not None:
                self._show_front(progress.front, knee=False)
                self.hypervolume_figure.append(progress.iteration, progress.hypervolume)
                self.progress_bar.value = min(int(progress.iteration), self.progress_bar.max)
                self.status_text.object = (
                    f"Generation **{progress.iteration:,}** / {self._run_generations:,} · "
                    f"{progress.n_evaluations:,} evaluations · front of "
                    f"**{len(progress.front):,}** designs · hypervolume "
                    f"**{progress.hypervolume:.4f}** of the reference box · "
                    f"{progress.elapsed:.1f} s")
            if update.finished:
                self._finish(update)

    def _finish(self, update) -> None:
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
        self.show_result(result)
        self.status_text.object = (
            f"Finished after {result.iterations:,} generations, {result.n_evaluations:,} "
            f"evaluations, {result.elapsed:.1f} s "
            f"({STOP_REASONS.get(result.stop_reason, result.stop_reason)}): front of "
            f"{front_summary(result)}.")
        pn.state.execute(lambda: self.state.param.update(pareto_result=result), schedule=True)

    def show_result(self, result) -> None:
        """Draw a finished run (front with its knee, the whole hypervolume history)."""
        if tuple(result.objectives) != self._run_objectives:
            self._rebuild_figures(result.objectives)
        self._show_front(result.front, knee=True)
        self.hypervolume_figure.show_history(result.history)
        self.download.disabled = not len(result.front)

    def _show_front(self, front, knee: bool) -> None:
        self._front = front
        self.front_figure.show(front, knee=knee)
        self.parallel_figure.show(front)

    # -- inspecting a member --------------------------------------------------------------
    def _on_tap(self, _attr, _old, new) -> None:
        if not new or self._front is None:
            return
        member = int(self.front_figure.source.data["member"][new[0]])
        self.inspect(member)

    def inspect(self, member: int) -> None:
        """Make front member ``member`` the session's inspected design."""
        design = self._front.member(member)
        try:
            self.state.car.param.update(kt=design["kt"], ks=design["ks"], cs=design["cs"])
        except ValueError as error:
            self._say(f"This design cannot be inspected: {error}", "danger")
            return
        values = " · ".join(
            f"{OBJECTIVE_INFO[name].label} {design[name] * OBJECTIVE_AXES[name][2]:.4g} "
            f"{OBJECTIVE_AXES[name][1]}" for name in self._front.objectives)
        self.inspect_text.object = (
            f"Inspected: k_t = {design['kt'] / 1e3:,.1f} kN/m, k_s = {design['ks'] / 1e3:,.1f} "
            f"kN/m, c_s = {design['cs'] / 1e3:,.3f} kN·s/m ({values}). The other tabs show it.")

    def _csv_file(self):
        from io import StringIO

        result = self.state.pareto_result
        front = result.front if result is not None else self._front
        return StringIO(front_csv(front) if front is not None else "")

    # -- sensitivity ----------------------------------------------------------------------
    def start_sensitivity(self) -> bool:
        """Compute the Sobol indices of the chosen objectives on a thread."""
        if self.sensitivity_running:
            return False
        objectives = self.objectives
        if len(set(objectives)) != len(objectives):
            self._say("Choose different objectives for the axes and the colour.", "danger")
            return False
        problem = problem_with_objectives(self.state.problem, objectives)
        outcome = SensitivityOutcome()

        def work() -> None:
            try:
                outcome.indices = design_sensitivity(problem, n_base=SOBOL_BASE,
                                                     seed=SOBOL_SEED)
            except Exception as error:  # a message, never a traceback
                outcome.error = f"{type(error).__name__}: {error}"

        self._sensitivity_outcome = outcome
        self._sensitivity_thread = threading.Thread(target=work, name="sobol", daemon=True)
        self.sensitivity_running = True
        self.sensitivity_button.disabled = True
        self.sensitivity_text.object = "Computing the Sobol indices…"
        self._sensitivity_thread.start()
        self._sensitivity_poller.start()
        return True

    def join_sensitivity(self, timeout: float | None = None) -> bool:
        thread = self._sensitivity_thread
        if thread is not None:
            thread.join(timeout)
        return thread is None or not thread.is_alive()

    def flush_sensitivity(self) -> None:
        thread, outcome = self._sensitivity_thread, self._sensitivity_outcome
        if thread is None or thread.is_alive() or outcome is None:
            return
        self._sensitivity_poller.stop()
        self._sensitivity_thread = self._sensitivity_outcome = None
        self.sensitivity_running = False
        self.sensitivity_button.disabled = False
        if outcome.error is not None:
            self.sensitivity_text.object = f"The sensitivity analysis failed: {outcome.error}"
            return
        indices = outcome.indices
        self.show_sensitivity(indices)
        self.state.sensitivity_result = indices

    def show_sensitivity(self, indices) -> None:
        with pn.io.hold():
            self.sobol_figure = SobolFigure.build(indices)
            self.tornado_figure = TornadoFigure.build(self._tornado(indices))
            self.sensitivity_plots[:] = [
                wrapping_row(self.sobol_figure.figure, self.tornado_figure.figure,
                             min_width=420)]
            self.sensitivity_text.object = (
                f"Sobol indices over the bounds ({indices.n_evaluations:,} model runs, "
                f"{indices.elapsed:.1f} s; the frequency constraint is ignored there). S1: the "
                "share of an objective's variance one input explains alone; ST: with its "
                "interactions. The tornado follows the current design.")

    def _tornado(self, indices):
        problem = problem_with_objectives(self.state.problem, indices.outputs)
        return tornado(problem, self.state.car.design)

    def _on_design_change(self, *_events) -> None:
        indices = self.state.sensitivity_result
        if self.tornado_figure is None or indices is None:
            return
        result = self._tornado(indices)
        on_page(lambda: self.tornado_figure.show(result))

    def _on_session_destroyed(self, _session_context) -> None:
        if self._run is not None:
            self._run.stop()
        self._poller.stop()
        self._sensitivity_poller.stop()
