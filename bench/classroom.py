"""A classroom on one server: ``panel serve dashboard/app.py`` with N students, measured.

Starts the server itself on a free loopback port exactly as ``tests/conftest.py``
(``panel_serve_command``) does, plus ``--check-unused-sessions 1000
--unused-session-lifetime 2000`` so closed sessions are cleaned up within seconds.

Clients (2 cores cannot run a browser per student):

* students are **Bokeh client sessions** (``bokeh.client.pull_session``, one websocket and one
  Tornado loop per student, each on its own thread). A student sets the header pane's
  ``drawn`` and sends ``DocumentReady`` as a browser does after loading (the app builds the
  page content then, ``dashboard.carry.PageDrawn``), waits for the time plot's
  data, and for a run switches to the Optimisation tab and clicks Run (a ``ButtonClick``
  event on the Run button's model);
* one **real Chromium page** (Playwright, ``/usr/bin/chromium``) is the *observer* for the
  slider latency: from setting the damping c_s slider's model to the new DTL data arriving in
  the time plot's ``ColumnDataSource`` (``performance.now()`` in the page).

Figures (each beside its reference measured in this same run: the N = 1 figures, or one run
alone; ratios first, the machine is shared and noisy):

1. first plot per session when N students open within ``--window`` s (median, p90, max),
   from the websocket request to the plot data in the client's document;
2. server CPU seconds per new session (psutil: the web process; the Dask worker processes
   and the rest of the process tree separately);
3. slider -> plot latency in the observer page: idle, and while 10 runs go (started by
   other students pressing Run; the default PSO run 70 x 2000);
4. run times (click -> Run re-enabled) of 10 concurrent default runs vs one alone (the
   median of three), and the ideal makespan 10 x one / workers: once with the observer's
   page open and left alone, once while it moves the slider (the latency of 3); the CPU of
   the web process, of the workers and of the bench's own clients beside them;
5. RSS of the web process and of the whole process tree at start, after the first session,
   and after ``--cycles`` open/close cycles (after the unused-session cleanup).

Bounded: every wait has a timeout, the server is stopped at the end. ``--quick`` (about a
minute on an idle machine) is N = 1, 3, 3 concurrent runs, 5 cycles and 5 slider changes;
``--runs 0`` skips the runs and the observer.

``--profile FILE`` runs the server under cProfile (its main thread: the event loop, where
every session callback runs) and writes the profile when the server stops.

Usage: ``.venv/bin/python bench/classroom.py [--quick] [--students 1,10,30] [--runs 10]
[--cycles 100] [--changes 10] [--window 2] [--profile /tmp/server.prof]``
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from tests.conftest import (  # noqa: E402  (the same server as the browser tests)
    CHROMIUM,
    CHROMIUM_ARGS,
    free_port,
    panel_serve_command,
    stop_server,
    wait_for_http,
)

CLEANUP_ARGS = ["--check-unused-sessions", "1000", "--unused-session-lifetime", "2000"]
TIME_SOURCE = "time:Current design"
RUN_LABEL = "\u25b6 Run"
FINISHED = re.compile(r"evaluations, ([0-9.]+) s")
POLL_S = 0.02
ALONE_REPEATS = 3
"""Runs alone, one after another: their median is the reference (one run alone varied
1.15-1.53 s between bench runs)."""

PAGE_HELPERS = """
window.__bench = {
  models() {
    const out = [];
    for (const doc of Bokeh.documents) {
      const all = doc._all_models ? doc._all_models.values() : doc.all_models;
      for (const m of all) out.push(m);
    }
    return out;
  },
  byName(name) { return this.models().find(m => m.name === name) || null; },
  dampingSlider(value) {
    return this.models().find(m => typeof m.start === 'number' && typeof m.end === 'number'
                              && m.step === 100 && Math.abs(m.value - value) < 1e-6) || null;
  },
  sliderLatency(slider, value) {
    const source = this.byName('__SOURCE__');
    return new Promise((resolve, reject) => {
      let t0 = 0;
      const done = () => {
        source.properties.data.change.disconnect(done, this);
        clearTimeout(timer);
        resolve(performance.now() - t0);
      };
      const timer = setTimeout(() => reject(new Error('no plot update within 60 s')), 60000);
      source.properties.data.change.connect(done, this);
      t0 = performance.now();
      slider.value = value;
    });
  },
};
""".replace("__SOURCE__", TIME_SOURCE)


def _import_client_models() -> None:
    """The Panel/HoloViews Bokeh models a pulled document refers to."""
    import holoviews.plotting.bokeh  # noqa: F401
    import panel.models  # noqa: F401
    import panel.models.layout  # noqa: F401
    import panel.models.tabulator  # noqa: F401
    import panel.models.widgets  # noqa: F401

    import dashboard.page  # noqa: F401  (any custom model the app defines)


# -- one student: a Bokeh client session on its own thread ---------------------------------
class Student:
    """A websocket client of the app on its own thread (its own Tornado loop).

    Everything that touches the client's document runs on that loop (``_call``); waits poll
    predicates there every 20 ms and return the time they became true.
    """

    def __init__(self, url: str):
        self.url = url
        self.session = None
        self.error: BaseException | None = None
        self.t_open = self.t_plot = None
        self._connected = threading.Event()
        self._plot = threading.Event()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._main, daemon=True, name="student")

    def open(self) -> Student:
        self.t_open = time.monotonic()
        self._thread.start()
        return self

    def _main(self) -> None:
        from bokeh.client import pull_session
        from bokeh.events import DocumentReady

        try:
            self.session = pull_session(url=self.url)
            self._say_drawn()  # as the page's script does in a browser (dashboard.carry)
            self.session.document.callbacks.send_event(DocumentReady())
            self._connected.set()
            self._watch(lambda: self._has_plot(), self._plot, "t_plot")
            self.session._connection.loop_until_closed()
        except BaseException as error:  # reported by the waits
            self.error = error
            self._connected.set()
            self._plot.set()
        finally:
            self._closed.set()
            loop = getattr(getattr(self.session, "_connection", None), "io_loop", None)
            if loop is not None:
                loop.close(all_fds=True)

    def _say_drawn(self) -> None:
        """Set the ``PageDrawn`` header pane's ``drawn``, which starts the page's build."""
        for model in list(self.session.document.models):
            data = getattr(model, "data", None)
            if data is not None and "drawn" in data.properties():
                data.drawn = True
                return

    def _call(self, function) -> None:
        self.session._connection.io_loop.add_callback(function)

    def _watch(self, predicate, event: threading.Event, attr: str | None = None) -> None:
        """On the loop: poll ``predicate`` every 20 ms; set ``event`` (and ``attr``)."""
        from tornado.ioloop import IOLoop

        loop = IOLoop.current()

        def check():
            try:
                ok = predicate()
            except RuntimeError:  # the document changed while we looked: look again
                ok = False
            if ok:
                if attr:
                    setattr(self, attr, time.monotonic())
                event.set()
            elif not self._closed.is_set():
                loop.call_later(POLL_S, check)

        check()

    def _models(self, kind: str):
        return [m for m in list(self.session.document.models) if type(m).__name__ == kind]

    def _find(self, kind: str, test):
        return next((m for m in self._models(kind) if test(m)), None)

    def _has_plot(self) -> bool:
        source = self._find("ColumnDataSource", lambda m: m.name == TIME_SOURCE)
        return source is not None and any(len(v) for v in source.data.values())

    def wait_plot(self, timeout: float) -> float | None:
        """Seconds from ``open`` to the first plot data (None on timeout or error)."""
        if not self._plot.wait(timeout) or self.error is not None:
            return None
        return self.t_plot - self.t_open

    # -- a run --------------------------------------------------------------------------
    def prepare_run(self, timeout: float = 120.0) -> bool:
        """Open the Optimisation tab and wait for its Run button to be enabled."""
        shown = threading.Event()

        def show_tab():
            tabs = self._find("Tabs", lambda m: any(
                getattr(t, "title", "") == "Optimisation" for t in m.tabs))
            tabs.active = [t.title for t in tabs.tabs].index("Optimisation")
            self._watch(lambda: self._run_button() is not None
                        and not self._run_button().disabled, shown)

        self._call(show_tab)
        return shown.wait(timeout)

    def _run_button(self):
        return self._find("Button", lambda m: m.label == RUN_LABEL)

    def run(self, started: threading.Event | None = None, timeout: float = 600.0):
        """Click Run; (seconds click -> Run enabled again, worker's elapsed s) or None."""
        from bokeh.events import ButtonClick

        box: dict = {}
        busy, done = threading.Event(), threading.Event()

        def click():
            button = self._run_button()
            box["t0"] = time.monotonic()
            self.session.document.callbacks.send_event(ButtonClick(button))

            def finished():
                if not busy.is_set():
                    if button.disabled:
                        busy.set()
                    return False
                return not button.disabled

            self._watch(finished, done)

        self._call(click)
        if not busy.wait(timeout):
            return None
        if started is not None:
            started.set()
        if not done.wait(timeout):
            return None
        wall = time.monotonic() - box["t0"]
        elapsed = []

        def read_status():
            for m in self._models("HTML") + self._models("Markdown"):
                match = FINISHED.search(str(getattr(m, "text", "")))
                if match:
                    elapsed.append(float(match.group(1)))
            box["read"] = True

        self._call(read_status)
        deadline = time.monotonic() + 5
        while "read" not in box and time.monotonic() < deadline:
            time.sleep(0.01)
        return wall, (elapsed[0] if elapsed else float("nan"))

    def close(self, timeout: float = 10.0) -> None:
        if self.session is not None and not self._closed.is_set():
            self._call(self.session.close)
        self._closed.wait(timeout)


# -- the server -----------------------------------------------------------------------------
class Server:
    """``panel serve dashboard/app.py`` as the tests start it, with psutil on its tree."""

    def __init__(self, profile: str | None = None, extra_args: tuple[str, ...] = ()):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}/app"
        command = panel_serve_command(self.port) + CLEANUP_ARGS + list(extra_args)
        if profile:
            command = [command[0], "-m", "cProfile", "-o", profile, "-m", *command[2:]]
        self.profile = profile
        # tests/conftest.py's start_server, split so the RSS is read before the first request
        self.process = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True)
        self.ps = psutil.Process(self.process.pid)
        threading.Thread(target=self._drain, daemon=True).start()
        try:
            self._wait_listening(120.0)
            time.sleep(0.5)
            self.rss_unrequested = self.rss()
            wait_for_http(self.url)  # the tests' probe: a page request (opens one session)
        except Exception:
            stop_server(self.process)
            raise

    def _wait_listening(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"server exited with {self.process.returncode}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1):
                    return
            except OSError:
                time.sleep(0.1)
        raise TimeoutError("the server did not listen in time")

    def _drain(self) -> None:
        for _line in self.process.stdout:  # a full pipe would block the server's log
            pass

    def _tree(self) -> list[psutil.Process]:
        try:
            return self.ps.children(recursive=True)
        except psutil.Error:
            return []

    def cpu(self) -> tuple[float, float]:
        """(web process CPU s, CPU s of the rest of the tree: Dask scheduler-less workers)."""
        own = sum(self.ps.cpu_times()[:2])
        rest = 0.0
        for child in self._tree():
            try:
                rest += sum(child.cpu_times()[:2])
            except psutil.Error:
                pass
        return own, rest

    def rss(self) -> tuple[float, float, int]:
        """(web process RSS MB, whole tree RSS MB, processes in the tree)."""
        own = self.ps.memory_info().rss
        tree = own
        children = self._tree()
        for child in children:
            try:
                tree += child.memory_info().rss
            except psutil.Error:
                pass
        return own / 2**20, tree / 2**20, 1 + len(children)

    def stop(self) -> None:
        if self.profile:  # a clean exit writes the profile
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=30)
                return
            except Exception:
                pass
        stop_server(self.process)


# -- measurements ---------------------------------------------------------------------------
def stats(values: list[float]) -> tuple[float, float, float]:
    """(median, p90, max); NaNs when empty."""
    if not values:
        return (float("nan"),) * 3
    p90 = statistics.quantiles(values, n=10, method="inclusive")[-1] if len(values) > 1 \
        else values[0]
    return statistics.median(values), p90, max(values)


def open_classroom(server: Server, n: int, window: float, timeout: float):
    """N students open within ``window`` s: their first-plot times and CPU per session."""
    cpu0 = server.cpu()
    t0 = time.monotonic()
    students = []
    for i in range(n):
        delay = t0 + window * i / max(n - 1, 1) - time.monotonic()
        if n > 1 and delay > 0:
            time.sleep(delay)
        students.append(Student(server.url).open())
    times = [s.wait_plot(max(1.0, t0 + timeout - time.monotonic())) for s in students]
    time.sleep(0.5)  # the last patches
    cpu1 = server.cpu()
    failed = sum(t is None for t in times)
    return students, [t for t in times if t is not None], failed, \
        (cpu1[0] - cpu0[0]) / n, (cpu1[1] - cpu0[1]) / n, time.monotonic() - t0


def idle_cpu_rate(server: Server, seconds: float = 5.0) -> tuple[float, float]:
    """CPU s per s of the web process and of the rest of the tree with no session open."""
    cpu0, t0 = server.cpu(), time.monotonic()
    time.sleep(seconds)
    cpu1, t1 = server.cpu(), time.monotonic()
    return (cpu1[0] - cpu0[0]) / (t1 - t0), (cpu1[1] - cpu0[1]) / (t1 - t0)


def close_all(students: list[Student]) -> None:
    for s in students:
        s.close()


def wait_cleanup(server: Server, seconds: float = 5.0) -> None:
    """Let the unused-session check (every 1 s, lifetime 2 s) discard closed sessions."""
    time.sleep(seconds)


class Observer:
    """One real Chromium page on the app, for the slider -> plot latency."""

    def __init__(self, url: str):
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self.browser = self._pw.chromium.launch(executable_path=CHROMIUM, headless=True,
                                                args=CHROMIUM_ARGS)
        self.page = self.browser.new_page(viewport={"width": 1400, "height": 900})
        self.page.add_init_script(script=PAGE_HELPERS)
        self.page.goto(url, timeout=180_000)
        self.page.wait_for_function(
            f"() => window.Bokeh && window.__bench.byName('{TIME_SOURCE}') !== null"
            " && window.__bench.dampingSlider(21053) !== null", timeout=180_000, polling=50)
        self.page.evaluate("() => { window.__slider = window.__bench.dampingSlider(21053); }")
        self.page.wait_for_timeout(1000)
        self._i = 0

    def latency_ms(self) -> float:
        self._i += 1
        value = 15_000.0 + 500.0 * (self._i % 12)
        return self.page.evaluate(
            f"() => window.__bench.sliderLatency(window.__slider, {value})")

    def latencies(self, n: int, until=None) -> list[float]:
        """``n`` changes 150 ms apart (or as many as fit while ``until()`` is false)."""
        out = []
        while len(out) < n or (until is not None and not until()):
            if until is not None and until() and out:
                break
            out.append(self.latency_ms())
            self.page.wait_for_timeout(150)
            if until is None and len(out) >= n:
                break
        return out

    def close(self) -> None:
        self.browser.close()
        self._pw.stop()


def concurrent_runs(students: list[Student], timeout: float) -> list:
    """Every student clicks Run at once; their (wall s, worker elapsed s) when done."""
    results: list = [None] * len(students)
    started = [threading.Event() for _ in students]

    def one(i):
        results[i] = students[i].run(started[i], timeout=timeout)

    threads = [threading.Thread(target=one, args=(i,), daemon=True)
               for i in range(len(students))]
    for thread in threads:
        thread.start()
    return results, threads, started


def timed_batch(server: Server, runners: list[Student], timeout: float, observer=None):
    """Every runner presses Run at once (``observer``, if given, moves its slider while the
    runs go): (results, makespan s, (web, rest) CPU s per run, the bench's clients' CPU s
    per run, the observer's latencies)."""
    cpu_a, own_a = server.cpu(), client_cpu(server)
    began = time.monotonic()
    results, threads, started = concurrent_runs(runners, timeout)
    latencies = []
    if observer is not None:
        for event in started:
            event.wait(timeout)
        latencies = observer.latencies(3, until=lambda: not any(t.is_alive() for t in threads))
    for thread in threads:
        thread.join(timeout)
    makespan = time.monotonic() - began
    cpu_b, own_b = server.cpu(), client_cpu(server)
    runs = len(runners)
    run_cpu = tuple((b - a) / runs for a, b in zip(cpu_a, cpu_b, strict=True))
    return results, makespan, run_cpu, (own_b - own_a) / runs, latencies


def client_cpu(server: Server) -> float:
    """CPU s of this bench process and its children but the server's tree (the students'
    Bokeh clients, the observer's Chromium and Playwright): on this machine they share the
    cores with the server, in a classroom they run on the students' own machines."""
    me = psutil.Process()
    total = sum(me.cpu_times()[:2])
    servers = {server.ps.pid} | {p.pid for p in server._tree()}
    for child in me.children(recursive=True):
        if child.pid in servers:
            continue
        try:
            total += sum(child.cpu_times()[:2])
        except psutil.Error:
            pass
    return total


def batch_lines(label: str, done: list, makespan: float, alone, ideal: float,
                runs: int) -> list[str]:
    """One batch of concurrent runs beside the run alone and the ideal makespan."""
    walls = [r[0] for r in done]
    return [
        f"   {label:15s}: median {statistics.median(walls) / alone[0]:.1f} x alone, last "
        f"{makespan / alone[0]:.1f} x alone; makespan / (runs x alone / cores) = "
        f"{makespan / ideal:.2f}",
        f"                    {fmt(walls)}; makespan {makespan:.2f} s vs ideal {ideal:.2f} s; "
        f"worker elapsed median {statistics.median(r[1] for r in done):.2f} s; "
        f"{len(done)}/{runs} finished",
    ]


def fmt(values, unit="s", scale=1.0, digits=2) -> str:
    med, p90, top = stats([v * scale for v in values])
    return f"median {med:.{digits}f} {unit}, p90 {p90:.{digits}f}, max {top:.{digits}f}"


def main() -> None:  # noqa: C901, PLR0915  (one linear script)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--students", default="1,10,30", help="N students, comma-separated")
    parser.add_argument("--runs", type=int, default=10, help="concurrent default runs")
    parser.add_argument("--cycles", type=int, default=100, help="open/close cycles for RSS")
    parser.add_argument("--changes", type=int, default=10, help="slider changes (idle)")
    parser.add_argument("--window", type=float, default=2.0, help="s over which N open")
    parser.add_argument("--timeout", type=float, default=300.0, help="per phase, s")
    parser.add_argument("--max-wall", type=float, default=1500.0,
                        help="s after which the open/close cycles stop early")
    parser.add_argument("--quick", action="store_true", help="about a minute: N=1,5, 4 runs")
    parser.add_argument("--no-browser", action="store_true", help="skip the Chromium observer")
    parser.add_argument("--profile", help="run the server under cProfile, write to this file")
    args = parser.parse_args()
    if args.quick:
        args.students, args.runs, args.cycles, args.changes = "1,3", 3, 5, 5
        args.timeout = min(args.timeout, 120.0)
    counts = [int(n) for n in args.students.split(",") if n.strip()]
    _import_client_models()
    # Bokeh's client handles each websocket message one recursion level deeper
    # (ClientConnection._next -> _handle_messages -> _next ...): a student receiving a run's
    # progress for minutes passes the default limit and its loop stops. Room for ~10^5.
    sys.setrecursionlimit(200_000)
    threading.stack_size(256 * 2**20)
    began = time.monotonic()
    load0 = os.getloadavg()
    lines: list[str] = []

    def phase(text: str) -> None:
        print(f"[{time.monotonic() - began:6.1f} s, load {os.getloadavg()[0]:.1f}] {text}",
              file=sys.stderr, flush=True)

    def say(text: str) -> None:
        print(text, flush=True)
        lines.append(text)

    server = Server(args.profile)
    workers = None
    try:
        rss_start = server.rss()
        phase("server up; the first session")
        first = Student(server.url).open()
        first_plot = first.wait_plot(args.timeout)
        time.sleep(3.0)  # the cluster start (background) and numba warm-up settle
        rss_first = server.rss()
        workers = rss_first[2]
        first.close()
        wait_cleanup(server)
        idle_rate = idle_cpu_rate(server)

        # 1, 2: N students at once
        classroom = {}
        for n in counts:
            phase(f"{n} students")
            students, times, failed, cpu_web, cpu_rest, took = open_classroom(
                server, n, args.window if n > 1 else 0.0, args.timeout)
            cpu_net = cpu_web - idle_rate[0] * took / n
            classroom[n] = (times, failed, cpu_web, cpu_net, cpu_rest)
            close_all(students)
            wait_cleanup(server)

        # 3, 4: observer latencies idle and under runs; run times alone and concurrent
        results, alone, idle, busy, ready, makespan = [], None, [], [], [], 0.0
        busy_results, busy_makespan = [], 0.0
        run_cpu_alone = run_cpu_batch = run_cpu_busy = (float("nan"),) * 2
        client_cpu_batch = client_cpu_busy = float("nan")
        if args.runs:
            phase(f"{args.runs} runners and the observer")
            runners = [Student(server.url).open() for _ in range(args.runs)]
            for s in runners:
                s.wait_plot(args.timeout)
            ready = [s.prepare_run(args.timeout) for s in runners]
            observer = None if args.no_browser else Observer(server.url)
            idle = observer.latencies(args.changes) if observer else []
            phase(f"one run alone, {ALONE_REPEATS} times")
            cpu_a = server.cpu()
            singles = [runners[0].run(timeout=args.timeout) for _ in range(ALONE_REPEATS)]
            cpu_b = server.cpu()
            singles = [r for r in singles if r is not None]
            if singles:  # the median run (wall, worker elapsed): one run is a noisy reference
                alone = sorted(singles)[len(singles) // 2]
            run_cpu_alone = tuple((b - a) / ALONE_REPEATS
                                  for a, b in zip(cpu_a, cpu_b, strict=True))
            time.sleep(1.0)
            # 4: the runs' own figure, the observer's page open but left alone
            phase(f"{args.runs} runs at once, the observer idle")
            results, makespan, run_cpu_batch, client_cpu_batch, _ = timed_batch(
                server, runners, args.timeout)
            time.sleep(1.0)
            # 3: the observer's slider while the runs go (and those runs' times beside it)
            if observer:
                phase(f"{args.runs} runs at once, the observer moving the slider")
                busy_results, busy_makespan, run_cpu_busy, client_cpu_busy, busy = timed_batch(
                    server, runners, args.timeout, observer)
                observer.close()
            close_all(runners)
            wait_cleanup(server)

        # 5: RSS after open/close cycles
        phase(f"{args.cycles} open/close cycles")
        rss_before_cycles = server.rss()
        cycle_fail = 0
        cycles_done = 0
        for _ in range(args.cycles):
            if time.monotonic() - began > args.max_wall:
                break
            cycles_done += 1
            s = Student(server.url).open()
            if s.wait_plot(args.timeout) is None:
                cycle_fail += 1
            s.close()
        wait_cleanup(server, 8.0)
        rss_cycles = server.rss()
        cpu_total = server.cpu()
    finally:
        server.stop()
    load1 = os.getloadavg()

    # -- the table ------------------------------------------------------------------------
    say("bench/classroom.py: panel serve dashboard/app.py (tests' command + "
        + " ".join(CLEANUP_ARGS) + ")")
    say(f"clients: students = Bokeh client sessions (pull_session, one websocket each); "
        f"observer = {'none' if args.no_browser else 'one headless Chromium page'}; "
        f"{os.cpu_count()} cores, server tree {workers} processes")
    say(f"load average (1/5/15 min): before {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, "
        f"after {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}; "
        f"wall {time.monotonic() - began:.0f} s")
    say(f"first session on the fresh server: first plot {first_plot or float('nan'):.2f} s")
    ref_n = counts[0]
    ref_times, _, _, ref_cpu, _ = classroom[ref_n]
    ref_med = stats(ref_times)[0]
    say(f"\n1-2. N students opening within {args.window:g} s (reference: N = {ref_n})")
    say(f"{'N':>4} {'med/ref':>8} {'p90/ref':>8} {'max/ref':>8} {'median':>8} {'p90':>8} "
        f"{'max':>8} {'fail':>5} {'CPU/sess web':>13} {'net':>6} {'/ref':>6} {'rest':>6} "
        f"{'N x net':>8}")
    for n, (times, failed, cpu_web, cpu_net, cpu_rest) in classroom.items():
        med, p90, top = stats(times)
        say(f"{n:>4} {med / ref_med:8.2f} {p90 / ref_med:8.2f} {top / ref_med:8.2f} "
            f"{med:7.2f}s {p90:7.2f}s {top:7.2f}s {failed:>5} {cpu_web:12.2f}s "
            f"{cpu_net:5.2f}s {cpu_net / ref_cpu:6.2f} {cpu_rest:5.2f}s {n * cpu_net:7.1f}s")
    say(f"   CPU/sess web: the web process's CPU s per new session; net: less its idle rate "
        f"({idle_rate[0]:.2f} CPU s/s with no session: the in-process Dask scheduler and "
        f"loops); rest: the Dask worker processes ({idle_rate[1]:.2f} CPU s/s idle); "
        "N x net: the "
        "last first plot on a free core (one event loop builds the pages one after another)")
    say("\n3. slider c_s -> DTL plot data in the observer page")
    if idle:
        idle_med = stats(idle)[0]
        say(f"   idle           : {fmt(idle, 'ms', digits=0)} ({len(idle)} changes)")
        if busy:
            say(f"   during {args.runs} runs : {stats(busy)[0] / idle_med:.1f} x idle; "
                f"{fmt(busy, 'ms', digits=0)} ({len(busy)} changes)")
    else:
        say("   (no observer)")
    say(f"\n4. default PSO runs 70 x 2000, click -> Run enabled again ({max(workers - 1, 1)} "
        "processes beside the web process)")
    done = [r for r in results if r is not None]
    if alone is not None and done:
        n_workers = os.cpu_count() or 1
        ideal = args.runs * alone[0] / n_workers
        say(f"   one alone      : {alone[0]:.2f} s (the median of {ALONE_REPEATS}; worker's own "
            f"elapsed {alone[1]:.2f} s)")
        for line in batch_lines(f"{args.runs} at once", done, makespan, alone, ideal, args.runs):
            say(line)
        say(f"   CPU per run    : workers {run_cpu_batch[1]:.2f} s at once vs "
            f"{run_cpu_alone[1]:.2f} s alone ({run_cpu_batch[1] / run_cpu_alone[1]:.2f} x); "
            f"web process {run_cpu_batch[0]:.2f} s vs {run_cpu_alone[0]:.2f} s; the bench's "
            f"clients (students' sessions, observer's Chromium) {client_cpu_batch:.2f} s")
        busy_done = [r for r in busy_results if r is not None]
        if busy_done:
            for line in batch_lines("with the slider", busy_done, busy_makespan, alone, ideal,
                                    args.runs):
                say(line)
            say(f"   CPU per run    : workers {run_cpu_busy[1]:.2f} s, web process "
                f"{run_cpu_busy[0]:.2f} s (the observer's slider changes included), the "
                f"bench's clients {client_cpu_busy:.2f} s")
    elif not args.runs:
        say("   (skipped: --runs 0)")
    else:
        say(f"   runs did not finish (alone {alone}, {len(done)}/{args.runs} at once; "
            f"tabs ready {sum(ready)}/{len(ready)})")
    per_cycle = (rss_cycles[0] - rss_before_cycles[0]) / max(cycles_done, 1)
    say("\n5. RSS (web process / process tree)")
    say(f"   at start, no request yet : {server.rss_unrequested[0]:6.0f} MB / "
        f"{server.rss_unrequested[1]:6.0f} MB")
    say(f"   after the tests' probe   : {rss_start[0]:6.0f} MB / {rss_start[1]:6.0f} MB "
        "(one page request: the template; the model imported in the background)")
    say(f"   after the first session  : {rss_first[0]:6.0f} MB / {rss_first[1]:6.0f} MB")
    say(f"   before the cycles        : {rss_before_cycles[0]:6.0f} MB / "
        f"{rss_before_cycles[1]:6.0f} MB")
    say(f"   after {cycles_done:3d} open/close cycles: {rss_cycles[0]:6.0f} MB / "
        f"{rss_cycles[1]:6.0f} MB ({per_cycle:.2f} MB per cycle in the web process; "
        f"{cycle_fail} failed)")
    say(f"   CPU totals: web process {cpu_total[0]:.1f} s, the rest of the tree "
        f"{cpu_total[1]:.1f} s")


if __name__ == "__main__":
    main()
