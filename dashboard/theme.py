"""Projector themes: light, dark or high contrast, in normal or large type, for the page and
every plot; the colour-blind-safe palette and the line dashes the designs are drawn with.

A mode is a page key of the link (``dashboard.links``): ``?theme=dark&type=large``. The
page is built in its mode (Panel's template theme, and one Bokeh ``Theme`` for the whole
document, so every figure of every tab follows it, also those built later); switching
reloads the page with the new key, as Panel's own theme toggle does, and the link restores
everything else. ``?theme=dark`` is also Panel's own query key for the Fast templates, so
the two agree.

Colours: the designs take the Okabe-Ito palette (Okabe & Ito 2008, "Color Universal
Design"), distinguishable with every common colour-vision deficiency; each of the four
design colours has at least 3:1 contrast (WCAG 2.1, non-text) against the plot background
of every mode. Line dashes (solid, dashed, dotted, dash-dot) keep the designs apart in
greyscale, where the four colours' luminances are close.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import panel as pn
import param
from bokeh.themes import Theme as BokehTheme
from panel.theme.fast import DARK_STYLE, DEFAULT_STYLE, FastDarkTheme, FastDefaultTheme, FastStyle

OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky blue": "#56B4E9",
    "bluish green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish purple": "#CC79A7",
}
"""The Okabe-Ito colour-blind-safe palette, by its published names."""

DESIGN_PALETTE = tuple(OKABE_ITO[name] for name in (
    "blue", "vermillion", "bluish green", "reddish purple", "orange", "sky blue"))
"""Design colours in order: the four designs the page always shows first, then others."""

LINE_DASHES = ("solid", "dashed", "dotted", "dashdot", "dotdash")
"""Bokeh dash patterns in order, one per design (solid for the current design)."""

ROAD_COLOR = "#808080"
"""The road's line: a neutral grey with 3.9:1 contrast on white and 4:1 on the dark plots."""

NEUTRAL_COLOR = ROAD_COLOR
"""Lines and outlines that belong to no design (mean of a swarm, marker edges, the
schematic's road and tyre): the road's grey, 3.9:1 or more on every mode's plot background."""

MARK_COLOR = "#e0474c"
"""Marks that belong to no design and must stand out (modes, the global best): a warm red
with 4:1 or more contrast on every mode's plot background (4.1 on white, 4.4 on the dark,
5.2 on black)."""

BEST_COLOR = "#8c6bb1"
"""The convergence plot's best-so-far line: a mid purple, 4.1:1 or more on every mode's
plot background (the mean of the feasible members is :data:`NEUTRAL_COLOR`)."""

SCHEMATIC_COLORS = {"spring": "#0072B2", "damper": "#D55E00", "body": "#0072B2",
                    "wheel": "#6b6b6b"}
"""The quarter-car schematic's parts (Okabe-Ito blue and vermillion, a mid grey): each 3.3:1
or more against every mode's plot background, and white labels on the body and wheel read
at 5:1 or more."""

VERDICT_COLORS = {True: "#1a7f37", False: "#cf222e"}
"""Pass (green) and fail (red) badges, white text on them at 5:1 or more; each badge 3.3:1 or
more against every mode's background. Never colour alone: the badge says PASS or FAIL."""

TAG_TEXT_COLOR = "#1b1b1b"
"""Text on the Paper check's pale evidence-tag backgrounds, in every mode (the page's own
text colour is light on the dark modes and would vanish on the pale cells)."""

ACCENT = "#0b3d91"
"""The page's header and accent colour in the light and dark modes."""

DEFAULT_MODE = "light"
LARGE = "large"
"""The ``type`` key's value for large type (absent: normal type)."""


@dataclass(frozen=True)
class Mode:
    """One colour mode of the page and its plots."""

    label: str
    background: str       # page and plot background
    surface: str          # sidebar and cards
    text: str             # text, axes, ticks
    grid: str
    grid_alpha: float
    cursor: str           # the time cursor (a Span): distinct from every design colour
    accent: str
    header: str
    luminance: float      # the Fast design's luminance (1 light, 0 black)
    dark: bool


MODES = {
    "light": Mode("Light", "#ffffff", "#f7f7f7", "#2b2b2b", "#888888", 0.25,
                  OKABE_ITO["black"], ACCENT, ACCENT, 1.0, False),
    "dark": Mode("Dark", "#181818", "#212121", "#e5e5e5", "#9a9a9a", 0.3,
                 OKABE_ITO["yellow"], "#56B4E9", ACCENT, 0.1, True),
    "contrast": Mode("High contrast", "#000000", "#000000", "#ffffff", "#ffffff", 0.45,
                     OKABE_ITO["yellow"], OKABE_ITO["yellow"], "#000000", 0.1, True),
}
"""The modes by their link value: ``light`` (default), ``dark``, ``contrast``."""


@dataclass(frozen=True)
class TypeSize:
    """Font sizes of the plots (Bokeh) and of the page's widgets."""

    title: str
    axis_label: str
    tick_label: str
    legend: str
    widget_px: int   # the widgets' text (page CSS, large type only; normal keeps Fast's)


TYPE_SIZES = {
    False: TypeSize("11pt", "10pt", "9pt", "9pt", 13),
    True: TypeSize("16pt", "14pt", "13pt", "13pt", 18),
}
"""Normal and large type."""


def parse_mode(text: str | None) -> str:
    """The mode of a link's ``theme`` value (``default`` is Panel's name for light); a
    ValueError for any other text."""
    if text in (None, "", "default"):
        return DEFAULT_MODE
    if text not in MODES:
        raise ValueError(f"no such theme (one of {', '.join(MODES)})")
    return text


def parse_type(text: str | None) -> bool:
    """Whether a link's ``type`` value asks for large type; a ValueError for other text."""
    if text in (None, "", "normal"):
        return False
    if text != LARGE:
        raise ValueError(f"no such type size (only {LARGE!r})")
    return True


def bokeh_theme_json(mode: str, large: bool = False) -> dict:
    """The Bokeh theme of ``mode`` in normal or ``large`` type, as Bokeh's theme JSON.

    It styles what a figure does not set itself: backgrounds, text, axes, grids, legends,
    colour bars, titles, labels and glyph text sizes, and ``Span`` lines (the time
    cursors)."""
    m, size = MODES[mode], TYPE_SIZES[bool(large)]
    text = {"text_color": m.text}
    return {"attrs": {
        "Plot": {"background_fill_color": m.background, "border_fill_color": m.background,
                 "outline_line_color": m.grid, "outline_line_alpha": 0.5},
        "Grid": {"grid_line_color": m.grid, "grid_line_alpha": m.grid_alpha},
        "Axis": {"axis_line_color": m.text, "major_tick_line_color": m.text,
                 "minor_tick_line_color": m.text, "major_label_text_color": m.text,
                 "axis_label_text_color": m.text, "axis_label_text_font_style": "normal",
                 "major_label_text_font_size": size.tick_label,
                 "axis_label_text_font_size": size.axis_label},
        "Legend": {"label_text_color": m.text, "label_text_font_size": size.legend,
                   "background_fill_color": m.background, "background_fill_alpha": 0.85,
                   "border_line_color": m.grid, "inactive_fill_color": m.background},
        "ColorBar": {"background_fill_color": m.background, "title_text_color": m.text,
                     "major_label_text_color": m.text, "title_text_font_size": size.tick_label,
                     "major_label_text_font_size": size.tick_label},
        "Title": {**text, "text_font_size": size.title},
        # text a figure places itself (time labels, mode labels): the mode's text colour
        "Label": {**text, "text_font_size": size.legend},
        "Text": {"text_font_size": size.axis_label},  # glyph text that sets no size
        "Span": {"line_color": m.cursor},
    }}


def bokeh_theme(mode: str, large: bool = False) -> BokehTheme:
    """The Bokeh ``Theme`` of ``mode`` (see :func:`bokeh_theme_json`)."""
    return BokehTheme(json=bokeh_theme_json(mode, large))


def fast_style(mode: str) -> FastStyle:
    """The Fast template's style of ``mode`` (page background, text, accent, header)."""
    m = MODES[mode]
    base = DARK_STYLE if m.dark else DEFAULT_STYLE
    values = {k: v for k, v in base.param.values().items() if k != "name"}
    values.update(
        background_color=m.background, color=m.text, neutral_fill_card_rest=m.surface,
        neutral_foreground_rest=m.text, neutral_focus=m.grid, accent_base_color=m.accent,
        header_background=m.header, header_neutral_color=m.header, luminance=m.luminance,
        shadow=not m.dark,
    )
    return FastStyle(**values)


@cache
def template_theme(mode: str, large: bool = False) -> type:
    """The Panel template theme class of ``mode`` and type size (a Fast theme whose Bokeh
    theme is :func:`bokeh_theme`); its ``_name`` is the mode's key in the design."""
    base = FastDarkTheme if MODES[mode].dark else FastDefaultTheme
    style = fast_style(mode)
    name = "default" if mode == DEFAULT_MODE else mode

    def bokeh(self):
        return bokeh_theme(mode, large)

    return type(f"{mode.capitalize()}{'Large' if large else ''}Theme", (base,), {
        "_name": name, "bokeh_theme": property(bokeh), "__doc__": f"{MODES[mode].label}.",
        "style": param.ClassSelector(default=style, class_=FastStyle)})


@cache
def themed_design(design: type, mode: str, large: bool = False) -> type:
    """``design`` (a Panel Fast design class) in ``mode`` and type size, whichever theme
    name Panel asks it for: components take their theme from ``pn.config.theme``, which
    knows only ``default`` and ``dark`` (from ``?theme=``), so a ``contrast`` page would
    otherwise draw its widgets in the light theme.

    The class keeps the name of ``design``: Panel finds a design's bundled files by it."""
    session = template_theme(mode, large)
    themes = {"default": session, "dark": session, mode: session}
    return type(design.__name__, (design,), {"_themes": themes, "__doc__": design.__doc__})


def page_css(mode: str, large: bool = False) -> list[str]:
    """Page-level CSS of the mode: the widgets' type size (CSS variables such as Bokeh's
    ``--bokeh-font-size`` reach every widget's shadow root) and a title that fits a
    phone's header."""
    size = TYPE_SIZES[bool(large)]
    css = [
        # the Fast design provider sets the type ramp on its element: name it to win
        f":root, #body-design-provider {{ --bokeh-font-size: {size.widget_px}px; "
        f"--type-ramp-base-font-size: {size.widget_px}px; }}",
        f"body {{ font-size: {size.widget_px}px; }}",
    ] if large else []  # normal type: the template's own sizes
    css.append(
        f"@media (max-width: {SMALL_SCREEN}px) {{ #header a.title {{ font-size: 1.1rem "
        "!important; white-space: nowrap; overflow: hidden; text-overflow: ellipsis; } "
        ".app-header { overflow: hidden; min-width: 0; flex: 1 1 auto; } "
        "#main { padding: 0 4px; } "
        # opened on a phone, the sidebar lies over the page instead of widening it
        "#sidebar:not(.hidden) { position: fixed; left: 0; z-index: 1000; "
        "min-width: min(var(--sidebar-width), 100vw); max-width: 100vw; "
        "background-color: var(--background-color); } }")
    if mode == "contrast":
        css.append("#header { border-bottom: 2px solid #ffffff; } "
                   "a { color: #F0E442; }")
    return css


SMALL_SCREEN = 800
"""Widths (px) at or below which the sidebar collapses and plots stack at full width."""

NARROW_STYLESHEET = (f"@media (max-width: {SMALL_SCREEN}px) {{ :host {{ min-width: 0 "
                     "!important; flex: 1 1 100% !important; max-width: 100%; }} }}")
"""A component stylesheet: on a small screen the component drops its minimum width and
takes the whole row (``!important`` in the shadow root overrides the inline minimum)."""

COLLAPSE_SIDEBAR_JS = f"""
(() => {{
  if (window.__dashboard_sidebar_watch) {{ return; }}
  window.__dashboard_sidebar_watch = true;
  const narrow = window.matchMedia("(max-width: {SMALL_SCREEN}px)");
  const fit = () => {{
    if (narrow.matches && typeof closeNav === "function") {{ closeNav(); }}
    else if (!narrow.matches && typeof openNav === "function") {{ openNav(); }}
  }};
  narrow.addEventListener("change", fit);
  fit();
}})();
"""
"""The template's own sidebar toggle (``closeNav``/``openNav``) applied by the width: closed
at or below ``SMALL_SCREEN`` px (its button still opens it), open above."""

SWITCH_JS = """
const url = new URL(window.location.href);
const value = %s;
if (value === %r) { url.searchParams.delete(%r); } else { url.searchParams.set(%r, value); }
if (url.href !== window.location.href) { %s window.location.assign(url.href); }
"""
"""Reload the page with one page key changed (the rest of the address, the state, kept);
the last ``%s`` adds the session's results token (``dashboard.carry.switch_url_js``)."""


def theme_controls(mode: str, large: bool, carry_token: str | None = None) -> list:
    """The sidebar's theme select and large-type toggle, showing ``mode`` and ``large``; a
    change reloads the page in the new mode (browser-side), with ``carry_token`` (the
    session's, see ``dashboard.carry``) so the new page takes the results over."""
    from dashboard.carry import switch_url_js

    carry = switch_url_js(carry_token)
    kept = ("every setting and result is kept" if carry_token else
            "every setting is kept")
    select = pn.widgets.Select(
        label="Theme", options={m.label: key for key, m in MODES.items()}, value=mode,
        sizing_mode="stretch_width", css_classes=["theme-select"],
        description="Light, dark (for a dim room) or high contrast (for a projector). "
        f"The page reloads in it: {kept}.",
    )
    select.jscallback(value=SWITCH_JS % ("cb_obj.value", DEFAULT_MODE, "theme", "theme",
                                         carry))
    large_box = pn.widgets.Toggle(  # a button: its label is its accessible name
        label="Large type", value=large, css_classes=["large-type"], align="end",
        color="light",
    )
    large_box.jscallback(value=SWITCH_JS % ("cb_obj.active ? 'large' : 'normal'", "normal",
                                            "type", "type", carry))
    return [select, large_box]


def sidebar_script() -> pn.pane.HTML:
    """An invisible pane that collapses the sidebar on small screens
    (:data:`COLLAPSE_SIDEBAR_JS`); put it in the template's header, drawn at first paint."""
    return pn.pane.HTML(f"<script>{COLLAPSE_SIDEBAR_JS}</script>", width=0, height=0,
                        margin=0, css_classes=["sidebar-collapse"])

TAB_BAR_STYLESHEET = (f"@media (max-width: {SMALL_SCREEN}px) {{ :host {{ min-width: 0; "
                      "max-width: 100%; } .bk-header { overflow: visible; } "
                      ".bk-headers-wrapper { flex-wrap: wrap; row-gap: 2px; } }")
"""A ``Tabs`` stylesheet: on a small screen the tab headers wrap onto more rows instead of
running off the page's right edge (Bokeh lays them in one clipped row)."""
