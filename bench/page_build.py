"""CPU to build and serialise one page, with dashboard.bokeh_speed and with Bokeh's own code.

A new session's first paint: ``DashboardApp`` (the views and their figures), the Bokeh
models of its sidebar and tabs, and the document's serialisation, in this process, each
measured with ``time.process_time``. The two variants alternate (``--repeats`` each) and
the medians are printed side by side with their ratio (the machine is shared: the ratio
is the figure). ``bench/classroom.py`` measures the served figure (web-process CPU per new
session, with the template, the websocket and the session's cleanup).

    python bench/page_build.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import panel as pn  # noqa: E402
from bokeh.document import Document  # noqa: E402

from dashboard import bokeh_speed  # noqa: E402

OWN, CHEAPER = 0, 1
"""Which side of ``bokeh_speed.replacements()`` to use."""


def use(side: int) -> None:
    for (owner, name), functions in bokeh_speed.replacements().items():
        setattr(owner, name, functions[side])


def build_once() -> tuple[float, float, float, int]:
    """CPU seconds of (the app, its models, the serialisation) and the number of models."""
    from dashboard.page import DashboardApp

    started = time.process_time()
    app = DashboardApp()
    built = time.process_time()
    doc = Document()
    doc.add_root(pn.Column(*app.sidebar, *app.main).get_root(doc))
    modelled = time.process_time()
    doc.to_json()
    serialised = time.process_time()
    return built - started, modelled - built, serialised - modelled, len(doc.models)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="builds per variant")
    args = parser.parse_args()
    variants = {"bokeh_speed": CHEAPER, "Bokeh own": OWN}
    for variant in variants.values():  # imports, numba, caches: warm both
        use(variant)
        build_once()
    rows: dict[str, list] = {name: [] for name in variants}
    for _ in range(args.repeats):
        for name, variant in variants.items():
            use(variant)
            gc.collect()
            rows[name].append(build_once())
    use(CHEAPER)
    totals = {}
    print(f"one page, median of {args.repeats} (CPU ms): app, models, serialise = total")
    for name, runs in rows.items():
        app, models, serialise = (statistics.median(r[i] for r in runs) * 1e3 for i in range(3))
        totals[name] = statistics.median(sum(r[:3]) for r in runs) * 1e3
        print(f"  {name:12s} {app:5.0f} + {models:5.0f} + {serialise:5.0f} = "
              f"{totals[name]:5.0f} ms ({runs[0][3]} models)")
    print(f"  ratio: {totals['bokeh_speed'] / totals['Bokeh own']:.2f}")


if __name__ == "__main__":
    main()
