"""Links that restore a state: the page's URL holds every setting that matters.

What a link holds (query names, values in SI units as in the model, never display units):

- design ``mb mw ks cs kt`` (kg, kg, N/m, N s/m, N/m);
- bump ``a`` (half height, m), ``d`` (length, m), ``bv`` (speed, m/s), ``t0`` (start, s);
- random road ``G``, ``n``, ``rv`` (speed, m/s), ``fmin``, ``fmax`` (Hz);
- problem ``obj`` (objective name), ``kt_lo kt_hi ks_lo ks_hi cs_lo cs_hi`` (bounds, SI),
  ``flo``, ``fhi`` (the unsprung-frequency band, Hz);
- optimiser ``alg`` (``pso`` | ``ga``), PSO ``pso_n pso_it pso_w pso_c1 pso_c2 pso_seed``,
  GA ``ga_n ga_gen ga_px ga_elites ga_seed`` (a seed is digits, or ``none`` for a fresh one);
- Trade-off ``to_x to_y to_c`` (objective names; ``to_c`` empty: two objectives), NSGA-II
  ``to_n to_gen to_seed``;
- Table 1 ``t1_np t1_ni`` (particle and iteration counts, comma separated), ``t1_seeds``
  (seeds per cell), ``t1_seed`` (base seed), ``t1_a`` (bump half height, m: 0.035 or
  0.05, the tab's two choices), ``t1_bounds`` (``swapped`` | ``printed``);
- Paper check ``pc_speed`` (``km/h`` | ``km/s``), ``pc_bounds``, ``pc_a`` (Table 1's
  half height, m: 0.05 or 0.035), ``pc_runs`` (swarms per reading);
- page ``tab`` (the tab title in lower case, spaces as ``-``: ``frequency-domain``),
  ``intro`` (``closed`` when the introduction is collapsed), ``theme`` (``dark`` or
  ``contrast``; absent: light) and ``type`` (``large``; absent: normal type), see
  ``dashboard.theme``.

The rule, so that an old link shows what it showed when it was copied:

1. A page at its defaults writes nothing: the URL is the bare address.
2. As soon as anything differs from the defaults the URL holds ``v=1`` and EVERY value of
   the list above, the defaults included. A later version that changes a default therefore
   cannot change what an old link shows: the link never relied on a default.
3. Reading: a link without ``v`` is read as version 1 (a hand-written ``?cs=30000``
   works); an unknown version is read as version 1 with a message. Keys not in the list
   are ignored. Every value is parsed strictly (``dashboard.entries.parse_number``) and
   judged by the model's own parameter (its bounds, and the pair checks: f_min < f_max,
   lower bound <= upper bound): a refused value is named in a message (``ks=abc``: not a
   number) and the current value is kept; all other values are still restored.

A new version number is needed only if the meaning of a key changes (a unit, a name);
adding a key keeps ``v=1`` (old links lack it and get the then-current default, which
they never saw anyway).
"""

from __future__ import annotations

import urllib.parse
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import panel as pn
import param

from model.optimise.problem import SuspensionProblem
from model.road import RandomRoad

from .carry import store_token_js, switch_url_js
from .controls import check_road_band
from .entries import parse_count_list, parse_number
from .messages import readable_error
from .state import AppState
from .table1 import HALF_HEIGHTS

LINK_VERSION = "1"
INTRO_CLOSED = "closed"
LARGE_TYPE = "large"


@dataclass(frozen=True)
class LinkField:
    """One value a link holds: query ``key`` <-> ``getattr(state.<owner>, name)``.

    ``kind``: ``"float"``, ``"int"``, ``"choice"``, ``"seed"``, ``"counts"`` (a list of
    whole numbers); ``index`` picks one end of a range parameter (0 lower, 1 upper);
    ``among``: the only values the page offers for it (its radio buttons). ``owner`` ``""``
    is the ``AppState`` itself.
    """

    key: str
    owner: str
    name: str
    kind: str = "float"
    index: int | None = None
    among: tuple | None = None


TABLE1_HALF_HEIGHTS = tuple(HALF_HEIGHTS.values())
"""The bump half heights (m) the Table 1 and Paper check tabs offer: printed, and Table 1's."""


def _fields() -> tuple[LinkField, ...]:
    fields = [LinkField(name, "car", name) for name in ("mb", "mw", "ks", "cs", "kt")]
    fields += [LinkField(key, "bump", name) for key, name in
               (("a", "half_height"), ("d", "length"), ("bv", "speed"), ("t0", "start"))]
    fields += [LinkField(key, "road", name) for key, name in
               (("G", "G"), ("n", "n"), ("rv", "speed"), ("fmin", "f_min"),
                ("fmax", "f_max"))]
    fields.append(LinkField("obj", "problem", "objective", "choice"))
    for variable in ("kt", "ks", "cs"):
        fields += [LinkField(f"{variable}_{end}", "problem", f"{variable}_bounds", index=i)
                   for i, end in enumerate(("lo", "hi"))]
    fields += [LinkField("flo", "problem", "f_lo"), LinkField("fhi", "problem", "f_hi")]
    fields.append(LinkField("alg", "", "algorithm", "choice"))
    fields += [
        LinkField("pso_n", "pso", "n_particles", "int"),
        LinkField("pso_it", "pso", "n_iterations", "int"),
        LinkField("pso_w", "pso", "W"),
        LinkField("pso_c1", "pso", "c1"),
        LinkField("pso_c2", "pso", "c2"),
        LinkField("pso_seed", "pso", "seed", "seed"),
        LinkField("ga_n", "ga", "population_size", "int"),
        LinkField("ga_gen", "ga", "n_generations", "int"),
        LinkField("ga_px", "ga", "crossover_probability"),
        LinkField("ga_elites", "ga", "n_elites", "int"),
        LinkField("ga_seed", "ga", "seed", "seed"),
        LinkField("to_x", "tradeoff", "x", "choice"),
        LinkField("to_y", "tradeoff", "y", "choice"),
        LinkField("to_c", "tradeoff", "colour", "choice"),
        LinkField("to_n", "nsga", "population_size", "int"),
        LinkField("to_gen", "nsga", "n_generations", "int"),
        LinkField("to_seed", "nsga", "seed", "seed"),
        LinkField("t1_np", "sweep", "particles", "counts"),
        LinkField("t1_ni", "sweep", "iterations", "counts"),
        LinkField("t1_seeds", "sweep", "n_seeds", "int"),
        LinkField("t1_seed", "sweep", "seed", "int"),
        LinkField("t1_a", "sweep", "half_height", among=TABLE1_HALF_HEIGHTS),
        LinkField("t1_bounds", "sweep", "bounds", "choice"),
        LinkField("pc_speed", "reading", "speed_unit", "choice"),
        LinkField("pc_bounds", "reading", "bounds", "choice"),
        LinkField("pc_a", "reading", "table1_half_height", among=TABLE1_HALF_HEIGHTS),
        LinkField("pc_runs", "", "paper_seeds", "int"),
    ]
    return tuple(fields)


FIELDS = _fields()
"""Every state value a link holds, in the order they are written and restored."""
PAGE_KEYS = ("tab", "intro", "theme", "type")
"""The page's own keys (not part of ``AppState``)."""


def tab_key(title: str) -> str:
    """The query value of tab ``title``: ``"Table 1"`` -> ``"table-1"``."""
    return "-".join(title.lower().split())


def _owner(state: AppState, owner: str) -> param.Parameterized:
    return state if owner == "" else getattr(state, owner)


def format_value(value, kind: str) -> str | None:
    """The query text of ``value`` (exact: ``repr`` of a float round-trips); None when a
    link cannot hold it (a numpy Generator as seed)."""
    if kind == "seed":
        if value is None:
            return "none"
        if isinstance(value, np.random.Generator):
            return None
        return str(int(value))
    if kind == "choice":
        return str(value)
    if kind == "counts":
        return ",".join(str(int(count)) for count in value)
    if kind == "int":
        return str(int(value))
    return repr(float(value))


def parse_value(text: str, kind: str):
    """The value of query ``text`` for a field of ``kind`` (ValueError saying why not)."""
    if kind == "choice":
        return text
    if kind == "counts":
        return parse_count_list(text)
    if kind == "seed":
        if text.strip().lower() in ("none", ""):
            return None
        return parse_number(text, integer=True)
    return parse_number(text, integer=kind == "int")


def state_values(state: AppState) -> dict[str, str]:
    """Every field's query text for ``state`` (fields a link cannot hold are left out)."""
    values = {}
    for spec in FIELDS:
        value = getattr(_owner(state, spec.owner), spec.name)
        if spec.index is not None:
            value = value[spec.index]
        text = format_value(value, spec.kind)
        if text is not None:
            values[spec.key] = text
    return values


def default_values() -> dict[str, str]:
    """The query texts of a fresh session's state."""
    return state_values(AppState())


def state_query(
    state: AppState, tab: str | None = None, intro_closed: bool = False,
    defaults: Mapping[str, str] | None = None, theme: str | None = None,
    large_type: bool = False,
) -> dict[str, str]:
    """The query a link to this page needs: ``{}`` at the defaults (tab = the first, or
    None; intro open; theme None = light, normal type), else ``v=1`` and every value
    (module docstring)."""
    values = state_values(state)
    defaults = default_values() if defaults is None else defaults
    page = {}
    if tab is not None:
        page["tab"] = tab
    if intro_closed:
        page["intro"] = INTRO_CLOSED
    if theme is not None:
        page["theme"] = theme
    if large_type:
        page["type"] = LARGE_TYPE
    if values == dict(defaults) and not page:
        return {}
    return {"v": LINK_VERSION, **values, **page}


def query_string(query: Mapping[str, str]) -> str:
    """``"?v=1&mb=..."`` or ``""`` for an empty query (the bare address)."""
    return "?" + urllib.parse.urlencode(query) if query else ""


def parse_query_string(search: str) -> dict[str, str]:
    """The raw texts of a ``location.search`` (``"?a=1&b=2"``), the last value of a key
    repeated; blank values kept (so ``ks=`` is refused, not silently ignored)."""
    return dict(urllib.parse.parse_qsl(search.lstrip("?"), keep_blank_values=True))


@dataclass
class Restored:
    """What :func:`apply_query` did: the keys restored, the refusal messages, the page
    values (``tab`` key, ``intro``, ``theme`` and ``type`` texts) left for the page."""

    restored: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)
    tab: str | None = None
    intro: str | None = None
    theme: str | None = None
    type: str | None = None

    @property
    def any(self) -> bool:
        """Whether the link held anything (a value restored or refused, a tab, the intro;
        not the theme and type alone, which the page shows as it loads)."""
        return bool(self.restored or self.refused or self.tab or self.intro)


def _check(obj: param.Parameterized) -> None:
    """The model's pair checks: a non-empty road band, bounds lower <= upper."""
    if isinstance(obj, RandomRoad):
        check_road_band(obj, {})
    elif isinstance(obj, SuspensionProblem):
        obj.validate()
        if not obj.f_lo <= obj.f_hi:
            raise ValueError(f"the band needs f_lo <= f_hi (got {obj.f_lo:g} Hz and "
                             f"{obj.f_hi:g} Hz)")


def _try_update(obj: param.Parameterized, change: dict) -> str | None:
    """Apply ``change`` to ``obj`` if the model accepts all of it; else leave ``obj`` as it
    was and return the reason."""
    old = {name: getattr(obj, name) for name in change}
    try:
        obj.param.update(**change)
        _check(obj)
    except (ValueError, TypeError) as error:
        try:
            obj.param.update(**old)
        except (ValueError, TypeError):  # pragma: no cover - the old values were accepted
            pass
        return readable_error(error)
    return None


def apply_query(state: AppState, query: Mapping[str, str]) -> Restored:
    """Restore ``state`` from a link's ``query`` (raw texts, see :func:`parse_query_string`).

    Values are applied per object, all at once (so a band moved as a whole, fmin=30 and
    fmax=40, is accepted whatever the order); if the object refuses the whole change, each
    value is tried alone and only the refused ones are dropped, each named in a message.
    """
    result = Restored()
    version = query.get("v")
    if version is not None and version != LINK_VERSION:
        result.refused.append(f"v={version}: unknown link version, read as version "
                              f"{LINK_VERSION}")
    changes: dict[str, dict[str, object]] = {}
    keys: dict[tuple[str, str], list[str]] = {}
    for spec in FIELDS:
        if spec.key not in query:
            continue
        text = query[spec.key]
        obj = _owner(state, spec.owner)
        try:
            value = parse_value(text, spec.kind)
            if spec.among is not None and value not in spec.among:
                raise ValueError("not one of " + ", ".join(
                    format_value(choice, spec.kind) for choice in spec.among))
        except ValueError as error:
            result.refused.append(f"{spec.key}={_clipped(text)}: {_clause(error)}; kept "
                                  f"{_kept(obj, spec)}")
            continue
        change = changes.setdefault(spec.owner, {})
        if spec.index is not None:
            ends = list(change.get(spec.name, getattr(obj, spec.name)))
            ends[spec.index] = value
            value = tuple(ends)
        change[spec.name] = value
        keys.setdefault((spec.owner, spec.name), []).append(spec.key)
    for owner, change in changes.items():
        obj = _owner(state, owner)
        if _try_update(obj, change) is None:
            result.restored += [key for name in change for key in keys[(owner, name)]]
            continue
        for name, value in change.items():
            reason = _try_update(obj, {name: value})
            names = keys[(owner, name)]
            if reason is None:
                result.restored += names
            else:
                shown = ", ".join(f"{key}={_clipped(query[key])}" for key in names)
                spec = next(s for s in FIELDS if s.key == names[0])
                result.refused.append(f"{shown}: {_clause(reason)}; kept {_kept(obj, spec)}")
    result.tab = query.get("tab") or None
    result.intro = query.get("intro") or None
    result.theme = query.get("theme") or None
    result.type = query.get("type") or None
    return result


def _clipped(text: str, limit: int = 40) -> str:
    """A link's value as a message quotes it: at most ``limit`` characters."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text):,} characters)"


def _clause(reason) -> str:
    """A refusal's reason as a clause of the message (no full stop before "; kept")."""
    return str(reason).rstrip(". ")


def _kept(obj: param.Parameterized, spec: LinkField) -> str:
    value = getattr(obj, spec.name)
    if spec.index is not None:
        value = value[spec.index]
    return format_value(value, spec.kind) or "the current value"


def reset_state(state: AppState) -> None:
    """Every setting a link holds, and all other settings of the same objects (design,
    bump, road, problem, the optimisers, the tabs' settings, the algorithm), back to a
    fresh session's.

    The objects are updated in place, so every widget bound to them stays bound.
    """
    fresh = AppState()
    for owner in dict.fromkeys(spec.owner for spec in FIELDS if spec.owner):
        obj, new = getattr(state, owner), getattr(fresh, owner)
        change = {
            name: getattr(new, name) for name in obj.param
            if name != "name" and not isinstance(obj.param[name], param.ClassSelector)
            and not _same(getattr(obj, name), getattr(new, name))
        }
        if change:
            obj.param.update(**change)
    for name in (spec.name for spec in FIELDS if not spec.owner):
        if getattr(state, name) != getattr(fresh, name):
            setattr(state, name, getattr(fresh, name))


def _same(a, b) -> bool:
    try:
        return bool(a == b)
    except ValueError:  # arrays
        return False


class LinkSync:
    """Keeps a page's URL equal to its state, and restores the state from it.

    ``location`` is the session's ``pn.state.location``; ``get_page()`` returns the page's
    ``(tab key, intro closed)`` or ``(tab key, intro closed, theme, large type)``.
    :meth:`restore` reads the URL once (at build), then
    :meth:`watch` rewrites ``location.search`` after every change (a reload, or a new
    session after a server restart, rebuilds the same page from it).
    """

    def __init__(self, state: AppState, location, get_page: Callable[[], tuple]):
        self.state, self.location, self._get_page = state, location, get_page
        self._defaults = default_values()
        self._first_tab: str | None = None

    def restore(self) -> Restored:
        """Apply the URL's query to the state (see :func:`apply_query`)."""
        if self.location is None:
            return Restored()
        return apply_query(self.state, parse_query_string(self.location.search or ""))

    def query(self) -> dict[str, str]:
        """The query of the page now."""
        tab, intro_closed, *display = self._get_page()
        theme, large_type = (*display, None, False)[:2]
        return state_query(self.state, tab=tab, intro_closed=intro_closed,
                           defaults=self._defaults, theme=theme, large_type=large_type)

    def write(self, *_events) -> None:
        """Write the current query into the URL (only if it changed)."""
        if self.location is None:
            return
        search = query_string(self.query())
        if (self.location.search or "") != search:
            self.location.search = search

    def watch(self, extra: list[tuple[param.Parameterized, str]] = ()) -> None:
        """Rewrite the URL whenever a linked value (or an ``extra`` (object, param) such as
        the tabs' ``active``) changes."""
        state = self.state
        names: dict[int, tuple[param.Parameterized, set]] = {}
        for spec in FIELDS:
            obj = _owner(state, spec.owner)
            names.setdefault(id(obj), (obj, set()))[1].add(spec.name)
        for obj, params in names.values():
            obj.param.watch(self.write, sorted(params))
        for obj, name in extra:
            obj.param.watch(self.write, name)


RELOAD_MARKER = "dashboard-reload-marker"
"""Text of the marker pane: how the browser finds this page's document and, after a
reconnect, tells a live session (marker still there) from a new empty one (marker gone)."""

GIVE_UP_RECONNECTING_S = 15
"""Seconds a page tries to reconnect to its session before it asks whether the server is up
and, if it is, reloads itself (a new session from its URL, the results carried over)."""

RELOAD_WHEN_SESSION_LOST_JS = f"""
(() => {{
  const has_marker = (doc) => [...doc._all_models.values()].some(
    (m) => typeof m.text === "string" && m.text.includes("{RELOAD_MARKER}"));
  const reload_here = () => {{
    const url = new URL(window.location.href);
    __CARRY__  // this session's results token (dashboard.carry.switch_url_js), if any
    window.location.replace(url.href);
  }};
  __STORE__  // keep the token in this tab for a plain reload (dashboard.carry.store_token_js)
  const script = document.querySelector('script[src*="static/js/bokeh"]');
  const probe_url = script ? new URL(script.src, window.location.href).href : null;
  const docs = (window.Bokeh && Bokeh.documents) || [];
  for (const doc of docs) {{
    if (doc.__dashboard_reload_watch === true || !has_marker(doc)) {{ continue; }}
    doc.__dashboard_reload_watch = true;
    let lost_at = null;
    doc.on_event("connection_lost", () => {{
      // Bokeh retries by itself; the server refuses a session's token once it has expired
      // (--session-token-expiration), so a page whose connection dropped after that would
      // retry for ever. Once the server answers again, such a page starts a new session.
      if (lost_at !== null) {{ return; }}
      lost_at = Date.now();
      const probe = () => {{
        if (lost_at === null || probe_url === null) {{ return; }}
        if (Date.now() - lost_at < {GIVE_UP_RECONNECTING_S * 1000}) {{
          setTimeout(probe, 1000);
          return;
        }}
        fetch(probe_url, {{method: "HEAD", cache: "no-store"}}).then(
          (answer) => {{ if (answer.ok && lost_at !== null) {{ reload_here(); }}
                        else {{ setTimeout(probe, 2000); }} }},
          () => setTimeout(probe, 2000));  // the server is down: wait for it
      }};
      setTimeout(probe, 1000);
    }});
    doc.on_event("client_reconnected", () => {{
      lost_at = null;
      // Reconnected to a live session: the document still holds this page. To a restarted
      // server: Bokeh made a new, empty session and re-pulled it; the page reloads, and its
      // new session restores the settings from the URL (always current).
      const check = (tries) => {{
        if (has_marker(doc)) {{ return; }}
        if (tries > 0) {{ setTimeout(() => check(tries - 1), 500); return; }}
        reload_here();
      }};
      setTimeout(() => check(4), 500);
    }});
  }}
}})();
"""
"""The marker pane's script; ``__CARRY__`` becomes the line that adds the session's results
token to the reload URL (``dashboard.carry.switch_url_js``), ``__STORE__`` the line that keeps
it in the browser tab for a plain reload (``dashboard.carry.store_token_js``)."""


def reload_when_session_lost(carry_token: str | None = None) -> pn.pane.HTML:
    """An invisible pane whose script watches its page's document and gets the page a
    working session again when its own is out of reach:

    - the page reconnects (``pn.config.reconnect``) to a server that no longer has its
      session (a restart): Bokeh shows the empty session it made; the page reloads instead;
    - the page cannot reconnect for ``GIVE_UP_RECONNECTING_S`` while the server answers (its
      session token expired: Bokeh's default lifetime is 300 s, so any page open for five
      minutes could never reconnect after a drop): the page reloads.

    Either way the new session restores the settings from the URL and, with
    ``carry_token`` (``dashboard.carry``), takes the old session's results over if the
    server still has them. A reconnection to a live session changes nothing. The script
    also keeps ``carry_token`` in the browser tab, so a plain reload keeps the results too
    (``dashboard.carry.RELOAD_TOKEN_JS``)."""
    script = (RELOAD_WHEN_SESSION_LOST_JS.replace("__CARRY__", switch_url_js(carry_token))
              .replace("__STORE__", store_token_js(carry_token)))
    return pn.pane.HTML(
        f'<span class="{RELOAD_MARKER}"></span><script>{script}</script>',
        height=0, margin=0, sizing_mode="stretch_width", css_classes=["reload-marker"],
    )
