"""``hrc view``'s servers by their real sockets: every one it listens on is on 127.0.0.1, and
however the view ends (Ctrl-C, SIGTERM, even SIGKILL) its meshcat server goes with it and
frees its ports."""

from __future__ import annotations

import re
import select
import signal
import socket
import subprocess
import sys
import time

import psutil
import pytest
from hrc_cpp.cli import main as cli
from hrc_cpp.view import server

#: A live view of an empty in-process bus: it starts every server ``hrc view`` has, without
#: a log to replay. --duration bounds it should a test fail to stop it.
VIEW = [sys.executable, "-m", "hrc_cpp.cli.main", "view", "--lcm-url", "memq://"]


class View:
    """``hrc view`` in a subprocess, up once it has printed the URL to open."""

    def __init__(self, *extra: str, timeout_s: float = 60.0) -> None:
        self.proc = subprocess.Popen(
            [*VIEW, "--duration", "120", *extra],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.url = self._read_url(timeout_s)
        self.port = int(re.fullmatch(r"http://127\.0\.0\.1:(\d+)/static/", self.url)[1])
        self.children = psutil.Process(self.proc.pid).children(recursive=True)

    def _read_url(self, timeout_s: float) -> str:
        end = time.monotonic() + timeout_s
        assert self.proc.stderr is not None
        while time.monotonic() < end:
            ready, _, _ = select.select([self.proc.stderr], [], [], end - time.monotonic())
            line = self.proc.stderr.readline() if ready else ""
            m = re.match(r"hrc view: open (\S+)", line)
            if m:
                return m[1]
            if not line and self.proc.poll() is not None:
                break
        self.kill()
        raise AssertionError(f"hrc view printed no URL (exit {self.proc.returncode})")

    def listening(self) -> list[tuple[int, str, int]]:
        """(pid, address, port) of every TCP socket of the view and its children that listens."""
        out = []
        for p in [psutil.Process(self.proc.pid), *self.children]:
            for c in p.net_connections(kind="inet"):
                if c.status == psutil.CONN_LISTEN:
                    out.append((p.pid, c.laddr.ip, c.laddr.port))
        return out

    def kill(self) -> None:
        for p in [*self.children, self.proc]:
            try:
                p.kill()
            except (psutil.NoSuchProcess, ProcessLookupError):
                pass
        self.proc.wait(timeout=30)
        self.proc.stderr.close()


def listeners_on(ports: set[int]) -> list[tuple[str, int]]:
    """Every LISTEN socket of the host (/proc/net/tcp and tcp6) on one of ``ports``."""
    return [
        (c.laddr.ip, c.laddr.port)
        for c in psutil.net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN and c.laddr.port in ports
    ]


def test_every_socket_hrc_view_listens_on_is_on_loopback():
    v = View()
    try:
        sockets = v.listening()
        assert v.children, "the meshcat server runs as a child process"
        ports = {port for _, _, port in sockets}
        assert v.port in ports, sockets  # the web server printed is among them
        assert len(ports) >= 2, sockets  # and meshcat's ZMQ socket
        assert {addr for _, addr, _ in sockets} == {"127.0.0.1"}, sockets
    finally:
        v.kill()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_the_meshcat_server_ends_with_the_view(sig):
    """SIGTERM stops the view as Ctrl-C does; SIGKILL cannot be handled, and the server ends
    when the pipe from the view closes. Left running, it kept its port and the next view
    moved to another."""
    v = View()
    try:
        ports = {port for _, _, port in v.listening()}
        v.proc.send_signal(sig)
        code = v.proc.wait(timeout=30)
        if sig != signal.SIGKILL:
            assert code == 0, v.proc.stderr.read()  # as serving ended by Ctrl-C
        gone, alive = psutil.wait_procs(v.children, timeout=15)
        assert not alive, f"still running after {sig.name}: {alive}"
        assert listeners_on(ports) == []
        for port in ports:  # free to bind again
            with socket.socket() as s:
                s.bind(("127.0.0.1", port))
    finally:
        v.kill()


def test_a_view_says_when_its_port_was_taken(capsys):
    with socket.socket() as holder:
        try:
            holder.bind(("127.0.0.1", server.DEFAULT_PORT))
            holder.listen()
        except OSError:
            pass  # in use already: the view must say so all the same
        assert cli.main(["view", "--lcm-url", "memq://", "--duration", "0.1"]) == 0
    err = capsys.readouterr().err
    port = int(re.search(r"hrc view: open http://127\.0\.0\.1:(\d+)/static/", err)[1])
    assert port != server.DEFAULT_PORT
    assert f"(port {server.DEFAULT_PORT} is in use)" in err


@pytest.mark.parametrize("url", ["udpm://239.255.76.67:7667?ttl=255", "http://127.0.0.1:80"])
def test_hrc_view_checks_its_lcm_url(url, capsys):
    assert cli.main(["view", "--lcm-url", url]) == 1
    err = capsys.readouterr().err
    assert err.startswith("hrc view: error: --lcm-url: ") and "open http" not in err


def test_viewer_close_stops_its_server():
    with server.Viewer() as v:
        child = psutil.Process(v._proc.pid)
        sockets = [c.laddr for c in child.net_connections(kind="inet")
                   if c.status == psutil.CONN_LISTEN]  # fmt: skip
        assert sockets and {a.ip for a in sockets} == {"127.0.0.1"}, sockets
    assert v._proc.returncode is not None  # waited for
    assert listeners_on({a.port for a in sockets}) == []
