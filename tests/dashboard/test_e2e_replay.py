"""The swarm replay in a real Chromium: on the served page after a small seeded run, and in
an offline snapshot opened from ``file://`` with every other request aborted.

The reference is the same seeded run computed here in-process (``ParticleSwarm`` with the
page's settings): after each step, key press or a stretch of play, the particles the page
draws (the sources ``swarm:feasible`` and ``swarm:infeasible``, in kN/m and kN s/m) must be
that run's recorded positions at the iteration the convergence cursor (``replay:cursor``)
marks, and the trail the previous kept iterations' positions. Played at 2 iterations per
second over snapshots 2 iterations apart, no two frames may come less than 1 s apart, and
the page sends the server nothing about the replayed models while it plays.
"""

from __future__ import annotations

import numpy as np
import pytest
from playwright.sync_api import expect

from dashboard.export import write_snapshot
from dashboard.state import AppState
from model.optimise.problem import SuspensionProblem
from model.optimise.pso import ParticleSwarm
from tests.dashboard.test_e2e_optimisation import HELPERS, OptimisationPage

pytestmark = pytest.mark.browser

RUN = {"seed": 7, "particles": 12, "iterations": 40, "stride": 2, "early": 0}
"""early 0: snapshots only every 2 iterations (the steps below count on it)."""
TIMEOUT_MS = 60_000
LOAD_TIMEOUT_MS = 180_000
SPEED = 2  # iterations per second: one kept snapshot (2 iterations apart) per second

REPLAY_HELPERS = """
window.__replay = {
  model(name) { return window.__rf.byName(name); },
  location() { return this.model('replay:cursor').location; },
  playing() { return this.model('replay:slider')._replay_timer != null; },
  record() {
    // Times of the cursor's moves (one per frame shown), from the page's own clock.
    const cursor = this.model('replay:cursor');
    this.moves = [];
    cursor.properties.location.change.connect(
      () => this.moves.push([cursor.location, performance.now()]));
  },
  ids() {
    return ['swarm:feasible', 'swarm:infeasible', 'swarm:best', 'replay:trail',
            'replay:cursor', 'replay:slider'].map((name) => this.model(name).id);
  },
};
"""


@pytest.fixture(scope="module")
def reference():
    """The page's run, computed here."""
    return ParticleSwarm(n_particles=RUN["particles"], n_iterations=RUN["iterations"],
                         seed=RUN["seed"], history_stride=RUN["stride"],
                         early_snapshots=RUN["early"]).optimize(
        SuspensionProblem())


def recorded(reference, iteration: int) -> np.ndarray:
    """(k_s, c_s) of every member at ``iteration`` in kN/m and kN s/m, sorted."""
    snapshot = next(s for s in reference.history["snapshots"] if s["iteration"] == iteration)
    positions = np.asarray(snapshot["positions"])  # columns k_t, k_s, c_s in SI
    return np.array(sorted(zip(positions[:, 1] / 1e3, positions[:, 2] / 1e3, strict=True)))


def shown(page) -> np.ndarray:
    points = []
    for kind in ("feasible", "infeasible"):
        ks = page.evaluate("(n) => window.__rf.column(n, 'ks')", f"swarm:{kind}")
        cs = page.evaluate("(n) => window.__rf.column(n, 'cs')", f"swarm:{kind}")
        points += list(zip(ks, cs, strict=True))
    return np.array(sorted(points))


def cursor(page) -> int:
    return page.evaluate("() => window.__replay.location()")


def assert_frame(page, reference, iteration: int) -> None:
    """The page shows the recorded swarm at ``iteration`` (float32 on the page)."""
    assert cursor(page) == iteration
    assert np.allclose(shown(page), recorded(reference, iteration), rtol=1e-6)
    best = page.evaluate("() => window.__rf.column('swarm:best', 'ks')")
    snapshot = next(s for s in reference.history["snapshots"] if s["iteration"] == iteration)
    assert best[0] == pytest.approx(snapshot["best_x"][1] / 1e3, rel=1e-6)


def wait_for_cursor(page, iteration: int) -> None:
    page.wait_for_function(f"() => window.__replay.location() === {iteration}",
                           timeout=TIMEOUT_MS)


def exercise_replay(page, reference) -> None:
    """Step with the keyboard, scrub, play at SPEED, pause: every frame is the recorded one."""
    kept = [s["iteration"] for s in reference.history["snapshots"]]
    play = page.get_by_role("button", name="▶ Play")
    expect(play).to_be_visible(timeout=TIMEOUT_MS)
    assert page.evaluate("() => window.__rf.column('replay:frames', 'iteration')") == kept
    assert_frame(page, reference, 40)  # the last kept iteration first

    back = page.get_by_role("button", name="◀ Step back")
    back.focus()
    page.keyboard.press("Enter")
    wait_for_cursor(page, 38)
    assert_frame(page, reference, 38)
    trail = page.evaluate("() => window.__rf.column('replay:trail', 'ks')")
    previous = np.concatenate([recorded(reference, i)[:, 0] for i in (36, 34, 32)])
    assert np.allclose(np.sort(trail), np.sort(previous), rtol=1e-6)  # 3 kept iterations

    slider = page.get_by_role("slider", name="Replayed iteration")
    slider.focus()
    page.keyboard.press("ArrowLeft")
    wait_for_cursor(page, 36)
    assert_frame(page, reference, 36)
    expect(slider).to_have_attribute("aria-valuetext", "iteration 36", timeout=TIMEOUT_MS)

    forward = page.get_by_role("button", name="Step forward ▶")
    forward.click()
    forward.click()
    wait_for_cursor(page, 40)

    speed = page.get_by_role("textbox", name="Speed (iterations/s)")
    for typed in ("", "1e30", "-5", "2.5", "abc"):  # a careless user: each refused, 5 kept
        speed.fill(typed)
        speed.press("Enter")
        if typed != "abc":  # letters never reach the box: Bokeh drops them as they come
            page.get_by_text(f'Speed (iterations/s): "{typed}" refused: a whole number from '
                             '1 to 60. Kept 5.').wait_for(timeout=TIMEOUT_MS)
        assert page.evaluate("() => window.__replay.model('replay:speed').value") == 5
        expect(speed).to_have_value("5")
    speed.fill(str(SPEED))
    speed.press("Enter")
    page.wait_for_function(f"() => window.__replay.model('replay:speed').value === {SPEED}",
                           timeout=TIMEOUT_MS)
    page.evaluate("() => window.__replay.record()")
    play.click()  # at the end: starts again from iteration 0
    page.wait_for_function("() => window.__replay.location() >= 6", timeout=TIMEOUT_MS)
    page.get_by_role("button", name="❚❚ Pause").click()
    page.wait_for_function("() => !window.__replay.playing()", timeout=TIMEOUT_MS)
    paused = cursor(page)
    assert paused in kept and 6 <= paused < 40
    assert_frame(page, reference, paused)
    moves = page.evaluate("() => window.__replay.moves")
    locations = [location for location, _time in moves]
    assert locations[:2] == [0, 2] and locations[-1] == paused
    assert np.all(np.diff(locations) == 2)  # one kept iteration after the other
    gaps_ms = np.diff([time for _location, time in moves])
    # 2 iterations at 2 iterations/s: 1 s per frame, never faster (a loaded machine may
    # be slower)
    assert gaps_ms.min() >= 0.9 * 1000 * 2 / SPEED
    expect(play).to_be_visible(timeout=TIMEOUT_MS)


class ReplayPage(OptimisationPage):
    """The optimisation tab with the replay helpers, recording what the page sends."""

    def __init__(self, browser, url: str):
        self.context = browser.new_context(viewport={"width": 1600, "height": 1000})
        self.context.add_init_script(script=HELPERS + REPLAY_HELPERS)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.sent: list[str] = []
        self.page.on("console", self._on_console)
        self.page.on("pageerror", lambda error: self.errors.append(str(error)))
        self.page.on("websocket", lambda ws: ws.on(
            "framesent", lambda payload: self.sent.append(str(payload))))
        self.page.goto(url, timeout=LOAD_TIMEOUT_MS)
        self.page.wait_for_function(
            "() => window.Bokeh && Bokeh.documents.length > 0", timeout=120_000)
        self.open_tab("Optimisation")
        self.wait_for("window.__rf.byName('convergence') !== null")

    def open_tab(self, title: str) -> None:
        # The tabs are drawn once the page's first content is computed: on a loaded
        # machine that can take longer than a click's default 30 s.
        self.page.locator(".bk-tab", has_text=title).first.click(timeout=LOAD_TIMEOUT_MS)


def test_replay_on_the_served_page(browser, dashboard_url, reference, artifacts_dir):
    page = ReplayPage(browser, dashboard_url)
    try:
        page.set_setting("pso-history_stride", RUN["stride"])
        page.set_setting("pso-early_snapshots", RUN["early"])
        page.configure(seed=RUN["seed"], particles=RUN["particles"],
                       iterations=RUN["iterations"])
        page.run()
        page.wait_until_finished()
        sent_before = len(page.sent)
        assert sent_before > 0  # the settings went over this websocket: it is recorded
        exercise_replay(page.page, reference)
        ids = page.page.evaluate("() => window.__replay.ids()")
        during = page.sent[sent_before:]
        assert not [frame for frame in during if any(f'"{i}"' in frame for i in ids)]
        page.screenshot(artifacts_dir / "replay_served.png")
        assert page.errors == []
    finally:
        page.close()


def test_replay_in_the_offline_snapshot(browser, reference, tmp_path, artifacts_dir):
    state = AppState()
    state.pso.param.update(n_particles=RUN["particles"], n_iterations=RUN["iterations"],
                           seed=RUN["seed"], history_stride=RUN["stride"],
                           early_snapshots=RUN["early"])
    state.result = reference
    path = write_snapshot(state, tmp_path / "replay.html")
    url = path.resolve().as_uri()
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    context.add_init_script(script=HELPERS + REPLAY_HELPERS)
    page = context.new_page()
    requests, errors = [], []

    def route(request_route):
        if request_route.request.url.startswith("file://"):
            request_route.continue_()
        else:
            requests.append(request_route.request.url)
            request_route.abort()

    page.route("**/*", route)
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        page.goto(url, timeout=120_000)
        page.wait_for_function("() => window.Bokeh && Bokeh.documents.length > 0",
                               timeout=120_000)
        exercise_replay(page, reference)
        page.screenshot(path=str(artifacts_dir / "replay_offline.png"), full_page=True)
        assert requests == [] and errors == []
    finally:
        context.close()
