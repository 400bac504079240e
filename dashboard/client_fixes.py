"""Websockets that drop: the page's reconnection gets a working protocol and the server's
current document again, changes made while it was down are not lost (BokehJS 3.9 fixes),
and the server's log stays quiet about writes to a socket the browser already closed.

Three faults of BokehJS 3.9.2 (``client/connection.js``) on a reconnection:

- A ``ClientConnection`` keeps one message ``Receiver`` for its whole life, across
  reconnections. A Bokeh message is several websocket frames (header, metadata, content,
  then a header and a payload per buffer); when the connection drops between two frames of
  one message (a proxy's idle timeout, Wi-Fi roaming, a laptop lid; under load, a patch of a
  plot's data is several frames long), the receiver is left waiting for the rest of it. The
  reconnected socket's first frame, the server's ACK header, is then read as that message's
  metadata: "First message was not an ACK", and every later message is misparsed ("No msgid
  in header", "Expected text fragment but received binary fragment"). BokehJS then tries to
  close the socket with code 1002, which browsers refuse (a script may only use 1000 or
  3000-4999), so the broken connection is never replaced.
- The reconnection re-pulls the session's document to catch up with what the server did
  meanwhile (the patches sent to the dead socket are lost), but drops the reply's binary
  buffers (``replace_with_json`` without them): once any plot holds array data, the re-pull
  fails with "Failed to repull session Error: buffer for id=... not found" and the page keeps
  its stale document, e.g. the old design after a preset click whose new time histories went
  out on the dropped socket (bokeh/bokeh#15347, fixed after 3.9.2 by #15348).
- A change made while the socket is down (a click, a slider) is dropped ("not connected so
  cannot send"; on a closing socket, silently).

The fix, installed on each served document as a ``document_ready`` callback: every newly
opened socket starts with a fresh receiver, and a protocol error closes the socket with an
application code (4002) so BokehJS reconnects; the re-pull passes the buffers and replaces
the document without echoing it to the server; and the page's document patches made while
the socket is not open and acknowledged are kept, in order, and sent as soon as the new
socket's ACK arrives, before the re-pull's request, so the server applies them first and the
pulled document already shows them (sent after the re-pull, the server would not echo a
widget's own new value back, and the page would show the old one). A change in flight when
the socket died, or kept while the session expired, can still be lost: the protocol has no
acknowledgement per change to resend against. Remove when BokehJS fixes these.

On the server, a page that unloads while a patch is being sent (a reload, a theme switch, a
closed laptop) leaves Tornado's per-message write task failing with ``WebSocketClosedError``;
Bokeh does not await those tasks, so asyncio logs "Task exception was never retrieved" with a
traceback for an ordinary close. :func:`quiet_closed_websocket_writes` drops exactly that
report (the socket is gone, nothing is lost: the session keeps its state for a reconnection)
and passes every other unhandled exception to the loop's previous handler.
"""

from __future__ import annotations

import asyncio
import logging

from bokeh.models import CustomJS
from tornado.websocket import WebSocketClosedError

log = logging.getLogger("dashboard")

RECONNECT_FIX_JS = """
const connection = Bokeh.require("client/connection");
const receiver = Bokeh.require("protocol/receiver");
const {Document} = Bokeh.require("document/document");
const {logger} = Bokeh.require("core/logging");
const proto = connection.ClientConnection.prototype;
if (!proto._dashboard_reconnect_fix) {
  const on_open = proto._on_open;
  proto._on_open = function (resolve, reject) {
    this._receiver = new receiver.Receiver();  // a new socket starts at a message's header
    this._dashboard_acked = false;
    return on_open.call(this, resolve, reject);
  };
  proto._close_bad_protocol = function (detail) {
    console.error(`Closing connection: ${detail}`);
    if (this.socket != null) {
      this.socket.close(4002, String(detail).slice(0, 120));  // 1002 is refused by browsers
    }
  };
  const send = proto.send;
  proto.send = function (message) {
    const ready = this.socket != null && this.socket.readyState === WebSocket.OPEN
      && this._dashboard_acked !== false;
    if (!ready && this.session != null && !this.closed_permanently
        && message.msgtype() === "PATCH-DOC") {
      const outbox = (this._dashboard_outbox ??= []);
      outbox.push(message);  // a change made while disconnected
      logger.debug(`Keeping a change until the websocket is back (${outbox.length} kept)`);
      return;
    }
    return send.call(this, message);
  };
  const awaiting_ack = proto._awaiting_ack_handler;
  proto._awaiting_ack_handler = function (message, resolve, reject) {
    if (message.msgtype() === "ACK") {
      this._dashboard_acked = true;
      const outbox = this._dashboard_outbox ?? [];
      this._dashboard_outbox = [];
      for (const kept of outbox) {
        send.call(this, kept);  // before the re-pull below, so the pulled document has them
      }
    }
    return awaiting_ack.call(this, message, resolve, reject);
  };
  const on_close = proto._on_close;
  proto._on_close = function (event, reject) {
    this._dashboard_acked = false;
    return on_close.call(this, event, reject);
  };
  const repull = proto._repull_session_doc;
  proto._repull_session_doc = async function (resolve, reject) {
    if (this.session == null) {
      return repull.call(this, resolve, reject);  // the first pull passes the buffers
    }
    logger.debug("Repulling session");
    try {
      const {doc_json, buffers} = await this._pull_doc_json();
      const pulled = Document.from_json(doc_json, undefined, buffers);
      const {document} = this.session;
      // Document.destructively_move, but not sent back: the server has this document
      const roots = [...pulled.roots()];
      const {config} = pulled;
      document.clear({sync: false});
      pulled.clear({sync: false});
      document.config = config;
      for (const root of roots) {
        document.add_root(root, {sync: false});
      }
      document.set_title(pulled.title(), {sync: false});
      logger.debug("Updated existing session with new pulled doc");
      resolve(this.session);
    } catch (error) {
      logger.error(`Failed to repull session ${error}`);
      reject(error instanceof Error ? error : `${error}`);
    }
  };
  proto._dashboard_reconnect_fix = true;
}
"""
"""Patches ``ClientConnection`` once per page (idempotent: a flag on the prototype): a fresh
receiver per socket, the re-pull with its buffers, and the changes kept while down."""


def install_reconnect_fix(doc) -> None:
    """Run :data:`RECONNECT_FIX_JS` in the browser when ``doc`` (a served session's
    document) is first shown, before any reconnection can happen."""
    doc.js_on_event("document_ready", CustomJS(code=RECONNECT_FIX_JS))


def closed_websocket_write(context: dict) -> bool:
    """Whether an asyncio exception ``context`` is a write to an already closed websocket."""
    return isinstance(context.get("exception"), WebSocketClosedError)


def quiet_closed_websocket_writes(loop: asyncio.AbstractEventLoop | None = None) -> None:
    """Install, once per loop, an exception handler that drops the reports of
    :func:`closed_websocket_write` (logged at debug level) and hands the rest on."""
    loop = loop if loop is not None else asyncio.get_event_loop()
    previous = loop.get_exception_handler()
    if getattr(previous, "_dashboard_quiet_closed_writes", False):
        return

    def handler(event_loop, context):
        if closed_websocket_write(context):
            log.debug("a write to a closed websocket was dropped: %s", context.get("message"))
            return
        if previous is not None:
            previous(event_loop, context)
        else:
            event_loop.default_exception_handler(context)

    handler._dashboard_quiet_closed_writes = True
    loop.set_exception_handler(handler)
