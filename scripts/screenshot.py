"""Make ``docs/screenshot.png``: the served dashboard in headless Chromium, small enough to commit.

    .venv/bin/python scripts/screenshot.py [--out docs/screenshot.png] [--url URL]

Without ``--url`` it runs the Procfile's ``web:`` command on a free loopback port, waits for
the page, plays the quarter-car animation for a moment (so the bump is under the wheel), pauses
it, takes a 1440 x 900 screenshot and stores it as a 256-colour PNG (well under 300 KB).
"""

from __future__ import annotations

import argparse
import io
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from PIL import Image
from playwright.sync_api import sync_playwright

REPO_ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
VIEWPORT = {"width": 1440, "height": 900}
MAX_BYTES = 300_000


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def procfile_command() -> str:
    """The command of the Procfile's ``web:`` line (the deployment's own command)."""
    for line in (REPO_ROOT / "Procfile").read_text().splitlines():
        if line.startswith("web:"):
            return line.removeprefix("web:").strip()
    raise RuntimeError("no web: line in the Procfile")


def serve_dashboard(port: int) -> subprocess.Popen:
    """The Procfile's web command under bash with PORT=``port``, once it answers."""
    env = {**os.environ, "PORT": str(port), "WEBSOCKET_ORIGIN": f"127.0.0.1:{port}",
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    process = subprocess.Popen(["bash", "-c", "exec " + procfile_command()], cwd=REPO_ROOT,
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"the web command exited with {process.returncode}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/liveness", timeout=5):
                return process
        except OSError:
            time.sleep(0.5)
    process.terminate()
    raise TimeoutError("the dashboard did not start within 120 s")


def capture(url: str) -> bytes:
    """A PNG screenshot of the dashboard at ``url`` with the animation mid-bump."""
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, headless=True,
            args=["--no-sandbox", "--disable-gpu", "--no-first-run"],
        )
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(url, timeout=120_000)
            page.wait_for_function(
                "() => window.Bokeh && Bokeh.documents.length > 0 && "
                "Bokeh.documents[0].get_model_by_name('quarter_car:body') !== null",
                timeout=120_000,
            )
            page.wait_for_timeout(2000)  # let the layout settle
            player = page.locator(".bk-panel-models-widgets-Player").first
            player.locator("button.play").click()
            page.wait_for_function(  # the wheel is on the bump from t0 = 0.5 s to 1.44 s
                "() => parseFloat(Bokeh.documents[0].get_model_by_name('quarter_car:time')"
                ".text.replace('t = ', '')) >= 0.95", timeout=60_000,
            )
            player.locator("button.pause").click()
            page.evaluate("() => window.scrollTo(0, 0)")
            return page.screenshot()
        finally:
            browser.close()


def small_png(png: bytes) -> bytes:
    """``png`` as a 256-colour palette PNG (the dashboard's flat colours survive)."""
    image = Image.open(io.BytesIO(png)).convert("RGB")
    palette = image.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    buffer = io.BytesIO()
    palette.save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs" / "screenshot.png")
    parser.add_argument("--url", help="an already served dashboard (default: serve one)")
    args = parser.parse_args(argv)
    server = None
    url = args.url
    if url is None:
        port = free_port()
        server = serve_dashboard(port)
        url = f"http://127.0.0.1:{port}/app"
    try:
        png = small_png(capture(url))
    finally:
        if server is not None:
            server.terminate()
            server.wait(timeout=30)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(png)
    print(f"wrote {args.out} ({len(png) / 1e3:.0f} kB)")
    if len(png) > MAX_BYTES:
        print(f"warning: larger than {MAX_BYTES / 1e3:.0f} kB", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
