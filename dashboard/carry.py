"""A theme switch keeps the session's results: the reloaded page takes them over.

Switching the theme or the type size reloads the page (the template is built in one
theme), which opens a new session: the settings come back from the URL, but a finished run,
sweep, paper check, trade-off front or sensitivity analysis would be lost, and a lecturer
who switches to the dark theme for the projector after a run would have to run again.

So each served page registers its session's ``AppState`` under a random token, which only
that page knows (it is in its theme switch's browser-side callback and its reload script,
never in the URL the page shows or copies). The switch reloads with ``carry=<token>``, and
so does a page that cannot reconnect to its session (``dashboard.links``). A plain reload
(F5, the browser's reload button: a student whose page seems stuck) and Back/Forward to the
page do the same: the page keeps its token in its browser tab's ``sessionStorage`` with the
tab's ``window.name`` (:func:`store_token_js`: never another tab's, not even one opened from
it, which copies the storage but not the name), and the reloaded page sends it to its new
session before the content is built (:data:`RELOAD_TOKEN_JS`); a new tab, a typed address or
a followed link starts fresh. A second reload before the new page kept its own token
presents the old one again, which then gives the new session's results (``forward``).
The new session claims the token once and takes the results over (the objects themselves:
they are not changed after a run ends). The old session's state is held while the session
lives; when it is destroyed (Bokeh cleans a closed page's session up after its
unused-session lifetime) only its results are kept, for :data:`KEEP_S` seconds, and only
if there are any, so a class opening and closing pages keeps nothing. A token is used
once: the new page's URL is rewritten from its state without it at once, so a copied link
never carries results.
"""

from __future__ import annotations

import secrets
import time
from dataclasses import dataclass, field

import panel as pn
import param

CARRY_KEY = "carry"
"""The URL query key of the token (read once by the new page, never written back)."""

CACHE_KEY = "dashboard:result-carry"
"""Where the server process keeps its one :class:`ResultCarry` (``pn.state.cache``)."""

KEEP_S = 120.0
"""Seconds a destroyed session's results wait for the reloaded page to claim them."""

RESULT_NAMES = ("result", "paper_report", "sweep_result", "pareto_result",
                "sensitivity_result")
"""The ``AppState`` results a theme switch carries over (the settings travel in the URL)."""


def results_of(state) -> dict:
    """The results ``state`` holds (name -> object), without the empty ones."""
    return {name: getattr(state, name) for name in RESULT_NAMES
            if getattr(state, name, None) is not None}


@dataclass(frozen=True)
class Claimed:
    """What a new page takes over: ``results`` (name -> object) and the ``running`` work of
    the old page (e.g. "the optimisation run"), which its reload stopped."""

    results: dict = field(default_factory=dict)
    running: tuple = ()


@dataclass
class ResultCarry:
    """Tokens of live sessions' states, and the results of destroyed ones for a while."""

    live: dict = field(default_factory=dict)  # token -> (state, running() -> names)
    kept: dict = field(default_factory=dict)  # token -> (expires at, results)
    forward: dict = field(default_factory=dict)  # claimed token -> its claimer's token

    def register(self, state, running=None, replaces: str | None = None) -> str:
        """A new token for ``state`` (a live session's ``AppState``); ``running()`` names
        what the session is computing (for the new page to say it was stopped).
        ``replaces``: the token this session claimed; presented again (a second reload
        before this page kept its own token in the tab), it gives this session's results."""
        self._expire()
        token = secrets.token_urlsafe(16)
        self.live[token] = (state, running or tuple)
        if replaces:
            self.forward[replaces] = token
        return token

    def release(self, token: str) -> None:
        """The session of ``token`` is gone: keep its results (if any) for ``KEEP_S``."""
        state, _running = self.live.pop(token, (None, None))
        results = results_of(state) if state is not None else {}
        if results:
            self.kept[token] = (time.monotonic() + KEEP_S, results)
        self._expire()

    def claim(self, token: str | None) -> Claimed:
        """What was registered under ``token`` (nothing if the token is unknown, used or
        expired). A token is claimed once."""
        self._expire()
        if not token:
            return Claimed()
        while token in self.forward:  # claimed already: its claimer's (each a new token)
            token = self.forward.pop(token)
        state, running = self.live.pop(token, (None, None))
        if state is not None:
            return Claimed(results_of(state), tuple(running()))
        _expires, results = self.kept.pop(token, (None, {}))
        return Claimed(results)

    def _expire(self) -> None:
        now = time.monotonic()
        for token in [t for t, (expires, _r) in self.kept.items() if expires < now]:
            del self.kept[token]
        for token in [t for t, target in self.forward.items()
                      if target not in self.live and target not in self.kept
                      and target not in self.forward]:
            del self.forward[token]


def served_carry() -> ResultCarry | None:
    """The server process's ``ResultCarry``, or None outside a served session."""
    doc = pn.state.curdoc
    if doc is None or doc.session_context is None:
        return None
    return pn.state.as_cached(CACHE_KEY, ResultCarry)


def take_over(state, carry: ResultCarry, token: str | None) -> Claimed:
    """Put the results claimed with ``token`` into ``state``; what was claimed."""
    claimed = carry.claim(token)
    if claimed.results:
        state.param.update(**claimed.results)
    return claimed


STORE_KEY = "dashboard-carry"
"""The browser tab's ``sessionStorage`` key of its page's token (for a plain reload)."""

RELOAD_TOKEN_JS = f"""
// Every page says it is drawn; a reload (or Back/Forward to it) also hands the server the
// token its tab kept (once per page), first: the page's content is built on this message.
if (!window.__dashboard_reload_checked) {{
  window.__dashboard_reload_checked = true;
  const navigation = performance.getEntriesByType("navigation")[0];
  const kinds = ["reload", "back_forward"];
  if (navigation !== undefined && kinds.includes(navigation.type) && window.name) {{
    let kept = null;
    try {{ kept = JSON.parse(sessionStorage.getItem({STORE_KEY!r}) || "null"); }}
    catch (error) {{ kept = null; }}
    // Only this tab's: a tab opened from this one (window.open) starts with a copy of its
    // sessionStorage, but not with its window.name.
    if (kept && kept.tab === window.name && typeof kept.token === "string") {{
      data.token = kept.token;
    }}
  }}
}}
data.drawn = true;
"""
"""Browser-side render script of the template's :class:`PageDrawn` pane: the
page tells its new session that it is drawn, and a reloaded page hands over its tab's kept
token first, so the session takes the old one's results over when it builds the page (and
says if the reload stopped a run)."""


def store_token_js(token: str | None) -> str:
    """Browser-side: keep this page's ``token`` in its tab (with the tab's own name, which a
    tab opened from it does not inherit), for a reload."""
    if not token:
        return ""
    return ("try { if (!window.name) { window.name = 'dashboard-' + "
            "Math.random().toString(36).slice(2); } "
            f"sessionStorage.setItem({STORE_KEY!r}, JSON.stringify("
            f"{{token: {token!r}, tab: window.name}})); }} catch (error) {{}}")


def switch_url_js(token: str | None) -> str:
    """Browser-side: add the carry token to a reload URL ``url`` (nothing without one)."""
    if not token:
        return ""
    return f"url.searchParams.set({CARRY_KEY!r}, {token!r});"


class PageDrawn(pn.reactive.ReactiveHTML):
    """An invisible header pane that starts the page's build once the browser has drawn
    the template: its render script (:data:`RELOAD_TOKEN_JS`) sets ``drawn``,
    after setting ``token`` to the one its tab kept when the page is a plain reload (F5),
    so the build always knows the token and takes the old session's results over.

    A client that runs no script (a Bokeh client session) gets its build
    ``FALLBACK_S`` seconds after it says the document is ready.
    """

    token = param.String(default="", doc="The kept token a reload of this tab brought.")
    drawn = param.Boolean(default=False, doc="Set by the browser once the template is drawn.")

    FALLBACK_S = 3.0

    _template = '<span id="page_drawn"></span>'
    _scripts = {"render": RELOAD_TOKEN_JS}  # noqa: RUF012 (Panel's class-level declaration)

    def __init__(self, **params):
        params.setdefault("width", 0)
        params.setdefault("height", 0)
        params.setdefault("margin", 0)
        super().__init__(**params)
        self._callback = None

    def then(self, callback) -> None:
        """Call ``callback`` once: when the page is drawn, or after the fallback delay.

        Never before the session's ``document_ready``: the page's ``drawn`` message can reach
        the server first (its render script runs before the page is idle), and Panel drops
        the model changes made in a session it does not count as connected yet
        (``pn.io.hold`` hands them to the document's first full serialisation, which has
        already happened), so a build there would leave the page on its loading indicator.
        So a ``drawn`` that comes first waits for ``document_ready``, and the build then
        runs on the next tick, not inside the handling of that message: built there, with
        pages opening at once, later patches sent some of its models (stylesheets) again in
        full, which the client already had ("reference already known"; measured, and tested
        in ``test_e2e_lifecycle``).
        """
        def once(*_args) -> None:
            pending, self._callback = self._callback, None
            if pending is not None:
                pending()

        def on_drawn(event) -> None:
            if not event.new:
                return
            if pn.state.loaded:
                once()
            else:  # after, not inside, the handling of the page's document_ready
                pn.state.onload(lambda: pn.state.curdoc.add_next_tick_callback(once))

        self._callback = callback
        self.param.watch(on_drawn, "drawn")
        pn.state.onload(lambda: pn.state.curdoc.add_timeout_callback(
            once, int(self.FALLBACK_S * 1000)))
