"""Replay of a finished run's swarm (or population) that plays in the browser.

After a run, the page gets the run's kept snapshots (``result.history["snapshots"]``: the
positions, values and feasibility of every member, and the best design so far) once, as two
``ColumnDataSource``\\ s: ``replay:frames`` (one row per kept iteration: its number, where its
members start in ``replay:members`` and how many there are, the best design so far) and
``replay:members`` (every kept member, flat, in display units). Bokeh ``CustomJS`` callbacks
on the player's widgets copy iteration ``i`` into the swarm figure's own sources
(``swarm:feasible``, ``swarm:infeasible``, ``swarm:best``), draw the trail of the previous
kept iterations, faded, and move the convergence plot's cursor (a ``Span``) to the iteration.
A JavaScript ``setTimeout`` chain started and stopped by the Play button advances the
replay at the chosen speed in iterations per second (the wait before a kept iteration is its
distance from the previous one divided by the speed). Every replayed model is marked
``syncable=False``: no frame goes back to the server, so the replay is smooth on a loaded
server and plays the same in the offline snapshot (:mod:`dashboard.export` builds it with
this class).

While a run is live the swarm view shows the run as it goes (:mod:`dashboard.optimisation`);
emptying ``replay:frames`` (:meth:`SwarmReplay.clear`) stops the replay in the browser,
clears the trail and hides the cursor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import panel as pn
from bokeh.models import (
    Button,
    Column,
    ColumnDataSource,
    CustomJS,
    CustomJSTickFormatter,
    Div,
    Row,
    Slider,
    Span,
    Spinner,
)
from bokeh.palettes import Viridis256

from dashboard.optimisation_plots import (
    KN_PER_N,
    OBJECTIVE_AXES,
    OBJECTIVE_DIGITS,
    ConvergenceFigure,
    SwarmFigure,
)
from dashboard.runner import RunUpdate
from model.optimise.run import SNAPSHOT_BUDGET

REPLAY_MEMBER_BUDGET = 100_000
"""Most members sent to the page for a replay (17 B each in the browser, so about 1.7 MB).
A run that kept more is replayed from every k-th kept iteration (the first and the last
always), with the smallest k that fits; the caption says so."""

DEFAULT_SPEED = 5
"""Iterations per second at first: the first 50 iterations take 10 s."""

MAX_SPEED = 60
DEFAULT_TRAIL = 3
MAX_TRAIL = 10
TRAIL_ALPHA = 0.45
"""Opacity of the newest trail; older kept iterations fade linearly towards 0."""

PLAY_LABEL, PAUSE_LABEL = "▶ Play", "❚❚ Pause"

MEMBER_COLUMNS = ("ks", "cs", "kt", "value")
"""Display units: k_s, k_t in kN/m, c_s in kN s/m, the objective in its display unit."""

EMPTY_FRAMES = {"iteration": [], "start": [], "count": [], "n_feasible": [], "best_ks": [],
                "best_cs": [], "best_kt": [], "best_value": []}
EMPTY_MEMBERS = {"ks": [], "cs": [], "kt": [], "value": [], "feasible": []}
EMPTY_TRAIL = {"ks": [], "cs": [], "kt": [], "value": [], "alpha": []}


def step_word(algorithm: str) -> str:
    """One step of ``algorithm``: a swarm's iteration, a GA's or DE's generation."""
    return "generation" if algorithm in ("ga", "de") else "iteration"


# --------------------------------------------------------------------------- the data
def result_objective(result, default: str) -> str:
    """The objective ``result`` minimised (from its settings), else ``default``."""
    problem = (result.settings or {}).get("problem")
    objective = problem.get("objective") if isinstance(problem, dict) else None
    return objective if objective in OBJECTIVE_AXES else default


@dataclass(frozen=True)
class ReplayData:
    """A run's kept snapshots laid out for the browser.

    ``frames`` has one row per replayed snapshot: ``iteration``, ``start`` and ``count`` (its
    members' rows in ``members``), ``n_feasible``, and ``best_ks``, ``best_cs``, ``best_kt``
    (display units) and ``best_value`` (the objective's display unit) of the best design so
    far (NaN for results saved before it was recorded). ``members`` holds ``ks``, ``cs``,
    ``kt``, ``value`` (float32, display units) and ``feasible`` (uint8) of every member of
    every replayed snapshot, snapshot after snapshot. ``stride`` is the run's final
    ``snapshot_stride``, ``kept`` the number of snapshots the run kept and ``every`` the
    page's further thinning (1: every kept snapshot is replayed).
    """

    frames: dict[str, np.ndarray]
    members: dict[str, np.ndarray]
    stride: int
    kept: int
    every: int
    algorithm: str
    iterations: int
    unit: str

    @property
    def n_frames(self) -> int:
        return len(self.frames["iteration"])


def replayed_indices(sizes: list[int], budget: int = REPLAY_MEMBER_BUDGET) -> tuple[list, int]:
    """Which kept snapshots (by index) the page replays, and the thinning factor k.

    Every k-th snapshot from the first, and the last, for the smallest k >= 1 whose
    members fit in ``budget`` (the first and the last always).
    """
    n = len(sizes)
    for every in range(1, max(n, 1) + 1):
        indices = list(range(0, n, every))
        if n and indices[-1] != n - 1:
            indices.append(n - 1)
        if sum(sizes[i] for i in indices) <= budget or len(indices) <= 2:
            return indices, every
    return list(range(n)), 1  # pragma: no cover - the loop always returns


def replay_data(result, objective: str, budget: int = REPLAY_MEMBER_BUDGET) -> ReplayData:
    """The replay of ``result`` (an ``OptimizationResult``) for ``objective``'s display unit."""
    _quantity, unit, scale = OBJECTIVE_AXES[objective]
    snapshots = list(result.history.get("snapshots", []))
    names = list(result.names)
    columns = {name: names.index(name) for name in ("kt", "ks", "cs")}
    indices, every = replayed_indices([len(s["values"]) for s in snapshots], budget)
    frames = {key: [] for key in EMPTY_FRAMES}
    parts: dict[str, list] = {key: [] for key in EMPTY_MEMBERS}
    start = 0
    for index in indices:
        snapshot = snapshots[index]
        positions = np.asarray(snapshot["positions"], dtype=float).reshape(-1, len(names))
        feasible = np.asarray(snapshot["feasible"], dtype=bool)
        count = positions.shape[0]
        for name in ("ks", "cs", "kt"):
            parts[name].append(positions[:, columns[name]] * KN_PER_N)
        parts["value"].append(np.asarray(snapshot["values"], dtype=float) * scale)
        parts["feasible"].append(feasible)
        best_x = snapshot.get("best_x")
        best = (np.asarray(best_x, dtype=float) if best_x is not None
                else np.full(len(names), math.nan))
        frames["iteration"].append(int(snapshot["iteration"]))
        frames["start"].append(start)
        frames["count"].append(count)
        frames["n_feasible"].append(int(feasible.sum()))
        for name in ("ks", "cs", "kt"):
            frames[f"best_{name}"].append(best[columns[name]] * KN_PER_N)
        frames["best_value"].append(float(snapshot.get("best_fun", math.nan)) * scale)
        start += count

    def joined(key: str, dtype) -> np.ndarray:
        return (np.concatenate(parts[key]).astype(dtype) if parts[key]
                else np.zeros(0, dtype=dtype))

    members = {key: joined(key, np.float32) for key in MEMBER_COLUMNS}
    members["feasible"] = joined("feasible", np.uint8)
    frame_arrays = {key: np.asarray(values, dtype=np.int32 if key in
                                    ("iteration", "start", "count", "n_feasible") else float)
                    for key, values in frames.items()}
    return ReplayData(
        frames=frame_arrays, members=members,
        stride=int(result.history.get("snapshot_stride", 1)), kept=len(snapshots),
        every=every, algorithm=result.algorithm, iterations=int(result.iterations), unit=unit,
    )


def frame_columns(data: ReplayData, index: int, trail: int = DEFAULT_TRAIL) -> dict[str, dict]:
    """What frame ``index`` shows: the swarm sources' data and the trail's (as FRAME_JS).

    ``feasible``/``infeasible``/``best`` have ``ks``, ``cs``, ``kt``, ``value``; ``trail``
    also ``alpha``: the members of the ``trail`` previous replayed snapshots, the newest at
    ``TRAIL_ALPHA``, each older one fainter by ``TRAIL_ALPHA / trail``.
    """
    frames, members = data.frames, data.members
    index = int(min(max(index, 0), data.n_frames - 1))
    rows = slice(frames["start"][index], frames["start"][index] + frames["count"][index])
    feasible = members["feasible"][rows].astype(bool)
    out = {}
    for kind, mask in (("feasible", feasible), ("infeasible", ~feasible)):
        out[kind] = {key: members[key][rows][mask] for key in MEMBER_COLUMNS}
    out["best"] = {key: [frames[f"best_{key}"][index]] for key in MEMBER_COLUMNS}
    trail_parts: dict[str, list] = {key: [] for key in EMPTY_TRAIL}
    for k in range(1, trail + 1):
        if index - k < 0:
            break
        start, count = frames["start"][index - k], frames["count"][index - k]
        for key in MEMBER_COLUMNS:
            trail_parts[key].append(members[key][start:start + count])
        trail_parts["alpha"].append(np.full(count, TRAIL_ALPHA * (1 - (k - 1) / trail)))
    out["trail"] = {key: (np.concatenate(values) if values else np.zeros(0))
                    for key, values in trail_parts.items()}
    return out


def _early_run(data: ReplayData) -> int:
    """The last iteration of the unbroken run 0, 1, 2, ... at the start of the replayed
    iterations (0 if the second one is not 1, or when the page thinned the replay)."""
    iterations = np.asarray(data.frames["iteration"])
    if data.every != 1 or iterations.size < 2:
        return 0
    gaps = np.flatnonzero(np.diff(iterations) != 1)
    return int(iterations[gaps[0]] if gaps.size else iterations[-1])


def thinning_caption(data: ReplayData) -> str:
    """The replay's caption: what was kept, by which rule, and how to replay it."""
    word = step_word(data.algorithm)
    early = _early_run(data)
    if data.stride > 1 and 0 < early < data.iterations:
        kept = (f"every {word} from 0 to {early:,}, then every {data.stride:,} {word}s and "
                f"the last ({data.iterations:,})")
    elif data.stride > 1:
        kept = f"{word} 0, every {data.stride:,} {word}s and the last ({data.iterations:,})"
    else:
        kept = f"every {word} from 0 to {data.iterations:,}"
    text = (
        f"**Replay** of the run's {data.kept:,} kept {word}s ({kept}). A run keeps a "
        f"snapshot of each of its first *Early snapshots* {word}s, then one every *History "
        f"stride* {word}s (Advanced settings), until its snapshots "
        f"would hold more than {SNAPSHOT_BUDGET:,} members; then it drops every other "
        "snapshot and doubles the stride."
    )
    if data.every > 1:
        text += (f" To keep the page under {REPLAY_MEMBER_BUDGET:,} members, one kept {word} "
                 f"in {data.every} is replayed here ({data.n_frames:,} in all).")
    return text + (
        f" Speed in {word}s per second; the trail shows the members of the previous kept "
        f"{word}s, fading; the convergence plot's dotted line marks the replayed {word}."
    )


# --------------------------------------------------------------------------- the view
# Shared by every callback: render(i) shows replayed frame i. Numbers are in display units
# already; `word` and `unit` are the labels, `digits` the objective's decimals.
RENDER_JS = """
function stop() {
    if (slider._replay_timer != null) { clearTimeout(slider._replay_timer); }
    slider._replay_timer = null;
    play.label = play_label;
}
function render(index) {
    const f = frames.data, m = members.data;
    const n = f.iteration.length;
    if (n == 0) { return; }
    const i = Math.max(0, Math.min(n - 1, Math.round(index)));
    const cols = ["ks", "cs", "kt", "value"];
    const shown = {1: {}, 0: {}};
    for (const c of cols) { shown[1][c] = []; shown[0][c] = []; }
    const start = f.start[i], end = f.start[i] + f.count[i];
    for (let j = start; j < end; j++) {
        const target = shown[m.feasible[j] ? 1 : 0];
        for (const c of cols) { target[c].push(m[c][j]); }
    }
    feasible.data = shown[1];
    infeasible.data = shown[0];
    best.data = {ks: [f.best_ks[i]], cs: [f.best_cs[i]], kt: [f.best_kt[i]],
                 value: [f.best_value[i]]};
    const length = Math.max(0, Math.round(trail_length.value || 0));
    const t = {ks: [], cs: [], kt: [], value: [], alpha: []};
    for (let k = 1; k <= length && i - k >= 0; k++) {
        const alpha = trail_alpha * (1 - (k - 1) / length);
        const s = f.start[i - k], e = f.start[i - k] + f.count[i - k];
        for (let j = s; j < e; j++) {
            for (const c of cols) { t[c].push(m[c][j]); }
            t.alpha.push(alpha);
        }
    }
    trail.data = t;
    const iteration = f.iteration[i];
    cursor.location = iteration;
    cursor.visible = iteration >= 1;
    const value = f.best_value[i];
    const best_text = Number.isFinite(value) ? value.toFixed(digits) + " " + unit : "n/a";
    status.text = word_title + " " + iteration.toLocaleString("en-US") + " of "
        + last_iteration().toLocaleString("en-US") + " · best so far " + best_text + " · "
        + f.n_feasible[i].toLocaleString("en-US") + " of "
        + f.count[i].toLocaleString("en-US") + " feasible";
}
function last_iteration() {
    const it = frames.data.iteration;
    return it.length ? it[it.length - 1] : 0;
}
"""

FIND_VIEW_JS = """
function find_view(model) {
    const index = window.Bokeh ? Bokeh.index : null;
    if (index == null) { return null; }
    if (typeof index.find_one === "function") { return index.find_one(model); }
    for (const root of Object.values(index)) {
        const view = root && root.owner && root.owner.find_one ? root.owner.find_one(model) : null;
        if (view) { return view; }
    }
    return null;
}
"""
"""``find_view(model)``: the model's view on the page (BokehJS keeps them in ``Bokeh.index``),
or null before it is drawn. Shared by the callbacks below that name what Bokeh leaves unnamed."""

# The scrubber's value shows the kept iteration's number, not its index. Bokeh's slider
# handle has no accessible name: once the slider has drawn its title (this formatter runs
# then), the handle gets the title as its aria-label and the iteration as its value text.
SLIDER_FORMAT_JS = FIND_VIEW_JS + """
const it = frames.data.iteration;
const i = Math.max(0, Math.min(it.length - 1, Math.round(tick)));
const text = it.length ? String(it[i]) : String(Math.round(tick));
setTimeout(() => {
    const view = find_view(slider);
    const handle = view && view.shadow_el ? view.shadow_el.querySelector(".noUi-handle") : null;
    if (handle) {
        handle.setAttribute("aria-label", slider.title);
        handle.setAttribute("aria-valuetext", slider.title.replace("Replayed ", "") + " " + text);
    }
}, 0);
return text;
"""

# Bokeh's spinner draws its up and down buttons with no text: once the spinner shows its
# value (this formatter runs then) or its title changes, the buttons get names from its title
# ("Increase Speed (iterations/s)"), so a screen reader says what they do; and its box gets a
# check of what is typed (a refusal in the status line names the spinner, the text, the range
# and the value kept).
NAME_SPIN_BUTTONS_JS = FIND_VIEW_JS + """
setTimeout(() => {
    const view = find_view(spinner);
    const root = view && view.shadow_el ? view.shadow_el : null;
    if (root == null) { return; }
    for (const [cls, verb] of [["bk-spin-btn-up", "Increase"], ["bk-spin-btn-down", "Decrease"]]) {
        const button = root.querySelector("." + cls);
        if (button) {
            button.setAttribute("aria-label", verb + " " + spinner.title);
            button.setAttribute("title", verb + " " + spinner.title);
        }
    }
    // A typed value must be a whole number in the spinner's range: Bokeh takes "abc" or an
    // empty box as no value (the replay then crawls) and leaves "1e30" shown but unused.
    const input = root.querySelector("input");
    if (input == null || input.__dashboard_guard === true) { return; }
    input.__dashboard_guard = true;
    let kept = spinner.value;
    let typed_text = null;  // what was typed: Bokeh may rewrite the box before "change"
    input.addEventListener("input", () => { typed_text = input.value; });
    input.addEventListener("change", () => {
        const text = (typed_text ?? input.value).trim();
        typed_text = null;
        const typed = text === "" ? NaN : Number(text);
        if (Number.isInteger(typed) && typed >= spinner.low && typed <= spinner.high) {
            kept = typed;
            if (spinner.value !== typed) { spinner.value = typed; }
            return;
        }
        spinner.value = kept;
        input.value = String(kept);
        if (status != null) {
            status.text = `${spinner.title}: "${text}" refused: a whole number from ` +
                `${spinner.low} to ${spinner.high}. Kept ${kept}.`;
        }
    });
}, 0);
"""

SPINNER_FORMAT_JS = NAME_SPIN_BUTTONS_JS + "return String(tick);"

SLIDER_JS = RENDER_JS + "render(cb_obj.value);"

STEP_JS = RENDER_JS + """
stop();
const n = frames.data.iteration.length;
const i = Math.max(0, Math.min(n - 1, Math.round(slider.value) + delta));
if (i != slider.value) { slider.value = i; } else { render(i); }
"""

PLAY_JS = RENDER_JS + """
if (slider._replay_timer != null) { stop(); return; }
const n = frames.data.iteration.length;
if (n < 2) { return; }
if (Math.round(slider.value) >= n - 1) { slider.value = 0; }
play.label = pause_label;
function tick() {
    const f = frames.data;
    const i = Math.round(slider.value);
    if (i >= f.iteration.length - 1) { stop(); return; }
    const gap = Math.max(1, f.iteration[i + 1] - f.iteration[i]);
    const speed = Math.max(1, Math.min(max_speed, speed_widget.value || 1));
    slider._replay_timer = setTimeout(() => { slider.value = i + 1; tick(); },
                                      1000 * gap / speed);
}
tick();
"""

FRAMES_JS = RENDER_JS + """
stop();
const n = frames.data.iteration.length;
if (n == 0) {
    trail.data = {ks: [], cs: [], kt: [], value: [], alpha: []};
    cursor.visible = false;
    return;
}
slider.end = Math.max(n - 1, 1);
if (slider.value != n - 1) { slider.value = n - 1; } else { render(n - 1); }
"""


@dataclass(eq=False)
class SwarmReplay:
    """The player under the convergence and swarm figures, and the data it replays.

    Build it on a :class:`ConvergenceFigure` and a :class:`SwarmFigure` (it adds the cursor
    and the trail to them); :meth:`show_result` fills both figures from a result and loads
    the replay, :meth:`load` loads it on figures that already show the run, :meth:`clear`
    hides it for a live run. ``layout`` is the player and its caption.
    """

    convergence: ConvergenceFigure
    swarm: SwarmFigure
    frames: ColumnDataSource
    members: ColumnDataSource
    trail: ColumnDataSource
    cursor: Span
    slider: Slider
    play: Button
    back: Button
    forward: Button
    speed: Spinner
    trail_length: Spinner
    status: Div
    controls: Column
    caption: pn.pane.Markdown
    layout: pn.Column
    """The player (buttons, scrubber, speed, trail), its status line and its caption."""
    data: ReplayData | None = None

    @classmethod
    def build(cls, convergence: ConvergenceFigure, swarm: SwarmFigure) -> SwarmReplay:
        frames = ColumnDataSource(dict(EMPTY_FRAMES), name="replay:frames")
        members = ColumnDataSource(dict(EMPTY_MEMBERS), name="replay:members")
        trail = ColumnDataSource(dict(EMPTY_TRAIL), name="replay:trail", syncable=False)
        # its colour: the theme's cursor colour (dashboard.theme.MODES), as the time cursors
        cursor = Span(location=1, dimension="height", line_width=2,
                      line_dash="dotted", visible=False, name="replay:cursor", syncable=False)
        convergence.figure.add_layout(cursor)
        renderer = swarm.figure.scatter(
            "ks", "cs", source=trail, marker="circle", size=6, line_alpha=0.0,
            fill_color={"field": "kt", "transform": swarm.color_mapper}, fill_alpha="alpha",
            name="replay:trail_glyph",
        )
        # its legend swatch: a one-colour stand-in (see SwarmFigure's legend)
        swarm.figure.scatter([math.nan], [math.nan], marker="circle", size=6, line_alpha=0.0,
                             fill_color=Viridis256[128], fill_alpha=TRAIL_ALPHA,
                             legend_label="trail (previous kept iterations)",
                             name="replay:trail_legend")
        others = [r for r in swarm.figure.renderers if r is not renderer]
        swarm.figure.renderers = [renderer, *others]  # the trail under the current members
        for source in swarm.sources.values():
            source.syncable = False  # the browser rewrites them 60 times a second at most
        formatter = CustomJSTickFormatter(args={"frames": frames}, code=SLIDER_FORMAT_JS)
        slider = Slider(title="Replayed iteration", start=0, end=1, value=1, step=1,
                        format=formatter, sizing_mode="stretch_width", min_width=200,
                        syncable=False, name="replay:slider")
        formatter.args = {"frames": frames, "slider": slider}
        play = Button(label=PLAY_LABEL, button_type="success", min_width=110, syncable=False,
                      name="replay:play")
        back = Button(label="◀ Step back", syncable=False, name="replay:back")
        forward = Button(label="Step forward ▶", syncable=False,
                         name="replay:forward")
        speed = Spinner(title="Speed (iterations/s)", low=1, high=MAX_SPEED, step=1,
                        value=DEFAULT_SPEED, min_width=150, syncable=False,
                        name="replay:speed")
        trail_length = Spinner(title="Trail (kept iterations)", low=0, high=MAX_TRAIL, step=1,
                               value=DEFAULT_TRAIL, min_width=150, syncable=False,
                               name="replay:trail_length")
        status = Div(text="", sizing_mode="stretch_width", syncable=False,
                     name="replay:status", styles={"font-variant-numeric": "tabular-nums"})
        for spinner in (speed, trail_length):
            spinner.format = CustomJSTickFormatter(args={"spinner": spinner, "status": status},
                                                   code=SPINNER_FORMAT_JS)
            spinner.js_on_change("title", CustomJS(args={"spinner": spinner, "status": status},
                                                   code=NAME_SPIN_BUTTONS_JS))
        # no fixed widths: the buttons and spinners fit their labels in any type size (fixed
        # ones overlapped in large type)
        buttons = Row(back, play, forward, speed, trail_length, sizing_mode="stretch_width",
                      styles={"flex-wrap": "wrap", "align-items": "flex-end"})
        controls = Column(buttons, slider, sizing_mode="stretch_width", visible=False,
                          name="replay:controls")
        caption = pn.pane.Markdown("", sizing_mode="stretch_width", visible=False,
                                   styles={"font-size": "0.9em"}, margin=(0, 10))
        # Panel owns the visibility of the models it wraps: the player's own Column (shown
        # only with a replay) sits inside a Row of the pane's.
        layout = pn.Column(
            pn.pane.Bokeh(Row(controls, sizing_mode="stretch_width"),
                          sizing_mode="stretch_width"),
            pn.pane.Bokeh(status, sizing_mode="stretch_width"),
            caption,
            sizing_mode="stretch_width",
        )
        replay = cls(convergence, swarm, frames, members, trail, cursor, slider, play, back,
                     forward, speed, trail_length, status, controls, caption, layout)
        replay._link()
        return replay

    def _link(self) -> None:
        args = {
            "frames": self.frames, "members": self.members, "trail": self.trail,
            "cursor": self.cursor, "slider": self.slider, "play": self.play,
            "speed_widget": self.speed, "trail_length": self.trail_length,
            "status": self.status, "trail_alpha": TRAIL_ALPHA, "max_speed": MAX_SPEED,
            "play_label": PLAY_LABEL, "pause_label": PAUSE_LABEL,
            **self.swarm.sources, **self._labels(None),
        }
        self._callbacks = {
            "slider": CustomJS(args=args, code=SLIDER_JS),
            "back": CustomJS(args={**args, "delta": -1}, code=STEP_JS),
            "forward": CustomJS(args={**args, "delta": 1}, code=STEP_JS),
            "play": CustomJS(args=args, code=PLAY_JS),
            "trail": CustomJS(args=args, code=RENDER_JS + "render(slider.value);"),
            "frames": CustomJS(args=args, code=FRAMES_JS),
        }
        self.slider.js_on_change("value", self._callbacks["slider"])
        self.back.js_on_click(self._callbacks["back"])
        self.forward.js_on_click(self._callbacks["forward"])
        self.play.js_on_click(self._callbacks["play"])
        self.trail_length.js_on_change("value", self._callbacks["trail"])
        self.frames.js_on_change("data", self._callbacks["frames"])

    @staticmethod
    def _labels(data: ReplayData | None) -> dict:
        word = step_word(data.algorithm) if data is not None else "iteration"
        unit = data.unit if data is not None else ""
        return {"word_title": word.capitalize(), "unit": unit,
                "digits": OBJECTIVE_DIGITS.get(unit, 3)}

    # -- server side --------------------------------------------------------------------
    def show_result(self, result, objective: str) -> None:
        """Draw ``result``'s convergence history and load its replay (at its last kept
        iteration): for a page or a snapshot that did not watch the run."""
        with pn.io.hold(freeze=True):
            self._show_result(result, objective)

    def _show_result(self, result, objective: str) -> None:
        history = result.history
        self.convergence.reset(objective, max(result.iterations, 2))
        self.convergence.stream(
            RunUpdate(
                iterations=np.asarray(history["iteration"], dtype=float),
                best=np.asarray(history["best"], dtype=float),
                mean_feasible=np.asarray(history["mean_feasible"], dtype=float),
            ),
            objective,
        )
        self._load(result, objective)

    def load(self, result, objective: str) -> None:
        """Send ``result``'s kept snapshots to the page and show its last one.

        One held batch: a served page gets one message, not one per changed property. Frozen:
        the callbacks' new arguments refer to models, and each such change would make the
        document walk all its models again; frozen, it walks them once at the end (an
        unfrozen hold that changes no references costs no walk at all, so only here)."""
        with pn.io.hold(freeze=True):
            self._load(result, objective)

    def _load(self, result, objective: str) -> None:
        data = replay_data(result, objective)
        self.data = data
        if data.n_frames < 2:  # nothing to replay (a run stopped before its first iteration)
            self._clear()
            return
        word = step_word(data.algorithm)
        labels = self._labels(data)
        for callback in self._callbacks.values():
            callback.args = {**callback.args, **labels}
        self.swarm.set_algorithm(data.algorithm)
        last = data.n_frames - 1
        self.slider.update(title=f"Replayed {word}", start=0, end=last, value=last)
        self.speed.title = f"Speed ({word}s/s)"
        self.trail_length.title = f"Trail (kept {word}s)"
        for item in self.swarm.figure.legend[0].items:
            if any(r.name == "replay:trail_legend" for r in item.renderers):
                item.label = {"value": f"trail (previous kept {word}s)"}
        shown = frame_columns(data, last, int(self.trail_length.value))
        for kind in ("feasible", "infeasible", "best"):
            self.swarm.sources[kind].data = shown[kind]
        self.trail.data = shown["trail"]
        self.cursor.update(location=int(data.frames["iteration"][last]), visible=True)
        self.status.text = status_text(data, last)
        self.members.data = data.members
        self.frames.data = data.frames  # last: the browser's FRAMES_JS reads both
        self.controls.visible = True
        self.caption.param.update(object=thinning_caption(data), visible=True)

    def clear(self) -> None:
        """Hide the replay (a run is live or there is nothing to replay)."""
        with pn.io.hold():
            self._clear()

    def _clear(self) -> None:
        self.members.data = dict(EMPTY_MEMBERS)
        self.frames.data = dict(EMPTY_FRAMES)
        self.trail.data = dict(EMPTY_TRAIL)
        self.cursor.visible = False
        self.status.text = ""
        self.controls.visible = False
        self.caption.visible = False


def status_text(data: ReplayData, index: int) -> str:
    """The status line under the player for frame ``index`` (as RENDER_JS writes it)."""
    frames = data.frames
    word = step_word(data.algorithm).capitalize()
    value = float(frames["best_value"][index])
    digits = SwarmReplay._labels(data)["digits"]
    best = f"{value:.{digits}f} {data.unit}" if math.isfinite(value) else "n/a"
    return (f"{word} {int(frames['iteration'][index]):,} of {int(frames['iteration'][-1]):,}"
            f" · best so far {best} · {int(frames['n_feasible'][index]):,} of "
            f"{int(frames['count'][index]):,} feasible")
