"""The server's loop drops only the reports of writes to closed websockets."""

from __future__ import annotations

import asyncio
import base64
import json
from pathlib import Path

import bokeh
import numpy as np
import pytest
from bokeh.document import Document
from bokeh.models import ColumnDataSource
from bokeh.protocol import Protocol
from tornado.websocket import WebSocketClosedError

from dashboard.client_fixes import (
    RECONNECT_FIX_JS,
    install_reconnect_fix,
    quiet_closed_websocket_writes,
)


def test_closed_websocket_writes_are_dropped_and_other_errors_handed_on():
    loop = asyncio.new_event_loop()
    try:
        seen = []
        loop.set_exception_handler(lambda _loop, context: seen.append(context["exception"]))
        quiet_closed_websocket_writes(loop)
        quiet_closed_websocket_writes(loop)  # once per loop: not wrapped twice
        handler = loop.get_exception_handler()
        handler(loop, {"message": "Task exception was never retrieved",
                       "exception": WebSocketClosedError()})
        other = ValueError("a real bug")
        handler(loop, {"message": "Task exception was never retrieved", "exception": other})
        assert seen == [other]
    finally:
        loop.close()


def test_the_default_handler_still_logs_other_errors(caplog):
    loop = asyncio.new_event_loop()
    try:
        quiet_closed_websocket_writes(loop)
        with caplog.at_level("ERROR", logger="asyncio"):
            loop.call_exception_handler({"message": "boom", "exception": RuntimeError("x")})
            loop.call_exception_handler({"message": "closed",
                                         "exception": WebSocketClosedError()})
        assert "boom" in caplog.text and "closed" not in caplog.text
    finally:
        loop.close()



def test_the_reconnect_fix_runs_when_each_served_document_is_shown():
    doc = Document()
    install_reconnect_fix(doc)
    (callback,) = doc.callbacks.js_event_callbacks["document_ready"]
    assert callback.code == RECONNECT_FIX_JS


FAKE_SOCKET_JS = """() => {
    class FakeSocket {
        static CONNECTING = 0; static OPEN = 1; static CLOSING = 2; static CLOSED = 3;
        static all = [];
        constructor(url, protocols) {
            this.readyState = FakeSocket.CONNECTING;
            this.sent = [];
            FakeSocket.all.push(this);
        }
        send(frame) {
            if (this.readyState !== FakeSocket.OPEN) throw new Error("not open");
            this.sent.push(typeof frame === "string" ? frame : "<binary>");
        }
        close(code, reason) {
            this.readyState = FakeSocket.CLOSED;
            this.onclose({code, reason});
        }
        open() { this.readyState = FakeSocket.OPEN; this.onopen(); }
        deliver(frames) {
            for (const frame of frames) {
                const data = typeof frame === "string" ? frame
                    : Uint8Array.from(atob(frame.base64), (c) => c.charCodeAt(0)).buffer;
                this.onmessage({data});
            }
        }
    }
    window.WebSocket = FakeSocket;
}"""
"""A page-side WebSocket the test drives frame by frame (frames are strings, or
``{"base64": ...}`` for a binary buffer)."""

RECONNECT_SCENARIO_JS = """async ([fix, token, ack, first_doc, patch_header, second_doc]) => {
    const sockets = WebSocket.all;
    const wait_for = async (condition, what) => {  // a condition, up to 60 s
        const deadline = Date.now() + 60000;
        while (!condition()) {
            if (Date.now() > deadline) throw new Error(`no ${what} within 60 s`);
            await new Promise((resolve) => setTimeout(resolve, 10));
        }
    };
    const next_socket = async (n) => {
        await wait_for(() => sockets.length >= n, `socket ${n}`);
        return sockets[n - 1];
    };
    const reply_to = async (socket, frames) => {  // a PULL-DOC-REPLY to the socket's request
        await wait_for(() => socket.sent.some((frame) => frame.includes('"PULL-DOC-REQ"')),
                       "PULL-DOC-REQ after the ACK");
        const request = JSON.parse(socket.sent[socket.sent.length - 3]);
        const header = JSON.parse(frames[0]);
        header.reqid = request.msgid;
        socket.deliver([JSON.stringify(header), ...frames.slice(1)]);
    };
    const {ClientConnection} = Bokeh.require("client/connection");
    const connection = new ClientConnection("ws://test/ws", token);
    const connected = connection.connect();
    const first = await next_socket(1);
    first.open();
    first.deliver(ack);
    await reply_to(first, first_doc);
    const session = await connected;
    new Function(fix)();  // what document_ready runs on a served page
    const errors = [];
    const console_error = console.error;
    console.error = (...args) => { errors.push(args.join(" ")); console_error(...args); };

    first.deliver([patch_header]);  // a patch's first frame, then the drop
    first.close(1006, "dropped mid-message");
    const source = session.document.get_model_by_name("src");
    source.tags = ["changed while down"];  // kept: the page has no socket now

    const second = await next_socket(2);
    second.open();
    const sent_before_ack = [...second.sent];
    second.deliver(ack);
    const parse = (frame) => { try { return JSON.parse(frame); } catch { return frame; } };
    const sent_after_ack = second.sent.map(parse);
    await reply_to(second, second_doc);
    await wait_for(() => session.document.get_model_by_name("src") !== source,
                   "re-pulled document");
    const pulled = session.document.get_model_by_name("src");
    return {
        sent_before_ack,
        sent_after_ack,
        sent_after_pull: second.sent.slice(sent_after_ack.length).map(parse),
        y: Array.from(pulled.data.y),
        errors,
    };
}"""


def messages(frames: list) -> list[tuple[str, dict]]:
    """(msgtype, content) of each Bokeh message in a socket's parsed frames."""
    found, at = [], 0
    while at < len(frames):
        header, content = frames[at], frames[at + 2]
        found.append((header["msgtype"], content))
        at += 3 + 2 * header.get("num_buffers", 0)
    return found


def pull_reply_frames(doc) -> list:
    """The websocket frames of a PULL-DOC-REPLY carrying ``doc`` (its arrays as binary
    buffers, as the server sends them)."""
    message = Protocol().create("PULL-DOC-REPLY", "request", doc)
    frames = [message.header_json, message.metadata_json, message.content_json]
    for buffer in message.buffers:
        frames += [json.dumps(buffer.ref),
                   {"base64": base64.b64encode(buffer.to_bytes()).decode()}]
    return frames


@pytest.mark.browser
def test_a_reconnection_reads_frames_afresh_repulls_arrays_and_sends_kept_changes_first(
        browser):
    """BokehJS 3.9.2's own ClientConnection, with the fix, over a socket the test plays
    the server on: the connection drops after one frame of a patch, a change is made while
    it is down, and the server's document meanwhile got new array data. The new socket's
    ACK is read as an ACK (a fresh receiver), the kept change goes out right after it and
    before the re-pull's request, and the re-pulled document has the server's arrays."""
    doc = Document()
    source = ColumnDataSource(data={"y": np.array([1.0, 2.0, 3.0])}, name="src")
    doc.add_root(source)
    first_doc = pull_reply_frames(doc)
    source.data = {"y": np.array([4.0, 5.0, 6.0])}  # the server's change while down
    second_doc = pull_reply_frames(doc)
    ack = ['{"msgid": "a1", "msgtype": "ACK"}', "{}", "{}"]
    patch_header = '{"msgid": "p1", "msgtype": "PATCH-DOC", "num_buffers": 1}'
    token = base64.urlsafe_b64encode(json.dumps({"session_id": "test"}).encode()).decode()

    page = browser.new_page()
    try:
        page.set_content("<html><body></body></html>")
        bokeh_js = Path(bokeh.__file__).parent / "server/static/js/bokeh.min.js"
        page.add_script_tag(path=str(bokeh_js))
        page.evaluate(FAKE_SOCKET_JS)
        result = page.evaluate(RECONNECT_SCENARIO_JS, [
            RECONNECT_FIX_JS, token.rstrip("="), ack, first_doc, patch_header, second_doc])
    finally:
        page.close()

    assert result["sent_before_ack"] == []  # nothing before the server said it is ready
    (kept, kept_content), (request, _) = messages(result["sent_after_ack"])
    assert (kept, request) == ("PATCH-DOC", "PULL-DOC-REQ")
    (event,) = kept_content["events"]
    assert event["attr"] == "tags" and event["new"] == ["changed while down"]
    assert result["y"] == [4.0, 5.0, 6.0]  # the server's arrays, from the binary buffers
    # then only BokehJS's own "reconnected" event: the re-pulled document is not echoed
    after = []
    for msgtype, content in messages(result["sent_after_pull"]):
        events = content["events"] if msgtype == "PATCH-DOC" else [{"kind": msgtype}]
        after += [(event["kind"], event.get("msg_data", {}).get("name")) for event in events]
    assert after == [("MessageSent", "client_reconnected")]
    assert result["errors"] == []
