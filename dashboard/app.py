"""Placeholder servable app (replaced by the dashboard)."""

import panel as pn

pn.panel("Road-friendly suspension design").servable()
