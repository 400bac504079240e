"""The Table 1 tab: run the paper's particles x iterations sweep and compare it with the paper.

The sweep (:class:`model.optimise.sweep.Table1Sweep`, worker processes) runs on a background thread
(:class:`dashboard.runner.BackgroundSweep`); the page polls it a few times a second and fills
our heatmap cell by cell as the runs finish. Both heatmaps share one colour scale (kN), so a
cell that looks the same colour *is* the same load.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import panel as pn
import param
from bokeh.models import ColorBar, ColumnDataSource, FactorRange, LinearColorMapper
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from dashboard.entries import param_widgets
from dashboard.optimisation import BOUNDS_LABELS, AbandonedSessionWatch, PagePoller, on_page
from dashboard.plots import wrapping_row
from dashboard.runner import BackgroundSweep
from dashboard.state import AppState
from model.optimise.sweep import PAPER_TABLE1_HALF_HEIGHT, SweepResult, Table1Sweep

KN_PER_N = 1e-3
SWEEP_POLL_MS = 250

HALF_HEIGHTS = {"0.035 m (printed)": 0.035, "0.05 m (Table 1's)": 0.05}

STATISTICS = {"median over seeds": "median", "best over seeds": "minimum",
              "worst over seeds": "maximum"}

INTRO = f"""
**Table 1 of the paper**: the best max |DTL| the PSO finds for each swarm size N_p and
iteration count N_i. Every cell here is an independent PSO run per seed.

The paper prints a bump half height of 0.035 m, but its table's converged 12.13 kN is the
max |DTL| of its own design at **a = {PAPER_TABLE1_HALF_HEIGHT:g} m** (8.49 kN at 0.035 m): pick
0.05 m to compare on the paper's scale
(<a href="docs/interpretations.md" target="_blank" rel="noopener">see the notes</a>).
Both maps share one colour scale.
"""


def partial_result(sweep: Table1Sweep, runs) -> SweepResult:
    """The statistics of the runs finished so far (cells without a run are NaN)."""
    return SweepResult(
        particles=tuple(sweep.particles),
        iterations=tuple(sweep.iterations),
        n_seeds=sweep.n_seeds,
        base_seed=sweep.seed,
        half_height=float(sweep.half_height),
        bounds=sweep.bounds,
        runs=tuple(runs),
        elapsed=math.nan,
    )


def _label(value_kn: float) -> str:
    return f"{value_kn:.2f}" if math.isfinite(value_kn) else "–"


def heatmap_data(values_kn: np.ndarray, particles, iterations, low: float, high: float) -> dict:
    """Long-form columns of a (P, I) grid in kN for ``rect`` + ``text`` glyphs."""
    x, y, value, label, text_color = [], [], [], [], []
    span = high - low if high > low else 1.0
    for a, n_particles in enumerate(particles):
        for b, n_iterations in enumerate(iterations):
            v = float(values_kn[a, b])
            x.append(str(n_iterations))
            y.append(str(n_particles))
            value.append(v)
            label.append(_label(v))
            # Viridis is dark at the low end: white text there, black on the light cells.
            light = math.isfinite(v) and (v - low) / span > 0.6
            text_color.append("#000000" if light else "#ffffff" if math.isfinite(v) else "#555")
    return {"iterations": x, "particles": y, "value": value, "label": label,
            "text_color": text_color}


def color_limits(*grids: np.ndarray) -> tuple[float, float]:
    """One (low, high) in kN spanning every finite value of ``grids``."""
    finite = np.concatenate([np.asarray(g, dtype=float).ravel() for g in grids])
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return 0.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    return (low, high) if high > low else (low - 0.5, high + 0.5)


class Table1Heatmaps:
    """Ours and the paper's grid side by side, one shared colour mapper (kN)."""

    def __init__(self, particles, iterations):
        self.mapper = LinearColorMapper(palette=Viridis256, low=7.0, high=15.0,
                                        nan_color="#e8e8e8")
        self.sources = {}
        self.figures = {}
        titles = {"ours": "Ours", "paper": "Paper (Table 1, as printed)"}
        for kind, title in titles.items():
            source = ColumnDataSource(
                {"iterations": [], "particles": [], "value": [], "label": [],
                 "text_color": []},
                name=f"table1:{kind}",
            )
            fig = figure(
                title=title,
                height=300,
                min_width=320,
                sizing_mode="stretch_width",
                x_range=FactorRange(factors=[str(n) for n in iterations]),
                y_range=FactorRange(factors=[str(n) for n in particles]),
                x_axis_label="iterations N_i",
                y_axis_label="particles N_p",
                tools="save,hover",
                tooltips=[("N_p", "@particles"), ("N_i", "@iterations"),
                          ("max |DTL|", "@label kN")],
                toolbar_location="right",
                name=f"table1_figure:{kind}",
            )
            fig.toolbar.logo = None
            fig.grid.visible = False
            fig.rect("iterations", "particles", 1, 1, source=source, line_color="#ffffff",
                     fill_color={"field": "value", "transform": self.mapper})
            fig.text("iterations", "particles", text="label", source=source,
                     text_align="center", text_baseline="middle", text_font_size="10pt",
                     text_color="text_color")
            self.sources[kind], self.figures[kind] = source, fig
        self.figures["paper"].add_layout(
            ColorBar(color_mapper=self.mapper, title="kN", width=10), "right"
        )

    def set_grid(self, particles, iterations) -> None:
        for fig in self.figures.values():
            fig.x_range.factors = [str(n) for n in iterations]
            fig.y_range.factors = [str(n) for n in particles]

    def show(self, ours_kn: np.ndarray, paper_kn: np.ndarray, particles, iterations) -> None:
        low, high = color_limits(ours_kn, paper_kn)
        self.mapper.update(low=low, high=high)
        for kind, values in (("ours", ours_kn), ("paper", paper_kn)):
            self.sources[kind].data = heatmap_data(values, particles, iterations, low, high)


def comparison_frame(result: SweepResult) -> pd.DataFrame:
    """One row per cell: ours (min / median / max over seeds) beside the paper, kN."""
    frame = pd.DataFrame(result.rows())
    frame["difference_%"] = 100.0 * (frame["median_kN"] - frame["paper_kN"]) / frame["paper_kN"]
    frame = frame.rename(
        columns={
            "particles": "N_p", "iterations": "N_i", "min_kN": "ours best (kN)",
            "median_kN": "ours median (kN)", "max_kN": "ours worst (kN)",
            "paper_kN": "paper (kN)", "difference_%": "Δ median vs paper (%)",
            "feasible_runs": "feasible runs",
        }
    )
    return frame.drop(columns=["runs"]).round(3)


class Table1View(pn.viewable.Viewer):
    """Run the Table 1 sweep in the background and compare it with the paper's values."""

    state = param.ClassSelector(class_=AppState, doc="The session's shared state.")
    sweep = param.ClassSelector(class_=Table1Sweep, doc="The sweep's settings.")
    statistic = param.Selector(
        objects=list(STATISTICS.values()), default="median",
        doc="Which statistic over the seeds our heatmap shows.",
    )
    running = param.Boolean(default=False, doc="True while a sweep is in progress.")
    message = param.String(default="", doc="Readable status or error of the last request.")
    max_sweep_evaluations = param.Integer(
        default=40_000_000, bounds=(1, None),
        doc="Cap on one sweep's total objective evaluations (all cells and seeds).",
    )

    def __init__(self, **params):
        params.setdefault("state", AppState())
        params.setdefault("sweep", params["state"].sweep)  # the session's (in its link)
        super().__init__(**params)
        self._task: BackgroundSweep | None = None
        self._runs: list = []
        self._run_sweep: Table1Sweep | None = None
        self.result: SweepResult | None = None
        self._poller = PagePoller(self.flush, period_ms=SWEEP_POLL_MS)
        self._watch = AbandonedSessionWatch()
        self.heatmaps = Table1Heatmaps(self.sweep.particles, self.sweep.iterations)
        self._build_widgets()
        self._show_grid(partial_result(self.sweep, []))
        self.sweep.param.watch(self._on_settings_change, list(self.sweep.param))
        self.param.watch(self._on_statistic_change, "statistic")
        self._on_settings_change()
        if self.state.sweep_result is not None:  # the session's sweep (a theme switch's page)
            self._show_session_sweep(self.state.sweep_result)
        if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
            pn.state.on_session_destroyed(self._on_session_destroyed)

    def _show_session_sweep(self, result: SweepResult) -> None:
        self.result = result
        on_page(lambda: self._show_grid(result))
        self.status_text.object = (
            f"This session's sweep: {len(result.runs):,} runs in {result.elapsed:.1f} s "
            f"(a = {result.half_height:g} m, "
            f"{BOUNDS_LABELS.get(result.bounds, result.bounds)} bounds)."
        )

    # -- widgets ------------------------------------------------------------------------
    def _build_widgets(self) -> None:
        # Text boxes read by our strict parser (dashboard.entries): a refused entry (2.5
        # particles, 1000 workers on a 2-core machine, [-5, 0]) is named with its range and
        # the box shows the kept value again.
        self.settings = pn.Column(
            *param_widgets(
                self.sweep,
                ["n_seeds", "seed", "bounds", "particles", "iterations", "workers"],
                widgets={
                    "n_seeds": {"name": "Seeds per cell"},
                    "seed": {"name": "Base seed"},
                    "bounds": {"name": "Bounds reading of Eq. (4)"},
                    "particles": {"name": "Particle counts N_p (rows)"},
                    "iterations": {"name": "Iteration counts N_i (columns)"},
                    "workers": {"name": "Worker processes"},
                },
                css_prefix="table1",
            ),
            sizing_mode="stretch_width",
        )
        self.half_height_widget = pn.widgets.RadioButtonGroup.from_param(
            self.sweep.param.half_height, options=HALF_HEIGHTS, label="", color="primary",
            variant="outline", sizing_mode="stretch_width",
        )
        self.statistic_widget = pn.widgets.RadioButtonGroup.from_param(
            self.param.statistic, options=STATISTICS, label="", sizing_mode="stretch_width",
            color="default",
        )
        self.run_button = pn.widgets.Button(label="▶ Run sweep", color="success",
                                            width=130)
        self.stop_button = pn.widgets.Button(label="■ Stop sweep", color="danger", width=130,
                                             disabled=True)
        self.run_button.on_click(lambda _event: self.start_sweep())
        self.stop_button.on_click(lambda _event: self.stop_sweep())
        self.progress_bar = pn.indicators.Progress(value=0, max=1, bar_color="success",
                                                   sizing_mode="stretch_width", height=20,
                                                   margin=(12, 10))
        self.cost_text = pn.pane.Markdown("", margin=(0, 10), styles={"font-size": "0.9em"})
        self.status_text = pn.pane.Markdown("Ready: press **Run sweep**.", margin=(0, 10))
        self.alert = pn.pane.Alert("", alert_type="danger", visible=False, margin=(5, 10))
        self.table = pn.widgets.Tabulator(
            pd.DataFrame(), disabled=True, show_index=False, sizing_mode="stretch_width",
            height=320, layout="fit_data_stretch",
            configuration={"columnDefaults": {"headerWordWrap": True}},
        )

    def __panel__(self) -> pn.viewable.Viewable:
        controls = pn.Column(
            pn.pane.Markdown(INTRO, margin=(0, 10)),
            pn.pane.Markdown("**Bump half height a**", margin=(0, 10)),
            self.half_height_widget,
            self.settings,
            self.cost_text,
            width=340,
            styles={"border-right": "1px solid #ddd"},
        )
        main = pn.Column(
            pn.Row(self.run_button, self.stop_button, self.progress_bar,
                   sizing_mode="stretch_width"),
            self.status_text,
            self.alert,
            self.statistic_widget,
            wrapping_row(self.heatmaps.figures["ours"], self.heatmaps.figures["paper"]),
            self.table,
            sizing_mode="stretch_width",
        )
        return pn.Row(controls, main, sizing_mode="stretch_width")

    # -- reactions ------------------------------------------------------------------------
    def _on_settings_change(self, *_events) -> None:
        try:
            total, largest = self.sweep.evaluations()
        except ValueError as error:
            self.cost_text.object = f"Invalid grid: {error}"
            return
        self.cost_text.object = (
            f"Cost: {self.sweep.n_runs():,} runs, {total:,} evaluations "
            f"(cap {self.max_sweep_evaluations:,}; largest run {largest:,})"
        )
        if not self.running:
            on_page(lambda: self._show_grid(partial_result(self.sweep, [])))

    def _on_statistic_change(self, _event=None) -> None:
        sweep = self._run_sweep or self.sweep
        on_page(lambda: self._show_grid(self.result or partial_result(sweep, self._runs)))

    def _say(self, message: str) -> None:
        self.message = message
        self.alert.param.update(object=message, visible=bool(message))

    # -- control ------------------------------------------------------------------------
    def request_problem(self) -> str | None:
        """Why this sweep must not start (a readable sentence), or None when it can."""
        try:
            total, largest = self.sweep.evaluations()
        except ValueError as error:
            return f"Cannot run: {error}."
        if largest > self.state.max_evaluations:
            return (
                f"The largest run of this grid costs {largest:,} evaluations, above the cap of "
                f"{self.state.max_evaluations:,} per run."
            )
        if total > self.max_sweep_evaluations:
            return (
                f"This sweep would cost {total:,} evaluations, above this server's cap of "
                f"{self.max_sweep_evaluations:,} per sweep. Use fewer seeds or a smaller grid."
            )
        return None

    def start_sweep(self) -> bool:
        if self.running:
            return False
        reason = self.request_problem()
        if reason is not None:
            self._say(reason)
            return False
        self._say("")
        settings = {k: v for k, v in self.sweep.param.values().items() if k != "name"}
        self._run_sweep = Table1Sweep(**settings)
        self._runs, self.result = [], None
        self._task = BackgroundSweep(self._run_sweep, service=self.state.run_service)
        self.progress_bar.param.update(value=0, max=len(self._run_sweep.tasks()))
        on_page(lambda: self._show_grid(partial_result(self._run_sweep, [])))
        self._task.start()
        self.running = True
        self._watch.reset()
        self.run_button.disabled, self.stop_button.disabled = True, False
        self.status_text.object = "Starting the runs…"
        self._poller.start()
        return True

    def stop_sweep(self) -> None:
        if self._task is not None:
            self._task.stop()
            self.stop_button.disabled = True
            self.status_text.object = "Stopping: the runs in progress end after their iteration…"

    @property
    def stopped_unwatched(self) -> bool:
        """Whether the last run was stopped because its page went away (a closed or
        reloaded tab; ``AbandonedSessionWatch``)."""
        return self._watch.stopped_a_run

    def join(self, timeout: float | None = None) -> bool:
        return True if self._task is None else self._task.join(timeout)

    def flush(self) -> None:
        """Show the runs finished since the last flush (one batch)."""
        task = self._task
        if task is None:
            return
        if self.running and self._watch.stop_if_abandoned(task.stop, self._poller):
            self.running = False  # a closed or reloaded tab
            return
        update = task.drain()
        if update.empty:
            return
        self._runs.extend(update.runs)
        with pn.io.hold():
            self.progress_bar.value = update.done
            if update.finished:
                self._finish(update)
            else:
                self._show_grid(partial_result(self._run_sweep, self._runs))
                self.status_text.object = f"{update.done:,} / {update.total:,} runs finished…"

    def _finish(self, update) -> None:
        self._poller.stop()
        self.running = False
        self.run_button.disabled, self.stop_button.disabled = False, True
        if update.error is not None:
            self._say(f"The sweep failed: {update.error}")
            self.status_text.object = "Failed."
            return
        result = update.result
        stopped = len(result.runs) < update.total
        previous = self.state.sweep_result
        if stopped and previous is not None and len(previous.runs) >= len(result.runs):
            # A stopped re-run does not replace a fuller sweep: the finished one stays shown.
            self.result = previous
            self._show_grid(previous)
            self.status_text.object = (
                f"Stopped: {len(result.runs):,} / {update.total:,} runs; the earlier sweep "
                f"({len(previous.runs):,} runs, a = {previous.half_height:g} m, "
                f"{BOUNDS_LABELS.get(previous.bounds, previous.bounds)} bounds) is kept."
            )
            return
        self.result = result
        self.state.sweep_result = self.result  # the paper check tab shows it too
        self._show_grid(self.result)
        self.status_text.object = (
            f"{'Stopped' if stopped else 'Finished'}: {len(self.result.runs):,} / "
            f"{update.total:,} runs in {self.result.elapsed:.1f} s "
            f"(a = {self.result.half_height:g} m, "
            f"{BOUNDS_LABELS.get(self.result.bounds, self.result.bounds)} bounds)."
        )

    def _show_grid(self, result: SweepResult) -> None:
        ours = getattr(result, self.statistic)() * KN_PER_N
        paper = result.paper() * KN_PER_N
        with pn.io.hold():
            self.heatmaps.set_grid(result.particles, result.iterations)
            self.heatmaps.show(ours, paper, result.particles, result.iterations)
            self.table.value = comparison_frame(result)

    def _on_session_destroyed(self, _session_context) -> None:
        if self._task is not None:
            self._task.stop()
        self._poller.stop()
