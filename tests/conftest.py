"""Shared fixtures: a real Chromium driven by Playwright, and `panel serve` on a free loopback port.

Browser tests are marked ``browser``. Without Chromium they are skipped on a developer's
machine, but with ``CI=true`` a missing browser is a failure: CI must run them.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ARTIFACTS = REPO_ROOT / "artifacts"
SERVER_LOGS: list[Path] = []
"""The log files of the servers this test session started (newest last)."""
LOG_TAIL_LINES = 60
TEST_STARTED = pytest.StashKey[float]()


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_for_http(
    url: str, timeout: float = 180.0, process: subprocess.Popen | None = None
) -> None:
    """Poll ``url`` until it answers 200, failing early if ``process`` died.

    A page can take many seconds to build on a loaded 2-core machine, so each request may
    take up to 60 s.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process is not None and process.poll() is not None:
            output = server_output(process)[-20_000:]
            raise RuntimeError(f"server exited with {process.returncode}:\n{output}")
        try:
            with urllib.request.urlopen(url, timeout=60) as response:
                if response.status == 200:
                    return
        except OSError:
            time.sleep(0.25)
    raise TimeoutError(f"{url} did not answer within {timeout} s")


def start_server(command: list[str], url: str, env: dict | None = None) -> subprocess.Popen:
    """Start a server subprocess in the repository root and wait until ``url`` answers.

    Its output goes to a log file (``server_output``), never to an undrained pipe: a server
    that fills a pipe's buffer blocks on its next log line. A failing test that used a
    server gets the end of that server's log in its report (``pytest_runtest_makereport``).
    """
    log = tempfile.NamedTemporaryFile(  # noqa: SIM115 (closed in stop_server)
        "w+", prefix="server-", suffix=".log", delete=False)
    process = subprocess.Popen(
        command,
        cwd=REPO_ROOT,
        env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
        stdout=log,
        stderr=subprocess.STDOUT,
        text=True,
    )
    process.log = log
    SERVER_LOGS.append(Path(log.name))
    try:
        wait_for_http(url, process=process)
    except Exception:
        stop_server(process)
        raise
    return process


def server_output(process: subprocess.Popen) -> str:
    """Everything ``process`` (started by :func:`start_server`) has printed so far."""
    return Path(process.log.name).read_text(errors="replace")


def stop_server(process: subprocess.Popen) -> None:
    process.terminate()
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    log = getattr(process, "log", None)  # started by start_server (a bench may start its own)
    if log is not None:
        log.close()


def panel_serve_command(port: int, app: str = "dashboard/app.py") -> list[str]:
    return [
        sys.executable, "-m", "panel", "serve", app,
        "--address", "127.0.0.1", "--port", str(port),
        "--allow-websocket-origin", f"127.0.0.1:{port}",
        "--auth-module", "dashboard/hosts.py",
        "--static-dirs", "docs=docs",
        "--session-token-expiration", "86400",  # as the Procfile: a page may reconnect later
    ]


def open_tab(page, title: str) -> None:
    """Click the page's tab ``title`` (the tab header itself, not a mention of it in text)."""
    page.locator(".bk-tab", has_text=title).first.click()


@pytest.fixture(scope="session")
def artifacts_dir() -> Path:
    """Where browser tests save screenshots (gitignored, kept as CI artifacts)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


@pytest.fixture(scope="session")
def browser():
    """A headless system Chromium under Playwright (session-wide)."""
    if not shutil.which(CHROMIUM) and not Path(CHROMIUM).exists():
        message = f"Chromium not found at {CHROMIUM}"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message + " (CI=true: browser tests must run, not skip)")
        pytest.skip(message)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(
            executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
        )
        yield chromium
        chromium.close()


@pytest.fixture(scope="session")
def dashboard_url() -> Iterator[str]:
    """`panel serve dashboard/app.py` on a free loopback port, for the whole session."""
    port = free_port()
    url = f"http://127.0.0.1:{port}/app"
    process = start_server(panel_serve_command(port), url)
    yield url
    stop_server(process)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A failing or erroring test gets the end of every server log written to while it ran
    (a page that never became ready says why only there: a traceback, a refused socket)."""
    outcome = yield
    report = outcome.get_result()
    if call.when == "setup":
        item.stash[TEST_STARTED] = call.start
    if not report.failed:
        return
    since = item.stash.get(TEST_STARTED, call.start)
    for path in SERVER_LOGS:
        try:
            if path.stat().st_mtime < since:
                continue
            lines = path.read_text(errors="replace").splitlines()
        except OSError:
            continue
        report.sections.append(
            (f"server log {path.name} (last {LOG_TAIL_LINES} lines)",
             "\n".join(lines[-LOG_TAIL_LINES:])))
