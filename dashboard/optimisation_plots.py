"""What the optimisation tab draws: objectives in display units, the convergence and swarm
figures.

The live tab (:mod:`dashboard.optimisation`), its replay (:mod:`dashboard.replay`) and the
offline snapshot (:mod:`dashboard.export`) build these same figures. Display units:
stiffnesses in kN/m, damping in kN s/m, tyre loads in kN (the objective of the RMS
body-acceleration problem stays in m/s^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from bokeh.models import (
    ColorBar,
    ColumnDataSource,
    FixedTicker,
    HoverTool,
    LinearColorMapper,
    Range1d,
)
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from dashboard.runner import RunUpdate
from dashboard.theme import BEST_COLOR, MARK_COLOR, NEUTRAL_COLOR
from model.optimise.objectives import OBJECTIVE_INFO

KN_PER_N = 1e-3
TOOLS = "pan,wheel_zoom,box_zoom,reset,save"

DISPLAY_UNITS = {"N": ("kN", KN_PER_N), "m": ("mm", 1e3), "m/s^2": ("m/s²", 1.0),
                 "m/s^1.75": ("m/s^1.75", 1.0), "1": ("%", 100.0)}
"""SI unit of an objective -> (display unit, scale from SI)."""

AXIS_QUANTITIES = {
    "max_dtl_bump": "max |DTL| over the bump",
    "aw_random": "a_w (ISO 2631-1 weighted RMS body acceleration), random road",
    "rms_sws_random": "RMS suspension working space on the random road",
    "rms_dtl_random": "RMS DTL on the random road",
    "rms_ba_random": "RMS body acceleration on the random road",
    "dlc_random": "dynamic load coefficient on the random road",
    "max_sws_bump": "max |SWS| over the bump",
    "vdv_bump": "VDV (ISO 2631-1) over the bump",
}

OBJECTIVE_AXES = {
    # objective: (axis quantity, display unit, display scale from SI)
    name: (AXIS_QUANTITIES.get(name, info.label), *DISPLAY_UNITS.get(info.unit, (info.unit, 1.0)))
    for name, info in OBJECTIVE_INFO.items()
}
"""Every objective the problem accepts (``model.optimise.objectives``), with its display unit."""

OBJECTIVE_DIGITS = {"kN": 2, "mm": 1, "%": 1}
"""Decimals an objective is shown with, by display unit (3 for any other unit)."""


def objective_axis_label(objective: str) -> str:
    quantity, unit, _scale = OBJECTIVE_AXES[objective]
    return f"{quantity} ({unit})"


def format_objective(value: float, objective: str) -> str:
    _quantity, unit, scale = OBJECTIVE_AXES[objective]
    if not math.isfinite(value):
        return "n/a"
    digits = OBJECTIVE_DIGITS.get(unit, 3)
    return f"{value * scale:.{digits}f} {unit}"


def swarm_columns(progress, objective: str, names=("kt", "ks", "cs")) -> dict[str, dict]:
    """Feasible / infeasible members and the best design, in display units (kN/m, kN s/m)."""
    scale = OBJECTIVE_AXES[objective][2]
    positions = np.asarray(progress.positions, dtype=float)
    column = {name: positions[:, i] for i, name in enumerate(names)}
    feasible = np.asarray(progress.feasible, dtype=bool)
    values = np.asarray(progress.values, dtype=float) * scale

    def subset(mask: np.ndarray) -> dict:
        return {
            "ks": column["ks"][mask] * KN_PER_N,
            "cs": column["cs"][mask] * KN_PER_N,
            "kt": column["kt"][mask] * KN_PER_N,
            "value": values[mask],
        }

    best = progress.best_x
    return {
        "feasible": subset(feasible),
        "infeasible": subset(~feasible),
        "best": {
            "ks": [best["ks"] * KN_PER_N],
            "cs": [best["cs"] * KN_PER_N],
            "kt": [best["kt"] * KN_PER_N],
            "value": [progress.best_fun * scale],
        },
    }


def log_ticks(low: float, high: float) -> list[float]:
    """1-2-5 ticks within [low, high] (positive), for readable log axes."""
    if not (0.0 < low < high):
        return []
    ticks = []
    for decade in range(math.floor(math.log10(low)), math.ceil(math.log10(high)) + 1):
        for mantissa in (1.0, 2.0, 5.0):
            tick = mantissa * 10.0**decade
            if low * (1 - 1e-9) <= tick <= high * (1 + 1e-9):
                ticks.append(tick)
    return ticks


def log_axis_range(low: float, high: float, fraction: float = 0.04) -> tuple[float, float]:
    """A positive range around [low, high], padded by ``fraction`` of its log span."""
    high = max(high, 1e-12)
    low = low if low > 0.0 else high * 1e-3
    ratio = (high / low) ** fraction if high > low else 1.1
    return low / ratio, high * ratio

def _set_fixed_ticks(axes, ticks: list[float]) -> None:
    """Put ``ticks`` on each of ``axes`` (a figure's splattable axis list), reusing an axis's
    ``FixedTicker``: a new ticker model makes the served document walk all its models again
    (about 0.1 s of the web process per run on a full page)."""
    for axis in axes:
        if isinstance(axis.ticker, FixedTicker):
            axis.ticker.ticks = ticks
        else:
            axis.ticker = FixedTicker(ticks=ticks)


# ------------------------------------------------------------------------ live figures
@dataclass
class ConvergenceFigure:
    """Best and mean feasible objective per iteration; the data is streamed in."""

    figure: figure
    source: ColumnDataSource

    @classmethod
    def build(cls, objective: str, n_iterations: int) -> ConvergenceFigure:
        source = ColumnDataSource(
            {"iteration": [], "best": [], "mean_feasible": []}, name="convergence"
        )
        fig = figure(
            title="Convergence",
            height=340,
            sizing_mode="stretch_width",
            min_width=320,
            tools=TOOLS,
            active_scroll=None,
            x_axis_label="iteration (log scale)",
            y_axis_label=objective_axis_label(objective),
            x_axis_type="log",
            x_range=Range1d(1, max(n_iterations, 2)),
            name="convergence_figure",
        )
        fig.toolbar.logo = None
        fig.line(
            "iteration", "mean_feasible", source=source, line_width=1.5, line_dash="dashed",
            color=NEUTRAL_COLOR, legend_label="mean of feasible members",
        )
        fig.line(
            "iteration", "best", source=source, line_width=2.5, color=BEST_COLOR,
            legend_label="best so far",
        )
        fig.legend.location = "top_right"
        fig.legend.click_policy = "hide"
        return cls(fig, source)

    def reset(self, objective: str, n_iterations: int) -> None:
        self.source.data = {"iteration": [], "best": [], "mean_feasible": []}
        self.figure.x_range.update(start=1, end=max(n_iterations, 2))
        self.figure.yaxis.axis_label = objective_axis_label(objective)

    def stream(self, update: RunUpdate, objective: str) -> None:
        scale = OBJECTIVE_AXES[objective][2]
        self.source.stream(
            {
                "iteration": update.iterations,
                "best": update.best * scale,
                "mean_feasible": update.mean_feasible * scale,
            }
        )


@dataclass
class SwarmFigure:
    """The swarm (or population) in the k_s-c_s plane, k_t as colour, the best as a star."""

    figure: figure
    sources: dict[str, ColumnDataSource]
    color_mapper: LinearColorMapper

    @classmethod
    def build(cls, problem) -> SwarmFigure:
        empty = {"ks": [], "cs": [], "kt": [], "value": []}
        sources = {
            kind: ColumnDataSource(dict(empty), name=f"swarm:{kind}")
            for kind in ("feasible", "infeasible", "best")
        }
        mapper = LinearColorMapper(palette=Viridis256, low=0.0, high=1.0)
        fig = figure(
            title="Swarm in the k_s-c_s plane (colour: k_t)",
            height=370,
            sizing_mode="stretch_width",
            min_width=320,
            tools=TOOLS,
            active_scroll=None,
            x_axis_label="suspension stiffness k_s (kN/m, log scale)",
            y_axis_label="damping c_s (kN·s/m, log scale)",
            x_axis_type="log",
            y_axis_type="log",
            x_range=Range1d(1, 10),
            y_range=Range1d(1, 10),
            name="swarm_figure",
        )
        fig.toolbar.logo = None
        color = {"field": "kt", "transform": mapper}
        fig.scatter(
            "ks", "cs", source=sources["infeasible"], marker="x", size=9, line_width=2,
            line_color=color, line_alpha=0.55,
        )
        fig.scatter(
            "ks", "cs", source=sources["feasible"], marker="circle", size=9,
            fill_color=color, fill_alpha=0.9, line_color=NEUTRAL_COLOR, line_width=0.6,
        )
        # Legend swatches from one-colour stand-ins with no visible point, never from the
        # members' renderers: BokehJS draws a swatch from member 0's mapped colour, and a
        # layout in the same update as a source going from empty to full paints it before
        # the colours exist, an out-of-bounds read that aborts the rest of the update in the
        # browser (found on the Trade-off tab's front, issue 12; see tradeoff_plots.py).
        swatch = Viridis256[128]
        fig.scatter([math.nan], [math.nan], marker="x", size=9, line_width=2,
                    line_color=swatch, line_alpha=0.55, legend_label="infeasible (frequency)",
                    name="swarm_legend:infeasible")
        fig.scatter([math.nan], [math.nan], marker="circle", size=9, fill_color=swatch,
                    fill_alpha=0.9, line_color=NEUTRAL_COLOR, line_width=0.6,
                    legend_label="feasible", name="swarm_legend:feasible")
        fig.scatter(
            "ks", "cs", source=sources["best"], marker="star", size=24, fill_color=MARK_COLOR,
            fill_alpha=0.35, line_color=MARK_COLOR, line_width=2.5, legend_label="global best",
        )
        fig.add_tools(
            HoverTool(
                tooltips=[
                    ("k_s", "@ks{0,0.0} kN/m"),
                    ("c_s", "@cs{0,0.00} kN·s/m"),
                    ("k_t", "@kt{0,0} kN/m"),
                    ("objective", "@value{0.000}"),
                ]
            )
        )
        fig.add_layout(
            ColorBar(color_mapper=mapper, title="k_t (kN/m)", width=10, label_standoff=6),
            "right",
        )
        legend = fig.legend[0]
        legend.orientation = "horizontal"
        legend.location = "center"
        fig.add_layout(legend, "below")
        swarm = cls(fig, sources, mapper)
        swarm.set_bounds(problem)
        return swarm

    def set_algorithm(self, algorithm: str) -> None:
        """Title the plot for the run's algorithm: a PSO's swarm, a GA's or DE's population."""
        what = "Population" if algorithm in ("ga", "de") else "Swarm"
        self.figure.title.text = f"{what} in the k_s-c_s plane (colour: k_t)"

    def set_bounds(self, problem) -> None:
        """Axes and colour scale spanning the problem's bounds (kN/m, kN s/m)."""
        ks_lo, ks_hi = (value * KN_PER_N for value in problem.ks_bounds)
        cs_lo, cs_hi = (value * KN_PER_N for value in problem.cs_bounds)
        kt_lo, kt_hi = (value * KN_PER_N for value in problem.kt_bounds)
        for axis, (low, high), fig_range in (
            (self.figure.xaxis, (ks_lo, ks_hi), self.figure.x_range),
            (self.figure.yaxis, (cs_lo, cs_hi), self.figure.y_range),
        ):
            if low < high:
                start, end = log_axis_range(low, high)
                fig_range.update(start=start, end=end)
                _set_fixed_ticks(axis, log_ticks(start, end))
        if kt_lo < kt_hi:
            self.color_mapper.update(low=kt_lo, high=kt_hi)

    def clear(self) -> None:
        for source in self.sources.values():
            source.data = {"ks": [], "cs": [], "kt": [], "value": []}

    def show(self, progress, objective: str) -> None:
        for kind, data in swarm_columns(progress, objective).items():
            self.sources[kind].data = data
