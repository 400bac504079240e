"""Links in a real Chromium: a copied address reopens the same page, and a page whose server
restarted rebuilds the student's settings from its address.

1. On the shared server: change the damping, the bump height and the tab; the page's URL
   must then hold them; a fresh browser context opening that URL shows the same values and
   the same tab, and says "Restored your settings from the link".
2. On a server of its own: a page with a changed damping and bump stays open while the
   server is stopped and started again on the same port; the page reloads (Panel's
   reconnect, or our reload once the session is gone), the values come back from the URL,
   and a change made afterwards works (the plots follow it).
3. The Table 1 and Paper check tabs' settings (typed counts, a reading switch) are in the
   URL too: a fresh context on it shows them, each tab built from the link.
"""

from __future__ import annotations

import re
import urllib.parse

import pytest
from playwright.sync_api import expect

from tests.conftest import (
    free_port,
    open_tab,
    panel_serve_command,
    start_server,
    stop_server,
)

pytestmark = pytest.mark.browser

LOAD_TIMEOUT_MS = 120_000
UPDATE_TIMEOUT_MS = 30_000
RESTART_TIMEOUT_MS = 180_000

READY_JS = """() => window.Bokeh !== undefined && Bokeh.documents.length > 0
    && Bokeh.documents[0].get_model_by_name('time:Current design') !== null"""

PEAK_DTL_JS = """() => {
    const source = Bokeh.documents[0].get_model_by_name('time:Current design');
    if (source === null) { return null; }
    const data = source.data;
    const key = Object.keys(data).find((k) => k.toLowerCase().includes('dtl'));
    return key === undefined ? null : Math.max(...Array.from(data[key], Math.abs));
}"""


def box(page, label: str):
    """The text box of the sidebar control labelled ``label``."""
    return page.locator(".bk-panel-models-layout-Column", has_text=label).last.locator(
        "input").first


def type_into(entry, text: str) -> None:
    entry.fill("")
    entry.press_sequentially(text)
    entry.press("Enter")


def query_of(url: str) -> dict[str, str]:
    return dict(urllib.parse.parse_qsl(urllib.parse.urlsplit(url).query))


def address(page) -> str:
    """The page's address as the browser has it (``page.url`` misses ``pushState``)."""
    return page.evaluate("() => window.location.href")


def wait_for_query(page, **expected: str) -> dict[str, str]:
    """Wait until the page's URL holds every ``key=value`` of ``expected``."""
    condition = " && ".join(
        f"p.get({key!r}) === {value!r}" for key, value in expected.items())
    page.wait_for_function(
        f"() => {{ const p = new URLSearchParams(window.location.search); "
        f"return {condition}; }}", timeout=UPDATE_TIMEOUT_MS)
    return query_of(address(page))


def open_page(browser, url: str, ready: str = READY_JS):
    context = browser.new_context(viewport={"width": 1400, "height": 1400})
    page = context.new_page()
    page.errors = []
    page.on("pageerror", lambda error: page.errors.append(str(error)))
    page.goto(url, timeout=LOAD_TIMEOUT_MS)
    page.wait_for_function(ready, timeout=LOAD_TIMEOUT_MS)
    return context, page


def active_tab(page) -> str:
    return page.locator(".bk-tab.bk-active").first.inner_text().strip()


def test_a_copied_link_reopens_the_same_values_and_tab(browser, dashboard_url):
    context, page = open_page(browser, dashboard_url)
    try:
        assert query_of(address(page)) == {}  # defaults write nothing
        # each metrics row says what it means, with its unit
        page.locator(".metrics-table span[title*='Largest |dynamic tyre load|']").first.wait_for(
            timeout=UPDATE_TIMEOUT_MS)
        type_into(box(page, "Damping c_s"), "15000")
        type_into(box(page, "Half height a"), "50")
        page.locator(".bk-tab", has_text="Frequency domain").first.click()
        query = wait_for_query(page, cs="15000.0", a="0.05", tab="frequency-domain")
        assert query["v"] == "1" and query["ks"] == "123807.0"  # every value once changed
        link = address(page)
    finally:
        context.close()

    context, page = open_page(browser, link, ready=READY_JS.replace("time:", "psd:"))
    try:
        expect(box(page, "Damping c_s")).to_have_value("15000", timeout=UPDATE_TIMEOUT_MS)
        expect(box(page, "Half height a")).to_have_value("50", timeout=UPDATE_TIMEOUT_MS)
        expect(page.locator(".bk-tab.bk-active").first).to_have_text(
            "Frequency domain", timeout=UPDATE_TIMEOUT_MS)
        page.locator(".notyf__message", has_text="Restored your settings from the link"
                     ).first.wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert query_of(address(page)) == query_of(link)
        context.grant_permissions(["clipboard-read", "clipboard-write"])
        page.get_by_role("button", name="Copy link").click()
        expect(page.get_by_role("button", name="Link copied ✓")).to_be_visible(
            timeout=UPDATE_TIMEOUT_MS)
        assert query_of(page.evaluate("() => navigator.clipboard.readText()")) == query_of(link)
        assert page.errors == []
    finally:
        context.close()


def test_the_table_1_and_paper_check_settings_travel_in_the_link(browser, dashboard_url):
    context, page = open_page(browser, dashboard_url)
    try:
        open_tab(page, "Table 1")
        type_into(page.locator(".table1-particles input"), "10, 20")
        type_into(page.locator(".table1-n_seeds input"), "2")
        open_tab(page, "Paper check")
        page.get_by_role("button", name="km/s").click()
        type_into(page.locator(".paper-seeds input"), "3")
        wait_for_query(page, t1_np="10,20", t1_seeds="2", pc_speed="km/s", pc_runs="3",
                       tab="paper-check")
        link = address(page)
    finally:
        context.close()

    context, page = open_page(browser, link, ready="() => window.Bokeh !== undefined")
    try:  # a fresh tab on the link: the paper check's settings as left, then Table 1's
        expect(page.locator(".paper-seeds input")).to_have_value(
            "3", timeout=LOAD_TIMEOUT_MS)
        expect(page.get_by_role("button", name="km/s")).to_have_class(
            re.compile("bk-active"), timeout=UPDATE_TIMEOUT_MS)
        open_tab(page, "Table 1")
        expect(page.locator(".table1-particles input")).to_have_value(
            "10, 20", timeout=UPDATE_TIMEOUT_MS)
        expect(page.locator(".table1-n_seeds input")).to_have_value(
            "2", timeout=UPDATE_TIMEOUT_MS)
        page.get_by_text("Cost: 28 runs").wait_for(timeout=UPDATE_TIMEOUT_MS)  # 2 x 7 x 2
        assert page.errors == []
    finally:
        context.close()


def test_a_restarted_server_rebuilds_the_page_from_its_link(browser):
    port = free_port()
    url = f"http://127.0.0.1:{port}/app"
    command = panel_serve_command(port)
    server = start_server(command, url)
    context = None
    try:
        context, page = open_page(browser, url)
        type_into(box(page, "Damping c_s"), "15000")
        type_into(box(page, "Half height a"), "50")
        wait_for_query(page, cs="15000.0", a="0.05")
        peak_before = page.evaluate(PEAK_DTL_JS)
        page.evaluate("() => { window.__before_restart = true; }")

        stop_server(server)
        server = start_server(command, url)

        # The page reloads itself (the marker of the old document is gone) and is rebuilt.
        page.wait_for_function("() => window.__before_restart === undefined",
                               timeout=RESTART_TIMEOUT_MS)
        page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)
        expect(box(page, "Damping c_s")).to_have_value("15000", timeout=UPDATE_TIMEOUT_MS)
        expect(box(page, "Half height a")).to_have_value("50", timeout=UPDATE_TIMEOUT_MS)
        page.locator(".notyf__message", has_text="Restored your settings from the link"
                     ).first.wait_for(timeout=UPDATE_TIMEOUT_MS)
        peak_restored = page.evaluate(PEAK_DTL_JS)
        assert peak_restored == pytest.approx(peak_before, rel=1e-9)

        # The new session works: a change reaches the plots and the URL.
        type_into(box(page, "Damping c_s"), "50000")
        wait_for_query(page, cs="50000.0", a="0.05")
        page.wait_for_function(f"() => {{ const v = ({PEAK_DTL_JS})(); "
                               f"return v !== null && Math.abs(v - {peak_restored}) > 1e-3; }}",
                               timeout=UPDATE_TIMEOUT_MS)
        assert page.errors == []
    finally:
        if context is not None:
            context.close()
        stop_server(server)
