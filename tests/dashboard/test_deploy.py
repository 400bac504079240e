"""The Procfile: its ``web:`` command, run as a platform runs it, serves the dashboard.

The platform runs the ``web:`` line under a shell with ``PORT`` (and, set by the instructor,
``WEBSOCKET_ORIGIN``) in the environment. The tests run exactly that line under bash.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
from conftest import REPO_ROOT, free_port, start_server, stop_server

PROCFILE = REPO_ROOT / "Procfile"
PAGE_TIMEOUT_MS = 120_000  # generous, not a performance limit: the machine is shared


def web_command() -> str:
    """The command of the Procfile's ``web:`` process, as written."""
    lines = [line for line in PROCFILE.read_text().splitlines() if line.startswith("web:")]
    assert len(lines) == 1, f"expected one web: line in {PROCFILE}, got {lines}"
    return lines[0].removeprefix("web:").strip()


def platform_env(**variables: str) -> dict[str, str]:
    """The environment a platform gives the command: ours, without the origin variables,
    the venv's ``panel`` first on PATH, plus ``variables``."""
    env = {
        key: value
        for key, value in os.environ.items()
        if key not in ("PORT", "WEBSOCKET_ORIGIN", "BOKEH_ALLOW_WS_ORIGIN")
    }
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.update(variables)
    return env


def expanded_arguments(**variables: str) -> list[str]:
    """The argv the shell builds from the web: line (the command replaced by printf)."""
    command = web_command()
    program, _, arguments = command.partition(" ")
    assert program == "panel", command
    script = "printf '%s\\n' " + arguments
    result = subprocess.run(
        ["bash", "-c", script], env=platform_env(**variables), capture_output=True, text=True,
        check=True,
    )
    return result.stdout.splitlines()


def option(arguments: list[str], name: str) -> str:
    assert arguments.count(name) == 1, f"{name} should appear once in {arguments}"
    return arguments[arguments.index(name) + 1]


def test_web_line_serves_the_app_on_all_interfaces_at_the_platform_port():
    arguments = expanded_arguments(PORT="8123", WEBSOCKET_ORIGIN="roads.example.org")
    assert arguments[:2] == ["serve", "dashboard/app.py"]
    assert option(arguments, "--address") == "0.0.0.0"
    assert option(arguments, "--port") == "8123"
    assert option(arguments, "--allow-websocket-origin") == "roads.example.org"


def test_origin_defaults_to_localhost_at_the_port_never_to_a_wildcard():
    arguments = expanded_arguments(PORT="8123")
    assert option(arguments, "--allow-websocket-origin") == "localhost:8123"
    assert not any("*" in argument for argument in arguments)
    assert option(expanded_arguments(), "--port") == "5006"


def test_serve_options_for_hosts_session_cleanup_and_health_are_set():
    arguments = expanded_arguments(PORT="8123")
    # every session callback on the event loop (no thread pool), the host check on
    assert "--num-threads" not in arguments
    assert option(arguments, "--auth-module") == "dashboard/hosts.py"
    check = int(option(arguments, "--check-unused-sessions"))
    lifetime = int(option(arguments, "--unused-session-lifetime"))
    assert 0 < check <= lifetime
    assert 0 < int(option(arguments, "--keep-alive")) < 55_000  # under common proxy timeouts
    # a page may reconnect to its session long after it opened (Bokeh's default: 300 s)
    assert int(option(arguments, "--session-token-expiration")) >= 8 * 3600
    assert "--liveness" in arguments
    # the options are real panel serve options (an unknown one would make it exit)
    help_text = subprocess.run(
        [sys.executable, "-m", "panel", "serve", "--help"], capture_output=True, text=True,
        check=True,
    ).stdout
    for argument in arguments:
        if argument.startswith("--"):
            assert argument in help_text, argument


ORIGIN_PORT = free_port()
ALLOWED_ORIGIN = f"localhost:{ORIGIN_PORT}"
"""Stands for the public host an instructor puts in WEBSOCKET_ORIGIN; its pages are served by
Playwright itself (no server, no network)."""


@pytest.fixture(scope="module")
def procfile_server():
    """The Procfile's web command under bash, with PORT and WEBSOCKET_ORIGIN set."""
    port = free_port()
    env = platform_env(PORT=str(port), WEBSOCKET_ORIGIN=ALLOWED_ORIGIN)
    # wait for the cheap health endpoint: a first page build can take longer than the
    # helper's 2 s per-request timeout on a loaded machine (imports, first responses)
    process = start_server(
        ["bash", "-c", "exec " + web_command()], f"http://127.0.0.1:{port}/liveness", env=env
    )
    yield port
    stop_server(process)


@pytest.mark.browser
def test_procfile_command_serves_a_live_dashboard(procfile_server, browser, artifacts_dir):
    port = procfile_server
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/liveness", timeout=10) as response:
        assert response.status == 200
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        with page.expect_websocket(timeout=PAGE_TIMEOUT_MS) as socket_info:
            page.goto(f"http://127.0.0.1:{port}/app", timeout=PAGE_TIMEOUT_MS)
        socket = socket_info.value
        assert socket.url == f"ws://127.0.0.1:{port}/app/ws"
        page.wait_for_function("() => window.Bokeh && Bokeh.index && "
                               "Object.keys(Bokeh.index).length > 0", timeout=PAGE_TIMEOUT_MS)
        exercise_a_control(page)
        page.screenshot(path=str(artifacts_dir / "procfile_app.png"))
        assert not socket.is_closed()
    finally:
        page.close()
    assert errors == []


CURRENT_MAX_DTL_KN = """() => {
    const source = Bokeh.documents[0].get_model_by_name('time:Current design');
    return source ? Math.max(...Array.from(source.data.dtl, Math.abs)) : null;
}"""


def exercise_a_control(page) -> None:
    """Load the GA preset from the sidebar: the server recomputes the bump response and sends
    the new DTL back over the websocket (max |DTL| 8.49 kN -> 15.99 kN, the paper's designs)."""
    page.wait_for_function(f"() => ({CURRENT_MAX_DTL_KN})() !== null", timeout=PAGE_TIMEOUT_MS)
    before = page.evaluate(CURRENT_MAX_DTL_KN)
    assert abs(before - 8.49) < 0.05, before
    page.get_by_role("button", name="Sun 2007 GA").click()
    page.wait_for_function(f"() => ({CURRENT_MAX_DTL_KN})() > 12", timeout=PAGE_TIMEOUT_MS)
    after = page.evaluate(CURRENT_MAX_DTL_KN)
    assert abs(after - 15.99) < 0.05, after


HANDSHAKE_PAGE = """<!DOCTYPE html><title>waiting</title><script>
const socket = new WebSocket("ws://127.0.0.1:%d/app/ws", ["bokeh", "not-a-session-token"]);
socket.onopen = () => { document.title = "accepted"; };
socket.onerror = () => { if (document.title === "waiting") document.title = "refused"; };
</script>"""


def websocket_handshake_from(browser, origin: str, port: int) -> str:
    """Open the server's websocket from a page of ``origin`` (served by Playwright itself,
    no network): "accepted" if the server completes the handshake, "refused" on 403."""
    # Chromium's local-network-access check would block the socket before our server could
    # decide; the permission lets the server's answer through.
    context = browser.new_context(permissions=["local-network-access"])
    page = context.new_page()
    try:
        page.route(f"{origin}/", lambda route: route.fulfill(
            status=200, content_type="text/html", body=HANDSHAKE_PAGE % port))
        page.goto(f"{origin}/")
        page.wait_for_function("() => document.title !== 'waiting'", timeout=PAGE_TIMEOUT_MS)
        return page.title()
    finally:
        context.close()


@pytest.mark.browser
def test_websocket_origin_comes_from_the_environment(procfile_server, browser):
    """A page on the WEBSOCKET_ORIGIN host may open the app's websocket, a page on any other
    site may not (cross-site websocket hijacking). Same-origin visits (the app's own page,
    above) are always allowed by Tornado >= 6.6, whatever the list says."""
    port = procfile_server
    assert websocket_handshake_from(browser, f"http://{ALLOWED_ORIGIN}", port) == "accepted"
    other = f"http://localhost:{ORIGIN_PORT + 1 if ORIGIN_PORT < 65535 else ORIGIN_PORT - 1}"
    assert websocket_handshake_from(browser, other, port) == "refused"


def raw_request(port: int, path: str, host: str, websocket: bool) -> int:
    """Status of a GET with a forged ``Host`` (and, for a websocket, ``Origin``) header."""
    import http.client

    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    headers = {"Host": host}
    if websocket:
        headers.update({"Origin": f"http://{host}", "Connection": "Upgrade",
                        "Upgrade": "websocket", "Sec-WebSocket-Version": "13",
                        "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
                        "Sec-WebSocket-Protocol": "bokeh, not-a-token"})
    try:
        connection.request("GET", path, headers=headers)
        return connection.getresponse().status
    finally:
        connection.close()


def test_a_foreign_host_is_refused_the_dns_rebinding_shape(procfile_server):
    """A page whose name an attacker made resolve to this server sends Origin and Host of
    that name: Tornado calls it same-origin, so only the host check refuses it (403), for
    the page and for the websocket alike; the configured host is let in."""
    port = procfile_server
    rebinding = "evil.example:5222"
    assert raw_request(port, "/app", rebinding, websocket=False) == 403
    assert raw_request(port, "/app/ws", rebinding, websocket=True) == 403
    assert raw_request(port, "/app", ALLOWED_ORIGIN, websocket=False) == 200
    assert raw_request(port, "/app", f"127.0.0.1:{port}", websocket=False) == 200


def test_shlex_can_split_the_web_line():
    """The line is plain shell words (no unbalanced quotes a platform would choke on)."""
    assert shlex.split(web_command())[0] == "panel"
