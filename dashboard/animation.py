"""Animated quarter-car schematic that runs in the browser (no server needed to play it).

All frames are precomputed in Python and shipped in two ``ColumnDataSource``s: ``frames``
(one row per frame: time and the displacements) and ``coords`` (every frame's glyph
coordinates in one flat float32 array, i.e. one binary buffer). A ``CustomJS`` callback on a
``pn.widgets.Player`` copies frame ``i`` into the glyph sources, so the animation plays in a
live session and in an exported static HTML file alike.

Schematic: the road profile under the tyre (scrolling past at the vehicle speed, true
horizontal scale in m), the tyre spring k_t, the wheel m_w, the suspension spring k_s and
damper c_s, the body m_b. Vertical displacements are drawn ``exaggeration`` times larger than
they are (stated in the figure title); the rest geometry is schematic, not to scale.

Public API (signatures kept stable for the export helper)::

    quarter_car_animation(response, n_frames=150, *, speed=..., exaggeration=3.0,
                          cursors=()) -> pn.Column            (figure + player)
    build_quarter_car_animation(...same...) -> QuarterCarAnimation   (update/link in place)
    animation_frames(response, n_frames=150, *, speed=..., exaggeration=3.0) -> dict
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import panel as pn
from bokeh.models import ColumnDataSource, Label, Span
from bokeh.plotting import figure

from model.road import Bump

from .bokeh_speed import drop_spare_glyphs
from .theme import NEUTRAL_COLOR, SCHEMATIC_COLORS

DEFAULT_SPEED = float(Bump.param.speed.default)
"""The paper's bump speed (3.08 km/h) in m/s, the default road scrolling speed."""

DEFAULT_FRAMES = 150
DEFAULT_EXAGGERATION = 3.0

# Rest geometry of the schematic (schematic units; the road surface at rest is y = 0).
GROUND_LEVEL = -0.28
TYRE_SPRING_LENGTH = 0.32
WHEEL_WIDTH, WHEEL_HEIGHT = 0.55, 0.22
SUSPENSION_LENGTH = 0.46
BODY_WIDTH, BODY_HEIGHT = 1.25, 0.38
WHEEL_CENTER_REST = TYRE_SPRING_LENGTH + WHEEL_HEIGHT / 2
WHEEL_TOP_REST = TYRE_SPRING_LENGTH + WHEEL_HEIGHT
BODY_BOTTOM_REST = WHEEL_TOP_REST + SUSPENSION_LENGTH
BODY_CENTER_REST = BODY_BOTTOM_REST + BODY_HEIGHT / 2
SPRING_X, DAMPER_X = -0.24, 0.24
ROAD_HALF_WINDOW = 1.6  # m of road shown either side of the tyre
ROAD_POINTS = 161
X_RANGE = (-ROAD_HALF_WINDOW, ROAD_HALF_WINDOW)
Y_RANGE = (GROUND_LEVEL, BODY_BOTTOM_REST + BODY_HEIGHT + 0.42)

MOVING_PARTS = ("road", "tyre", "wheel", "spring", "damper", "body", "labels")
"""Glyph sources that move; each has fixed ``x`` and per-frame ``y`` (``<part>_y``)."""

# Copy frame i's y-coordinates into every moving glyph source (in place, no server round
# trip), update the time label, and (in CURSOR_JS) move the time cursors of the time plots.
FRAME_JS = """
const frame_count = frames.data["t"].length;
const i = Math.max(0, Math.min(frame_count - 1, Math.round(cb_obj.value)));
const y = coords.data["y"];
const stride = y.length / frame_count;
const parts = [road, tyre, wheel, spring, damper, body, labels];
for (let k = 0; k < parts.length; k++) {
    const start = i * stride + offsets[k];
    parts[k].data["y"] = y.slice(start, start + lengths[k]);
    parts[k].change.emit();
}
time_label.text = "t = " + frames.data["t"][i].toFixed(2) + " s";
"""

CURSOR_JS = """
const frame_count = frames.data["t"].length;
const i = Math.max(0, Math.min(frame_count - 1, Math.round(cb_obj.value)));
for (const cursor of cursors) { cursor.location = frames.data["t"][i]; }
"""


def _zigzag(coils: int = 6, amplitude: float = 0.07, lead: float = 0.12):
    """x offsets and fractions along the length of a zig-zag spring."""
    n_points = 2 * coils + 1
    fractions = np.concatenate([[0.0], np.linspace(lead, 1.0 - lead, n_points), [1.0]])
    offsets = np.zeros_like(fractions)
    offsets[2:-2] = amplitude * np.where(np.arange(n_points - 2) % 2 == 0, 1.0, -1.0)
    return offsets, fractions


_SPRING_OFFSETS, _SPRING_FRACTIONS = _zigzag(coils=6, amplitude=0.08)
_TYRE_OFFSETS, _TYRE_FRACTIONS = _zigzag(coils=4, amplitude=0.06, lead=0.15)

_DAMPER_CYLINDER_GAP = 0.04  # stem between the wheel top and the cylinder bottom
_DAMPER_CYLINDER_HEIGHT = 0.26
_DAMPER_HALF_WIDTH = 0.06
_DAMPER_ROD_LENGTH = 0.30  # body bottom to piston at rest: piston mid-cylinder
_NAN = np.nan

_DAMPER_X = DAMPER_X + np.array([
    0.0, 0.0, _NAN,  # stem
    -_DAMPER_HALF_WIDTH, -_DAMPER_HALF_WIDTH, _DAMPER_HALF_WIDTH, _DAMPER_HALF_WIDTH, _NAN,
    0.0, 0.0, _NAN,  # rod
    -0.8 * _DAMPER_HALF_WIDTH, 0.8 * _DAMPER_HALF_WIDTH,  # piston
])

_LABEL_X = np.array([0.0, 0.0, SPRING_X - 0.2, DAMPER_X + 0.19, 0.16])
_LABEL_TEXT = ["body m_b", "m_w", "k_s", "c_s", "k_t"]
_LABEL_COLOR = ["#ffffff", "#ffffff", SCHEMATIC_COLORS["spring"], SCHEMATIC_COLORS["damper"],
                NEUTRAL_COLOR]
"""White on the body and the wheel; beside a part, the part's colour (``dashboard.theme``:
legible on every mode's background)."""


def _rectangle(center_x: float, width: float) -> np.ndarray:
    return center_x + np.array([-1.0, 1.0, 1.0, -1.0]) * width / 2


def _rectangle_y(center_y: np.ndarray, height: float) -> np.ndarray:
    """(n, 4) y corners of rectangles centred at ``center_y`` (matches :func:`_rectangle`)."""
    return center_y[:, None] + np.array([-1.0, -1.0, 1.0, 1.0]) * height / 2


def _between(y0: np.ndarray, y1: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    return y0[:, None] + (y1 - y0)[:, None] * fractions[None, :]


def _frame_times(response, n_frames: int) -> np.ndarray:
    t = np.asarray(response.t, dtype=float)
    return np.linspace(t[0], t[-1], int(n_frames))


def animation_frames(
    response,
    n_frames: int = DEFAULT_FRAMES,
    *,
    speed: float = DEFAULT_SPEED,
    exaggeration: float = DEFAULT_EXAGGERATION,
) -> dict[str, object]:
    """Per-frame data of the schematic for a ``TimeResponse``.

    Returns columns ``t`` (s), ``xr``, ``xb``, ``xw`` (m, interpolated from the response at
    ``n_frames`` equally spaced times) and, for each part in :data:`MOVING_PARTS`,
    ``<part>_y``: one array of schematic y-coordinates per frame. The body's centre is at
    ``BODY_CENTER_REST + exaggeration * xb``, the wheel's at
    ``WHEEL_CENTER_REST + exaggeration * xw``; the road under the tyre is
    ``exaggeration * xr``, and ``speed`` (m/s) scrolls the road profile past the tyre.
    """
    if n_frames < 2:
        raise ValueError(f"an animation needs at least 2 frames, not {n_frames}")
    if not speed > 0:
        raise ValueError(f"speed must be positive (m/s), not {speed!r}")
    t = np.asarray(response.t, dtype=float)
    road = np.asarray(response.road, dtype=float)
    times = _frame_times(response, n_frames)
    xb = np.interp(times, t, np.asarray(response.xb, dtype=float))
    xw = np.interp(times, t, np.asarray(response.xw, dtype=float))
    xr = np.interp(times, t, road)
    e = float(exaggeration)

    # The tyre is at x = 0; road point x passes under it at time t + x / V.
    road_x = np.linspace(-ROAD_HALF_WINDOW, ROAD_HALF_WINDOW, ROAD_POINTS)
    road_times = times[:, None] + road_x[None, :] / speed
    road_y = e * np.interp(road_times, t, road, left=road[0], right=road[-1])

    wheel_center = WHEEL_CENTER_REST + e * xw
    wheel_bottom = wheel_center - WHEEL_HEIGHT / 2
    wheel_top = wheel_center + WHEEL_HEIGHT / 2
    body_center = BODY_CENTER_REST + e * xb
    body_bottom = body_center - BODY_HEIGHT / 2
    contact = e * xr

    cylinder_bottom = wheel_top + _DAMPER_CYLINDER_GAP
    cylinder_top = cylinder_bottom + _DAMPER_CYLINDER_HEIGHT
    piston = body_bottom - _DAMPER_ROD_LENGTH
    nan = np.full_like(times, np.nan)
    damper_y = np.column_stack([
        wheel_top, cylinder_bottom, nan,
        cylinder_top, cylinder_bottom, cylinder_bottom, cylinder_top, nan,
        body_bottom, piston, nan,
        piston, piston,
    ])
    labels_y = np.column_stack([
        body_center, wheel_center, (wheel_top + body_bottom) / 2,
        (cylinder_bottom + cylinder_top) / 2, (contact + wheel_bottom) / 2,
    ])
    per_frame = {
        "road_y": road_y,
        "tyre_y": _between(contact, wheel_bottom, _TYRE_FRACTIONS),
        "wheel_y": _rectangle_y(wheel_center, WHEEL_HEIGHT),
        "spring_y": _between(wheel_top, body_bottom, _SPRING_FRACTIONS),
        "damper_y": damper_y,
        "body_y": _rectangle_y(body_center, BODY_HEIGHT),
        "labels_y": labels_y,
    }
    frames: dict[str, object] = {"t": times, "xr": xr, "xb": xb, "xw": xw}
    frames.update({key: list(value) for key, value in per_frame.items()})
    return frames


def _fixed_x() -> dict[str, np.ndarray]:
    return {
        "road": np.linspace(-ROAD_HALF_WINDOW, ROAD_HALF_WINDOW, ROAD_POINTS),
        "tyre": 0.0 + _TYRE_OFFSETS,
        "wheel": _rectangle(0.0, WHEEL_WIDTH),
        "spring": SPRING_X + _SPRING_OFFSETS,
        "damper": _DAMPER_X,
        "body": _rectangle(0.0, BODY_WIDTH),
        "labels": _LABEL_X,
    }


def part_layout() -> tuple[list[int], list[int]]:
    """Offsets and lengths of each moving part's y-coordinates within one packed frame."""
    lengths = [len(_fixed_x()[part]) for part in MOVING_PARTS]
    offsets = [int(v) for v in np.concatenate([[0], np.cumsum(lengths)[:-1]])]
    return offsets, lengths


def pack_coordinates(frames: dict) -> np.ndarray:
    """Every frame's y-coordinates of every moving part, concatenated (float32, 1-D).

    Frame ``i`` occupies ``[i * stride, (i + 1) * stride)``, parts in
    :data:`MOVING_PARTS` order at :func:`part_layout`'s offsets.
    """
    blocks = [np.asarray(frames[f"{part}_y"], dtype=np.float32) for part in MOVING_PARTS]
    return np.concatenate(blocks, axis=1).ravel()


def _frame_table(frames: dict) -> dict:
    return {key: np.asarray(frames[key], dtype=float) for key in ("t", "xr", "xb", "xw")}


def _frame_data(frames: dict, part: str, x: np.ndarray, index: int) -> dict:
    data = {"x": x, "y": np.asarray(frames[f"{part}_y"][index])}
    if part == "road":
        data["y1"] = np.full_like(x, GROUND_LEVEL)
    if part == "labels":
        data["text"] = list(_LABEL_TEXT)
        data["color"] = list(_LABEL_COLOR)
    return data


@dataclass(eq=False)
class QuarterCarAnimation:
    """The schematic figure, its player and the data behind them.

    ``frame_data`` is :func:`animation_frames`' output; the browser gets it as ``frames``
    (t, xr, xb, xw per frame) and ``coords`` (:func:`pack_coordinates`); ``sources[part]``
    hold the currently shown coordinates of each moving part; ``player`` drives them
    client-side.
    """

    figure: figure
    player: pn.widgets.Player
    frames: ColumnDataSource
    coords: ColumnDataSource
    frame_data: dict
    sources: dict[str, ColumnDataSource]
    time_label: Label
    speed: float
    exaggeration: float

    @property
    def n_frames(self) -> int:
        return len(self.frames.data["t"])

    def frame_index(self, value: int | None = None) -> int:
        """The frame shown for player value ``value`` (default: the player's value)."""
        value = self.player.value if value is None else value
        return int(min(max(value, 0), self.n_frames - 1))

    def update(self, response, speed: float | None = None) -> None:
        """Replace the frames by those of ``response``, keeping the player's position."""
        if speed is not None:
            self.speed = float(speed)
        self.frame_data = animation_frames(
            response, self.n_frames, speed=self.speed, exaggeration=self.exaggeration
        )
        self.frames.data = _frame_table(self.frame_data)
        self.coords.data = {"y": pack_coordinates(self.frame_data)}
        self.show_frame(self.frame_index())

    def show_frame(self, index: int) -> None:
        """Set the glyph sources to frame ``index`` from Python (the browser does it on play)."""
        frames = self.frame_data
        fixed = _fixed_x()
        for part, source in self.sources.items():
            source.data = _frame_data(frames, part, fixed[part], index)
        self.time_label.text = f"t = {frames['t'][index]:.2f} s"

    def link_cursors(self, cursors: Sequence[Span]) -> None:
        """Move ``cursors`` (vertical ``Span``s on time plots) with the player, client-side."""
        cursors = list(cursors)
        if cursors:
            self.player.jscallback(args={"frames": self.frames, "cursors": cursors},
                                   value=CURSOR_JS)

    @property
    def layout(self) -> pn.Column:
        """Figure above its player."""
        return pn.Column(
            pn.pane.Bokeh(self.figure, sizing_mode="fixed"),
            self.player,
            width=390,
        )


def _schematic_figure(sources: dict[str, ColumnDataSource], exaggeration: float):
    fig = figure(
        title=f"Quarter car (vertical motion ×{exaggeration:g})",
        width=380,
        height=450,
        x_range=X_RANGE,
        y_range=Y_RANGE,
        tools="",
        toolbar_location=None,
        name="quarter_car_figure",
    )
    fig.axis.visible = False
    fig.grid.visible = False
    fig.outline_line_color = None
    # colours from dashboard.theme, legible on every mode; text sizes from the document's
    # theme (title, labels), so large type enlarges them
    road = sources["road"]
    lean = drop_spare_glyphs  # nothing here is selected or muted
    lean(fig.varea(x="x", y1="y1", y2="y", source=road, fill_color=NEUTRAL_COLOR,
                   fill_alpha=0.35, name="ground"))
    lean(fig.line("x", "y", source=road, line_color=NEUTRAL_COLOR, line_width=2.5,
                  name="road_line"))
    for level in (WHEEL_CENTER_REST, BODY_CENTER_REST):
        fig.add_layout(Span(location=level, dimension="width", line_dash="dotted",
                            line_color=NEUTRAL_COLOR, line_width=1, name="rest_level"))
    lean(fig.line("x", "y", source=sources["tyre"], line_color=NEUTRAL_COLOR, line_width=2,
                  name="tyre_spring"))
    wheel = SCHEMATIC_COLORS["wheel"]
    lean(fig.patch("x", "y", source=sources["wheel"], fill_color=wheel, line_color=wheel,
                   name="wheel"))
    lean(fig.line("x", "y", source=sources["spring"], line_color=SCHEMATIC_COLORS["spring"],
                  line_width=2.5, name="suspension_spring"))
    lean(fig.line("x", "y", source=sources["damper"], line_color=SCHEMATIC_COLORS["damper"],
                  line_width=3, name="damper"))
    body = SCHEMATIC_COLORS["body"]
    lean(fig.patch("x", "y", source=sources["body"], fill_color=body, line_color=body,
                   line_width=1.5, name="body"))
    lean(fig.text("x", "y", text="text", source=sources["labels"], text_align="center",
                  text_baseline="middle", text_color="color", text_font_style="bold",
                  name="part_labels"))
    return fig


def build_quarter_car_animation(
    response,
    n_frames: int = DEFAULT_FRAMES,
    *,
    speed: float = DEFAULT_SPEED,
    exaggeration: float = DEFAULT_EXAGGERATION,
    cursors: Sequence[Span] = (),
    interval_ms: int | None = None,
) -> QuarterCarAnimation:
    """The animation of ``response`` (a ``TimeResponse``) as an updatable object.

    ``interval_ms`` between frames defaults to real time; ``cursors`` are moved with the
    player (client-side). See :func:`animation_frames` for ``speed`` and ``exaggeration``.
    """
    frames_data = animation_frames(response, n_frames, speed=speed, exaggeration=exaggeration)
    frames = ColumnDataSource(_frame_table(frames_data), name="quarter_car:frames")
    coords = ColumnDataSource({"y": pack_coordinates(frames_data)}, name="quarter_car:coords")
    offsets, lengths = part_layout()
    fixed = _fixed_x()
    sources = {
        part: ColumnDataSource(_frame_data(frames_data, part, fixed[part], 0),
                               name=f"quarter_car:{part}")
        for part in MOVING_PARTS
    }
    fig = _schematic_figure(sources, exaggeration)
    # text colour and size: the document's theme (dashboard.theme)
    time_label = Label(x=10, y=10, x_units="screen", y_units="screen", text="t = 0.00 s",
                       name="quarter_car:time")
    fig.add_layout(time_label)
    fig.add_layout(Label(x=370, y=10, x_units="screen", y_units="screen", text_align="right",
                         text="road passes at the vehicle speed →",
                         name="quarter_car:road_note"))
    times = frames_data["t"]
    if interval_ms is None:
        interval_ms = max(15, int(round(1000 * (times[-1] - times[0]) / (len(times) - 1))))
    player = pn.widgets.Player(
        label="Animation time",
        start=0,
        end=len(times) - 1,
        value=0,
        step=1,
        interval=int(interval_ms),
        loop_policy="once",
        show_loop_controls=False,
        width=360,
        height=60,
        scale_buttons=0.8,
        margin=(0, 10),
        visible_buttons=["slower", "first", "previous", "pause", "play", "next", "last",
                         "faster"],
    )
    player.jscallback(
        args={"frames": frames, "coords": coords, "offsets": offsets, "lengths": lengths,
              "time_label": time_label, **sources},
        value=FRAME_JS,
    )
    animation = QuarterCarAnimation(
        figure=fig, player=player, frames=frames, coords=coords, frame_data=frames_data,
        sources=sources, time_label=time_label,
        speed=float(speed), exaggeration=float(exaggeration),
    )
    animation.link_cursors(cursors)
    return animation


def quarter_car_animation(
    response,
    n_frames: int = DEFAULT_FRAMES,
    *,
    speed: float = DEFAULT_SPEED,
    exaggeration: float = DEFAULT_EXAGGERATION,
    cursors: Sequence[Span] = (),
) -> pn.Column:
    """Figure + player for ``response`` (a ``TimeResponse``); plays without a server."""
    return build_quarter_car_animation(
        response, n_frames, speed=speed, exaggeration=exaggeration, cursors=cursors
    ).layout
