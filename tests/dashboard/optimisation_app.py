"""A page with only the optimisation and Table 1 tabs, for browser tests of those views alone.

``panel serve tests/dashboard/optimisation_app.py``: one ``AppState`` per session, as in the
real app, with a plain layout (no template) so it loads fast.
"""

import panel as pn

from dashboard.optimisation import OptimisationView
from dashboard.state import AppState

try:
    from dashboard.table1 import Table1View
except ModuleNotFoundError:  # pragma: no cover - while the Table 1 tab does not exist
    Table1View = None

pn.extension("tabulator", sizing_mode="stretch_width")

state = AppState()
tabs = pn.Tabs(("Optimisation", OptimisationView(state=state)), dynamic=False)
if Table1View is not None:
    tabs.append(("Table 1", Table1View(state=state)))
pn.Column(tabs).servable(title="Optimisation views")
