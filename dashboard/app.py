"""The dashboard: ``panel serve dashboard/app.py``, or ``create_app()`` / ``DashboardApp()``
in a notebook.

Each browser session gets its own ``AppState`` (created in ``create_app``, never at import)
shared by the views: the controls in the sidebar, and tabs for the time domain, the
frequency domain, the optimisation and the paper's Table 1.

First paint never waits for the compiled objective: the analysis views use the exact numpy
solvers of ``model.response``, and the numba kernel of ``model.objective`` is compiled (or
loaded from its on-disk cache) once per server process in a background thread started after
the first page has loaded.
"""

from __future__ import annotations

import threading

import numpy as np
import panel as pn
import param

from dashboard.controls import ControlsView
from dashboard.frequency_view import FrequencyDomainView
from dashboard.state import AppState
from dashboard.time_view import TimeDomainView

try:  # written in parallel; import plainly once it exists
    from dashboard.optimisation import OptimisationView
except ModuleNotFoundError as error:
    if error.name != "dashboard.optimisation":
        raise
    OptimisationView = None
try:
    from dashboard.table1 import Table1View
except ModuleNotFoundError as error:
    if error.name != "dashboard.table1":
        raise
    Table1View = None

TITLE = "Road-friendly suspension design"
ACCENT = "#0b3d91"
WARMUP_CACHE_KEY = "dashboard:numba-warmup"

pn.extension("tabulator", notifications=True, sizing_mode="stretch_width")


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


def _placeholder(what: str) -> pn.pane.Markdown:
    return pn.pane.Markdown(f"*{what} is not available in this build yet.*")


class DashboardApp(pn.viewable.Viewer):
    """The whole page for one session: sidebar controls and the analysis tabs."""

    state = param.ClassSelector(class_=AppState, doc="The session's shared state.")

    def __init__(self, **params):
        if params.get("state") is None:
            params["state"] = AppState()
        super().__init__(**params)
        state = self.state
        self.controls = ControlsView(state=state)
        self.time_view = TimeDomainView(state=state)
        self.frequency_view = FrequencyDomainView(state=state)
        self.optimisation_view = (
            OptimisationView(state=state) if OptimisationView else _placeholder("Optimisation")
        )
        self.table1_view = Table1View(state=state) if Table1View else _placeholder("Table 1")
        self.message = pn.pane.Alert(
            state.message, alert_type="info", visible=bool(state.message),
            sizing_mode="stretch_width", name="state_message",
        )
        state.param.watch(self._show_message, "message")
        self.tabs = pn.Tabs(
            ("Time domain", self.time_view),
            ("Frequency domain", self.frequency_view),
            ("Optimisation", self.optimisation_view),
            ("Table 1", self.table1_view),
            # ("Paper check", PaperCheckView(state=state)),  <- the paper-check tab goes here
            sizing_mode="stretch_width",
            dynamic=False,
            name="main_tabs",
        )

    def _show_message(self, event) -> None:
        self.message.object = event.new
        self.message.visible = bool(event.new)

    def add_tab(self, title: str, view) -> None:
        """Append a tab (e.g. the paper check) after the built-in ones."""
        self.tabs.append((title, view))

    def template(self) -> pn.template.FastListTemplate:
        """The page as a ``FastListTemplate``: controls in the sidebar, tabs in the main area."""
        template = pn.template.FastListTemplate(
            title=TITLE,
            sidebar=[self.controls],
            main=[self.message, self.tabs],
            accent_base_color=ACCENT,
            header_background=ACCENT,
            sidebar_width=350,
            main_layout=None,
            theme_toggle=False,
            design=OfflineFast,
            font=SYSTEM_FONT,
            font_url="",
        )
        return template

    def __panel__(self):
        return pn.Row(
            pn.Column(self.controls, width=350),
            pn.Column(self.message, self.tabs, sizing_mode="stretch_width"),
            sizing_mode="stretch_width",
        )


def create_app(state: AppState | None = None) -> pn.template.FastListTemplate:
    """A new page (template) for one session, with its own state unless one is given."""
    app = DashboardApp(state=state)
    pn.state.onload(warm_once_per_process)
    return app.template()


if pn.state.served:
    create_app().servable(title=TITLE)
