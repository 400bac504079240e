"""The dashboard: ``panel serve dashboard/app.py``; in a notebook ``create_app()`` (the
template) or ``dashboard.page.DashboardApp()`` (the content alone).

Each browser session gets its own ``AppState`` (created when its page is built, never at
import) shared by the views: the controls in the sidebar, and tabs for the time domain, the
frequency domain, the optimisation, the paper's Table 1 and the paper check; a
"Download snapshot" button under the controls.

First paint: the served HTML is the template with a loading indicator, answered at once; the
content (``dashboard.page``, which imports the model) is built right after the page has
loaded, off the server's event loop. The analysis views use the exact numpy solvers of
``model.response``; the numba kernel of ``model.objective`` is compiled (or loaded from its
on-disk cache) once per server process in a background thread after the first build.
"""

from __future__ import annotations

import logging
import threading

import numpy as np
import panel as pn

from dashboard.messages import readable_exception

TITLE = "Road-friendly suspension design"
ACCENT = "#0b3d91"
WARMUP_CACHE_KEY = "dashboard:numba-warmup"
PRELOAD_CACHE_KEY = "dashboard:preload"
SIDEBAR_WIDTH = 350

def show_error(exception: BaseException) -> None:
    """Panel's handler for an exception in any widget callback: a readable notification in
    the page (never a traceback), and the full error in the server log."""
    logging.getLogger("dashboard").error("callback failed", exc_info=exception)
    if pn.state.notifications is not None:
        pn.state.notifications.error(f"Rejected: {readable_exception(exception)}",
                                     duration=10_000)


pn.extension("tabulator", notifications=True, sizing_mode="stretch_width",
             exception_handler=show_error)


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


def build_page(sidebar: pn.Column, main: pn.Column, state=None):
    """Build the session's ``DashboardApp`` and put it into ``sidebar`` and ``main``.

    Returns the app, or None after showing a readable message if the build failed.
    """
    try:
        from dashboard.page import DashboardApp

        app = DashboardApp(state=state)
    except Exception as error:  # never a traceback in the page
        main[:] = [pn.pane.Alert(f"The dashboard could not be built: {error}",
                                 alert_type="danger")]
        sidebar[:] = []
        return None
    with pn.io.hold():
        sidebar[:] = app.sidebar
        main[:] = app.main
    if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
        warm_once_per_process()  # served: compile the optimisers' kernel before a Run
    return app


def create_app(state=None) -> pn.template.FastListTemplate:
    """A new page (template) for one session, with its own ``AppState`` unless one is given.

    When served, the content is built once the page has loaded (the template paints at
    once with a loading indicator); without a server it is built immediately.
    """
    sidebar = pn.Column(_loading("Loading the controls ..."), sizing_mode="stretch_width")
    main = pn.Column(
        _loading("Computing the responses of the paper's designs ..."),
        sizing_mode="stretch_width", name="main_area",
    )
    template = pn.template.FastListTemplate(
        title=TITLE,
        sidebar=[sidebar],
        main=[main],
        accent_base_color=ACCENT,
        header_background=ACCENT,
        sidebar_width=SIDEBAR_WIDTH,
        main_layout=None,
        theme_toggle=False,
        design=OfflineFast,
        font=SYSTEM_FONT,
        font_url="",
    )
    if pn.state.served:
        preload_once_per_process()
    # Off the event loop when the server has a thread pool (panel serve --num-threads N).
    threaded = bool(pn.config.nthreads)
    pn.state.onload(lambda: build_page(sidebar, main, state), threaded=threaded)
    return template


if pn.state.served:
    create_app().servable(title=TITLE)
