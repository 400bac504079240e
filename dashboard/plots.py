"""Pure functions from model results to Bokeh figures and pandas tables.

Nothing here needs a server or a session: the live dashboard and the static HTML export
(``dashboard/export.py``) build the same figures from the same functions. Every figure
reads its data from a named ``ColumnDataSource``; the returned bundles
(:class:`TimeHistoryFigures`, :class:`FrequencyFigures`, :class:`RmsBars`) update those
sources in place (``set_response``), so the live page never rebuilds a figure. Each bundle
lays its figures out either as Panel panes (``.panel()``, what the app uses) or as one Bokeh
``gridplot`` (``.layout``); a figure can only sit in one of them.

Display units (the only place they appear): road and SWS in mm, body acceleration in m/s^2,
tyre loads in kN, PSDs in the squares of those per Hz, frequencies in Hz.

Public functions (signatures kept stable for the export helper)::

    time_history_figures(responses: Mapping[str, TimeResponse]) -> TimeHistoryFigures
        .figures {"road","ba","sws","dtl"}, .sources {label: CDS}, .cursors [Span],
        .set_response(label, response), .set_road(response), .remove(label),
        .panel(columns=2, panel_height=None) -> pn.Column, .layout -> bokeh gridplot
    psd_figures(responses: Mapping[str, FrequencyResponse]) -> FrequencyFigures
        (same shape: .figures, .sources, .set_response, .remove, .panel(), .layout)
    rms_bars(responses: Mapping[str, FrequencyResponse]) -> RmsBars
        .figures {"ba","sws","dtl"}, .source, .update(responses), .panel(), .layout
    design_metrics(car, response, f_lo=9.8, f_hi=10.2, metrics=None) -> dict[str, float]
    metrics_frame(metrics_by_design, reference=GA_LABEL) -> pandas.DataFrame
    format_metrics_frame(frame) -> pandas.DataFrame          (strings, for display)
    road_friendliness_frame(responses: Mapping[str, FrequencyResponse]) -> pandas.DataFrame
    design_color(label) -> str, short_label(label) -> str

Design labels: ``CURRENT_LABEL``, ``GA_LABEL``, ``PSO_LABEL``, ``OPTIMUM_LABEL`` (the
same strings as ``AppState.reference_designs()``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from bokeh.layouts import gridplot
from bokeh.models import (
    ColumnDataSource,
    CustomJS,
    FactorRange,
    FixedTicker,
    HoverTool,
    Legend,
    LegendItem,
    PrintfTickFormatter,
    Span,
)
from bokeh.plotting import figure

from dashboard.bokeh_speed import drop_spare_glyphs
from dashboard.theme import DESIGN_PALETTE, LINE_DASHES, ROAD_COLOR

CURRENT_LABEL = "Current design"
GA_LABEL = "Paper GA (Sun 2007)"
PSO_LABEL = "Paper PSO"
OPTIMUM_LABEL = "Last optimum"

DESIGN_ORDER = (CURRENT_LABEL, GA_LABEL, PSO_LABEL, OPTIMUM_LABEL)
"""The designs the dashboard always shows, in the order they take the palette and dashes."""

DESIGN_COLORS = dict(zip(DESIGN_ORDER, DESIGN_PALETTE, strict=False))
"""Fixed colours of those designs (Okabe-Ito: blue, vermillion, bluish green, reddish
purple; ``dashboard.theme``); other labels take one of the palette's remaining colours."""

DESIGN_DASHES = dict(zip(DESIGN_ORDER, LINE_DASHES, strict=False))
"""Their line dashes: solid, dashed, dotted, dash-dot (distinct in greyscale too)."""

MM_PER_M = 1e3
KN_PER_N = 1e-3

TIME_CHANNELS = {
    # key: (title, y-axis label, TimeResponse attribute, display scale)
    "road": ("Road profile under the tyre", "x_r (mm)", "road", MM_PER_M),
    "ba": ("Body acceleration (BA)", "BA (m/s²)", "body_acc", 1.0),
    "sws": ("Suspension working space (SWS)", "SWS (mm)", "sws", MM_PER_M),
    "dtl": ("Dynamic tyre load (DTL)", "DTL (kN)", "dtl", KN_PER_N),
}
"""Time-history panels in display order."""

PSD_CHANNELS = {
    # key: (title, y-axis label, FrequencyResponse.psd key, display scale of the PSD)
    "road": ("Road displacement PSD", "S_xr (mm²/Hz)", "road", MM_PER_M**2),
    "ba": ("Body acceleration PSD", "S_BA ((m/s²)²/Hz)", "ba", 1.0),
    "sws": ("Suspension working space PSD", "S_SWS (mm²/Hz)", "sws", MM_PER_M**2),
    "dtl": ("Dynamic tyre load PSD", "S_DTL (kN²/Hz)", "dtl", KN_PER_N**2),
}

RMS_CHANNELS = {
    # key: (title, unit, FrequencyResponse.rms key, display scale)
    "ba": ("RMS BA (m/s²)", "m/s²", "ba", 1.0),
    "sws": ("RMS SWS (mm)", "mm", "sws", MM_PER_M),
    "dtl": ("RMS DTL (kN)", "kN", "dtl", KN_PER_N),
}

LEGEND_HEIGHT = 40
"""Extra height (px) of the panel that carries the design legend above its plot."""

SHORT_LABELS = {
    CURRENT_LABEL: "Current",
    GA_LABEL: "GA (2007)",
    PSO_LABEL: "PSO (paper)",
    OPTIMUM_LABEL: "Optimum",
}
"""Short design names for bar-chart axes and narrow table columns."""

PSD_FREQUENCY_TICKS = [0.1, 0.25, 0.5, 1, 2, 5, 10, 20, 50, 100]

TOOLS = "pan,xwheel_zoom,box_zoom,reset,save"

# JavaScript that fits a horizontal legend above a plot to the plot's drawn width: as many
# columns as fit side by side (text width estimated at 0.55 em a character, on the generous
# side for the UI font), more rows when they do not, so a phone shows every entry instead of
# cutting the row off at the plot's right edge. Runs when the plot is laid out (its inner
# width changes) and when an entry is added.
FIT_LEGEND_JS = """
const items = legend.items;
const n = items.length;
const width = fig.inner_width;
if (n == 0 || width == null || !(width > 0)) { return; }
const size = String(legend.label_text_font_size);
const px = parseFloat(size) * (size.endsWith("pt") ? 4 / 3 : 1) || 12;
const widths = items.map((item) => {
    const label = item.label;
    const text = label == null ? "" : (typeof label === "string" ? label : (label.value ?? ""));
    return legend.glyph_width + legend.label_standoff + 0.55 * px * String(text).length
        + legend.spacing;
});
const room = width - 2 * (legend.padding + legend.margin);
let columns = 1;
for (let c = n; c > 1; c--) {  // the most columns whose widest entries fit side by side
    let total = 0;
    for (let k = 0; k < c; k++) {
        let widest = 0;
        for (let i = k; i < n; i += c) { widest = Math.max(widest, widths[i]); }
        total += widest;
    }
    if (total <= room) { columns = c; break; }
}
const wanted = columns >= n ? "auto" : columns;
if (legend.ncols !== wanted) { legend.ncols = wanted; }
// each extra row of entries adds its height to the plot, so the frame keeps its size
if (fig.__base_height === undefined) { fig.__base_height = fig.height; }
const rows = Math.ceil(n / columns);
const row = Math.max(legend.glyph_height, 1.3 * px) + legend.spacing;
const height = Math.round(fig.__base_height + (rows - 1) * row);
if (fig.height !== height) { fig.height = height; }
"""


def fit_legend(fig, legend: Legend) -> None:
    """Wrap ``legend`` (horizontal, above ``fig``) onto more rows when the plot is too
    narrow for one row (:data:`FIT_LEGEND_JS`; browser-side, also in a static export)."""
    callback = CustomJS(args={"fig": fig, "legend": legend}, code=FIT_LEGEND_JS)
    fig.js_on_change("inner_width", callback)
    legend.js_on_change("items", callback)


# JavaScript that mirrors a renderer's visibility onto the same design's renderers in the
# other panels, so one legend click hides a design everywhere (works in static HTML too).
_MIRROR_VISIBILITY_JS = """
for (const r of others) {
    if (r.visible !== cb_obj.visible) { r.visible = cb_obj.visible }
}
"""


def short_label(label: str) -> str:
    """A design's short name (for axes and narrow columns)."""
    return SHORT_LABELS.get(label, label)


def _label_index(label: str, count: int) -> int:
    """A stable index (not Python's salted ``hash``) of a label outside ``DESIGN_ORDER``."""
    return sum(label.encode()) % count


def design_color(label: str) -> str:
    """The colour of a design's lines and bars (stable across figures and sessions)."""
    if label in DESIGN_COLORS:
        return DESIGN_COLORS[label]
    extra = DESIGN_PALETTE[len(DESIGN_ORDER):]
    return extra[_label_index(label, len(extra))]


def _line_style(label: str) -> dict:
    """Width, alpha and dash of a design's lines: the current design solid and bold, the
    others dashed, dotted or dash-dot (a dotted line is drawn wider to read as well)."""
    if label == CURRENT_LABEL:
        return {"line_width": 2.6, "line_alpha": 1.0, "line_dash": "solid"}
    dash = DESIGN_DASHES.get(label) or LINE_DASHES[1 + _label_index(label,
                                                                     len(LINE_DASHES) - 1)]
    return {"line_width": 2.4 if dash == "dotted" else 1.9, "line_alpha": 0.9,
            "line_dash": dash}


def source_name(kind: str, label: str) -> str:
    """Name of a data source, for finding it in a Bokeh document (e.g. in browser tests)."""
    return f"{kind}:{label}"


def prefix_model_names(figures, prefix: str) -> None:
    """Prefix the name of every named model of ``figures`` (a second copy of a figure set on
    the same page, e.g. the paper check's, must not share names: BokehJS refuses to look up
    a name held twice)."""
    for fig in figures:
        for model in fig.references():
            if model.name and not model.name.startswith(prefix):
                model.name = prefix + model.name


def _replace_data(source: ColumnDataSource, data: dict, axis: str) -> None:
    """Put ``data`` into ``source``; if its ``axis`` column is unchanged, send only the
    other columns to the browser (a design change never moves the time/frequency grid)."""
    old_axis = source.data.get(axis)
    if (old_axis is not None and set(source.data) == set(data)
            and np.array_equal(np.asarray(old_axis), data[axis])):
        source.data.update({key: value for key, value in data.items() if key != axis})
    else:
        source.data = data


def _bokeh_grid(figures: Mapping[str, figure]):
    keys = list(figures)
    rows = [[figures[k] for k in keys[i:i + 2]] for i in range(0, len(keys), 2)]
    return gridplot(rows, sizing_mode="stretch_width", merge_tools=False)


def wrapping_row(*figures, min_width: int = 320):
    """Bokeh figures side by side that wrap one under the other when the row is narrower
    than their minimum widths (a 1280 x 720 projector with the sidebar open)."""
    import panel as pn

    panes = [pn.pane.Bokeh(fig, sizing_mode="stretch_width", min_width=min_width,
                           styles={"flex": f"1 1 {min_width}px"}) for fig in figures]
    return pn.FlexBox(*panes, flex_wrap="wrap", sizing_mode="stretch_width")


def _panel_grid(figures: Mapping[str, figure], columns: int = 2):
    import panel as pn  # only for this helper: the figures themselves are plain Bokeh

    panes = [pn.pane.Bokeh(fig, sizing_mode="stretch_width", min_width=280, align="end")
             for fig in figures.values()]
    rows = [pn.Row(*panes[i:i + columns], sizing_mode="stretch_width")
            for i in range(0, len(panes), columns)]
    return pn.Column(*rows, sizing_mode="stretch_width")


# ---------------------------------------------------------------------------- time domain
def time_history_data(response) -> dict[str, np.ndarray]:
    """Columns ``t`` (s), ``ba`` (m/s^2), ``sws`` (mm), ``dtl`` (kN) of a ``TimeResponse``.

    The plotted values are float32 (7 significant digits, half the bytes to the browser on
    every design change); ``t`` stays float64.
    """
    data = {"t": np.asarray(response.t, dtype=float)}
    for key, (_title, _axis, attribute, scale) in TIME_CHANNELS.items():
        if key != "road":
            values = np.asarray(getattr(response, attribute), dtype=float) * scale
            data[key] = values.astype(np.float32)
    return data


def road_history_data(response) -> dict[str, np.ndarray]:
    """Columns ``t`` (s) and ``road`` (mm) of a ``TimeResponse``."""
    return {
        "t": np.asarray(response.t, dtype=float),
        "road": np.asarray(response.road, dtype=float) * MM_PER_M,
    }


@dataclass(eq=False)
class TimeHistoryFigures:
    """Road, BA, SWS and DTL against time for several designs, on a shared time axis.

    ``sources[label]`` holds one design's columns (see :func:`time_history_data`),
    ``road_source`` the road, ``cursors`` one vertical ``Span`` per panel (a time cursor the
    animation moves), ``figures[key]`` the four panels and ``layout`` their grid.
    """

    figures: dict[str, figure]
    sources: dict[str, ColumnDataSource]
    road_source: ColumnDataSource
    cursors: list[Span]
    renderers: dict[str, list] = field(default_factory=dict)

    @property
    def layout(self):
        """The four panels as a Bokeh ``gridplot`` (use this or :meth:`panel`, not both)."""
        return _bokeh_grid(self.figures)

    def panel(self, columns: int = 2, panel_height: int | None = None):
        """The four panels as Panel panes, ``columns`` per row (sizes well in templates).

        With one column the panels stack on their shared time axis (like the paper's
        Fig. 3) and only the bottom one keeps its "time (s)" label; ``panel_height`` (px)
        resizes each panel.
        """
        if panel_height is not None:
            for key, fig in self.figures.items():
                fig.height = panel_height + (LEGEND_HEIGHT if key == "ba" else 0)
        if columns == 1:
            for key, fig in self.figures.items():
                fig.xaxis.axis_label = "time (s)" if key == "dtl" else None
        return _panel_grid(self.figures, columns)

    def set_response(self, label: str, response) -> None:
        """Show ``response`` (a ``TimeResponse``) as design ``label``, adding it if new.

        The road panel is left alone (see :meth:`set_road`): it only changes with the bump.
        """
        if label in self.sources:
            _replace_data(self.sources[label], time_history_data(response), "t")
        else:
            self._add_design(label, response)

    def set_road(self, response) -> None:
        """Show the road of ``response`` (any design's: they share the road)."""
        self.road_source.data = road_history_data(response)

    def remove(self, label: str) -> None:
        """Hide design ``label`` (its lines stay, empty, so the layout does not change)."""
        if label in self.sources:
            self.sources[label].data = {key: [] for key in self.sources[label].data}

    def _add_design(self, label: str, response) -> None:
        source = ColumnDataSource(time_history_data(response), name=source_name("time", label))
        self.sources[label] = source
        color = design_color(label)
        renderers = []
        for key in ("ba", "sws", "dtl"):
            renderer = drop_spare_glyphs(self.figures[key].line(
                "t", key, source=source, color=color, name=f"time:{label}:{key}",
                **_line_style(label),
            ))
            renderers.append(renderer)
            if label == CURRENT_LABEL:
                self.figures[key].add_tools(
                    HoverTool(
                        renderers=[renderer],
                        mode="vline",
                        tooltips=[("t", "@t{0.000} s"), (label, f"@{key}{{0.00}}")],
                    )
                )
        legend = self.figures["ba"].select_one({"type": Legend})
        legend.items.append(LegendItem(label=label, renderers=[renderers[0]]))
        for renderer in renderers:
            others = [r for r in renderers if r is not renderer]
            renderer.js_on_change("visible", CustomJS(args={"others": others},
                                                      code=_MIRROR_VISIBILITY_JS))
        self.renderers[label] = renderers


def _time_figure(key: str, x_range=None) -> figure:
    title, axis, _attribute, _scale = TIME_CHANNELS[key]
    options = {"x_range": x_range} if x_range is not None else {}
    fig = figure(
        title=title,
        height=230,
        width=300,  # a small preferred width: the figure stretches to fill its row
        sizing_mode="stretch_width",
        min_width=280,
        tools=TOOLS,
        active_scroll=None,
        x_axis_label="time (s)",
        y_axis_label=axis,
        toolbar_location="right",
        min_border_left=70,  # equal left borders line the stacked panels' time axes up
        name=f"time_figure:{key}",
        **options,
    )
    fig.toolbar.logo = None  # title and legend fonts: the document's theme (dashboard.theme)
    return fig


def time_history_figures(responses: Mapping[str, object]) -> TimeHistoryFigures:
    """Four time-history panels (road, BA, SWS, DTL) for ``responses``: label -> TimeResponse.

    The first response gives the road. Lines of the ``"Current design"`` are solid and bold,
    the others dashed; clicking a legend entry (on the BA panel) hides that design in all
    panels. Each panel carries a time cursor (``Span``) at t = 0.
    """
    if not responses:
        raise ValueError("time_history_figures needs at least one response")
    first = next(iter(responses.values()))
    road_fig = _time_figure("road")
    figures = {"road": road_fig}
    for key in ("ba", "sws", "dtl"):
        figures[key] = _time_figure(key, x_range=road_fig.x_range)
    road_source = ColumnDataSource(road_history_data(first), name=source_name("time", "road"))
    drop_spare_glyphs(road_fig.line("t", "road", source=road_source, color=ROAD_COLOR,
                                     line_width=2, name="road"))
    legend = Legend(items=[], orientation="horizontal", location="top_left",
                    click_policy="hide")
    figures["ba"].add_layout(legend, "above")
    fit_legend(figures["ba"], legend)  # a phone: the entries wrap instead of running off
    cursors = []
    for fig in figures.values():
        # level "overlay": moving the cursor repaints only the overlay layer, not the lines
        # its colour: the theme's cursor colour (dashboard.theme.MODES), unlike every design
        cursor = Span(location=0.0, dimension="height", line_width=1.5, line_alpha=0.8,
                      name="time_cursor", level="overlay")
        fig.add_layout(cursor)
        cursors.append(cursor)
    bundle = TimeHistoryFigures(
        figures=figures, sources={}, road_source=road_source, cursors=cursors
    )
    for label, response in responses.items():
        bundle.set_response(label, response)
    return bundle


# ---------------------------------------------------------------------------- frequency domain
def psd_data(response) -> dict[str, np.ndarray]:
    """Columns ``f`` (Hz) and the PSDs ``road, ba, sws, dtl`` in display units per Hz."""
    data = {"f": np.asarray(response.f, dtype=float)}
    for key, (_title, _axis, psd_key, scale) in PSD_CHANNELS.items():
        data[key] = np.asarray(response.psd[psd_key], dtype=float) * scale
    return data


@dataclass(eq=False)
class FrequencyFigures:
    """Log-log PSDs (road, BA, SWS, DTL) of several designs under one random road."""

    figures: dict[str, figure]
    sources: dict[str, ColumnDataSource]
    renderers: dict[str, list] = field(default_factory=dict)

    @property
    def layout(self):
        """The four panels as a Bokeh ``gridplot`` (use this or :meth:`panel`, not both)."""
        return _bokeh_grid(self.figures)

    def panel(self):
        """The four panels in a 2 x 2 Panel grid (sizes well inside Panel templates)."""
        return _panel_grid(self.figures)

    def set_response(self, label: str, response) -> None:
        """Show ``response`` (a ``FrequencyResponse``) as design ``label``, adding it if new."""
        if label in self.sources:
            _replace_data(self.sources[label], psd_data(response), "f")
            return
        source = ColumnDataSource(psd_data(response), name=source_name("psd", label))
        self.sources[label] = source
        color = design_color(label)
        renderers = []
        for key, fig in self.figures.items():
            if key == "road" and self.renderers:
                continue  # the road PSD is the same for every design: draw it once
            style = ({"color": ROAD_COLOR, "line_width": 2} if key == "road"
                     else {"color": color, **_line_style(label)})
            renderers.append(drop_spare_glyphs(
                fig.line("f", key, source=source, name=f"psd:{label}:{key}", **style)))
        design_renderers = [r for r in renderers if not r.name.endswith(":road")]
        legend = self.figures["ba"].select_one({"type": Legend})
        legend.items.append(LegendItem(label=label, renderers=[design_renderers[0]]))
        for renderer in design_renderers:
            others = [r for r in design_renderers if r is not renderer]
            renderer.js_on_change("visible", CustomJS(args={"others": others},
                                                      code=_MIRROR_VISIBILITY_JS))
        self.renderers[label] = renderers

    def remove(self, label: str) -> None:
        """Empty design ``label``'s lines."""
        if label in self.sources:
            self.sources[label].data = {key: [] for key in self.sources[label].data}


def _psd_figure(key: str, x_range=None) -> figure:
    title, axis, _psd_key, _scale = PSD_CHANNELS[key]
    options = {"x_range": x_range} if x_range is not None else {}
    fig = figure(
        title=title,
        height=230,
        width=300,  # a small preferred width: the figure stretches to fill its row
        sizing_mode="stretch_width",
        min_width=280,
        x_axis_type="log",
        y_axis_type="log",
        tools=TOOLS.replace("xwheel_zoom", "wheel_zoom"),
        active_scroll=None,
        x_axis_label="frequency (Hz)",
        y_axis_label=axis,
        name=f"psd_figure:{key}",
        **options,
    )
    fig.xaxis.ticker = FixedTicker(ticks=PSD_FREQUENCY_TICKS)
    fig.xaxis.formatter = PrintfTickFormatter(format="%g")
    fig.toolbar.logo = None  # title and legend fonts: the document's theme (dashboard.theme)
    return fig


def psd_figures(responses: Mapping[str, object]) -> FrequencyFigures:
    """Log-log PSD panels (road, BA, SWS, DTL) for ``responses``: label -> FrequencyResponse."""
    if not responses:
        raise ValueError("psd_figures needs at least one response")
    road_fig = _psd_figure("road")
    figures = {"road": road_fig}
    for key in ("ba", "sws", "dtl"):
        figures[key] = _psd_figure(key, x_range=road_fig.x_range)
    legend = Legend(items=[], orientation="horizontal", location="top_left",
                    click_policy="hide")
    figures["ba"].add_layout(legend, "above")
    fit_legend(figures["ba"], legend)  # a phone: the entries wrap instead of running off
    bundle = FrequencyFigures(figures=figures, sources={})
    for label, response in responses.items():
        bundle.set_response(label, response)
    return bundle


def rms_data(responses: Mapping[str, object]) -> dict[str, list]:
    """Columns ``design`` (short name), ``label``, ``color`` and RMS ``ba`` (m/s^2), ``sws``
    (mm), ``dtl`` (kN) of ``responses`` (label -> FrequencyResponse)."""
    labels = list(responses)
    data: dict[str, list] = {
        "design": [short_label(x) for x in labels],
        "label": labels,
        "color": [design_color(x) for x in labels],
    }
    for key, (_title, _axis, rms_key, scale) in RMS_CHANNELS.items():
        data[key] = [float(responses[x].rms[rms_key]) * scale for x in labels]
    return data


@dataclass(eq=False)
class RmsBars:
    """One bar chart per channel (BA, SWS, DTL): the RMS of each design under the road."""

    figures: dict[str, figure]
    source: ColumnDataSource

    @property
    def layout(self):
        """The bar charts as one Bokeh row (use this or :meth:`panel`, not both)."""
        return gridplot([list(self.figures.values())], sizing_mode="stretch_width",
                        toolbar_location=None)

    def panel(self):
        """The bar charts side by side in a Panel row."""
        import panel as pn

        return pn.Row(*[pn.pane.Bokeh(fig, sizing_mode="stretch_width", min_width=160)
                        for fig in self.figures.values()], sizing_mode="stretch_width")

    def update(self, responses: Mapping[str, object]) -> None:
        """Replace the bars by those of ``responses`` (label -> FrequencyResponse)."""
        data = rms_data(responses)
        for fig in self.figures.values():
            if list(fig.x_range.factors) != data["design"]:
                fig.x_range.factors = data["design"]
        self.source.data = data


def rms_bars(responses: Mapping[str, object]) -> RmsBars:
    """RMS BA, SWS and DTL per design as three bar charts (label -> FrequencyResponse)."""
    data = rms_data(responses)
    source = ColumnDataSource(data, name="rms_bars")
    figures = {}
    for key, (title, unit, _rms_key, _scale) in RMS_CHANNELS.items():
        fig = figure(
            title=title,
            x_range=FactorRange(factors=data["design"]),
            height=240,
            width=200,
            sizing_mode="stretch_width",
            min_width=150,
            tools="save",
            toolbar_location=None,
            name=f"rms_figure:{key}",
        )
        fig.vbar(x="design", top=key, width=0.7, color="color", source=source, alpha=0.9)
        tooltips = [("design", "@label"), (title, f"@{key}{{0.000}} {unit}")]
        fig.add_tools(HoverTool(tooltips=tooltips))
        fig.y_range.start = 0
        fig.xaxis.major_label_orientation = math.pi / 6
        fig.xgrid.grid_line_color = None
        figures[key] = fig
    return RmsBars(figures=figures, source=source)


def road_friendliness_frame(responses: Mapping[str, object]) -> pd.DataFrame:
    """Per design: RMS DTL (kN), static tyre load (kN), dynamic load coefficient (%) and the
    fourth-power road damage factor (relative to a static load, 1 = no dynamic loading)."""
    rows = {
        label: {
            "RMS DTL (kN)": float(r.rms["dtl"]) * KN_PER_N,
            "static tyre load (kN)": float(r.static_tyre_load) * KN_PER_N,
            "dynamic load coefficient (%)": 100.0 * float(r.dynamic_load_coefficient),
            "road damage factor (4th power)": float(r.road_damage_factor),
        }
        for label, r in responses.items()
    }
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "design"
    return frame


# ---------------------------------------------------------------------------- metrics
METRIC_ROWS = {
    # key in design_metrics -> display row label (with unit)
    "max_abs_dtl": "max |DTL| (kN)",
    "ptp_dtl": "peak-to-peak DTL (kN)",
    "ptp_body_acc": "peak-to-peak BA (m/s²)",
    "ptp_sws": "peak-to-peak SWS (mm)",
    "rms_dtl": "RMS DTL (kN)",
    "rms_body_acc": "RMS BA (m/s²)",
    "rms_sws": "RMS SWS (mm)",
    "settling_time": "settling time after the bump (s)",
    "cycles": "cycles after the bump",
    "unsprung_frequency": "unsprung natural frequency (Hz)",
    "constraint_holds": "frequency constraint holds",
}
"""Rows of the metrics table, in order."""

_METRIC_SCALES = {
    "max_abs_dtl": KN_PER_N, "ptp_dtl": KN_PER_N, "rms_dtl": KN_PER_N,
    "ptp_sws": MM_PER_M, "rms_sws": MM_PER_M,
}


def design_metrics(
    car, response, f_lo: float = 9.8, f_hi: float = 10.2, metrics=None
) -> dict[str, float]:
    """Display-unit metrics of one design's bump response (keys of :data:`METRIC_ROWS`).

    ``car`` is the ``QuarterCar``, ``response`` its ``TimeResponse``; ``[f_lo, f_hi]`` (Hz) is
    the band the unsprung natural frequency must lie in. Loads in kN, SWS in mm.
    ``metrics`` may pass ``response.metrics()`` if it is already known (it is not cheap).
    """
    metrics = (response.metrics() if metrics is None else metrics).to_dict()
    row = {}
    for key in METRIC_ROWS:
        if key in metrics:
            row[key] = float(metrics[key]) * _METRIC_SCALES.get(key, 1.0)
    frequency = float(car.unsprung_natural_frequency)
    row["unsprung_frequency"] = frequency
    row["constraint_holds"] = bool(f_lo <= frequency <= f_hi)
    return row


def percent_change(value: float, reference: float) -> float:
    """100 (value - reference) / |reference|, NaN when the reference is 0 or not finite."""
    if not np.isfinite(reference) or reference == 0 or not np.isfinite(value):
        return float("nan")
    return 100.0 * (value - reference) / abs(reference)


def change_column(label: str) -> str:
    """Name of the '% change vs the GA design' column of design ``label``."""
    return f"{label}: change vs GA (%)"


def metrics_frame(
    metrics_by_design: Mapping[str, Mapping[str, float]], reference: str | None = GA_LABEL
) -> pd.DataFrame:
    """The metrics table: one row per metric (:data:`METRIC_ROWS` labels), one column per
    design, and after each non-reference design a column of its % change vs ``reference``.

    Values are numbers in display units (loads kN, SWS mm); the constraint row holds bools.
    """
    columns: dict[str, list] = {}
    reference_row = metrics_by_design.get(reference) if reference else None
    for label, row in metrics_by_design.items():
        columns[label] = [row.get(key, float("nan")) for key in METRIC_ROWS]
        if reference_row is not None and label != reference:
            columns[change_column(label)] = [
                float("nan") if key in ("constraint_holds",)
                else percent_change(float(row.get(key, float("nan"))),
                                    float(reference_row.get(key, float("nan"))))
                for key in METRIC_ROWS
            ]
    frame = pd.DataFrame(columns, index=list(METRIC_ROWS.values()), dtype=object)
    frame.index.name = "metric"
    return frame


def _format_value(value) -> str:
    if isinstance(value, bool | np.bool_):
        return "yes ✓" if value else "NO ✗"
    value = float(value)
    if not math.isfinite(value):
        return "–"
    if value == 0:
        return "0"
    magnitude = abs(value)
    if value.is_integer() and magnitude < 100:
        return f"{value:.0f}"
    if magnitude >= 100:
        return f"{value:,.0f}"
    if magnitude >= 10:
        return f"{value:.1f}"
    if magnitude >= 0.01:
        return f"{value:.3g}" if magnitude < 1 else f"{value:.2f}"
    return f"{value:.2e}"


def _format_change(value) -> str:
    value = float(value)
    if not math.isfinite(value):
        return ""
    return f"{value:+.1f} %"


def format_metrics_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """``metrics_frame`` as display strings (numbers rounded, % changes signed, ✓/✗)."""
    formatted = pd.DataFrame(index=frame.index)
    for column in frame.columns:
        if column.endswith("change vs GA (%)"):
            formatted[column] = [_format_change(v) for v in frame[column]]
        else:
            formatted[column] = [_format_value(v) for v in frame[column]]
    return formatted
