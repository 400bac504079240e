"""Every change reaches every view (issue 10, part 3): a seeded random stress test in Chromium.

Two browser sessions on one ``panel serve dashboard/app.py`` take turns at a fast human
pace through a seeded random sequence of changes: sidebar number boxes and sliders of the
vehicle, bump and road; the Table 2 presets; the random-road class (sidebar and frequency
tab); tab switches; small optimiser runs started and stopped; the Table 1 and Paper check
tabs opened. The test keeps its own record of each session's parameters. At the end, on
every tab of each session, every plotted source, table cell and caption number must equal
what the model computes here from that session's final parameters, and no console error,
page error or "Could not update" alert may have appeared.

Reviewers saw, with a thread pool writing the documents: about 1 change in 10 on the
frequency tab never redrawn, Bokeh's "_pending_writes should be non-None" error in the
page, the time tab's table stale after changes on another tab, and one session showing
c_s 18,600 after 19,600 was set. Each of those fails here.
"""

from __future__ import annotations

import math
import os
import random
import re
from dataclasses import dataclass, field

import numpy as np
import pytest

from model.road import Bump, RandomRoad
from model.vehicle import QuarterCar

pytestmark = pytest.mark.browser

SEED = 20261216
N_ACTIONS = int(os.environ.get("STRESS_ACTIONS", "200"))  # both sessions; fewer to debug
LOAD_TIMEOUT_MS = 240_000
TAB_TIMEOUT_MS = 60_000
SLIDER_TIMEOUT_MS = 20_000
SETTLE_TIMEOUT_S = 60.0  # how long the final views may take to show the last changes
GRAVITY = 9.81

LABELS = ("Current design", "Paper GA (Sun 2007)", "Paper PSO")
PRESETS = {"Paper PSO": "paper_pso", "Sun 2007 GA": "sun2007_ga"}
REFERENCES = {"Paper GA (Sun 2007)": "sun2007_ga", "Paper PSO": "paper_pso"}
TABS = {  # tab -> a model its content sends to the browser when shown
    "Time domain": "time:Current design",
    "Frequency domain": "psd:Current design",
    "Design card": None,
    "Optimisation": "convergence",
    "Trade-off": "tradeoff:front",
    "Table 1": "table1:paper",
    "Paper check": "paper_check:table1:paper",
}


@dataclass(frozen=True)
class Box:
    """A sidebar number: (group, parameter), its label, display scale, typed range, digits."""

    group: str
    name: str
    label: str
    scale: float
    low: float
    high: float
    digits: int
    step: float


BOXES = [
    Box("car", "mb", "Body mass m_b", 1.0, 3000, 6000, 0, 10),
    Box("car", "mw", "Wheel mass m_w", 1.0, 400, 700, 0, 5),
    Box("car", "ks", "Suspension stiffness k_s", 1.0, 60_000, 700_000, 0, 1000),
    Box("car", "cs", "Damping c_s", 1.0, 5_000, 40_000, 0, 100),
    Box("car", "kt", "Tyre stiffness k_t", 1.0, 1_200_000, 2_500_000, 0, 1000),
    Box("bump", "half_height", "Half height a", 1e3, 10, 80, 1, 0.5),
    Box("bump", "length", "Length d", 1.0, 0.4, 1.5, 2, 0.05),
    Box("bump", "speed", "Speed V (km/h)", 3.6, 2, 20, 2, 0.01),
    Box("bump", "start", "Start t0", 1.0, 0.2, 1.0, 2, 0.05),
    Box("road", "G", "Roughness G", 1e6, 1, 20, 2, 0.01),
    Box("road", "n", "Roughness exponent n", 1.0, 1.8, 3.0, 2, 0.05),
    Box("road", "speed", "Speed V (km/h)", 3.6, 20, 100, 0, 1),
    Box("road", "f_min", "Band start f_min", 1.0, 0.1, 1.0, 2, 0.05),
    Box("road", "f_max", "Band end f_max", 1.0, 15, 40, 1, 0.5),
]
CARD_TITLES = {"car": "Vehicle (quarter car)", "bump": "Bump (time domain)",
               "road": "Random road (frequency domain)"}
ROAD_CLASSES = {"Paper (G = 5e-6, n = 2.5)": "paper",
                **{f"ISO 8608 class {letter}": letter for letter in "ABCD"}}

SLIDERS_JS = """(step) => window.__st.models().filter(
  (m) => m.type.split('.').pop() === 'Slider' && Math.abs(m.step - step) < 1e-12)
  .map((m) => [m.value, m.start, m.end])"""

LISTEN_SLIDER_JS = """(handle) => {
  const slider = handle.closest('.noUi-target').noUiSlider;
  window.__stSlid = null;
  slider.off('change.stress');
  slider.on('change.stress', (_values, _handle, unencoded) => { window.__stSlid = unencoded[0]; });
}"""
"""Note, from now on, the value the slider of ``handle`` produces on each key press (the
number its Bokeh view sends to the server), in ``window.__stSlid``."""

READ_SLIDER_JS = """(handle, box) => [window.__stSlid,
  handle.closest('.noUi-target').noUiSlider.get(true), box.value]"""
"""[last value the key presses produced, the value the slider shows now, the box's text]."""

TAB_SHOWN_JS = """(title) => {
  if (!window.Bokeh || Bokeh.documents.length === 0) return false;
  const tabs = [...Bokeh.documents[0]._all_models.values()].find(
    (m) => m.type.split('.').pop() === 'Tabs' && m.tabs.some((t) => t.title === title));
  if (tabs === undefined) return false;
  const panel = tabs.tabs[tabs.active];
  return panel.title === title && !(panel.child.tags || []).includes('hidden');
}"""
"""Whether tab ``title`` is the shown one and its content is in the page (not the hidden
tab's placeholder)."""

HELPERS = """
window.__st = {
  models() {
    const out = [];
    for (const doc of (window.Bokeh ? Bokeh.documents : [])) out.push(...doc._all_models.values());
    return out;
  },
  byName(name) {
    try {  // a document still being built may throw on a lookup
      return window.Bokeh && Bokeh.documents.length ? Bokeh.documents[0].get_model_by_name(name)
        : null;
    } catch (error) { return null; }
  },
  byClass(cls) {
    return this.models().find(m => Array.isArray(m.css_classes) && m.css_classes.includes(cls))
      || null;
  },
  data(source) {
    if (source === null) return null;
    const d = source.data, out = {};
    const keys = d instanceof Map ? [...d.keys()] : Object.keys(d);
    for (const k of keys) out[k] = Array.from(d instanceof Map ? d.get(k) : d[k],
                                              v => (v === null ? NaN : v));
    return out;
  },
  column(name, key) {
    const d = this.data(this.byName(name));
    return d === null || d[key] === undefined ? null : d[key];
  },
  table(cls) {
    const t = this.byClass(cls);
    return t === null ? null : this.data(t.source);
  },
  setValue(cls, value) {
    const model = this.byClass(cls);
    if (model === null) throw new Error('no widget with class ' + cls);
    model.value = value;
  },
};
"""


@dataclass
class Record:
    """What the test believes a session's parameters are (SI), changed as it acts."""

    car: dict = field(default_factory=lambda: dict(QuarterCar().param.values()))
    bump: dict = field(default_factory=lambda: dict(Bump().param.values()))
    road: dict = field(default_factory=lambda: dict(RandomRoad().param.values()))
    ran: bool = False

    def __post_init__(self):
        for values in (self.car, self.bump, self.road):
            values.pop("name", None)


class Session:
    """One browser context on the dashboard, with its parameter record and its errors."""

    def __init__(self, browser, url: str, name: str):
        self.name = name
        self.record = Record()
        self.context = browser.new_context(viewport={"width": 1400, "height": 1100})
        self.context.add_init_script(script=HELPERS)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(f"console: {m.text}")
                     if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"page: {e}"))
        self.page.goto(url, timeout=LOAD_TIMEOUT_MS)
        self.tab = "Time domain"
        self.wait_model(TABS[self.tab], LOAD_TIMEOUT_MS)
        self.running = False
        self.log: list[str] = []
        self.problems: list[str] = []  # found while acting

    # ---------------------------------------------------------------- finding
    def wait_model(self, name: str, timeout: float = TAB_TIMEOUT_MS) -> None:
        self.page.wait_for_function("(n) => window.__st.byName(n) !== null", arg=name,
                                    timeout=timeout)

    def slider_block(self, box: Box):
        card = self.page.locator(".card", has_text=CARD_TITLES[box.group]).first
        return card.locator(".bk-panel-models-layout-Column", has_text=box.label).last

    def text_box(self, box: Box):
        return self.slider_block(box).locator("input").first

    def evaluate(self, script: str, arg=None):
        return self.page.evaluate(script, arg)

    # ---------------------------------------------------------------- acting
    def type_number(self, box: Box, rng: random.Random) -> None:
        value = round(rng.uniform(box.low, box.high), box.digits)
        text = f"{value:.{box.digits}f}"
        entry = self.text_box(box)
        entry.fill(text)
        entry.press("Enter")
        getattr(self.record, box.group)[box.name] = float(text) / box.scale
        self.log.append(f"{box.group}.{box.name} = {text}")

    def nudge_slider(self, box: Box, rng: random.Random) -> None:
        """Press an arrow key on the slider a few times, then (as a person would) look until
        the number box and the slider both show where the key presses took it: that is the
        new value.

        "Where it went" is the value the slider itself produced on the last key press (its
        noUiSlider ``change`` event, the number Bokeh sends to the server), not the handle's
        ``aria-valuenow``: noUiSlider prints that with one decimal (``toFixed(1)``), so a
        0.01 km/h step from 14.99 to 15.00 reads "15.0" before and after, and a box still
        showing 14.99 seemed to have followed (issue 10: the record kept 14.99 km/h, the
        model had 15.00, and the plotted max |DTL| was 95.63 kN against the record's 95.54).
        While the server catches up it may send the slider an earlier value back (each change
        is re-sent to the browser once, see ``BoundSlider._resend``), so the box and the
        slider must agree with the last produced value and hold still."""
        block = self.slider_block(box)
        handle = block.locator(".noUi-handle").first
        key = rng.choice(["ArrowRight", "ArrowLeft"])
        handle.focus()
        handle.evaluate(LISTEN_SLIDER_JS)
        for _ in range(rng.randint(1, 3)):
            handle.press(key)
        box_element = self.text_box(box).element_handle()
        if handle.evaluate(READ_SLIDER_JS, box_element)[0] is None:
            self.log.append(f"{box.group}.{box.name} at the slider's end: not moved")
            return  # noUiSlider ignores a key press that would leave its range
        deadline = self.evaluate("() => performance.now()") + SLIDER_TIMEOUT_MS
        previous = None
        while True:
            produced, slider, text = handle.evaluate(READ_SLIDER_JS, box_element)
            agreed = all(close(value, produced, 1e-9) for value in (slider, float(text)))
            if agreed and previous == (slider, text):
                break
            previous = (slider, text) if agreed else None
            if self.evaluate("() => performance.now()") > deadline:
                # the box never followed the slider: a lost update
                self.problems.append(
                    f"{box.group}.{box.name}: the key presses took the slider to {produced}, "
                    f"after {SLIDER_TIMEOUT_MS / 1e3:g} s the slider shows {slider} and the "
                    f"box {text} (Bokeh sliders [value, start, end] of its step: "
                    f"{self.evaluate(SLIDERS_JS, box.step)}; its history: "
                    f"{[a for a in self.log if a.startswith(box.group + '.' + box.name)]})")
                if produced is not None:
                    getattr(self.record, box.group)[box.name] = produced / box.scale
                self.log.append(f"{box.group}.{box.name} slid to {produced}, box {text}")
                return
            self.page.wait_for_timeout(150)
        getattr(self.record, box.group)[box.name] = float(text) / box.scale
        self.log.append(f"{box.group}.{box.name} slid to {text}")

    def preset(self, label: str) -> None:
        self.page.get_by_role("button", name=label, exact=True).click()
        self.record.car.update(QuarterCar.preset(PRESETS[label]).design)
        self.log.append(f"preset {label}")

    def road_class(self, label: str, where: str) -> None:
        if where == "tab" and self.tab != "Frequency domain":
            where = "sidebar"
        scope = (self.page.locator(".card", has_text=CARD_TITLES["road"]).first
                 if where == "sidebar" else self.page.locator("#main"))
        scope.locator("select").first.select_option(label=label)
        road_class = ROAD_CLASSES[label]
        if road_class == "paper":
            self.record.road.update(G=5e-6, n=2.5)
        else:
            iso = RandomRoad.iso8608(road_class, speed=self.record.road["speed"])
            self.record.road.update(G=iso.G, n=iso.n)
        self.log.append(f"road class {label} ({where})")

    def open_tab(self, title: str) -> None:
        tab = self.page.locator(".bk-tab").filter(has_text=re.compile(rf"^\s*{title}\s*$"))
        tab.first.click()
        self.page.wait_for_function(TAB_SHOWN_JS, arg=title, timeout=TAB_TIMEOUT_MS)
        if TABS[title] is not None:
            self.wait_model(TABS[title])
        self.tab = title
        self.log.append(f"tab {title}")

    def start_run(self, rng: random.Random) -> None:
        if self.tab != "Optimisation":
            self.open_tab("Optimisation")
        if self.running:
            return
        particles, iterations = rng.choice([8, 10, 12]), rng.choice([20, 40, 60])
        for cls, value in (("pso-seed", rng.randrange(99)), ("pso-n_particles", particles),
                           ("pso-n_iterations", iterations)):
            self.evaluate("([c, v]) => window.__st.setValue(c, v)", [cls, str(value)])
        budget = f"{particles * (iterations + 1):,} evaluations"
        self.page.get_by_text(budget).first.wait_for(timeout=TAB_TIMEOUT_MS)
        self.page.get_by_role("button", name="▶ Run", exact=True).click()
        self.running = self.record.ran = True
        self.log.append(f"run {particles} x {iterations}")

    def stop_run(self) -> None:
        if self.tab != "Optimisation":
            self.open_tab("Optimisation")
        stop = self.page.get_by_role("button", name="■ Stop", exact=True)
        # Checked and clicked in one step in the page: the run may end (and disable the button)
        # between a separate is_enabled() and click(), as it did once in CI. A disabled button's
        # click() does nothing, which is what a user's late click does too.
        stop.evaluate("button => { if (!button.disabled) button.click(); }")
        self.running = False
        self.log.append("stop")

    def wait_run_over(self) -> None:
        if self.tab != "Optimisation":
            self.open_tab("Optimisation")
        self.page.wait_for_function(
            "() => !window.__st.models().some(m => m.type.split('.').pop() === 'Button' "
            "&& m.label === '▶ Run' && m.disabled)", timeout=120_000)


def choose_action(rng: random.Random, session: Session):
    """One random action for ``session``: (weight-drawn) kind and its arguments."""
    kinds = ["type"] * 10 + ["slide"] * 3 + ["preset"] * 2 + ["road_class"] * 2 + ["tab"] * 4
    kinds += ["run"] if not session.running else ["stop"] * 2
    kinds += ["analysis_tab"] * 2
    return rng.choice(kinds)


def act(rng: random.Random, session: Session) -> None:
    kind = choose_action(rng, session)
    if kind == "type":
        session.type_number(rng.choice(BOXES), rng)
    elif kind == "slide":
        session.nudge_slider(rng.choice(BOXES), rng)
    elif kind == "preset":
        session.preset(rng.choice(list(PRESETS)))
    elif kind == "road_class":
        session.road_class(rng.choice(list(ROAD_CLASSES)), rng.choice(["sidebar", "tab"]))
    elif kind == "tab":
        session.open_tab(rng.choice(list(TABS)))
    elif kind == "analysis_tab":
        session.open_tab(rng.choice(["Time domain", "Frequency domain"]))
    elif kind == "run":
        session.start_run(rng)
    else:
        session.stop_run()


# -------------------------------------------------------------------------------- expected
def simulation_grid(bump: Bump) -> tuple[float, float]:
    """The time view's grid: at least 5 s and 3 s after the bump, at most 5001 samples."""
    t_end = max(5.0, bump.end + 3.0)
    return t_end, max(1e-3, t_end / 5000)


def designs(record: Record) -> dict[str, QuarterCar]:
    masses = {"mb": record.car["mb"], "mw": record.car["mw"]}
    return {"Current design": QuarterCar(**record.car),
            **{label: QuarterCar.preset(name, **masses) for label, name in REFERENCES.items()}}


def cell_matches(cell: str, expected: float) -> bool:
    """Whether a table cell (e.g. "8.49", "1,234", "2.50e-03") shows ``expected`` to its
    printed precision (half a unit of its last digit, and 1e-9 relative for rounding)."""
    text = cell.replace(",", "").strip()
    if text == "–":
        return not math.isfinite(expected)
    mantissa = text.split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(text.split("e")[1]) if "e" in text else 0
    unit = 10.0 ** (exponent - decimals)
    return abs(float(text) - expected) <= 0.5 * unit * (1 + 1e-6) + 1e-9 * abs(expected)


def close(a: float, b: float, rel: float) -> bool:
    return abs(a - b) <= rel * max(abs(a), abs(b)) + 1e-12


# -------------------------------------------------------------------------------- checking
def time_tab_problems(session: Session) -> list[str]:
    record, problems = session.record, []
    bump = Bump(**record.bump)
    t_end, dt = simulation_grid(bump)
    table = session.evaluate("() => window.__st.table('metrics-table')")
    rows = table.get("metric") or table.get("index")
    for label, car in designs(record).items():
        response = car.bump_response(bump, t_end=t_end, dt=dt)
        data = session.evaluate("(n) => window.__st.data(window.__st.byName(n))",
                                f"time:{label}")
        if data is None or not data.get("dtl"):
            problems.append(f"{label}: no time-domain data")
            continue
        if len(data["t"]) != len(response.t) or not close(data["t"][-1], t_end, 1e-9):
            problems.append(f"{label}: time grid {len(data['t'])} samples to {data['t'][-1]}, "
                            f"expected {len(response.t)} to {t_end}")
            continue
        for key, values, scale in (("dtl", response.dtl, 1e-3), ("ba", response.body_acc, 1.0),
                                   ("sws", response.sws, 1e3)):
            shown, expected = np.max(np.abs(data[key])), np.max(np.abs(values)) * scale
            if not close(shown, expected, 1e-5):
                problems.append(f"{label}: plotted max |{key}| {shown:.6g}, "
                                f"expected {expected:.6g}")
        metrics = response.metrics()
        f_w = math.sqrt((car.ks + car.kt) / car.mw) / (2 * math.pi)
        for row, expected in (("max |DTL| (kN)", metrics.max_abs_dtl / 1e3),
                              ("peak-to-peak DTL (kN)", metrics.ptp_dtl / 1e3),
                              ("peak-to-peak BA (m/s²)", metrics.ptp_body_acc),
                              ("peak-to-peak SWS (mm)", metrics.ptp_sws * 1e3),
                              ("RMS DTL (kN)", metrics.rms_dtl / 1e3),
                              ("RMS BA (m/s²)", metrics.rms_body_acc),
                              ("RMS SWS (mm)", metrics.rms_sws * 1e3),
                              ("unsprung natural frequency (Hz)", f_w)):
            cell = table[label][rows.index(row)]
            if not cell_matches(cell, expected):
                problems.append(f"{label}: table '{row}' shows {cell}, expected {expected:.6g}")
    road = session.evaluate("(n) => window.__st.column(n, 'road')", "time:road")
    expected = np.max(response.road) * 1e3  # the sampled bump (its top may fall between)
    if road is None or not close(max(road), expected, 1e-9):
        problems.append(f"road: plotted height {road and max(road)}, expected {expected} mm")
    caption = session.page.locator("#main p", has_text="of height").first.inner_text()
    found = re.search(r"height ([\d.]+) mm \(a = ([\d.]+) mm\) and length ([\d.e+-]+) m, "
                      r"crossed at ([\d.]+) km/h from t0 = ([\d.e+-]+) s", caption)
    if found is None:
        problems.append(f"caption unreadable: {caption!r}")
    else:
        for text, expected in zip(found.groups(), (2e3 * bump.half_height, 1e3 * bump.half_height,
                                                   bump.length, 3.6 * bump.speed, bump.start),
                                  strict=True):
            if not cell_matches(text, expected) and not close(float(text), expected, 1e-5):
                problems.append(f"caption shows {text}, expected {expected:.6g}: {caption!r}")
    return problems


def frequency_tab_problems(session: Session) -> list[str]:
    record, problems = session.record, []
    road = RandomRoad(**record.road)
    bars = session.evaluate("(n) => window.__st.data(window.__st.byName(n))", "rms_bars")
    table = session.evaluate("() => window.__st.table('road-friendliness-table')")
    rows = table.get("quantity") or table.get("index")
    short = {"Current design": "Current", "Paper GA (Sun 2007)": "GA (2007)",
             "Paper PSO": "PSO (paper)"}
    for label, car in designs(record).items():
        response = car.road_response(road, n_freq=2000)
        data = session.evaluate("(n) => window.__st.data(window.__st.byName(n))",
                                f"psd:{label}")
        if data is None or len(data.get("f", [])) != len(response.f):
            problems.append(f"{label}: PSD grid differs")
            continue
        if not np.allclose(data["f"], response.f, rtol=1e-12, atol=0):
            problems.append(f"{label}: PSD frequencies {data['f'][0]}..{data['f'][-1]} Hz, "
                            f"expected {road.f_min}..{road.f_max}")
        for key, scale in (("road", 1e6), ("ba", 1.0), ("sws", 1e6), ("dtl", 1e-6)):
            if not np.allclose(data[key], response.psd[key] * scale, rtol=1e-9, atol=0):
                problems.append(f"{label}: plotted {key} PSD differs from the model's")
        index = bars["label"].index(label) if label in bars["label"] else None
        if index is None:
            problems.append(f"{label}: no RMS bar")
            continue
        for key, scale in (("ba", 1.0), ("sws", 1e3), ("dtl", 1e-3)):
            if not close(bars[key][index], response.rms[key] * scale, 1e-9):
                problems.append(f"{label}: RMS bar {key} {bars[key][index]:.6g}, "
                                f"expected {response.rms[key] * scale:.6g}")
        static = (car.mb + car.mw) * GRAVITY
        dlc = response.rms["dtl"] / static
        column = next((c for c in table if c.startswith(short[label].split(" ")[0])), None)
        if column is None:
            problems.append(f"{label}: no road-friendliness column in {list(table)}")
            continue
        for row, expected in (("RMS DTL (kN)", response.rms["dtl"] / 1e3),
                              ("static tyre load (kN)", static / 1e3),
                              ("dynamic load coefficient (%)", 100 * dlc),
                              ("road damage factor (4th power)", 1 + 6 * dlc**2 + 3 * dlc**4)):
            cell = table[column][rows.index(row)]
            if not cell_matches(cell, expected):
                problems.append(f"{label}: '{row}' shows {cell}, expected {expected:.6g}")
    text = session.page.locator("#main p", has_text="RMS road displacement").first.inner_text()
    found = re.search(r"G = ([\d.e+-]+), n = ([\d.e+-]+), V = ([\d.]+) km/h, over "
                      r"([\d.e+-]+)–([\d.e+-]+) Hz; RMS road displacement ([\d.]+) mm", text)
    if found is None:
        problems.append(f"road description unreadable: {text!r}")
    else:
        variance = road.G * road.speed ** (road.n - 1) * (
            (road.f_min ** (1 - road.n) - road.f_max ** (1 - road.n)) / (road.n - 1)
            if road.n != 1 else math.log(road.f_max / road.f_min))
        expected = (road.G, road.n, road.speed * 3.6, road.f_min, road.f_max,
                    math.sqrt(variance) * 1e3)
        for shown, value in zip(found.groups(), expected, strict=True):
            if not (cell_matches(shown, value) or close(float(shown), value, 2e-3)):
                problems.append(f"road description shows {shown}, expected {value:.6g}")
    return problems


def sidebar_problems(session: Session) -> list[str]:
    record, problems = session.record, []
    for box in BOXES:
        shown = session.text_box(box).input_value()
        expected = getattr(record, box.group)[box.name] * box.scale
        if not close(float(shown), expected, 1e-9):
            problems.append(f"box {box.group}.{box.name} shows {shown}, expected {expected:.12g}")
    car = record.car
    summary = session.page.locator(".card p", has_text="Unsprung natural frequency").first
    found = re.search(r"frequency ([\d.]+) Hz.*Body bounce ([\d.]+) Hz.*load ([\d.]+) kN",
                      summary.inner_text().replace("\n", " "))
    ks, kt = car["ks"], car["kt"]
    expected = (math.sqrt((ks + kt) / car["mw"]) / (2 * math.pi),
                math.sqrt(ks * kt / (ks + kt) / car["mb"]) / (2 * math.pi),
                (car["mb"] + car["mw"]) * GRAVITY / 1e3)
    if found is None:
        problems.append(f"design summary unreadable: {summary.inner_text()!r}")
    else:
        for shown, value in zip(found.groups(), expected, strict=True):
            if not cell_matches(shown, value):
                problems.append(f"design summary shows {shown}, expected {value:.4f}")
    return problems


HEATMAPS_JS = """(prefix) => ['ours', 'paper'].map((kind) => {
  const fig = window.__st.byName(prefix + 'table1_figure:' + kind);
  return fig === null ? null : [fig.title === null ? null : fig.title.text,
    fig.left.filter((r) => r.axis_label !== undefined).map((a) => a.axis_label)];
})"""

OPTIMUM_JS = """() => {
  const time = window.__st.column('time:Last optimum', 'dtl');
  return time === null ? null : time.length;
}"""


def optimum_problems(session: Session) -> list[str]:
    """The last optimum (if a run left one) is the same design on both analysis tabs."""
    problems = []
    session.open_tab("Time domain")
    table = session.evaluate("() => window.__st.table('metrics-table')")
    shown = session.evaluate(OPTIMUM_JS)
    if "Last optimum" not in table:
        return [] if not shown else ["a Last optimum is plotted but not in the metrics table"]
    rows = table.get("metric") or table.get("index")
    dtl = session.evaluate("() => window.__st.column('time:Last optimum', 'dtl')")
    cell = table["Last optimum"][rows.index("max |DTL| (kN)")]
    if not dtl or not cell_matches(cell, max(abs(v) for v in dtl)):
        problems.append(f"Last optimum: table max |DTL| {cell} vs plotted "
                        f"{dtl and max(abs(v) for v in dtl)}")
    return problems


def settled(check, session: Session) -> list[str]:
    """The check's problems once the page has had time to show the last change (a person
    looks until the page has caught up); a lost update never settles."""
    deadline = session.page.evaluate("() => performance.now()") + SETTLE_TIMEOUT_S * 1e3
    while True:
        problems = check(session)
        if not problems or session.page.evaluate("() => performance.now()") > deadline:
            return problems
        session.page.wait_for_timeout(250)


@pytest.fixture
def sessions(browser, dashboard_url):
    opened = [Session(browser, dashboard_url, name) for name in ("A", "B")]
    yield opened
    for session in opened:
        session.context.close()


def test_every_change_reaches_every_view_in_two_sessions(sessions, artifacts_dir):
    rng = random.Random(SEED)
    for step in range(N_ACTIONS):
        session = sessions[step % 2] if rng.random() < 0.7 else rng.choice(sessions)
        act(rng, session)
    problems: list[str] = []
    for session in sessions:
        session.stop_run()
        session.wait_run_over()
    for session in sessions:
        for title, check in (("Time domain", time_tab_problems),
                             ("Frequency domain", frequency_tab_problems)):
            session.open_tab(title)
            found = settled(check, session)
            found += settled(sidebar_problems, session)
            if found:
                session.page.screenshot(path=str(artifacts_dir / f"stress_{session.name}_"
                                                 f"{title.split()[0].lower()}.png"),
                                        full_page=True)
            problems += [f"session {session.name}, {title}: {p}" for p in found]
        problems += [f"session {session.name}: {p}" for p in optimum_problems(session)]
        for title, prefix in (("Table 1", ""), ("Paper check", "paper_check:")):
            session.open_tab(title)
            for heatmap in session.evaluate(HEATMAPS_JS, prefix):
                if heatmap is None or heatmap[0] not in ("Ours", "Paper (Table 1, as printed)") \
                        or heatmap[1] != ["particles N_p"]:
                    problems.append(f"session {session.name}, {title}: heatmap {heatmap}")
        alerts = session.page.get_by_text("Could not update").count()
        if alerts:
            problems.append(f"session {session.name}: {alerts} 'Could not update' alert(s)")
        problems += [f"session {session.name}: {e}" for e in session.errors + session.problems]
    log = {s.name: s.log[-15:] for s in sessions}
    assert problems == [], "\n".join(problems) + f"\nlast actions: {log}"
