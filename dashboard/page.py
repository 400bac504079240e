"""The page's content for one session: sidebar controls and the tabs, sharing one state.

``DashboardApp(state=...)`` is a ``pn.viewable.Viewer``: display it in a notebook, or let
``dashboard.app.create_app`` put its parts into the served template. Importing this module
imports the model (numpy/scipy/numba); ``dashboard.app`` imports it only once the first
paint is done.
"""

from __future__ import annotations

import panel as pn
import param

from dashboard.carry import CARRY_KEY, Claimed, served_carry, take_over
from dashboard.controls import ControlsView
from dashboard.design_card import DesignCardView
from dashboard.downloads import DownloadsCard
from dashboard.export import snapshot_download
from dashboard.frequency_view import FrequencyDomainView
from dashboard.intro import intro_card, metric_tooltip_formatter
from dashboard.links import (
    INTRO_CLOSED,
    LinkSync,
    Restored,
    parse_query_string,
    reload_when_session_lost,
    reset_state,
    tab_key,
)
from dashboard.optimisation import OptimisationView
from dashboard.paper_view import PaperCheckView
from dashboard.state import AppState
from dashboard.table1 import Table1View
from dashboard.theme import (
    DEFAULT_MODE,
    TAB_BAR_STYLESHEET,
    parse_mode,
    parse_type,
    theme_controls,
)
from dashboard.time_view import TimeDomainView
from dashboard.tradeoff_view import TradeoffView
from dashboard.views import AnalysisView

CARRIED_LABELS = {
    "result": "the optimisation run", "paper_report": "the paper check",
    "sweep_result": "the Table 1 sweep", "pareto_result": "the trade-off front",
    "sensitivity_result": "the sensitivity analysis",
}
"""How the notice after a theme switch names each result it kept."""

RUNNING_LABELS = {
    "Optimisation": "the optimisation run", "Trade-off": "the trade-off run",
    "Table 1": "the Table 1 sweep", "Paper check": "the paper check",
}
"""How the notice after a reload names the work the reload stopped (the tabs whose work a
closed page stops)."""

TAB_VIEWS = {
    "Time domain": TimeDomainView,
    "Frequency domain": FrequencyDomainView,
    "Design card": DesignCardView,
    "Optimisation": OptimisationView,
    "Trade-off": TradeoffView,
    "Table 1": Table1View,
    "Paper check": PaperCheckView,
}
"""The tabs, in order, and the view each one shows."""


def _recomputes_when_shown(view) -> bool:
    """Whether ``view`` has an ``active`` switch: it recomputes only while its tab is shown
    (the analysis views, the design card), catching up when the tab is opened."""
    return isinstance(view, AnalysisView) or "active" in getattr(view, "param", ())


COPY_LINK_JS = """
const url = window.location.href;
const done = (text) => {
  button.label = text;
  setTimeout(() => { button.label = "Copy link"; }, 2500);
};
const fallback = () => {
  // Plain http on a lecture-hall address is not a secure context: no navigator.clipboard.
  const area = document.createElement("textarea");
  area.value = url;
  area.style.position = "fixed";
  area.style.opacity = "0";
  document.body.appendChild(area);
  area.select();
  let ok = false;
  try { ok = document.execCommand("copy"); } catch (error) { ok = false; }
  document.body.removeChild(area);
  if (ok) { done("Link copied ✓"); } else { window.prompt("Copy this link:", url); }
};
if (navigator.clipboard && window.isSecureContext) {
  navigator.clipboard.writeText(url).then(() => done("Link copied ✓"), fallback);
} else {
  fallback();
}
"""
"""The "Copy link" button's browser-side callback: the page's address to the clipboard and
a "Link copied ✓" label for 2.5 s."""


def copy_link_button() -> pn.widgets.Button:
    """A "Copy link" button (browser-side: no round trip to the server)."""
    button = pn.widgets.Button(
        label="Copy link", color="primary", width=130, css_classes=["copy-link"],
        description="Copy this page's address: it reopens the page with every setting "
        "and the open tab as they are now.",
    )
    button.js_on_click(args={"button": button}, code=COPY_LINK_JS)
    return button


def _explain_metric_rows(view) -> None:
    """Give the rows of a view's metrics table (the time domain's) their meaning and unit
    as a tooltip on the row label."""
    table = getattr(view, "metrics", None)
    if isinstance(table, pn.widgets.Tabulator):
        table.formatters = {**table.formatters, "metric": metric_tooltip_formatter()}


def _display_of(restored: Restored) -> tuple[str, bool]:
    """(mode, large type) the link asks for (``dashboard.theme``: the template was built in
    the same one); a value it refuses is noted in ``restored.refused`` and the default kept."""
    try:
        mode = parse_mode(restored.theme)
    except ValueError as error:
        restored.refused.append(f"theme={restored.theme}: {error}; the light theme is shown")
        mode = DEFAULT_MODE
    try:
        large = parse_type(restored.type)
    except ValueError as error:
        restored.refused.append(f"type={restored.type}: {error}; normal type is shown")
        large = False
    return mode, large


def _session_location():
    """The served session's ``pn.state.location``, or None outside a server session."""
    doc = pn.state.curdoc
    if doc is None or doc.session_context is None:
        return None
    return pn.state.location


class DashboardApp(pn.viewable.Viewer):
    """The whole page for one session: sidebar controls and the analysis tabs.

    A tab's view is built the first time the tab is shown (or its attribute is read, e.g.
    ``app.optimisation_view``): a new session builds only the controls and the time-domain
    view, which halves the work before its first plots.
    """

    state = param.ClassSelector(class_=AppState, doc="The session's shared state.")
    reload_token = param.String(
        default=None, allow_None=True, doc="The carry token a plain reload of the page's "
        "browser tab brought (``dashboard.carry``), used when the URL has none.")
    location = param.Parameter(
        default=None, doc="Where the page's link lives (a ``panel.io.location.Location``): "
        "the served session's ``pn.state.location`` unless given; None: no link kept.")

    def __init__(self, **params):
        if params.get("state") is None:
            params["state"] = AppState()
        if params.get("location") is None:
            params["location"] = _session_location()
        super().__init__(**params)
        state = self.state
        # The link first: the views are then built once, on the restored state.
        self.link = LinkSync(state, self.location, self._page_values)
        self.restored = self.link.restore()
        self.carried = self._take_over_results()
        self.mode, self.large_type = _display_of(self.restored)
        self.theme_controls = theme_controls(self.mode, self.large_type, self.carry_token)
        self.controls = ControlsView(state=state)
        self.download = snapshot_download(state)
        self.downloads = DownloadsCard(state)
        self.intro = intro_card(collapsed=self.restored.intro == INTRO_CLOSED)
        self.copy_button = copy_link_button()
        self.reload_marker = reload_when_session_lost(self.carry_token)
        self.reset_button = pn.widgets.Button(
            label="Reset", color="light", width=100, css_classes=["reset-button"],
            description="Every setting (design, bump, road, problem, optimiser) back to "
            "the paper's defaults.",
        )
        self.reset_button.on_click(lambda _event: self.reset())
        self.message = pn.pane.Alert(
            state.message, alert_type="info", visible=bool(state.message),
            sizing_mode="stretch_width", name="state_message",
        )
        state.param.watch(self._show_message, "message")
        self._views: dict[str, pn.viewable.Viewer] = {}
        # The first tab is built now; the others are rendered on first show (Panel calls a
        # lazy function when the tab needs its model).
        first = next(iter(TAB_VIEWS))
        self._views[first] = TAB_VIEWS[first](state=state)
        _explain_metric_rows(self._views[first])
        tabs = [(first, self._views[first])] + [
            (title, pn.param.ParamFunction(self._view_of(title), lazy=True,
                                           loading_indicator=False, sizing_mode="stretch_width"))
            for title in list(TAB_VIEWS)[1:]
        ]
        self.tabs = pn.Tabs(
            *tabs,
            sizing_mode="stretch_width",
            dynamic=True,  # only the visible tab is sent to the browser: a fast first paint
            name="main_tabs",
            stylesheets=[TAB_BAR_STYLESHEET],  # a phone: the headers wrap, all reachable
        )
        self.tabs.param.watch(self._on_tab, "active")
        self._apply_page(self.restored)
        self._say_carried()
        self.link.watch(extra=[(self.tabs, "active"), (self.intro, "collapsed")])
        self.link.write()  # the URL from the state: a carry token is never shown or copied

    # -- a theme switch's results --------------------------------------------------------
    def _take_over_results(self) -> Claimed:
        """Served: take over the results of the page this one replaced (a theme switch, or
        a page that could not reconnect: its link's ``carry`` token, see
        ``dashboard.carry``), and register this session's state for its own reloads."""
        self.carry_token = None
        carry = served_carry()
        if carry is None or self.location is None:
            return Claimed()
        token = parse_query_string(self.location.search or "").get(CARRY_KEY) \
            or self.reload_token
        claimed = take_over(self.state, carry, token)
        self.carry_token = carry.register(self.state, running=self._running, replaces=token)
        pn.state.on_session_destroyed(
            lambda _context, token=self.carry_token: carry.release(token))
        return claimed

    def _running(self) -> list[str]:
        """What this page is computing now, or stopped when its page went away (the
        optimisation run stops about a second after the page's connection closes, before a
        reloaded page is built): "the optimisation run was going" (or "was waiting in line")."""
        views = getattr(self, "_views", {})
        return [f"{RUNNING_LABELS[title]} was "
                + ("waiting in line" if getattr(view, "waiting_in_line", False) else "going")
                for title, view in views.items()
                if title in RUNNING_LABELS and (getattr(view, "running", False)
                                                or getattr(view, "stopped_unwatched", False))]

    def _say_carried(self) -> None:
        notifications = pn.state.notifications
        if self.carried.results and notifications is not None:
            names = ", ".join(CARRIED_LABELS.get(name, name) for name in self.carried.results)
            notifications.info(f"Kept across the reload: {names}.", duration=8000)
        if self.carried.running:
            going = " and ".join(self.carried.running)
            self.state.message = message = (
                f"The page reloaded while {going}, which stopped it: press Run to "
                "start it again.")

            def clear(_event) -> None:  # a new run or result: the notice is old news
                if self.state.message == message:
                    self.state.message = ""

            self.state.param.watch(clear, ["result", "sweep_result", "pareto_result",
                                           "paper_report"])
            self._notice_clear = clear
            for view in getattr(self, "_views", {}).values():
                self._clear_notice_when_started(view)

    def _clear_notice_when_started(self, view) -> None:
        """Clear the reload's "which stopped it" notice when ``view`` starts its work again."""
        clear = getattr(self, "_notice_clear", None)
        if clear is not None and "running" in view.param:
            view.param.watch(lambda event: clear(event) if event.new else None, "running")

    # -- the link ----------------------------------------------------------------------
    def _page_values(self) -> tuple[str | None, bool, str | None, bool]:
        """(tab key or None for the first tab, intro collapsed, theme or None for light,
        large type) for the link."""
        tabs = getattr(self, "tabs", None)
        tab = None if tabs is None or tabs.active == 0 else tab_key(tabs._names[tabs.active])
        intro = getattr(self, "intro", None)
        mode = getattr(self, "mode", DEFAULT_MODE)
        return (tab, bool(intro is not None and intro.collapsed),
                None if mode == DEFAULT_MODE else mode, getattr(self, "large_type", False))

    def _apply_page(self, restored: Restored) -> None:
        """Open the link's tab and say what the link restored (and what it refused)."""
        if restored.tab is not None:
            keys = [tab_key(title) for title in self.tabs._names]
            if restored.tab in keys:
                self.tabs.active = keys.index(restored.tab)
            else:
                restored.refused.append(f"tab={restored.tab}: no such tab; the first is shown")
        if not restored.any:
            return
        notes = "; ".join(restored.refused)
        if restored.refused:
            self.state.message = f"Some values of the link were not used: {notes}."
        notifications = pn.state.notifications
        if notifications is not None:
            notifications.info("Restored your settings from the link", duration=6000)
            if restored.refused:
                notifications.warning(f"Not used from the link: {notes}", duration=12000)

    def reset(self) -> None:
        """Every setting back to the defaults (the tab shown is kept)."""
        reset_state(self.state)
        self.controls.error = ""
        self.state.message = ""
        if pn.state.notifications is not None:
            pn.state.notifications.info("All settings are back to the defaults.",
                                        duration=4000)

    def view(self, title: str) -> pn.viewable.Viewer:
        """The view of tab ``title``, built on first use (its tab shows it when rendered)."""
        if title not in self._views:
            view = TAB_VIEWS[title](state=self.state)
            if _recomputes_when_shown(view):
                view.active = title == self.tabs._names[self.tabs.active]
            self._views[title] = view
            self._clear_notice_when_started(view)
        return self._views[title]

    def _view_of(self, title: str):
        """A plain function building tab ``title`` (ParamFunction refuses a partial)."""
        def view():
            return self.view(title)

        return view

    time_view = property(lambda self: self.view("Time domain"))
    frequency_view = property(lambda self: self.view("Frequency domain"))
    optimisation_view = property(lambda self: self.view("Optimisation"))
    table1_view = property(lambda self: self.view("Table 1"))
    paper_view = property(lambda self: self.view("Paper check"))

    def _on_tab(self, event) -> None:
        """Build the shown tab's view if rendering has not; only the shown analysis view
        recomputes on a change, the other catches up when its tab is opened."""
        shown = self.tabs._names[event.new]
        self.view(shown)
        for title, view in self._views.items():
            if _recomputes_when_shown(view):
                view.active = title == shown

    def _show_message(self, event) -> None:
        self.message.object = event.new
        self.message.visible = bool(event.new)

    @property
    def sidebar(self) -> list:
        """What goes into the template's sidebar."""
        return [pn.Row(self.copy_button, self.reset_button, sizing_mode="stretch_width",
                       margin=(0, 5)),
                pn.Row(*self.theme_controls, sizing_mode="stretch_width", margin=(0, 5)),
                self.controls, self.download, self.downloads]

    @property
    def main(self) -> list:
        """What goes into the template's main area."""
        return [self.intro, self.message, self.tabs, self.reload_marker]

    def __panel__(self):
        return pn.Row(
            pn.Column(*self.sidebar, width=350),
            pn.Column(*self.main, sizing_mode="stretch_width"),
            sizing_mode="stretch_width",
        )
