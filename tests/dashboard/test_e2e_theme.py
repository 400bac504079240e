"""Projector themes, small screens and the keyboard, in a real Chromium.

1. Switching the theme to dark restyles the page and every plot (the figures'
   ``background_fill_color`` in ``Bokeh.documents[0]``, the page's background), keeps the
   settings, and survives a reload; large type enlarges the plots' titles.
2. At 390 x 844 (a phone) the sidebar is collapsed, the time plots stack at full width and
   the page does not scroll sideways, not even with the sidebar opened by its button; every
   tab header is inside the page and the BA plot's legend inside its plot.
3. Tab walks the sidebar's controls in order, each with its accessible name (Chromium's
   own accessibility tree), and a slider's value text is its box's value.
4. The replay's spinner buttons are named after their spinners (in the offline snapshot).
5. A theme switch after a run keeps the run: the reloaded page shows its result and replay,
   and its address carries no token (a copied link never carries results); during a run, the
   new page says the run was stopped.
"""

from __future__ import annotations

import re
import urllib.parse

import pytest
from conftest import open_tab
from playwright.sync_api import expect

pytestmark = pytest.mark.browser

LOAD_TIMEOUT_MS = 120_000
UPDATE_TIMEOUT_MS = 60_000

READY_JS = """() => window.Bokeh !== undefined && Bokeh.documents.length > 0
    && Bokeh.documents[0].get_model_by_name('time:Current design') !== null"""

NEW_PAGE_JS = """() => window.__before_switch === undefined && window.Bokeh !== undefined
    && Bokeh.documents.length > 0"""

FIGURE_JS = """(name) => {
    const fig = Bokeh.documents[0].get_model_by_name(name);
    return fig === null ? null : [fig.background_fill_color, fig.title.text_font_size];
}"""

BODY_BACKGROUND_JS = "() => getComputedStyle(document.body).backgroundColor"

DEEP_FOCUS_JS = """(() => {
    let element = document.activeElement;
    while (element && element.shadowRoot && element.shadowRoot.activeElement) {
        element = element.shadowRoot.activeElement;
    }
    return element;
})()"""

FIGURE_RECTS_JS = """() => {
    const rects = [];
    const walk = (root) => {
        for (const el of root.querySelectorAll('*')) {
            if (el.classList.contains('bk-Figure')) {
                const r = el.getBoundingClientRect();
                if (r.width > 0 && r.height > 0) { rects.push([r.left, r.top, r.width]); }
            }
            if (el.shadowRoot) { walk(el.shadowRoot); }
        }
    };
    walk(document);
    return rects;
}"""

TAB_HEADERS_JS = """() => {
    const out = [];
    const walk = (root) => {
        for (const el of root.querySelectorAll('.bk-tab')) {
            const r = el.getBoundingClientRect();
            out.push([el.textContent.trim(), r.left, r.right]);
        }
        for (const el of root.querySelectorAll('*')) { if (el.shadowRoot) walk(el.shadowRoot); }
    };
    walk(document);
    return out;
}"""

LEGEND_BOX_JS = """(name) => {
    const fig = Bokeh.documents[0].get_model_by_name(name);
    const legend = fig.above.find((m) => m.type === 'Legend' || m.constructor.name === 'Legend');
    const figure_view = Bokeh.index.find_one(fig);
    const box = Bokeh.index.find_one(legend).bbox;
    return {left: box.left, right: box.right, entries: legend.items.length,
            canvas: figure_view.canvas.bbox.width, frame: figure_view.frame.bbox.height};
}"""

VEHICLE = ["Body mass m_b (kg)", "Wheel mass m_w (kg)", "Suspension stiffness k_s (N/m)",
           "Damping c_s (N·s/m)", "Tyre stiffness k_t (N/m)"]
BUMP = ["Half height a (mm)", "Length d (m)", "Speed V (km/h)", "Start t0 (s)"]
ROAD = ["Roughness G (10⁻⁶ m^(3−n))", "Roughness exponent n", "Speed V (km/h)",
        "Band start f_min (Hz)", "Band end f_max (Hz)"]


def sliders(labels):
    return [item for label in labels for item in (("textbox", label),
                                                  ("slider", f"{label} slider"))]


EXPECTED_TAB_ORDER = [
    ("button", "Copy link"), ("button", "Reset"), ("combobox", "Theme"),
    ("button", "Large type"),
    ("button", "Vehicle (quarter car)"), ("button", "Paper PSO"), ("button", "Sun 2007 GA"),
    *sliders(VEHICLE),
    ("button", "Bump (time domain)"), *sliders(BUMP), ("link", "see the notes"),
    ("button", "Random road (frequency domain)"), ("combobox", "Road roughness"),
    *sliders(ROAD),
]
"""The sidebar's controls in page order, by role and accessible name (written out here
from the labels on screen, not from the code)."""


def open_page(browser, url: str, width: int = 1400, height: int = 900):
    context = browser.new_context(viewport={"width": width, "height": height})
    page = context.new_page()
    page.errors, page.foreign = [], []
    page.on("pageerror", lambda error: page.errors.append(str(error)))
    origin = "/".join(url.split("/")[:3])
    local = (origin, f"blob:{origin}", "data:")
    page.on("request", lambda request: None if request.url.startswith(local)
            else page.foreign.append(request.url))
    page.goto(url, timeout=LOAD_TIMEOUT_MS)
    page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)
    return context, page


def query(page) -> dict[str, str]:
    return dict(urllib.parse.parse_qsl(urllib.parse.urlsplit(
        page.evaluate("() => window.location.href")).query))


def box(page, label: str):
    return page.locator(".bk-panel-models-layout-Column", has_text=label).last.locator(
        "input").first


def wait_for_reload(page) -> None:
    """Wait until the page marked before has been replaced by a new, built one."""
    page.wait_for_function("() => window.__before_switch === undefined",
                           timeout=LOAD_TIMEOUT_MS)
    page.wait_for_function(READY_JS, timeout=LOAD_TIMEOUT_MS)


def test_dark_theme_restyles_page_and_plots_keeps_settings_and_survives_reload(
        browser, dashboard_url):
    context, page = open_page(browser, dashboard_url)
    try:
        assert page.evaluate(FIGURE_JS, "time_figure:dtl") == ["#ffffff", "11pt"]
        assert page.evaluate(BODY_BACKGROUND_JS) == "rgb(255, 255, 255)"
        assert "hidden" not in (page.locator("#sidebar").get_attribute("class") or "")
        entry = box(page, "Damping c_s")
        entry.fill("15000")
        entry.press("Enter")
        page.wait_for_function(
            "() => new URLSearchParams(window.location.search).get('cs') === '15000.0'",
            timeout=UPDATE_TIMEOUT_MS)

        page.evaluate("() => { window.__before_switch = true; }")
        page.locator(".theme-select select").select_option(label="Dark")
        wait_for_reload(page)
        page.wait_for_function(
            "() => Bokeh.documents[0].get_model_by_name('time_figure:dtl') !== null",
            timeout=UPDATE_TIMEOUT_MS)
        assert page.evaluate(FIGURE_JS, "time_figure:dtl") == ["#181818", "11pt"]
        assert page.evaluate(FIGURE_JS, "time_figure:road")[0] == "#181818"
        assert page.evaluate(BODY_BACKGROUND_JS) == "rgb(24, 24, 24)"
        assert query(page)["theme"] == "dark" and query(page)["cs"] == "15000.0"
        expect(box(page, "Damping c_s")).to_have_value("15000", timeout=UPDATE_TIMEOUT_MS)

        page.evaluate("() => { window.__before_switch = true; }")
        page.reload(timeout=LOAD_TIMEOUT_MS)
        wait_for_reload(page)
        assert page.evaluate(FIGURE_JS, "time_figure:dtl") == ["#181818", "11pt"]
        assert page.evaluate(BODY_BACKGROUND_JS) == "rgb(24, 24, 24)"
        expect(page.locator(".theme-select select")).to_have_value("Dark")
        expect(box(page, "Damping c_s")).to_have_value("15000", timeout=UPDATE_TIMEOUT_MS)

        page.evaluate("() => { window.__before_switch = true; }")
        page.get_by_role("button", name="Large type").click()
        wait_for_reload(page)
        assert page.evaluate(FIGURE_JS, "time_figure:dtl") == ["#181818", "16pt"]
        assert query(page)["type"] == "large" and query(page)["theme"] == "dark"
        assert page.errors == [] and page.foreign == []  # every theme's files are local
    finally:
        context.close()


def test_a_theme_switch_after_a_run_keeps_the_run(browser, dashboard_url):
    """A lecturer runs the swarm, then switches to the dark theme for the projector: the
    reloaded page (a new session) shows the same run (its best value, its replay) instead
    of an empty Optimisation tab, and says so."""
    context, page = open_page(browser, f"{dashboard_url}?pso_n=12&pso_it=40&pso_seed=7")
    try:
        open_tab(page, "Optimisation")
        page.get_by_role("button", name="▶ Run", exact=True).click()
        finished = page.get_by_text("Finished after")
        finished.wait_for(timeout=UPDATE_TIMEOUT_MS)
        best = re.search(r"best ([\d.]+ kN)", finished.first.inner_text()).group(1)
        page.evaluate("() => { window.__before_switch = true; }")
        page.locator(".theme-select select").select_option(label="Dark")
        page.wait_for_function(NEW_PAGE_JS, timeout=LOAD_TIMEOUT_MS)  # its tab: Optimisation
        kept = page.get_by_text("This session's last run: 40 iterations")
        kept.wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert f"best {best}" in kept.first.inner_text()
        page.get_by_text("Kept across the reload: the optimisation run").first.wait_for(
            timeout=UPDATE_TIMEOUT_MS)
        page.get_by_role("button", name="▶ Play").wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert page.evaluate(BODY_BACKGROUND_JS) == "rgb(24, 24, 24)"
        address = query(page)
        assert address["theme"] == "dark" and address["pso_it"] == "40"
        assert "carry" not in address  # rewritten from the state at once
        # A plain reload (F5) keeps the run too: the tab kept the page's token.
        page.evaluate("() => { window.__before_switch = true; }")
        page.reload(timeout=LOAD_TIMEOUT_MS)
        page.wait_for_function(NEW_PAGE_JS, timeout=LOAD_TIMEOUT_MS)
        kept = page.get_by_text("This session's last run: 40 iterations")
        kept.wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert f"best {best}" in kept.first.inner_text()
        assert "carry" not in query(page)
        # Another tab on the same address starts fresh: the token stays in its own tab.
        other = context.new_page()
        other.goto(page.url, timeout=LOAD_TIMEOUT_MS)
        other.get_by_role("button", name="▶ Run", exact=True).wait_for(timeout=UPDATE_TIMEOUT_MS)
        other.get_by_text("Ready.").first.wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert other.get_by_text("This session's last run").count() == 0
        # A tab opened from this one starts with a copy of its sessionStorage: reloaded at
        # once, it still starts fresh, and this tab keeps its run.
        with page.expect_popup() as popup:
            page.evaluate("() => { window.open(window.location.href); }")
        opened = popup.value
        opened.reload(timeout=LOAD_TIMEOUT_MS)
        opened.get_by_text("Ready.").first.wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert opened.get_by_text("This session's last run").count() == 0
        # F5 twice in a row: still kept (the race in which the page between has claimed the
        # token but not kept its own yet is test_carry's forwarding test).
        page.reload(timeout=LOAD_TIMEOUT_MS)
        page.reload(timeout=LOAD_TIMEOUT_MS)
        kept = page.get_by_text("This session's last run: 40 iterations")
        kept.wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert f"best {best}" in kept.first.inner_text()
        assert page.errors == [] and page.foreign == []
    finally:
        context.close()


def test_a_theme_switch_during_a_run_says_the_run_was_stopped(browser, dashboard_url):
    """Switching the theme reloads the page, which stops a run that is going: the new page
    says so (it lost the run silently: the tab just said "Ready.")."""
    context, page = open_page(browser, f"{dashboard_url}?pso_n=70&pso_it=28000")
    try:
        open_tab(page, "Optimisation")
        page.get_by_role("button", name="▶ Run", exact=True).click()
        page.get_by_text(re.compile(r"Iteration \d[\d,]* / 28,000")).first.wait_for(
            timeout=UPDATE_TIMEOUT_MS)
        page.evaluate("() => { window.__before_switch = true; }")
        page.locator(".theme-select select").select_option(label="Dark")
        page.wait_for_function(NEW_PAGE_JS, timeout=LOAD_TIMEOUT_MS)
        page.get_by_text("The page reloaded while the optimisation run was going, which "
                         "stopped it").wait_for(timeout=UPDATE_TIMEOUT_MS)
        assert query(page)["pso_it"] == "28000"
        assert page.errors == [] and page.foreign == []
    finally:
        context.close()


def test_a_phone_sized_page_collapses_the_sidebar_and_never_scrolls_sideways(
        browser, dashboard_url):
    context, page = open_page(browser, dashboard_url, width=390, height=844)
    try:
        expect(page.locator("#sidebar")).to_have_class("sidenav hidden",
                                                       timeout=UPDATE_TIMEOUT_MS)
        page.wait_for_function(f"() => ({FIGURE_RECTS_JS})().length >= 4",
                               timeout=UPDATE_TIMEOUT_MS)
        width, inner = page.evaluate(
            "() => [document.scrollingElement.scrollWidth, window.innerWidth]")
        assert inner == 390 and width <= inner
        rects = page.evaluate(FIGURE_RECTS_JS)[:4]  # the time plots, top to bottom
        for left, _top, fig_width in rects:
            assert left >= 0 and left + fig_width <= inner
            assert fig_width >= 0.85 * inner  # full width, not side by side
        tops = [top for _left, top, _width in rects]
        assert tops == sorted(tops) and len(set(tops)) == 4  # stacked
        # every tab header is on the page (they wrap onto more rows), none past its edge
        headers = page.evaluate(TAB_HEADERS_JS)
        assert [title for title, _left, _right in headers] == [
            "Time domain", "Frequency domain", "Design card", "Optimisation", "Trade-off",
            "Table 1", "Paper check"]
        for title, left, right in headers:
            assert left >= 0 and right <= inner, (title, left, right)
        # the BA plot's legend lies inside its plot, with the frame as tall as on a desktop
        legend = page.evaluate(LEGEND_BOX_JS, "time_figure:ba")
        assert legend["entries"] >= 3
        assert legend["left"] >= 0 and legend["right"] <= legend["canvas"], legend
        assert legend["frame"] >= 100
        # opened with its button, the sidebar lies over the page: still no sideways scroll
        page.locator("#sidebar-button").click()
        expect(page.locator("#sidebar")).not_to_have_class(re.compile("hidden"),
                                                           timeout=UPDATE_TIMEOUT_MS)
        expect(box(page, "Damping c_s")).to_be_in_viewport(timeout=UPDATE_TIMEOUT_MS)
        width, inner = page.evaluate(
            "() => [document.scrollingElement.scrollWidth, window.innerWidth]")
        assert width <= inner
        assert page.errors == []
    finally:
        context.close()


def test_tab_walks_the_sidebar_controls_in_order_with_accessible_names(
        browser, dashboard_url):
    context, page = open_page(browser, dashboard_url)
    try:
        page.wait_for_function(  # the handles' names are given once the sidebar is drawn
            """() => { const walk = (root) => { for (const el of root.querySelectorAll('*')) {
                if (el.classList.contains('noUi-handle') && el.getAttribute('aria-label'))
                    return true;
                if (el.shadowRoot && walk(el.shadowRoot)) return true; } return false; };
                return walk(document); }""", timeout=UPDATE_TIMEOUT_MS)
        cdp = context.new_cdp_session(page)
        page.get_by_role("button", name="Copy link").focus()
        seen, last_box = [], None
        for _ in EXPECTED_TAB_ORDER:
            focused = cdp.send("Runtime.evaluate", {"expression": DEEP_FOCUS_JS})
            node = cdp.send("Accessibility.getPartialAXTree", {
                "objectId": focused["result"]["objectId"], "fetchRelatives": False})["nodes"][0]
            role, name = node["role"]["value"], node.get("name", {}).get("value", "")
            seen.append((role, name))
            handle = page.evaluate_handle(DEEP_FOCUS_JS)
            if role == "textbox":
                last_box = handle.evaluate("(el) => el.value")
            elif role == "slider":  # the slider's value text is its box's value
                assert handle.evaluate("(el) => el.getAttribute('aria-valuetext')") == last_box
            page.keyboard.press("Tab")
        assert seen == EXPECTED_TAB_ORDER

        # k_s = 123807 N/m sits between two steps of its slider (124000 on the track); its
        # value text is the box's, before and after an arrow key moves it
        handle = page.get_by_role("slider", name="Suspension stiffness k_s (N/m) slider")
        expect(handle).to_have_attribute("aria-valuetext", "123807")
        handle.focus()
        handle.press("ArrowRight")
        stiffness = box(page, "Suspension stiffness k_s")
        expect(stiffness).not_to_have_value("123807", timeout=UPDATE_TIMEOUT_MS)
        value = stiffness.input_value()
        assert abs(float(value) - 125000.0) <= 1000.0
        expect(handle).to_have_attribute("aria-valuetext", value, timeout=UPDATE_TIMEOUT_MS)
        assert page.errors == []
    finally:
        context.close()


SPIN_BUTTONS_JS = """() => {
    const out = [];
    const walk = (root) => {
        for (const el of root.querySelectorAll('.bk-spin-btn')) {
            out.push(el.getAttribute('aria-label'));
        }
        for (const el of root.querySelectorAll('*')) { if (el.shadowRoot) walk(el.shadowRoot); }
    };
    walk(document);
    return out;
}"""


def test_the_replay_spinner_buttons_have_accessible_names(browser, tmp_path):
    from dashboard.export import write_snapshot
    from dashboard.state import AppState
    from model.optimise.problem import SuspensionProblem
    from model.optimise.pso import ParticleSwarm

    state = AppState()
    state.pso.param.update(n_particles=8, n_iterations=12, seed=3)
    state.result = ParticleSwarm(n_particles=8, n_iterations=12, seed=3).optimize(
        SuspensionProblem())
    path = write_snapshot(state, tmp_path / "spinners.html")
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        page.goto(path.resolve().as_uri(), timeout=LOAD_TIMEOUT_MS)
        expected = ["Increase Speed (iterations/s)", "Decrease Speed (iterations/s)",
                    "Increase Trail (kept iterations)", "Decrease Trail (kept iterations)"]
        page.wait_for_function(
            f"(expected) => JSON.stringify(({SPIN_BUTTONS_JS})()) === JSON.stringify(expected)",
            arg=expected, timeout=LOAD_TIMEOUT_MS)
        for name in expected:  # Chromium's accessibility tree names the buttons so
            expect(page.get_by_role("button", name=name, exact=True)).to_have_count(1)
        assert errors == []
    finally:
        context.close()
