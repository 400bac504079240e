"""The dashboard: ``panel serve dashboard/app.py``; in a notebook ``create_app()`` (the
template) or ``dashboard.page.DashboardApp()`` (the content alone).

Each browser session gets its own ``AppState`` (created when its page is built, never at
import) shared by the views: the controls in the sidebar, and tabs for the time domain, the
frequency domain, the optimisation, the paper's Table 1 and the paper check; a
"Download snapshot" button under the controls.

First paint: the served HTML is the template with a loading indicator, answered at once; the
content (``dashboard.page``, which imports the model) is built right after the browser has
drawn it (``dashboard.carry.PageDrawn``, whose message also brings a reloaded tab's results
token). The analysis views use the exact numpy solvers of ``model.response``.

Threads: every session callback runs on the server's event loop (serve without
``--num-threads``), so a session's Bokeh models are only ever changed on their own loop
holding the document lock, and no change can be lost to two threads writing one document.
What is slow does not run there: optimiser runs, Table 1 sweeps and the paper check go to the
server's Dask cluster (``dashboard.cluster``, one worker process per core, started in the
background when the first session loads), and a view's recomputation of one design takes
milliseconds.

Connection: ``pn.config.reconnect`` makes a page whose websocket dropped reconnect by itself
to its session (with a notice while it retries).
"""

from __future__ import annotations

import logging
import threading

import numpy as np
import panel as pn

from dashboard.bokeh_speed import skip_callback_diagnostics  # (and cheaper Bokeh reads)
from dashboard.carry import PageDrawn
from dashboard.client_fixes import install_reconnect_fix, quiet_closed_websocket_writes
from dashboard.messages import readable_exception
from dashboard.theme import (
    MODES,
    page_css,
    parse_mode,
    parse_type,
    sidebar_script,
    template_theme,
    themed_design,
)

TITLE = "Road-friendly suspension design"
WARMUP_CACHE_KEY = "dashboard:numba-warmup"
PRELOAD_CACHE_KEY = "dashboard:preload"
SIDEBAR_WIDTH = 350

def show_error(exception: BaseException) -> None:
    """Panel's handler for an exception in any widget callback: a readable notification in
    the page (never a traceback, HTML-escaped so param's "<class 'int'>" survives).

    A ``ValueError`` is a refused entry (param's bounds and types, the model's admissible
    ranges, ``dashboard.messages.Refusal``), and so is a param ``TypeError`` (a wrong item
    type): the page working, so ONE warning line in the server log, no traceback. Anything
    else is a fault: logged as an error with its traceback."""
    import html

    from dashboard.messages import PARAM_PREFIX

    text = readable_exception(exception)
    refused = isinstance(exception, ValueError) or (
        isinstance(exception, TypeError) and PARAM_PREFIX.match(str(exception)) is not None)
    if refused:
        logging.getLogger("dashboard").warning("refused entry: %s", text)
    else:
        logging.getLogger("dashboard").error("callback failed", exc_info=exception)
    if pn.state.notifications is not None:
        pn.state.notifications.error(html.escape(f"Rejected: {text}"), duration=10_000)


pn.extension("tabulator", notifications=True, sizing_mode="stretch_width",
             exception_handler=show_error)
pn.config.reconnect = True


def warm_numerical_core() -> None:
    """Compile (or load from numba's cache) the batch objective with one tiny evaluation."""
    from model.objective import max_abs_dtl
    from model.road import Bump
    from model.vehicle import QuarterCar

    car = QuarterCar()
    max_abs_dtl(np.array([[car.kt, car.ks, car.cs]]), Bump(), mb=car.mb, mw=car.mw)


def start_warmup() -> threading.Thread:
    """Warm the numba kernel in a daemon thread (returns the started thread)."""
    thread = threading.Thread(target=warm_numerical_core, name="numba-warmup", daemon=True)
    thread.start()
    return thread


def warm_once_per_process() -> threading.Thread:
    """Start the warm-up the first time any session loads (cached across sessions)."""
    return pn.state.as_cached(WARMUP_CACHE_KEY, start_warmup)


def _import_page_module() -> None:
    import dashboard.page  # noqa: F401  (the model, numpy, scipy, numba, the views)


def preload_once_per_process() -> threading.Thread:
    """Import the page's modules in a daemon thread when the first session's template is
    made: the import (about a second) then overlaps the browser loading the page's scripts
    instead of delaying the first session's content."""
    def start() -> threading.Thread:
        thread = threading.Thread(target=_import_page_module, name="page-preload", daemon=True)
        thread.start()
        return thread

    return pn.state.as_cached(PRELOAD_CACHE_KEY, start)


def _served() -> bool:
    """Whether this runs in a server's session (``pn.state.served`` inspects the call stack,
    reading source files: a measurable part of every new session's cost)."""
    return __name__.startswith("bokeh_app_") or (
        pn.state.curdoc is not None and pn.state.curdoc.session_context is not None)


def _start_run_service():
    """The Dask run service, started after the page modules' preload (on the cluster
    handle's thread): importing the model from two threads at once can deadlock."""
    preload_once_per_process().join()
    from model.optimise.service import RunService

    return RunService.from_environment()


def _offline_fast_design() -> type[pn.theme.Fast]:
    """Panel's Fast design without its Google web font (Open Sans).

    The page must load with no external request: a classroom may have no internet, and a
    failed font request is a console error. The class keeps the name ``Fast`` because Panel
    resolves the design's bundled files by the lower-cased class name.
    """
    resources = {**pn.theme.Fast._resources, "font": {}}
    return type("Fast", (pn.theme.Fast,), {"_resources": resources,
                                           "__doc__": _offline_fast_design.__doc__})


OfflineFast = _offline_fast_design()
SYSTEM_FONT = "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', sans-serif"


def _loading(text: str) -> pn.Column:
    return pn.Column(
        pn.indicators.LoadingSpinner(value=True, size=40, color="primary"),
        pn.pane.Markdown(text),
        sizing_mode="stretch_width",
    )


def build_page(sidebar: pn.Column, main: pn.Column, state=None, run_service=None,
               drawn: PageDrawn | None = None):
    """Build the session's ``DashboardApp`` and put it into ``sidebar`` and ``main``.

    A new ``AppState`` is made unless ``state`` is given; ``run_service`` is where its
    optimiser runs go (see ``AppState.run_service``); ``drawn`` is the header pane whose
    token a plain reload brought. Returns the app, or None after showing a readable
    message if the build failed.
    """
    try:
        from dashboard.page import DashboardApp  # first: the model is imported in one order
        from dashboard.state import AppState

        if state is None:
            state = AppState(run_service=run_service)

        token = drawn.token if drawn is not None else ""
        app = DashboardApp(state=state, reload_token=token or None)
    except Exception as error:  # never a traceback in the page
        main[:] = [pn.pane.Alert(f"The dashboard could not be built: {error}",
                                 alert_type="danger")]
        sidebar[:] = []
        return None
    with pn.io.hold(freeze=True):
        sidebar[:] = app.sidebar
        main[:] = app.main
    if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
        warm_once_per_process()  # served: load the compiled objective before it is needed
    return app


def session_theme() -> tuple[str, bool]:
    """(mode, large type) of the session's link (``?theme=dark&type=large``); a value the
    theme refuses gives the default (the page's link says what it did not use)."""
    args = pn.state.session_args if pn.state.curdoc is not None else {}

    def arg(key: str) -> str | None:
        values = args.get(key) or [b""]
        return values[0].decode("utf-8", "replace") or None

    try:
        mode = parse_mode(arg("theme"))
    except ValueError:
        mode = "light"
    try:
        large = parse_type(arg("type"))
    except ValueError:
        large = False
    return mode, large


def create_app(state=None) -> pn.template.FastListTemplate:
    """A new page (template) for one session, with its own ``AppState`` unless one is given.

    When served, the content is built once the browser has drawn the template (it paints
    at once with a loading indicator; ``dashboard.carry.PageDrawn``); without a server it
    is built immediately.
    """
    run_service = None
    sidebar = pn.Column(_loading("Loading the controls ..."), sizing_mode="stretch_width")
    main = pn.Column(
        _loading("Computing the responses of the paper's designs ..."),
        sizing_mode="stretch_width", name="main_area",
    )
    mode, large = session_theme()
    template = pn.template.FastListTemplate(
        title=TITLE,
        sidebar=[sidebar],
        main=[main],
        accent_base_color=MODES[mode].accent,
        header_background=MODES[mode].header,
        sidebar_width=SIDEBAR_WIDTH,
        main_layout=None,
        theme_toggle=False,  # the sidebar's theme select (dashboard.theme) instead
        theme=template_theme(mode, large),
        design=themed_design(OfflineFast, mode, large),
        font=SYSTEM_FONT,
        font_url="",
        raw_css=page_css(mode, large),
    )
    template.header.append(sidebar_script())  # small screens: the sidebar starts closed
    drawn = PageDrawn()
    template.header.append(drawn)  # F5: the new page takes the old one's results over
    if _served():
        skip_callback_diagnostics()  # a served page: no signature checks per callback
        preload_once_per_process()
        install_reconnect_fix(pn.state.curdoc)
        quiet_closed_websocket_writes()  # the server's loop (this runs on it), once
        if state is None:
            from dashboard.cluster import start_cluster

            run_service = start_cluster(_start_run_service).get  # the process's cluster
        drawn.then(lambda: build_page(sidebar, main, state, run_service, drawn))
    else:
        pn.state.onload(lambda: build_page(sidebar, main, state, run_service, drawn))
    return template


if _served():
    create_app().servable(title=TITLE)
