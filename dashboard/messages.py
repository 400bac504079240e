"""One readable line from an exception, for the page (imports nothing of the model, so
``dashboard.app`` can use it before the first paint)."""

from __future__ import annotations

import re

PARAM_PREFIX = re.compile(r"^\w+ parameter '(?P<owner>\w+)\.(?P<name>\w+)' ")
"""param's "<Type> parameter '<Class.name>' " at the start of its messages."""


def _first_line(error: BaseException) -> str:
    return (str(error).strip() or type(error).__name__).splitlines()[0]


def readable_error(error: BaseException) -> str:
    """param's sentence without its "<Type> parameter '<Class.name>'" prefix, for a message
    whose label already names the parameter."""
    return PARAM_PREFIX.sub("", _first_line(error))


def readable_exception(error: BaseException) -> str:
    """param's sentence with "ParticleSwarm.n_particles" for its "Integer parameter
    'ParticleSwarm.n_particles'" prefix, for a message with no label of its own."""
    return PARAM_PREFIX.sub(lambda m: f"{m['owner']}.{m['name']} ", _first_line(error))
