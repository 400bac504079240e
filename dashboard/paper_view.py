"""The "Paper check" tab: every claim of the paper re-computed, with its evidence tag.

The table itself is plain HTML built by :func:`report_table_html`, so the static snapshot
shows exactly what the live tab shows.  Once the check has run, :func:`comparison_layout`
also judges the paper's GA and PSO designs and our best one by the standard criteria: the
Design card's cards (``model.assess.card.assess``) in a compact table
(:func:`judged_html`, the Design card's ``card_table`` on a subset of its rows) under a
verdict computed from their numbers (:func:`verdict`).

The check runs on a worker thread (it includes particle-swarm runs of the paper's size);
the page polls it a few times a second.
"""

from __future__ import annotations

import html
import math
import threading

import panel as pn
import param

from dashboard.design_card import ROWS, card_table
from dashboard.entries import ParamEntry
from dashboard.optimisation import (
    BOUNDS_LABELS,
    AbandonedSessionWatch,
    PagePoller,
    on_page,
)
from dashboard.plots import (
    GA_LABEL,
    PSO_LABEL,
    prefix_model_names,
    psd_figures,
    time_history_figures,
    wrapping_row,
)
from dashboard.state import AppState
from dashboard.table1 import KN_PER_N, Table1Heatmaps, partial_result
from dashboard.theme import TAG_TEXT_COLOR
from model.assess.card import DesignCard, assess
from model.optimise.service import CallCancelled
from model.optimise.sweep import PAPER_ITERATIONS, PAPER_PARTICLES, SweepResult, Table1Sweep
from model.paper import (
    CLAIMS,
    CONTRADICTED,
    NOT_REPRODUCED,
    REPRODUCED,
    UNDER_INTERPRETATION,
    CheckStopped,
    PaperReading,
    PaperReport,
    check_paper,
)
from model.road import RandomRoad
from model.vehicle import QuarterCar

OUR_BEST_LABEL = "Our best (paper check)"
MODEL_PREFIX = "paper_check:"
"""Prefix of the comparison plots' model names (the time and frequency tabs hold the same)."""

TAG_COLORS = {
    REPRODUCED: "#d9f2e3",
    UNDER_INTERPRETATION: "#fff3c4",
    NOT_REPRODUCED: "#f3d9d9",
    CONTRADICTED: "#e6d3f0",
}
"""Background colour of each evidence tag: pale, with :data:`TAG_TEXT_COLOR` text on it in
every theme (the tag's name is written in the cell too: never colour alone)."""

POLL_PERIOD_MS = 100
"""Milliseconds between two looks at a running check (its progress; whether its page went
away: a closed tab's check then stops within ``DISCONNECT_GRACE_S`` + this + ~0.15 s)."""


def _number(value: float) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if not math.isfinite(value):
        return "n/a"
    if value != 0 and abs(value) < 0.01:
        return f"{value:.2e}"
    return f"{value:,.4g}" if abs(value) < 1e5 else f"{value:,.0f}"


def report_table_html(report: PaperReport) -> str:
    """The report as a self-contained HTML table, one colour per evidence tag."""
    head = (
        "<tr><th>§</th><th>claim</th><th>printed</th><th>ours</th><th>unit</th>"
        "<th>evidence</th><th>interpretation needed</th><th>ours, printed text</th>"
        "<th>note</th></tr>"
    )
    rows = []
    for result in report.results:
        claim = result.claim
        cells = (
            claim.section, claim.statement, claim.relation + _number(claim.printed),
            _number(result.ours),
            claim.unit, f"<b>{html.escape(result.tag)}</b>",
            html.escape(", ".join(result.interpretations)),
            _number(result.ours_printed_text), html.escape(result.note),
        )
        body = "".join(
            f"<td>{cell if i in (5, 6, 8) else html.escape(str(cell))}</td>"
            for i, cell in enumerate(cells)
        )
        color = TAG_COLORS[result.tag]
        rows.append(f'<tr style="background:{color};color:{TAG_TEXT_COLOR}" '
                    f'data-claim="{claim.key}">{body}</tr>')
    legend = " ".join(
        f'<span style="background:{color};color:{TAG_TEXT_COLOR};padding:2px 8px;'
        f'border-radius:3px">{tag}</span>'
        for tag, color in TAG_COLORS.items()
    )
    reading = "; ".join(html.escape(text) for text in report.reading.values())
    return (
        "<style>.paper-check td,.paper-check th{padding:4px 6px;border-bottom:1px solid #ddd;"
        "vertical-align:top;font-size:13px;text-align:left}</style>"
        f"<p><b>Reading used:</b> {reading}</p><p>{legend}</p>"
        f'<table class="paper-check" style="border-collapse:collapse;width:100%">{head}'
        + "".join(rows)
        + "</table>"
    )


def comparison_designs(report: PaperReport) -> dict[str, QuarterCar]:
    """The paper's GA and PSO designs and our best one (if the check found it)."""
    designs = {GA_LABEL: QuarterCar.preset("sun2007_ga"), PSO_LABEL: QuarterCar.preset("paper_pso")}
    best = next((r.design for r in report.results if r.design is not None), None)
    if best is not None:
        designs[OUR_BEST_LABEL] = QuarterCar.from_design(best)
    return designs


JUDGED_ROWS = (
    "a_w random road", "comfort band", "VDV bump", "max |DTL| bump", "DLC",
    "road stress factor", "lift-off on bump", "lift-off probability", "travel used",
    "sprung-mass frequency ≤ 2.0", "damping ratio D > 0.20", "D without dampers ≤ 0.5 D",
    "all criteria",
)
"""The Design card rows (``design_card.ROWS`` labels) the Paper check judges designs by."""


def judged_cards(report: PaperReport, bump, road=None) -> dict[str, DesignCard]:
    """The design card (``model.assess.card.assess``) of each of ``comparison_designs``
    on ``bump`` and ``road`` (the paper's random road by default)."""
    road = RandomRoad() if road is None else road
    return {label: assess(car, bump, road) for label, car in comparison_designs(report).items()}


def _names(labels) -> str:
    labels = list(labels)
    return labels[0] if len(labels) == 1 else ", ".join(labels[:-1]) + " and " + labels[-1]


def _ranking(cards: dict[str, DesignCard], value, unit: str, fmt: str) -> str | None:
    """'X at v unit, p % below Y at w unit and ...' for the lowest finite value, or None."""
    values = {label: float(value(card)) for label, card in cards.items()}
    finite = {label: v for label, v in values.items() if math.isfinite(v)}
    if len(finite) < 2:
        return None
    best = min(finite, key=finite.get)
    others = [
        f"{100 * (v - finite[best]) / v:.1f} % below {label} at {v:{fmt}} {unit}"
        for label, v in sorted(finite.items(), key=lambda item: item[1]) if label != best
    ]
    return f"{best} at {finite[best]:{fmt}} {unit}, {_names(others)}"


def verdict(cards: dict[str, DesignCard]) -> list[str]:
    """Plain-language verdict lines computed from ``cards``' numbers: which designs pass the
    EU road-friendly test (and what fails), which rides best (random-road a_w, and VDV over
    the bump) and which is kindest to the road (max |DTL| over the bump), by how much (%)."""
    passing = [label for label, card in cards.items() if card.eu_modes.passes]
    failing = {label: [c for c in card.eu_modes.criteria if not c.passes]
               for label, card in cards.items() if not card.eu_modes.passes}
    parts = []
    if passing:
        parts.append(f"{_names(passing)} {'passes' if len(passing) == 1 else 'pass'}")
    for label, criteria in failing.items():
        why = "; ".join(f"{c.name} {c.value:.3f}{'' if c.unit == '-' else ' ' + c.unit}, "
                        f"needs {c.comparison} {c.limit:.3f}" for c in criteria)
        parts.append(f"{label} fails ({why})")
    lines = ["EU road-friendly suspension test (96/53/EC Annex II): " + "; ".join(parts) + "."]
    ride = _ranking(cards, lambda c: c.random.aw, "m/s²", ".2f")
    if ride is not None:
        line = f"Rides best on the random road (ISO 2631-1 a_w): {ride}."
        shock = _ranking(cards, lambda c: c.shock.vdv, "m/s^1.75", ".3f")
        if shock is not None:
            line += f" Over the bump (VDV): {shock}."
        lines.append(line)
    road = _ranking(cards, lambda c: c.max_abs_dtl / 1e3, "kN", ".2f")
    if road is not None:
        dlc = _ranking(cards, lambda c: 100 * c.random.dlc, "%", ".1f")
        line = f"Kindest to the road over the bump (max |DTL|): {road}."
        if dlc is not None:
            line += f" On the random road (DLC): {dlc}."
        lines.append(line)
    return lines


def judged_html(cards: dict[str, DesignCard]) -> str:
    """The verdict lines above a compact design-card table of ``cards`` (units, hover)."""
    rows = tuple(row for row in ROWS if row[1] in JUDGED_ROWS)
    lines = "".join(f'<p class="verdict">{html.escape(line)}</p>' for line in verdict(cards))
    return lines + card_table(cards, rows=rows, modes=False)


def comparison_layout(report: PaperReport, bump) -> pn.Column:
    """The paper's designs and our best judged by the standard criteria (table and verdict),
    and beside each other on the bump time histories and the road PSDs."""
    designs = comparison_designs(report)
    times = time_history_figures(
        {label: car.bump_response(bump) for label, car in designs.items()}
    )
    road = RandomRoad()
    spectra = psd_figures({label: car.road_response(road) for label, car in designs.items()})
    prefix_model_names([*times.figures.values(), *spectra.figures.values()], MODEL_PREFIX)
    return pn.Column(
        pn.pane.Markdown(
            "### The paper's designs and our best, by the standard criteria\n"
            f"ISO 2631-1 comfort, road friendliness and the EU road-friendly test on the "
            f"bump (a = {bump.half_height:g} m, {3.6 * bump.speed:.2f} km/h) and the paper's "
            "random road; hover a row for its definition."),
        pn.pane.HTML(judged_html(judged_cards(report, bump, road)), name="paper_criteria",
                     sizing_mode="stretch_width"),
        pn.pane.Markdown(
            f"### The paper's designs beside our best (bump a = {bump.half_height:g} m)"),
        times.panel(),
        pn.pane.Markdown("### Under the paper's random road"),
        spectra.panel(),
        sizing_mode="stretch_width",
    )


def table1_caption(result: SweepResult | None) -> str:
    """What the Table 1 heatmaps of the paper check show."""
    if result is None:
        return ("### Table 1: the paper's grid beside our sweep\nNo sweep in this session yet: "
                "run it in the **Table 1** tab and our median over the seeds appears here, on "
                "the paper's colour scale.")
    planned = len(result.particles) * len(result.iterations) * result.n_seeds
    runs = (f"{len(result.runs):,} runs" if len(result.runs) == planned else
            f"stopped after {len(result.runs):,} of {planned:,} runs: empty cells were not run")
    return (
        f"### Table 1: the paper's grid beside our sweep\nOurs: median over {result.n_seeds} "
        f"seed(s) of the last sweep (a = {result.half_height:g} m, "
        f"{BOUNDS_LABELS.get(result.bounds, result.bounds)} bounds, "
        f"{runs}). One colour scale (kN) for both maps."
    )


def paper_check_heatmaps() -> Table1Heatmaps:
    """Heatmaps for the paper's Table 1 grid, named apart from the Table 1 tab's."""
    heatmaps = Table1Heatmaps(PAPER_PARTICLES, PAPER_ITERATIONS)
    prefix_model_names(heatmaps.figures.values(), MODEL_PREFIX)
    return heatmaps


def show_table1(heatmaps: Table1Heatmaps, result: SweepResult | None) -> None:
    """Fill ``heatmaps`` with ``result``'s medians beside the paper (empty cells if None)."""
    if result is None:
        result = partial_result(Table1Sweep(), [])
    heatmaps.set_grid(result.particles, result.iterations)
    heatmaps.show(result.median() * KN_PER_N, result.paper() * KN_PER_N,
                  result.particles, result.iterations)


CHOICE_STYLE = {"color": "primary", "variant": "outline"}
"""The reading switches: the chosen option filled, as on the Table 1 tab."""


def _labelled(label: str, widget) -> pn.Column:
    """``widget`` under a bold label (button groups have no title of their own)."""
    return pn.Column(pn.pane.Markdown(f"**{label}**", margin=(0, 5)), widget, width=260)


def table1_row(heatmaps: Table1Heatmaps) -> pn.FlexBox:
    """Our heatmap beside the paper's (one under the other on a narrow page)."""
    return wrapping_row(heatmaps.figures["ours"], heatmaps.figures["paper"])


def table1_layout(result: SweepResult | None) -> pn.Column:
    """A fresh caption and pair of heatmaps for ``result`` (for the static snapshot)."""
    heatmaps = paper_check_heatmaps()
    show_table1(heatmaps, result)
    return pn.Column(pn.pane.Markdown(table1_caption(result)), table1_row(heatmaps),
                     sizing_mode="stretch_width")


class PaperCheckView(pn.viewable.Viewer):
    """Run the paper check under a chosen reading and show its table and comparisons."""

    state = param.ClassSelector(class_=AppState, doc="The session's shared state.")
    reading = param.ClassSelector(class_=PaperReading, doc="How the paper is read.")
    running = param.Boolean(default=False, doc="Whether a check is running.")

    def __init__(self, **params):
        params.setdefault("state", AppState())
        params.setdefault("reading", params["state"].reading)  # the session's (in its link)
        super().__init__(**params)
        self._worker: threading.Thread | None = None
        self._progress = (0, len(CLAIMS), "")
        self._outcome: PaperReport | Exception | None = None
        self._stop = threading.Event()
        self._poller = PagePoller(self.poll, period_ms=POLL_PERIOD_MS)
        self._watch = AbandonedSessionWatch()
        self.run_button = pn.widgets.Button(label="Run the paper check", color="primary")
        self.run_button.on_click(self._start)
        self.stop_button = pn.widgets.Button(label="■ Stop check", color="danger", width=130,
                                             disabled=True)
        self.stop_button.on_click(lambda _event: self.stop_check())
        self.progress = pn.indicators.Progress(value=0, max=1, visible=False, width=300)
        self.status = pn.pane.Markdown("", sizing_mode="stretch_width")
        self.table = pn.pane.HTML(
            "<p>Press <b>Run the paper check</b>: every claim is re-computed by the model "
            "(a few seconds; the optimisation claims run particle swarms of the paper's "
            "size).</p>",
            sizing_mode="stretch_width",
            name="paper_table",
        )
        self.comparison = pn.Column(sizing_mode="stretch_width")
        self.settings = pn.Row(
            _labelled("Bump speed 3.08 read in", pn.widgets.RadioButtonGroup.from_param(
                self.reading.param.speed_unit, name="", **CHOICE_STYLE)),
            _labelled("Bounds of Eq. (4)", pn.widgets.RadioButtonGroup.from_param(
                self.reading.param.bounds, name="", **CHOICE_STYLE)),
            _labelled("Table 1 bump half height", pn.widgets.RadioButtonGroup.from_param(
                self.reading.param.table1_half_height, name="", **CHOICE_STYLE,
                options={"0.05 m": 0.05, "0.035 m (printed)": 0.035})),
        )
        self._seeds_entry = ParamEntry(self.state, "paper_seeds",
                                       label="Swarm runs per reading (1-10)",
                                       width=180, sizing_mode="fixed",
                                       css_classes=["paper-seeds"])
        self.seeds_input = self._seeds_entry.widget
        self.table1_heatmaps = paper_check_heatmaps()
        self.table1_caption = pn.pane.Markdown("", sizing_mode="stretch_width")
        self._show_table1()
        self.state.param.watch(lambda _event: on_page(self._show_table1), "sweep_result")
        if self.state.paper_report is not None:
            self._show(self.state.paper_report)
        if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
            pn.state.on_session_destroyed(self._on_session_destroyed)

    seeds = property(lambda self: self.state.paper_seeds,
                     lambda self, seeds: setattr(self.state, "paper_seeds", seeds),
                     doc="Swarms per reading: the session's ``paper_seeds`` (in its link).")

    def _show_table1(self) -> None:
        result = self.state.sweep_result
        with pn.io.hold():
            self.table1_caption.object = table1_caption(result)
            show_table1(self.table1_heatmaps, result)

    def _start(self, _event=None) -> None:
        if self.running:
            return
        reading = PaperReading(**{
            name: getattr(self.reading, name)
            for name in ("speed_unit", "bounds", "table1_half_height")
        })
        self.running = True
        self.run_button.disabled, self.stop_button.disabled = True, False
        self.progress.visible, self.progress.value = True, 0
        self.status.object = "Checking the claims..."
        self._outcome = None
        self._progress = (0, len(CLAIMS), "")
        self._stop = threading.Event()
        self._watch.reset()
        self._worker = threading.Thread(
            target=self._work, args=(reading, self.seeds, self._stop), daemon=True,
            name="paper-check",
        )
        self._worker.start()
        if pn.state.curdoc is not None:
            self._poller.start()

    def _work(self, reading: PaperReading, seeds: int, stop: threading.Event) -> None:
        def progress(done, total, key):
            self._progress = (done, total, key)

        try:
            service = self.state.run_service
            service = service() if callable(service) else service
            if service is None:
                self._outcome = check_paper(reading, seeds=seeds, progress=progress,
                                            should_stop=stop.is_set)
            else:  # on the cluster: this thread only waits and forwards progress and Stop
                self._outcome = service.call(check_paper, reading, seeds=seeds,
                                             progress=progress, should_stop=stop.is_set)
        except (CheckStopped, CallCancelled) as error:
            self._outcome = CheckStopped(str(error))
        except Exception as error:  # shown as a message, never as a traceback
            self._outcome = error

    def stop_check(self) -> None:
        """Stop the running check (thread-safe): it ends within one swarm iteration on its
        worker; the report shown before it (if any) stays."""
        if self._worker is not None:
            self._stop.set()
            self.stop_button.disabled = True
            self.status.object = "Stopping the check..."

    @property
    def stopped_unwatched(self) -> bool:
        """Whether the last check was stopped because its page went away (a closed or
        reloaded tab; ``AbandonedSessionWatch``)."""
        return self._watch.stopped_a_run

    def _on_session_destroyed(self, _session_context) -> None:
        self._stop.set()
        self._poller.stop()

    def wait(self, timeout: float | None = None) -> None:
        """Block until the running check ends (for scripts and tests), then show it."""
        if self._worker is not None:
            self._worker.join(timeout)
        self.poll()

    def poll(self) -> None:
        """Show the check's progress, and its result once it has finished; stop the check
        of a page that went away."""
        if self.running and self._watch.stop_if_abandoned(self._stop.set, self._poller):
            self.running = False  # a closed or reloaded tab
            return
        done, total, key = self._progress
        self.progress.max, self.progress.value = total, done
        if key and not self._stop.is_set():
            self.status.object = f"Checked {done} of {total} claims (last: `{key}`)"
        if self._worker is None or self._worker.is_alive():
            return
        self._finish()

    def _finish(self) -> None:
        self._poller.stop()
        outcome, self._worker = self._outcome, None
        self.running = False
        self.run_button.disabled, self.stop_button.disabled = False, True
        self.progress.visible = False
        if isinstance(outcome, CheckStopped):
            done, total, _key = self._progress
            kept = self.state.paper_report is not None
            self.status.object = (
                f"Stopped after {done} of {total} claims"
                + ("; the earlier check is kept." if kept else ".")
            )
            return
        if isinstance(outcome, Exception):
            self.status.object = f"The check failed: {type(outcome).__name__}: {outcome}"
            return
        self.state.paper_report = outcome
        self._show(outcome)

    def _show(self, report: PaperReport) -> None:
        counts = {tag: sum(r.tag == tag for r in report.results) for tag in TAG_COLORS}
        self.status.object = "**" + ", ".join(f"{n} {tag}" for tag, n in counts.items()) + "**"
        self.table.object = report_table_html(report)
        self.comparison[:] = [comparison_layout(report, self.state.bump)]

    def __panel__(self):
        return pn.Column(
            pn.pane.Markdown(
                "## Paper check\nEach claim of the paper, re-computed by our model: "
                "**reproduced** (within the printed precision, as printed), **reproduced under "
                "an interpretation** (named), **not reproduced** (our value shown) or "
                "**contradicted** (refuted, with the evidence). How the paper is read: "
                '<a href="docs/interpretations.md" target="_blank" rel="noopener">see the '
                "notes</a>."
            ),
            pn.Row(self.settings, self.seeds_input, sizing_mode="stretch_width"),
            pn.Row(self.run_button, self.stop_button, self.progress),
            self.status,
            self.table,
            self.table1_caption,
            table1_row(self.table1_heatmaps),
            self.comparison,
            sizing_mode="stretch_width",
        )
