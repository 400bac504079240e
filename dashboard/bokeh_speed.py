"""Cheaper Bokeh work for every new page: the same models and messages, less CPU.

A new session builds and serialises about 450 Bokeh models on the server's one event loop.
Profiling served sessions (py-spy on the server, Bokeh client sessions) put most of that
in Bokeh's (3.9) property machinery, not in our computations. Five steps do work whose
result depends on the class only, or is thrown away:

- ``HasProps.__init__`` asks each property of a new model whether its default is
  "unstable" (made fresh per instance: a list, a sub-model), to fill those in;
- every read of a property still at its default calls ``themed_default`` and so
  ``HasProps._overridden_defaults()``, a walk over the class's MRO merging a dict per
  class, although those are fixed when the class is made;
- ``HasProps.themed_values()`` uses ``getattr``, which for a model without a theme goes
  through ``HasProps.__getattr__`` and raises and catches an ``AttributeError``;
- ``Dict.validate`` (each ``styles`` and ``html_attributes`` a model is made with, through
  ``Either``) writes its error message, the type's whole description, before it knows
  whether there is an error;
- ``HasProps.query_properties_with_values(include_defaults=False)``, how every model is
  serialised, reads *every* property's value and then drops those that are not set (its
  own comment: "this should happen before get_value()").

:func:`install` replaces them with equivalents: the unstable defaults' names and the
overridden defaults found once per class, the themed values read from the instance's
``__dict__``, a dict's message written only for an error, and a serialising query that
reads only what it returns (``HasProps.__init__`` has filled in every unstable default,
so nothing it read there was new). Values, their order, errors and messages are
unchanged: ``tests/dashboard/test_bokeh_speed.py`` compares each with Bokeh's own over
every model of a built page, light and dark, under a theme, and the errors over valid and
invalid dicts. One difference: a required property never set no longer raises while its
model is serialised (it was not in the message either way). ``bench/page_build.py``
measures one page with each code path, ``bench/classroom.py`` the served figures (the
README has both). Idempotent; remove when Bokeh does the same.

:func:`drop_spare_glyphs` takes two models off each line: ``figure.line`` and
``figure.patch`` give a renderer a faded copy of its glyph for non-selected points and one
for a muted legend entry, which a plot that selects nothing and hides (not mutes) lines
never shows; left to ``"auto"``, BokehJS makes them if ever needed.
:func:`skip_callback_diagnostics` turns off Bokeh's documented ``perform_error_diagnostics``
in a served process.
"""

from __future__ import annotations

from functools import cache

from bokeh.core.has_props import HasProps
from bokeh.core.property.container import Dict
from bokeh.core.property.singletons import Intrinsic, Undefined
from bokeh.core.property.wrappers import PropertyValueContainer
from bokeh.models import GlyphRenderer
from bokeh.settings import settings

_MARK = "_dashboard_bokeh_speed"

ORIGINAL_QUERY = HasProps.query_properties_with_values
ORIGINAL_OVERRIDDEN_DEFAULTS = HasProps._overridden_defaults.__func__
ORIGINAL_THEMED_VALUES = HasProps.themed_values
ORIGINAL_DICT_VALIDATE = Dict.validate
ORIGINAL_INIT = HasProps.__init__


@cache
def overridden_defaults(cls: type[HasProps]) -> dict:
    """``HasProps._overridden_defaults``, computed once per class (the same dict each call:
    Bokeh's callers only read it; a class's ``__overridden_defaults__`` are set when it is
    made)."""
    return ORIGINAL_OVERRIDDEN_DEFAULTS(cls)


def themed_values(self: HasProps) -> dict | None:
    """``HasProps.themed_values`` without a failed attribute lookup per call."""
    return self.__dict__.get("__themed_values__")


def query_properties_with_values(self: HasProps, query, *, include_defaults: bool = True,
                                 include_undefined: bool = False) -> dict:
    """Bokeh's query, reading only the properties it returns when defaults are left out."""
    if include_defaults or include_undefined:
        return ORIGINAL_QUERY(self, query, include_defaults=include_defaults,
                              include_undefined=include_undefined)
    themed = self.themed_values()
    themed_keys = themed.keys() if themed is not None else set()
    selected = self._property_values.keys() | self._unstable_default_values.keys() | themed_keys
    result = {}
    for key in self.properties(_with_props=True):
        if key not in selected:
            continue
        descriptor = self.lookup(key)
        if not query(descriptor):
            continue
        value = descriptor.get_value(self)
        if (key not in themed_keys and isinstance(value, PropertyValueContainer)
                and key in self._unstable_default_values):
            continue
        result[key] = value
    return result


def drop_spare_glyphs(renderer: GlyphRenderer) -> GlyphRenderer:
    """Leave ``renderer``'s non-selection and muted glyphs to BokehJS (``"auto"``): two
    models fewer per line or patch, for a plot without selection tools or muting legends."""
    renderer.nonselection_glyph = "auto"
    renderer.muted_glyph = "auto"
    return renderer


def dict_validate(self: Dict, value, detail: bool = True) -> None:
    """``Dict.validate`` with its message written only when there is an error."""
    super(Dict, self).validate(value, detail)
    if not isinstance(value, dict):
        raise ValueError(f"expected a dict of type {self}, got a value of type {type(value)}"
                         if detail else "")
    key_is_valid = self.keys_type.is_valid
    value_is_valid = self.values_type.is_valid
    bad_keys = [str(k) for k in value if not key_is_valid(k)]
    bad_value_keys = [str(k) for (k, v) in value.items() if not value_is_valid(v)]
    has_bad_keys, has_bad_key_values = any(bad_keys), any(bad_value_keys)
    if not (has_bad_keys or has_bad_key_values):
        return
    if not detail:
        raise ValueError("")
    header = f"expected a dict of type {self}, got a dict with"
    bad_keys_text = f"invalid keys: {', '.join(bad_keys)}"
    bad_values_text = f"invalid values for keys: {', '.join(bad_value_keys)}"
    if has_bad_keys and has_bad_key_values:
        raise ValueError(f"{header} {bad_keys_text} and {bad_values_text}")
    raise ValueError(f"{header} {bad_keys_text if has_bad_keys else bad_values_text}")


@cache
def unstable_default_names(cls: type[HasProps]) -> tuple[str, ...]:
    """The properties of ``cls`` whose defaults ``HasProps.__init__`` fills in, in its
    order (``PropertyDescriptor.has_unstable_default`` reads only the class)."""
    return tuple(name for name in cls.properties(_with_props=True)
                 if cls.lookup(name).has_unstable_default(cls))


def has_props_init(self: HasProps, **properties) -> None:
    """``HasProps.__init__`` with the unstable defaults' names found once per class."""
    super(HasProps, self).__init__()
    self._property_values = {}
    self._unstable_default_values = {}
    self._unstable_themed_values = {}
    for name, value in properties.items():
        if value is Undefined or value is Intrinsic:
            continue
        setattr(self, name, value)
    for name in unstable_default_names(type(self)):
        if name not in properties:
            self.lookup(name)._get(self)  # fills in the ``_unstable_*_values``
    self._initialized = True


def skip_callback_diagnostics() -> None:
    """Bokeh's documented ``perform_error_diagnostics`` off, for a served process: Bokeh
    then no longer works out the signature of every callback Panel registers on a new
    model (``inspect.signature``, several hundred per page) to check its argument count,
    nor suggests names for a misspelt attribute. The tests keep them on (they build the
    same pages in-process), so a wrong callback is still found there."""
    settings.perform_error_diagnostics.set_value(False)


def replacements() -> dict[tuple[type, str], tuple[object, object]]:
    """``(owner, attribute) -> (Bokeh's own, the cheaper one)`` for each replaced step (what
    :func:`install` sets; ``bench/page_build.py`` switches between the two)."""
    return {
        (HasProps, "__init__"): (ORIGINAL_INIT, has_props_init),
        (HasProps, "_overridden_defaults"): (classmethod(ORIGINAL_OVERRIDDEN_DEFAULTS),
                                             classmethod(overridden_defaults)),
        (HasProps, "themed_values"): (ORIGINAL_THEMED_VALUES, themed_values),
        (HasProps, "query_properties_with_values"): (ORIGINAL_QUERY,
                                                     query_properties_with_values),
        (Dict, "validate"): (ORIGINAL_DICT_VALIDATE, dict_validate),
    }


def install() -> None:
    """Put the cheaper steps in place on ``HasProps`` and ``Dict`` (once)."""
    if getattr(HasProps, _MARK, False):
        return
    for (owner, name), (_own, cheaper) in replacements().items():
        setattr(owner, name, cheaper)
    setattr(HasProps, _MARK, True)


install()
