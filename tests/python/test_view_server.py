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

import lcm
import psutil
import pytest
from hrc_cpp import msg
from hrc_cpp.analysis import logs
from hrc_cpp.cli import main as cli
from hrc_cpp.runs import config
from hrc_cpp.view import server

#: A live view of an empty in-process bus: it starts every server ``hrc view`` has, without
#: a log to replay.
LIVE = ("--lcm-url", "memq://")
#: --duration bounds a view should a test fail to stop it.
VIEW = [sys.executable, "-m", "hrc_cpp.cli.main", "view", "--duration", "120"]
URL = re.compile(r"hrc view: open (http://127\.0\.0\.1:(\d+)/static/)")


@pytest.fixture(scope="module")
def small_log(tmp_path_factory) -> str:
    """Two seconds of an arm at rest: a log to replay, which says when it is served."""
    path = tmp_path_factory.mktemp("view_server") / "rest.lcmlog"
    r = msg.robot_state_t()
    r.num_joints, r.q = 3, [0.3, 0.8, -0.4]
    r.qd = r.tau = r.y = r.y_ref = r.wrench = [0.0] * 3
    r.task, r.motion, r.holding = 1, 0, False
    w = lcm.EventLog(str(path), "w")
    for k in range(5):
        r.utime = 1_000_000 + k * 500_000
        w.write_event(r.utime, logs.ROBOT_STATE, r.encode())
    w.close()
    return str(path)


class View:
    """``hrc view ARGS`` in a subprocess, up once a line of its stderr matches ``ready``."""

    def __init__(self, *args: str, ready: str = URL.pattern, timeout_s: float = 60.0) -> None:
        self.proc = subprocess.Popen(
            [*VIEW, *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.stderr: list[str] = []
        self._wait_for(re.compile(ready), timeout_s)
        m = next(m for m in map(URL.match, self.stderr) if m)
        self.url, self.port = m[1], int(m[2])
        self.children = psutil.Process(self.proc.pid).children(recursive=True)

    def _wait_for(self, ready: re.Pattern, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        assert self.proc.stderr is not None
        while time.monotonic() < end:
            ok, _, _ = select.select([self.proc.stderr], [], [], end - time.monotonic())
            line = self.proc.stderr.readline() if ok else ""
            self.stderr.append(line)
            if ready.search(line):
                return
            if not line and self.proc.poll() is not None:
                break
        self.kill()
        raise AssertionError(f"hrc view never printed {ready.pattern!r}: {self.stderr}")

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
    v = View(*LIVE)
    try:
        sockets = v.listening()
        assert v.children, "the meshcat server runs as a child process"
        ports = {port for _, _, port in sockets}
        assert v.port in ports, sockets  # the web server printed is among them
        assert len(ports) >= 2, sockets  # and meshcat's ZMQ socket
        assert {addr for _, addr, _ in sockets} == {"127.0.0.1"}, sockets
    finally:
        v.kill()


@pytest.mark.parametrize(
    "sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: signal.Signals(s).name
)
def test_the_meshcat_server_ends_with_the_view(sig, small_log):
    """SIGTERM stops a serving view as Ctrl-C does; SIGKILL cannot be handled, and the
    server ends when the pipe from the view closes. Left running, it kept its port and the
    next view moved to another."""
    v = View(small_log, ready=r"frames at .* fps")
    try:
        ports = {port for _, _, port in v.listening()}
        v.proc.send_signal(sig)
        code = v.proc.wait(timeout=30)
        gone, alive = psutil.wait_procs(v.children, timeout=15)
        assert not alive, f"still running after {sig.name}: {alive}"
        assert listeners_on(ports) == []
        for port in ports:  # free to bind again
            with socket.socket() as s:
                s.bind(("127.0.0.1", port))
        if sig != signal.SIGKILL:
            assert code == 0, v.proc.stderr.read()  # serving ended as by Ctrl-C
    finally:
        v.kill()


def test_a_view_says_when_its_port_was_taken(capsys):
    with socket.socket() as holder:
        try:
            holder.bind(("127.0.0.1", server.DEFAULT_PORT))
            holder.listen()
        except OSError:
            pass  # in use already: the view must say so all the same
        assert cli.main(["view", *LIVE, "--duration", "0.1"]) == 0
    err = capsys.readouterr().err
    port = int(re.search(r"hrc view: open http://127\.0\.0\.1:(\d+)/static/", err)[1])
    assert port != server.DEFAULT_PORT
    assert f"(port {server.DEFAULT_PORT} is in use)" in err


# A multicast URL that reaches beyond the host, on loopback: refused before anything opens it.
@pytest.mark.parametrize(
    "url", [f"{config.MULTICAST_SCHEMES[0]}://127.0.0.1:7667?ttl=255", "http://127.0.0.1:80"]
)
def test_hrc_view_checks_its_lcm_url(url, capsys, monkeypatch):
    def must_not_open(*args, **kw):
        # Opened, LCM's multicast self-test would send with that ttl: refused before that.
        raise AssertionError(f"{url} was opened")

    monkeypatch.setattr(lcm, "LCM", must_not_open)
    monkeypatch.setattr(server, "Viewer", must_not_open)
    assert cli.main(["view", "--lcm-url", url, "--duration", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("hrc view: error: --lcm-url: "), err


def test_viewer_close_stops_its_server():
    with server.Viewer() as v:
        child = psutil.Process(v._proc.pid)
        sockets = [c.laddr for c in child.net_connections(kind="inet")
                   if c.status == psutil.CONN_LISTEN]  # fmt: skip
        assert sockets and {a.ip for a in sockets} == {"127.0.0.1"}, sockets
    assert v._proc.returncode is not None  # waited for
    assert listeners_on({a.port for a in sockets}) == []
