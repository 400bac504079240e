"""The cheaper Bokeh property reads (dashboard.bokeh_speed) give Bokeh's own results, over
every model of a built page, light and dark, with a Bokeh theme on top (themed values)."""

from __future__ import annotations

import json

import panel as pn
import pytest
from bokeh.core.has_props import HasProps
from bokeh.core.properties import Dict, Either, Float, Int, Nullable, String
from bokeh.document import Document
from bokeh.model import Model
from bokeh.models import ColumnDataSource, Slider
from bokeh.plotting import figure
from bokeh.themes import Theme
from panel.io.location import Location

from dashboard import bokeh_speed

THEME = Theme(json={"attrs": {
    "Plot": {"background_fill_color": "#202020", "min_border_left": 51},
    "Axis": {"axis_label_text_color": "#eeeeee", "major_tick_out": 7},
    "Grid": {"grid_line_dash": [6, 4]},
}})


def serialised(model) -> bool:
    return model.serialized


def page_document(mode: str) -> Document:
    """A document holding the page of ``mode`` as first sent: its sidebar and its first
    tab (the tabs are dynamic)."""
    from dashboard.page import DashboardApp

    app = DashboardApp(location=Location(search=f"?theme={mode}"))
    doc = Document()
    doc.add_root(pn.Column(*app.sidebar, *app.main).get_root(doc))
    doc.theme = THEME
    return doc


@pytest.fixture(scope="module", params=["light", "dark"])
def document(request) -> Document:
    return page_document(request.param)


def test_it_is_installed():
    assert HasProps.__init__ is bokeh_speed.has_props_init
    assert Dict.validate is bokeh_speed.dict_validate
    assert HasProps.query_properties_with_values is bokeh_speed.query_properties_with_values
    assert HasProps.themed_values is bokeh_speed.themed_values


def test_every_models_serialised_properties_are_bokehs_own_in_the_same_order(document):
    models = list(document.models)
    assert len(models) > 300
    themed = 0
    for model in models:
        fast = model.query_properties_with_values(serialised, include_defaults=False)
        own = bokeh_speed.ORIGINAL_QUERY(model, serialised, include_defaults=False)
        assert list(fast.items()) == list(own.items()), type(model).__name__
        themed += model.themed_values() is not None
    assert themed > 20  # the theme reached the figures' plots, axes and grids


def test_every_models_themed_values_are_bokehs_own(document):
    for model in document.models:
        assert model.themed_values() is bokeh_speed.ORIGINAL_THEMED_VALUES(model)


def document_json(document: Document) -> str:
    """The document as the server sends it (a PULL-DOC-REPLY's content, buffers inline)."""
    return json.dumps(document.to_json(deferred=False), sort_keys=True)


def test_the_whole_document_serialises_to_the_same_json(document, monkeypatch):
    fast = document_json(document)
    monkeypatch.setattr(HasProps, "query_properties_with_values", bokeh_speed.ORIGINAL_QUERY)
    assert fast == document_json(document)


def test_every_model_class_has_bokehs_own_overridden_defaults(document):
    classes = set(Model.model_class_reverse_map.values()) | {type(m) for m in document.models}
    assert len(classes) > 100
    for cls in classes:
        assert cls._overridden_defaults() == bokeh_speed.ORIGINAL_OVERRIDDEN_DEFAULTS(cls)


def test_every_model_fills_in_the_unstable_defaults_bokeh_fills_in(document):
    for model in document.models:
        own = [name for name in model.properties(_with_props=True)
               if model.lookup(name).has_unstable_default(model)]
        assert list(bokeh_speed.unstable_default_names(type(model))) == own


MAKERS = {
    "figure": lambda: figure(title="x", width=300, tools="pan,reset"),
    "slider": lambda: Slider(start=0, end=2, value=1, title="s"),
    "source": lambda: ColumnDataSource({"a": [1, 2]}),
}


@pytest.mark.parametrize("make", MAKERS.values(), ids=MAKERS.keys())
def test_a_new_model_is_filled_in_as_bokeh_fills_it_in(make, monkeypatch):
    fast = make()
    monkeypatch.setattr(HasProps, "__init__", bokeh_speed.ORIGINAL_INIT)
    own = make()
    assert type(fast) is type(own)
    assert fast._property_values.keys() == own._property_values.keys()
    assert fast._unstable_default_values.keys() == own._unstable_default_values.keys()
    assert len(fast.references()) == len(own.references())


def test_a_theme_set_and_removed_is_seen_at_once():
    from bokeh.models import Range1d

    model = Range1d()
    assert model.themed_values() is None
    model.apply_theme({"start": 3.0})
    assert model.themed_values() == {"start": 3.0} and model.start == 3.0
    assert model.query_properties_with_values(serialised, include_defaults=False) == \
        bokeh_speed.ORIGINAL_QUERY(model, serialised, include_defaults=False)
    model.unapply_theme()
    assert model.themed_values() is None and model.start == 0


DICT_TYPES = [
    Dict(String, String),
    Dict(String, Nullable(String)),
    Dict(Int, Either(Float, String)),
]
DICT_VALUES = [
    {}, {"a": "b"}, {"a": None}, {1: 2.5, 3: "x"}, {"a": 1}, {1: "x", "b": "y"},
    {"": 1}, {1: [1]}, {"a": "b", 2: None}, [("a", "b")], "not a dict", None, 3.0,
]


@pytest.mark.parametrize("prop", DICT_TYPES, ids=str)
@pytest.mark.parametrize("value", DICT_VALUES, ids=repr)
@pytest.mark.parametrize("detail", [True, False])
def test_a_dict_is_refused_exactly_as_bokeh_refuses_it(prop, value, detail):
    def outcome(validate):
        try:
            validate(prop, value, detail)
        except ValueError as error:
            return "refused", str(error)
        return "accepted", ""

    assert outcome(bokeh_speed.dict_validate) == outcome(bokeh_speed.ORIGINAL_DICT_VALIDATE)
