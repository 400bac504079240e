"""Text boxes that mean what they say: our own parser in front of every number the page takes.

Why not Bokeh's numeric boxes (``NumericInput``/``Spinner``, behind Panel's ``FloatInput``,
``IntInput`` and the editable sliders)? BokehJS filters every keystroke through a regular
expression (``float_regex = /^[-+]?\\d*\\.?\\d*(?:(?:\\d|\\d.)[eE][-+]?)*\\d*$/``, and
``/^[-+]?\\d*$/`` in int mode) and silently *drops* a character that does not fit: typing
"12,5" leaves "125", "2.5" in an integer box "25", "1e30" "130". The box cannot refuse, so
it cannot say why; and its numbro display format (``0,0``) shows 1e-30 as "0" and 4450 as
"4,450", text that itself could not be typed back. Here a plain ``TextInput`` takes the
text (Enter or leaving the box commits it, as before), :func:`parse_number` reads it
strictly, the model's parameter judges the value, and a refusal restores the kept value in
the box and reports one sentence (parameter, typed value, reason, valid range, value kept).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
import panel as pn
import param

from .messages import (
    Refusal,
    notify_refusal,
    number_text,
    range_text,
    readable_error,
    refusal_message,
)

FLOAT_TEXT = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
INT_TEXT = re.compile(r"^[+-]?\d+$")
SEED_MAX = 2**128 - 1
"""Largest seed a box takes: numpy's fresh seeds are 128-bit (SeedSequence entropy)."""

DECIMAL_POINT = "write decimals with a point and no thousands separator (12.5, 1000)"


class EntryBox(pn.widgets.TextInput):
    """Panel's ``TextInput`` committing a text once.

    The browser's change event (Enter, or leaving the box) already sends the text; Panel's
    own Enter handler then sets ``value`` a second time from the typed text. After a refusal
    has put the kept value back, that second set would be the refused text again: a second
    refusal, a second log line. Here Enter only fires ``enter_pressed``.
    """

    def _process_event(self, event) -> None:
        if event.event_name == "enter-pressed":
            self.enter_pressed = True
            return
        super()._process_event(event)


def parse_number(text: str, integer: bool = False) -> float | int:
    """The number ``text`` says, or a ValueError saying why it is not one.

    Accepts "12.5", "-3", ".5", "1e-3", "2E6"; refuses "12,5" and "1,000" (a comma is a
    decimal comma to some and a thousands separator to others: never guessed), "nan",
    "inf", words. ``integer=True`` accepts digits only: "2.5" and "1e30" are refused, never
    rounded or truncated.
    """
    text = text.strip()
    if text == "":
        raise ValueError("the box is empty")
    if "," in text:
        raise ValueError(DECIMAL_POINT)
    if integer:
        if not INT_TEXT.match(text):
            if FLOAT_TEXT.match(text):
                raise ValueError("a whole number is needed (digits only, like 70)")
            raise ValueError("not a whole number")
        return int(text)
    if not FLOAT_TEXT.match(text):
        raise ValueError("not a number")
    value = float(text)
    if not math.isfinite(value):
        raise ValueError("too large to be a number here")
    return value


def parse_count_list(text: str) -> list[int]:
    """"30, 70, 100" or "[30, 70, 100]" -> [30, 70, 100]: whole numbers >= 1, no repeats."""
    body = text.strip()
    if body.startswith("[") and body.endswith("]"):
        body = body[1:-1]
    items = [item.strip() for item in body.replace(";", ",").split(",")]
    if items == [""]:
        raise ValueError("the list is empty")
    counts = []
    for item in items:
        if not INT_TEXT.match(item):
            raise ValueError(f"{item or 'an empty item'!r} is not a whole number")
        count = int(item)
        if count < 1:
            raise ValueError(f"every count must be at least 1 (got {count})")
        counts.append(count)
    if len(set(counts)) != len(counts):
        raise ValueError("a count is repeated")
    return counts


def list_text(values) -> str:
    return ", ".join(str(v) for v in values)


def parameter_range(parameter: param.Parameter, scale: float = 1.0) -> str:
    """The parameter's valid values in words (display units)."""
    if isinstance(parameter, param.List):
        maximum, length = getattr(parameter, "maximum", None), getattr(parameter, "max_length",
                                                                        None)
        if maximum is None or length is None:
            return "whole numbers of at least 1, comma separated, no repeats"
        return (f"1 to {length} whole numbers from 1 to {maximum:,}, comma separated, "
                "no repeats")
    bounds = getattr(parameter, "bounds", None)
    inclusive = getattr(parameter, "inclusive_bounds", (True, True))
    text = range_text(bounds, inclusive, scale)
    if getattr(parameter, "allow_None", False):
        text += ", or empty"
    return text


class ParamEntry:
    """A ``TextInput`` showing ``scale * obj.<name>`` (kind ``"float"``, ``"int"``,
    ``"seed"`` or ``"counts"``), linked both ways.

    The model's parameter is the judge: a value it refuses (or ``validate(obj, {name:
    value})`` refuses) is reported through ``on_refused(message)`` (default: a logged
    warning and a page notification) and the box shows the kept value again. An empty box
    sets None where the parameter allows it (a fresh seed, GA's default mutation rate).
    ``on_accepted()`` follows every accepted entry.
    """

    def __init__(
        self,
        obj: param.Parameterized,
        name: str,
        label: str | None = None,
        kind: str | None = None,
        scale: float = 1.0,
        on_refused: Callable[[str], None] = notify_refusal,
        on_accepted: Callable[[], None] | None = None,
        validate: Callable[[param.Parameterized, dict], object] | None = None,
        **widget_kwargs,
    ):
        self.obj, self.name, self.scale = obj, name, scale
        self.parameter = obj.param[name]
        self.label = label or self.parameter.label
        self.kind = kind or self._kind_of(self.parameter)
        self._on_refused, self._on_accepted, self._validate = on_refused, on_accepted, validate
        self._syncing = False
        widget_kwargs.setdefault("sizing_mode", "stretch_width")
        if self.kind == "seed":
            widget_kwargs.setdefault("placeholder", "empty = a fresh seed")
        self.widget = EntryBox(label=self.label, value=self.text(), **widget_kwargs)
        self.widget.param.watch(self._push, "value")
        obj.param.watch(self._pull, name)

    @staticmethod
    def _kind_of(parameter: param.Parameter) -> str:
        if isinstance(parameter, param.List):
            return "counts"
        if isinstance(parameter, param.Integer):
            return "int"
        if isinstance(parameter, param.Number):
            return "float"
        return "seed"

    # -- text <-> value --------------------------------------------------------------------
    def text(self, value=param.Undefined) -> str:
        """The box's text for ``value`` (default: the model's value), in display units."""
        value = getattr(self.obj, self.name) if value is param.Undefined else value
        if value is None:
            return ""
        if self.kind == "counts":
            return list_text(value)
        if isinstance(value, np.random.Generator):
            return "(a numpy Generator)"
        if self.kind in ("int", "seed"):
            return number_text(int(value))
        return number_text(value * self.scale)

    def parse(self, text: str):
        """The model value (SI) for ``text``, or a ValueError saying why it is refused."""
        if text.strip() == "" and (self.kind == "seed" or self.parameter.allow_None):
            return None
        if self.kind == "counts":
            return parse_count_list(text)
        if self.kind == "seed":
            seed = parse_number(text, integer=True)
            if not 0 <= seed <= SEED_MAX:
                raise ValueError("a seed is a whole number from 0 to 2^128 - 1")
            return seed
        value = parse_number(text, integer=self.kind == "int")
        return value if self.kind == "int" else value / self.scale

    def valid_text(self) -> str:
        if self.kind == "seed":
            return "a whole number from 0 to 2^128 - 1, or empty for a fresh seed"
        return parameter_range(self.parameter, self.scale)

    # -- reactions ------------------------------------------------------------------------
    def _show(self, text: str) -> None:
        self._syncing = True
        try:
            self.widget.value = text
        finally:
            self._syncing = False

    def _pull(self, _event) -> None:
        self._show(self.text())

    def _push(self, event) -> None:
        if self._syncing:
            return
        try:
            value = self.parse(event.new)
            if self._validate is not None:
                self._validate(self.obj, {self.name: value})
            self.obj.param.update(**{self.name: value})
        except (ValueError, TypeError) as error:
            self.refuse(event.new, readable_error(error))
            return
        self._show(self.text())  # the canonical text of what was taken
        if self._on_accepted is not None:
            self._on_accepted()

    def refuse(self, typed: str, reason: str) -> str:
        """Restore the kept value in the box and report the refusal; returns the message."""
        message = refusal_message(self.label, typed.strip() or "empty", reason,
                                  self.valid_text(), self.text())
        self._show(self.text())
        self._on_refused(message)
        return message


class RangeEntry:
    """Two :class:`ParamEntry`-style boxes, lowest and highest, for a ``param.Range``
    (e.g. a problem's ``ks_bounds``, N/m): each end is parsed strictly and the pair judged
    by the model; a refusal keeps the pair and shows it again."""

    def __init__(self, obj, name, label=None, on_refused=notify_refusal, css_classes=(),
                 **widget_kwargs):
        self.obj, self.name = obj, name
        self.parameter = obj.param[name]
        self.label = label or self.parameter.label
        self._on_refused = on_refused
        self._syncing = False
        widget_kwargs.setdefault("sizing_mode", "stretch_width")
        self.boxes = [
            EntryBox(label=f"{self.label} {end}", value=self._text(i),
                                 css_classes=[f"{c}-{end}" for c in css_classes],
                                 **widget_kwargs)
            for i, end in enumerate(("lowest", "highest"))
        ]
        for i, box in enumerate(self.boxes):
            box.param.watch(lambda event, i=i: self._push(i, event), "value")
        obj.param.watch(self._pull, name)
        self.widget = pn.Row(*self.boxes, sizing_mode="stretch_width",
                             css_classes=list(css_classes))

    def _text(self, i: int) -> str:
        value = getattr(self.obj, self.name)
        return "" if value is None or value[i] is None else number_text(value[i])

    def _pull(self, _event=None) -> None:
        self._syncing = True
        try:
            for i, box in enumerate(self.boxes):
                box.value = self._text(i)
        finally:
            self._syncing = False

    def _push(self, i: int, event) -> None:
        if self._syncing:
            return
        try:
            pair = list(getattr(self.obj, self.name))
            pair[i] = parse_number(event.new)
            if pair[0] > pair[1]:
                raise ValueError("the lowest end must not be above the highest")
            self.obj.param.update(**{self.name: tuple(pair)})
        except (ValueError, TypeError) as error:
            self._pull()
            kept = f"{self._text(0)} to {self._text(1)}"
            self._on_refused(refusal_message(
                self.boxes[i].label, event.new.strip() or "empty", readable_error(error),
                parameter_range(self.parameter), kept))
            return
        self._pull()


def raise_refusal(message: str) -> None:
    """An ``on_refused`` for code that wants an exception (scripts, tests)."""
    raise Refusal(message)


def param_widgets(
    obj: param.Parameterized,
    names,
    widgets: dict | None = None,
    css_prefix: str | None = None,
    **entry_kwargs,
) -> list:
    """One widget per parameter of ``obj``: a :class:`ParamEntry` box for numbers, seeds and
    count lists, and Panel's own widget (``pn.Param``) for the others (selectors,
    booleans, ranges). ``widgets[name]`` gives a label (``"name"``) and, for Panel's
    widgets, their options; ``css_prefix`` adds the class "<prefix>-<name>" to each."""
    widgets = widgets or {}
    out = []
    for name in names:
        options = dict(widgets.get(name, {}))
        css = [f"{css_prefix}-{name}"] if css_prefix else []
        parameter = obj.param[name]
        if isinstance(parameter, param.Range):
            out.append(RangeEntry(obj, name, label=options.get("name"), css_classes=css,
                                  **entry_kwargs).widget)
            continue
        numeric = isinstance(parameter, param.Number | param.List) or name == "seed"
        if numeric:
            kwargs = dict(entry_kwargs)
            if parameter.doc:  # the "?" tooltip: the parameter's own doc (meaning and unit)
                kwargs.setdefault("description", parameter.doc.strip())
            entry = ParamEntry(obj, name, label=options.get("name"), css_classes=css,
                               **kwargs)
            out.append(entry.widget)
        else:
            if css:
                options["css_classes"] = css
            out.append(pn.Param(obj, parameters=[name], widgets={name: options},
                                show_name=False, sizing_mode="stretch_width"))
    return out
