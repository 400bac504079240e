"""The page's content for one session: sidebar controls and the tabs, sharing one state.

``DashboardApp(state=...)`` is a ``pn.viewable.Viewer``: display it in a notebook, or let
``dashboard.app.create_app`` put its parts into the served template. Importing this module
imports the model (numpy/scipy/numba); ``dashboard.app`` imports it only once the first
paint is done.
"""

from __future__ import annotations

import panel as pn
import param

from dashboard.controls import ControlsView
from dashboard.export import snapshot_download
from dashboard.frequency_view import FrequencyDomainView
from dashboard.optimisation import OptimisationView
from dashboard.paper_view import PaperCheckView
from dashboard.state import AppState
from dashboard.table1 import Table1View
from dashboard.time_view import TimeDomainView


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
        self.optimisation_view = OptimisationView(state=state)
        self.table1_view = Table1View(state=state)
        self.paper_view = PaperCheckView(state=state)
        self.download = snapshot_download(state)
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
            ("Paper check", self.paper_view),
            sizing_mode="stretch_width",
            dynamic=True,  # only the visible tab is sent to the browser: a fast first paint
            name="main_tabs",
        )
        self._analysis_tabs = {0: self.time_view, 1: self.frequency_view}
        self.frequency_view.active = False  # the time-domain tab is shown first
        self.tabs.param.watch(self._on_tab, "active")

    def _on_tab(self, event) -> None:
        """Only the shown analysis view recomputes on a change; the other catches up when
        its tab is opened."""
        for index, view in self._analysis_tabs.items():
            view.active = index == event.new

    def _show_message(self, event) -> None:
        self.message.object = event.new
        self.message.visible = bool(event.new)

    def add_tab(self, title: str, view) -> None:
        """Append a tab (e.g. the paper check) after the built-in ones."""
        self.tabs.append((title, view))

    @property
    def sidebar(self) -> list:
        """What goes into the template's sidebar."""
        return [self.controls, self.download]

    @property
    def main(self) -> list:
        """What goes into the template's main area."""
        return [self.message, self.tabs]

    def __panel__(self):
        return pn.Row(
            pn.Column(*self.sidebar, width=350),
            pn.Column(*self.main, sizing_mode="stretch_width"),
            sizing_mode="stretch_width",
        )
