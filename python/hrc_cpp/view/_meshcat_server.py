"""meshcat's ZMQ + web server on 127.0.0.1 only: the child process of
:class:`hrc_cpp.view.Viewer` (``python -m hrc_cpp.view._meshcat_server``).

meshcat's own server (``python -m meshcat.servers.zmqserver``, meshcat 0.3) uses its
``host`` ("127.0.0.1") for the ZMQ URL and the web URL it prints, but calls tornado's
``Application.listen(port)`` without an address, which listens on every interface
(0.0.0.0 and ::). Here the same bridge listens on 127.0.0.1 and its ZMQ socket on a port
the system picks, so no port is guessed free and then taken by another process.

Protocol with the parent: two lines on stdout, ``zmq_url=tcp://127.0.0.1:PORT`` and
``web_url=http://127.0.0.1:PORT/static/``; then the server runs until its stdin reaches end
of file. The parent holds the other end of that pipe, so the server ends when the parent
closes it or dies in any way (SIGKILL included) and never keeps the port of a view that is
gone.
"""

from __future__ import annotations

import os
import sys
import threading

import zmq

from hrc_cpp.view._meshcat import meshcat

HOST = "127.0.0.1"
#: meshcat's first web port; taken, the next free one above it is used.
DEFAULT_PORT = meshcat.servers.zmqserver.DEFAULT_FILESERVER_PORT


class LoopbackBridge(meshcat.servers.zmqserver.ZMQWebSocketBridge):
    """meshcat's ZMQ-to-websocket bridge with both of its sockets bound to ``HOST``."""

    def __init__(self) -> None:
        super().__init__(zmq_url=f"tcp://{HOST}:*", host=HOST)

    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_host(port: int, address: str | None = None, **kw):
            # meshcat gives no address, and tornado's default is every interface.
            return listen(port, HOST, **kw)

        app.listen = listen_on_host
        return app

    def setup_zmq(self, url: str):
        socket, stream, _ = super().setup_zmq(url)
        # The port the system chose for "tcp://127.0.0.1:*".
        return socket, stream, socket.getsockopt_string(zmq.LAST_ENDPOINT)


def _stop_at_end_of_stdin(bridge: LoopbackBridge) -> None:
    while sys.stdin.buffer.read(4096):
        pass
    bridge.ioloop.add_callback(bridge.ioloop.stop)  # the one thread-safe IOLoop call


def main() -> None:
    bridge = LoopbackBridge()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    # Nobody reads these pipes from here on: meshcat's chatter (a line per browser
    # connection) would fill them and block the server.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    threading.Thread(target=_stop_at_end_of_stdin, args=(bridge,), daemon=True).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
