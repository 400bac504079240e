"""What the analysis views share: a per-view response cache and the watch/update plumbing.

A view watches the parts of the session's ``AppState`` it shows, recomputes only what a
change affects (the current design on a design change; the reference designs only when the
masses, the input or the last optimum change) and writes the new data into its existing
Bokeh sources inside one ``pn.io.hold`` (one message to the browser, safe from a thread).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable

import panel as pn
import param

from . import panel_fixes  # noqa: F401  (local stylesheets for hidden tabs' panes)
from .messages import readable_error
from .plots import CURRENT_LABEL, OPTIMUM_LABEL
from .state import AppState

DESIGN_PARAMETERS = ("ks", "cs", "kt")
MASS_PARAMETERS = ("mb", "mw")


class ResponseCache:
    """A small least-recently-used cache of computed responses, keyed by their inputs."""

    def __init__(self, maxsize: int = 32):
        self.maxsize = maxsize
        self._items: OrderedDict[Hashable, object] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key: Hashable, compute: Callable[[], object]) -> object:
        """The cached value for ``key``, computing (and storing) it when absent."""
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key]
        self.misses += 1
        value = compute()
        self._items[key] = value
        while len(self._items) > self.maxsize:
            self._items.popitem(last=False)
        return value


def car_key(car) -> tuple[float, ...]:
    """Hashable identity of a quarter car's parameters (SI)."""
    return (float(car.mb), float(car.mw), float(car.kt), float(car.ks), float(car.cs))


def parameters_key(obj: param.Parameterized) -> tuple:
    """Hashable identity of a Parameterized input (its parameter values, name excluded)."""
    return tuple(sorted((k, v) for k, v in obj.param.values().items() if k != "name"))


class AnalysisView(pn.viewable.Viewer):
    """Base of the time- and frequency-domain views.

    Subclasses implement ``_input`` (the state attribute they analyse: ``"bump"`` or
    ``"road"``), ``_refresh(labels)`` (recompute and redraw the listed designs) and
    ``_refresh_metrics()``; the base class wires the watchers.
    """

    state = param.ClassSelector(class_=AppState, doc="The session's shared state.")

    active = param.Boolean(default=True, doc=(
        "Whether the view is on screen. An inactive view only notes what changed and "
        "recomputes it when it becomes active again (the visible tab updates first)."))

    _input = "bump"

    def __init__(self, **params):
        if params.get("state") is None:
            params["state"] = AppState()
        super().__init__(**params)
        self._lock = threading.RLock()
        self._cache = ResponseCache()
        self._watchers: list[tuple[param.Parameterized, object]] = []
        self._doc = pn.state.curdoc
        self._stale: set[str] | None = set()  # labels to recompute when shown; None = all
        self.alert = pn.pane.Alert("", alert_type="warning", visible=False,
                                   sizing_mode="stretch_width")
        self.state.param.watch(self._rebind, ["car", self._input, "problem"])
        self.state.param.watch(self._on_result, ["result"])
        self.param.watch(self._on_active, ["active"])

    # ---------------------------------------------------------------- watching
    def _bind(self) -> None:
        """Watch the current car, input and problem objects (called again if replaced)."""
        for obj, watcher in self._watchers:
            obj.param.unwatch(watcher)
        state = self.state
        inputs = getattr(state, self._input)
        self._watchers = [
            (state.car, state.car.param.watch(self._on_design, list(DESIGN_PARAMETERS))),
            (state.car, state.car.param.watch(self._on_everything, list(MASS_PARAMETERS))),
            (inputs, inputs.param.watch(self._on_everything,
                                        [n for n in inputs.param if n != "name"])),
            (state.problem, state.problem.param.watch(self._on_constraint,
                                                      ["f_lo", "f_hi"])),
        ]

    def _rebind(self, _event=None) -> None:
        self._bind()
        self._on_everything()

    def _on_design(self, *_events) -> None:
        self.update([CURRENT_LABEL])

    def _on_everything(self, *_events) -> None:
        self.update(None)

    def _on_result(self, *_events) -> None:
        self.update([OPTIMUM_LABEL])

    def _on_constraint(self, *_events) -> None:
        self.update([])

    # ---------------------------------------------------------------- updating
    def designs(self) -> dict:
        """Label -> QuarterCar of every design shown: the current one first."""
        return {CURRENT_LABEL: self.state.car, **self.state.reference_designs()}

    def design_labels(self) -> list[str]:
        return list(self.designs())

    def _on_active(self, event) -> None:
        if event.new and (self._stale is None or self._stale):
            stale, self._stale = self._stale, set()
            self.update(None if stale is None else sorted(stale))

    def update(self, labels: list[str] | None) -> None:
        """Recompute designs ``labels`` (None: all) and redraw, showing errors in the view.

        While the view is inactive the labels are only remembered (see ``active``).
        """
        if not self.active:
            if labels is None or self._stale is None:
                self._stale = None
            else:
                self._stale.update(labels)
            return
        with self._lock:
            try:
                with pn.io.hold(self._doc):
                    self._refresh(labels)
                    self._refresh_metrics()
            except Exception as error:  # a view never shows a traceback
                self.show_error(f"Could not update the {self._what}: {readable_error(error)}")
            else:
                self.show_error("")

    _what = "plots"

    def show_error(self, message: str) -> None:
        self.alert.object = message
        self.alert.visible = bool(message)

    def _refresh(self, labels: list[str] | None) -> None:
        raise NotImplementedError

    def _redraw_designs(self, labels: list[str] | None) -> tuple[dict, list[str]]:
        """Drop the designs no longer shown; recompute and redraw ``labels`` (None: all).

        Uses the subclass's ``responses`` dict, ``response(car)`` and ``figures`` bundle;
        returns the shown designs and the labels redrawn.
        """
        designs = self.designs()
        labels = list(designs) if labels is None else labels
        for label in list(self.responses):
            if label not in designs:
                del self.responses[label]
                self.figures.remove(label)
        for label in labels:
            if label in designs:
                self.responses[label] = self.response(designs[label])
                self.figures.set_response(label, self.responses[label])
        return designs, labels

    def _refresh_metrics(self) -> None:
        raise NotImplementedError
