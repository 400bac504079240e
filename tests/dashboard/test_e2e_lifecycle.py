"""A served lesson's life cycle in a real Chromium: a closed or reloaded tab stops its run
within about a second (measured on the server's CPU, workers included), and a dropped
websocket reconnects by itself to the same session, keeping the student's changes."""

from __future__ import annotations

import re
import time

import psutil
import pytest
from conftest import (
    free_port,
    open_tab,
    panel_serve_command,
    start_server,
    stop_server,
    wait_for_http,
)

from dashboard.carry import PageDrawn
from model import Bump, QuarterCar

pytestmark = pytest.mark.browser

LOAD_TIMEOUT_MS = 180_000
UPDATE_TIMEOUT_MS = 60_000

READY_JS = """() => window.Bokeh !== undefined && Bokeh.documents.length > 0
    && Bokeh.documents[0].get_model_by_name('time:Current design') !== null"""

MAX_DTL_JS = """() => {
    const source = Bokeh.documents[0].get_model_by_name('time:Current design');
    return source ? Math.max(...Array.from(source.data.dtl, Math.abs)) : null;
}"""

PATCH_HEADER = re.compile(r'"msgtype"\s*:\s*"PATCH-DOC"')
"""A Bokeh message's first frame (its header) when the message is a document patch."""

SET_SETTING_JS = """([cls, value]) => {
    for (const doc of Bokeh.documents) {
        for (const model of doc._all_models.values()) {
            if (Array.isArray(model.css_classes) && model.css_classes.includes(cls)) {
                model.value = value;
                return true;
            }
        }
    }
    return false;
}"""


@pytest.fixture(scope="module")
def server():
    """Our own server (its process tree's CPU is what the tests measure)."""
    port = free_port()
    url = f"http://127.0.0.1:{port}/app"
    process = start_server(panel_serve_command(port), url)
    yield url, psutil.Process(process.pid)
    stop_server(process)


def worker_cpu_seconds(process: psutil.Process) -> float:
    """CPU seconds (user + system) so far of the server's Dask worker processes, where the
    runs execute (the web process's own CPU, e.g. building a reloaded page, is not counted)."""
    total = 0.0
    for member in process.children(recursive=True):
        try:
            if not any("spawn_main" in part for part in member.cmdline()):
                continue
            times = member.cpu_times()
            total += times.user + times.system
        except psutil.Error:
            pass
    return total


def cpu_rate(process: psutil.Process, window: float = 0.25) -> float:
    """Cores the workers keep busy over the next ``window`` seconds."""
    before = worker_cpu_seconds(process)
    time.sleep(window)
    return (worker_cpu_seconds(process) - before) / window


def new_page(browser):
    """A fresh context's page that collects its script errors in ``page.errors``."""
    context = browser.new_context(viewport={"width": 1400, "height": 1200})
    page = context.new_page()
    page.errors = []
    page.on("pageerror", lambda error: page.errors.append(str(error)))
    return context, page


def open_page(browser, url: str):
    context, page = new_page(browser)
    page.goto(url, timeout=LOAD_TIMEOUT_MS)
    page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)
    return context, page


def start_long_run(page) -> None:
    """A PSO of 70 x 28,000 iterations (1.96 M evaluations, just under the cap: about half
    a minute on a worker), started from the Optimisation tab and seen running."""
    open_tab(page, "Optimisation")
    page.get_by_role("button", name="▶ Run").wait_for(timeout=UPDATE_TIMEOUT_MS)
    assert page.evaluate(SET_SETTING_JS, ["pso-n_iterations", "28000"])
    page.get_by_text("1,960,070 evaluations").wait_for(timeout=UPDATE_TIMEOUT_MS)
    page.get_by_role("button", name="▶ Run").click()
    page.get_by_text(re.compile(r"Iteration \d[\d,]* / 28,000")).first.wait_for(
        timeout=UPDATE_TIMEOUT_MS)


def assert_busy(process: psutil.Process, limit: float = 15.0) -> None:
    """The workers keep more than 0.3 cores busy over some 0.5 s within ``limit`` seconds
    (a run is going: on a loaded machine a single window may fall short)."""
    deadline = time.monotonic() + limit
    while cpu_rate(process, 0.5) <= 0.3:
        assert time.monotonic() < deadline, "no worker got busy with the run"


def seconds_until_idle(process: psutil.Process, limit: float = 20.0) -> float:
    """Seconds from now until the workers are idle (< 0.15 cores over 0.25 s)."""
    started = time.monotonic()
    while time.monotonic() - started < limit:
        if cpu_rate(process) < 0.15:
            return time.monotonic() - started
    return float("inf")


def test_a_closed_tab_stops_its_run_within_a_second(browser, server):
    url, process = server
    context, page = open_page(browser, url)
    start_long_run(page)
    assert_busy(process)  # a worker is busy with the run
    context.close()
    idle_after = seconds_until_idle(process)
    # the 0.25 s measuring window ends after the run did: subtract it
    assert idle_after - 0.25 <= 1.0, f"the run went on {idle_after:.2f} s after the close"


def test_a_reloaded_tab_stops_its_old_run_and_gets_a_working_page(browser, server):
    url, process = server
    context, page = open_page(browser, url)
    try:
        start_long_run(page)
        page.reload(timeout=LOAD_TIMEOUT_MS)
        # the link restores the open tab (Optimisation): its Run button is the page ready
        page.get_by_role("button", name="▶ Run").wait_for(timeout=LOAD_TIMEOUT_MS)
        idle_after = seconds_until_idle(process)
        assert idle_after - 0.25 <= 1.0, f"the old run went on {idle_after:.2f} s"
        # the new page (the tab kept the old page's token) says what the reload did
        page.get_by_text("The page reloaded while the optimisation run was going, which "
                         "stopped it").wait_for(timeout=UPDATE_TIMEOUT_MS)
        open_tab(page, "Time domain")
        page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)
        before = page.evaluate(MAX_DTL_JS)
        page.get_by_role("button", name="Sun 2007 GA").click()
        page.wait_for_function(f"() => ({MAX_DTL_JS})() > {before} + 5",
                               timeout=UPDATE_TIMEOUT_MS)
        assert page.errors == []
    finally:
        context.close()


def start_long_paper_check(page) -> None:
    """The paper check with 10 swarm runs per reading (20 swarms of 70 x 2000: about 20 s
    on a worker), started from its tab and seen past its first claims."""
    open_tab(page, "Paper check")
    runs = page.locator(".paper-seeds input")
    runs.fill("10")
    runs.press("Enter")
    page.get_by_role("button", name="Run the paper check").click()
    page.get_by_text(re.compile(r"Checked \d+ of \d+ claims")).wait_for(
        timeout=UPDATE_TIMEOUT_MS)


def test_the_paper_check_stops_on_stop_and_with_its_closed_tab(browser, server):
    url, process = server
    context, page = open_page(browser, url)
    start_long_paper_check(page)
    assert_busy(process)  # a worker is checking
    page.get_by_role("button", name="■ Stop check").click()
    idle_after = seconds_until_idle(process)
    assert idle_after - 0.25 <= 1.0, f"the check went on {idle_after:.2f} s after Stop"
    page.get_by_text(re.compile(r"Stopped after \d+ of \d+ claims")).wait_for(
        timeout=UPDATE_TIMEOUT_MS)
    assert page.get_by_role("button", name="Run the paper check").is_enabled()
    assert page.errors == []
    start_long_paper_check(page)  # again, and the tab closed this time
    assert_busy(process)
    context.close()
    idle_after = seconds_until_idle(process)
    assert idle_after - 0.25 <= 1.0, f"the check went on {idle_after:.2f} s after the close"


def reference_max_dtl_kn(preset: str) -> float:
    """max |DTL| (kN) of a paper design over the default bump, from the model itself."""
    return QuarterCar.preset(preset).bump_response(Bump()).metrics().max_abs_dtl / 1e3


SOURCE_ID_JS = "() => Bokeh.documents[0].get_model_by_name('time:Current design').id"


def wait_until(page, condition, what: str, timeout: float = 60.0) -> None:
    """Let the page run until ``condition()`` (a check on what the routes or the console
    saw) holds, failing with ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"{what} within {timeout:.0f} s")
        page.wait_for_timeout(100)


def test_a_dropped_websocket_reconnects_to_the_same_session(browser, server):
    """The connection really closes (a proxy's idle timeout, Wi-Fi roaming) and stays down
    for a while: the page comes back by itself to the same session, and a click made while
    it was down reaches the server once it is back (client_fixes keeps it) instead of being
    dropped ("not connected so cannot send")."""
    url, _process = server
    context, page = new_page(browser)
    routes = []
    down = {"refuse": False}
    console = []
    page.on("console", lambda message: console.append(message.text))

    def route(ws):
        if down["refuse"]:
            ws.close(code=1006, reason="server unreachable")  # this attempt fails
            return
        routes.append((ws, ws.connect_to_server()))

    page.route_web_socket("**/app/ws*", route)
    ga, pso = reference_max_dtl_kn("sun2007_ga"), reference_max_dtl_kn("paper_pso")
    try:
        page.goto(url, timeout=LOAD_TIMEOUT_MS)
        page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)
        page.get_by_role("button", name="Sun 2007 GA").click()  # the student's change
        page.wait_for_function(f"() => ({MAX_DTL_JS})() > {ga} - 0.01",
                               timeout=UPDATE_TIMEOUT_MS)
        source_id = page.evaluate(SOURCE_ID_JS)
        page.evaluate("() => Bokeh.set_log_level('debug')")  # to see the click kept
        assert len(routes) == 1
        down["refuse"] = True
        page_side, server_side = routes[0]
        page_side.close(code=1006, reason="dropped")
        server_side.close()
        # the drop, then the first reconnection attempt refused: the page is offline
        wait_until(page, lambda: sum("Lost websocket" in text for text in console) >= 2,
                   "the page did not see the drop and a failed reconnection")
        page.get_by_role("button", name="Paper PSO").click()
        wait_until(page, lambda: any("Keeping a change" in text for text in console),
                   "the click made while offline was not kept")
        down["refuse"] = False
        wait_until(page, lambda: len(routes) >= 2, "the page did not open a new websocket")
        # the server got the kept click: the PSO design, in the same session (a new
        # session's document would have new model ids)
        page.wait_for_function(f"() => Math.abs(({MAX_DTL_JS})() - {pso}) < 0.01",
                               timeout=UPDATE_TIMEOUT_MS)
        assert page.evaluate(SOURCE_ID_JS) == source_id
        page.get_by_role("button", name="Sun 2007 GA").click()  # and changes still work
        page.wait_for_function(f"() => Math.abs(({MAX_DTL_JS})() - {ga}) < 0.01",
                               timeout=UPDATE_TIMEOUT_MS)
        assert page.errors == []
    finally:
        context.close()


def test_a_websocket_dropped_in_the_middle_of_a_message_reconnects_and_works(browser, server):
    """The drop falls between two frames of one Bokeh message (likely under load, when a
    plot's patch is several frames): exactly the patch that carries the click's new time
    histories is cut after its header frame. The reconnected page must read the new socket
    from a message's start and re-pull the server's document with its binary arrays
    (dashboard/client_fixes.py), so it shows the design the lost patch carried, and
    changes still go both ways."""
    url, _process = server
    context, page = new_page(browser)
    routes = []
    cut = {"source": None, "held": [], "done": False}

    def route(ws):
        to_server = ws.connect_to_server()
        routes.append(ws)

        def from_server(message):
            if cut["done"] and ws is routes[0]:
                return  # the dropped socket: nothing more reaches the page
            held = cut["held"]
            if cut["source"] is not None and not cut["done"] and (
                    held or (isinstance(message, str) and PATCH_HEADER.search(message))):
                held.append(message)  # a patch's header, metadata, content: which patch?
                if len(held) < 3:
                    return
                cut["held"] = []
                if isinstance(held[2], str) and cut["source"].search(held[2]):
                    ws.send(held[0])  # its header frame reaches the page, then the drop
                    ws.close(code=1006, reason="dropped mid-message")
                    to_server.close()
                    cut["done"] = True
                    return
                for frame in held:
                    ws.send(frame)
                return
            ws.send(message)

        to_server.on_message(from_server)

    page.route_web_socket("**/app/ws*", route)
    ga, pso = reference_max_dtl_kn("sun2007_ga"), reference_max_dtl_kn("paper_pso")
    try:
        page.goto(url, timeout=LOAD_TIMEOUT_MS)
        page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)
        source_id = page.evaluate(SOURCE_ID_JS)
        cut["source"] = re.compile(rf'"id"\s*:\s*"{re.escape(source_id)}"')
        page.get_by_role("button", name="Sun 2007 GA").click()  # its new data: cut
        wait_until(page, lambda: cut["done"] and len(routes) >= 2,
                   "the time plot's patch was not cut and followed by a new websocket")
        # only the re-pulled document can bring the GA design the cut patch carried
        page.wait_for_function(f"() => Math.abs(({MAX_DTL_JS})() - {ga}) < 0.01",
                               timeout=UPDATE_TIMEOUT_MS)
        page.get_by_role("button", name="Paper PSO").click()
        page.wait_for_function(f"() => Math.abs(({MAX_DTL_JS})() - {pso}) < 0.01",
                               timeout=UPDATE_TIMEOUT_MS)
        page.get_by_role("button", name="Sun 2007 GA").click()
        page.wait_for_function(f"() => Math.abs(({MAX_DTL_JS})() - {ga}) < 0.01",
                               timeout=UPDATE_TIMEOUT_MS)
        assert page.evaluate(SOURCE_ID_JS) == source_id  # the same session throughout
        assert page.errors == []
    finally:
        context.close()


@pytest.mark.timeout(600)
def test_a_page_whose_session_token_expired_reloads_itself_with_its_settings_and_run(browser):
    """Bokeh refuses a reconnection once the page's session token has expired (300 s by
    default, for a bare ``panel serve``): a page open that long whose websocket drops would
    retry for ever. It reloads itself instead once the server answers (dashboard/links.py):
    a new session, the settings from its URL and the finished run taken over
    (dashboard/carry.py), and changes work again. Here the token lives 8 s."""
    port = free_port()
    url = f"http://127.0.0.1:{port}/app"
    process = start_server(panel_serve_command(port) + ["--session-token-expiration", "8"], url)
    context, page = new_page(browser)
    routes = []
    page.route_web_socket("**/app/ws*", lambda ws: routes.append((ws, ws.connect_to_server())))
    ga = QuarterCar.preset("sun2007_ga")
    try:
        loaded = time.monotonic()
        page.goto(f"{url}?pso_n=6&pso_it=10&pso_seed=3", timeout=LOAD_TIMEOUT_MS)
        page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)
        page.get_by_role("button", name="Sun 2007 GA").click()
        page.wait_for_function(
            f"() => new URLSearchParams(window.location.search).get('ks') === '{ga.ks:.1f}'",
            timeout=UPDATE_TIMEOUT_MS)
        open_tab(page, "Optimisation")
        page.get_by_role("button", name="▶ Run").click()
        page.get_by_text("Finished after 10 iterations").wait_for(timeout=UPDATE_TIMEOUT_MS)
        time.sleep(max(0.0, loaded + 9.0 - time.monotonic()))  # the page's token has expired
        page.evaluate("() => { window.__old_page = true; }")
        page_side, server_side = routes[0]
        page_side.close(code=1006, reason="dropped")
        server_side.close()
        page.wait_for_function("() => window.__old_page === undefined",
                               timeout=UPDATE_TIMEOUT_MS)  # reloaded by itself
        page.get_by_text("This session's last run: 10 iterations").wait_for(
            timeout=UPDATE_TIMEOUT_MS)
        assert "carry" not in page.url and f"ks={ga.ks:.1f}" in page.url
        open_tab(page, "Time domain")
        reference = reference_max_dtl_kn("sun2007_ga")
        page.wait_for_function(f"() => Math.abs(({MAX_DTL_JS})() - {reference}) < 0.01",
                               timeout=UPDATE_TIMEOUT_MS)
        page.get_by_role("button", name="Paper PSO").click()  # the new session works
        page.wait_for_function(f"() => ({MAX_DTL_JS})() < {reference} - 5",
                               timeout=UPDATE_TIMEOUT_MS)
        assert page.errors == []
    finally:
        context.close()
        stop_server(process)


@pytest.mark.timeout(300)
def test_sigterm_stops_the_runs_and_exits_within_two_seconds_quietly():
    """A platform's SIGTERM (a restart, a deploy): the server ends its cluster's worker
    processes and exits within 2 s, with none of asyncio's or Dask's tracebacks."""
    import signal
    import subprocess

    from conftest import REPO_ROOT

    port = free_port()
    url = f"http://127.0.0.1:{port}/app"
    process = subprocess.Popen(panel_serve_command(port), cwd=REPO_ROOT, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 180
        wait_for_http(url, timeout=180)  # the page's template request starts the cluster
        server = psutil.Process(process.pid)
        while time.monotonic() < deadline and worker_count(server) < 1:
            time.sleep(0.25)
        assert worker_count(server) >= 1, "the cluster's workers never started"
        time.sleep(2.0)
        asked = time.monotonic()
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=30)
        took = time.monotonic() - asked
    finally:
        if process.poll() is None:
            process.kill()
    output = process.stdout.read()
    assert took <= 2.0, f"exited {took:.2f} s after SIGTERM"
    assert "Task exception was never retrieved" not in output
    assert "Failed sending message" not in output


def worker_count(process: psutil.Process) -> int:
    count = 0
    for member in process.children(recursive=True):
        try:
            count += any("spawn_main" in part for part in member.cmdline())
        except psutil.Error:
            pass
    return count


def _pull_until_plotted(url: str, say_drawn: bool, timeout: float = 60.0) -> float:
    """A Bokeh client session (no browser, so no page script) that says the document is
    ready, and sets the header pane's ``drawn`` only if ``say_drawn``; seconds until the
    time plot's data arrives."""
    import threading

    import panel.models.layout  # noqa: F401  (the page's Panel models, for the client)
    import panel.models.tabulator  # noqa: F401
    import panel.models.widgets  # noqa: F401
    from bokeh.client import pull_session
    from bokeh.events import DocumentReady

    import dashboard.page  # noqa: F401  (the app's own models)

    began = time.monotonic()
    client: dict = {}
    connected = threading.Event()

    def run_client() -> None:  # its own thread and loop (the test's thread may run one)
        try:
            session = pull_session(url=url)
            client["session"] = session
            if say_drawn:
                pane = next(m for m in list(session.document.models)
                            if getattr(m, "data", None) is not None
                            and "drawn" in m.data.properties())
                pane.data.drawn = True
            session.document.callbacks.send_event(DocumentReady())
        except Exception as error:  # reported by the test's thread
            client["error"] = error
            return
        finally:
            connected.set()
        session._connection.loop_until_closed()

    threading.Thread(target=run_client, daemon=True).start()
    assert connected.wait(timeout), "the client session did not connect"
    assert "error" not in client, client.get("error")
    session = client["session"]
    document, connection = session.document, session._connection

    def plotted() -> bool:
        try:
            source = document.get_model_by_name("time:Current design")
            return source is not None and len(source.data.get("t", [])) > 0
        except RuntimeError:  # the client's loop changed the document while we looked
            return False

    try:
        while time.monotonic() - began < timeout:
            if plotted():
                return time.monotonic() - began
            time.sleep(0.05)
        pytest.fail(f"no time plot within {timeout:.0f} s (drawn said: {say_drawn})")
    finally:
        connection.io_loop.add_callback(session.close)


HOLD_AFTER_DRAWN_JS = """(() => {
  // Everything the page sends after its header pane's 'drawn' change (document_ready among
  // it) waits 1.5 s, in order: what a loaded server or network does to a first page.
  const send = WebSocket.prototype.send;
  let state = "pass";
  const held = [];
  WebSocket.prototype.send = function (data) {
    if (state === "hold") { held.push([this, data]); return; }
    const sent = send.call(this, data);
    if (state === "pass" && typeof data === "string" && data.includes('"attr":"drawn"')) {
      state = "hold";
      setTimeout(() => { state = "sent"; for (const [socket, d] of held) send.call(socket, d); },
                 1500);
    }
    return sent;
  };
})();"""


def test_a_page_whose_document_ready_arrives_late_still_gets_its_content(browser, server):
    """The header pane's 'drawn' message can reach the server before the page's
    document_ready; a page built in between lost its whole content (Panel drops the changes of
    a session it does not count as connected), and stayed on its loading indicator for good:
    once in about 60 first pages of a fresh server, on CI. The build now waits for both."""
    url, _process = server
    pso = reference_max_dtl_kn("paper_pso")
    context, page = new_page(browser)
    try:
        page.add_init_script(HOLD_AFTER_DRAWN_JS)
        page.goto(url, timeout=LOAD_TIMEOUT_MS)
        page.wait_for_function(READY_JS, timeout=UPDATE_TIMEOUT_MS)
        page.wait_for_function(f"() => Math.abs(({MAX_DTL_JS})() - {pso}) < 0.01",
                               timeout=UPDATE_TIMEOUT_MS)  # the default design's response
        assert page.errors == []
    finally:
        context.close()


def test_a_client_that_runs_no_script_still_gets_its_page(server):
    """The page's content is built when its header script says the template is drawn
    (so a reloaded tab's token arrives first: dashboard.carry.PageDrawn); a client without
    scripts gets it after the fallback delay instead of never."""
    url, _process = server
    _pull_until_plotted(url, say_drawn=True)  # a warm server: the model imported, compiled
    said = _pull_until_plotted(url, say_drawn=True)
    silent = _pull_until_plotted(url, say_drawn=False)
    assert said < PageDrawn.FALLBACK_S, f"the drawn page took {said:.2f} s"
    assert silent >= PageDrawn.FALLBACK_S, f"built after {silent:.2f} s, before the fallback"


def test_pages_opened_at_once_get_each_model_sent_once(server, monkeypatch):
    """Ten Bokeh client sessions at once (a class arriving): no page is sent a model it
    already has. With the build run inside the server's handling of the page's
    document_ready, later patches sent stylesheet models again in full ("reference already
    known" in the client, 4-12 times in six pages); it now runs on the tick after it."""
    import threading

    from bokeh.core import serialization

    url, _process = server
    _pull_until_plotted(url, say_drawn=True)  # a warm server
    resent: list[str] = []
    decode = serialization.Deserializer._decode_object_ref

    def counting_decode(self, obj):
        if obj["id"] in self._references:
            resent.append(obj["name"])
        return decode(self, obj)

    monkeypatch.setattr(serialization.Deserializer, "_decode_object_ref", counting_decode)
    errors: list[BaseException] = []

    def student() -> None:
        try:
            _pull_until_plotted(url, say_drawn=True)
        except BaseException as error:  # reported below, on the test's thread
            errors.append(error)

    students = [threading.Thread(target=student) for _ in range(10)]
    for thread in students:
        thread.start()
    for thread in students:
        thread.join(120)
    assert not errors, errors
    assert resent == []
