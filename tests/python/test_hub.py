"""``hrc hub``, the loopback-only LCM TCP hub: the tcpq protocol byte for byte as LCM's Java
TCPService speaks it (the same scripted session through both hubs), liblcm clients through it
(regex subscriptions, a 1 MB message, two subscribers), the address it listens on read from
/proc/net, refused binds, clients that die mid-message or stop reading, and a clean Ctrl-C."""

from __future__ import annotations

import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import lcm
import numpy as np
import pytest
from hrc_cpp import InputError
from hrc_cpp.runs.hub import remote_addresses
from lcm_hub import HUBS, LCM_JAR, free_port, hub_command, read_ready_line, start_hub

# lcm/lcm_tcpq.c: MAGIC_SERVER 0x287617fa, MAGIC_CLIENT 0x287617fb, PROTOCOL_VERSION 0x0100,
# every word big-endian; message types PUBLISH 1, SUBSCRIBE 2, UNSUBSCRIBE 3.
SERVER_GREETING = bytes.fromhex("287617fa 00000100")
CLIENT_GREETING = bytes.fromhex("287617fb 00000100")


class RawClient:
    """A tcpq client written from lcm_tcpq.c, on a plain socket."""

    def __init__(self, port: int, greet: bool = True) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=20)
        self.greeting = self.recv_exactly(8)
        if greet:
            self.sock.sendall(CLIENT_GREETING)

    def recv_exactly(self, n: int) -> bytes:
        out = bytearray()
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            if not chunk:
                raise ConnectionError(f"closed after {len(out)} of {n} bytes")
            out += chunk
        return bytes(out)

    def subscribe(self, regex: str, kind: int = 2) -> None:
        name = regex.encode()
        self.sock.sendall(struct.pack(">II", kind, len(name)) + name)

    def unsubscribe(self, regex: str) -> None:
        self.subscribe(regex, kind=3)

    def publish(self, channel: str, data: bytes) -> None:
        name = channel.encode()
        self.sock.sendall(struct.pack(">II", 1, len(name)) + name + struct.pack(">I", len(data)))
        self.sock.sendall(data)

    def receive(self) -> tuple[str, bytes]:
        kind, n = struct.unpack(">II", self.recv_exactly(8))
        assert kind == 1
        channel = self.recv_exactly(n).decode()
        (size,) = struct.unpack(">I", self.recv_exactly(4))
        return channel, self.recv_exactly(size)

    def closed_by_peer(self) -> bool:
        try:
            return self.sock.recv(1) == b""
        except ConnectionResetError:
            return True

    def close(self) -> None:
        self.sock.close()


class HrcHub:
    """``hrc hub`` in its own process on a port it picks (``--port 0``)."""

    def __init__(self, tmp_path: Path, *args: str, prefix: tuple[str, ...] = ()) -> None:
        self.log = tmp_path / f"hub{time.monotonic_ns()}.err"
        with self.log.open("w") as err:
            self.proc = subprocess.Popen(
                [*prefix, *hub_command("hrc", 0, *args)],
                stdout=subprocess.PIPE,
                stderr=err,
                text=True,
            )
        try:
            self.ready = read_ready_line(self.proc)
        finally:
            self.proc.stdout.close()
        self.port = int(self.ready.rsplit(":", 1)[1])

    def stop(self) -> str:
        """Ctrl-C; the exit status must be 0. Returns what the hub wrote on stderr."""
        self.proc.send_signal(signal.SIGINT)
        assert self.proc.wait(timeout=10) == 0
        return self.log.read_text()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def hub(tmp_path):
    h = HrcHub(tmp_path)
    yield h
    h.kill()


@pytest.fixture(params=HUBS)
def any_hub(request):
    """A hub of each kind on 127.0.0.1: LCM's Java TCPService, the reference, and ours."""
    port = free_port()
    proc = start_hub(request.param, port)
    yield port
    proc.terminate()
    proc.wait(timeout=10)


def listening_addresses(port: int) -> set[str]:
    """The local addresses of the sockets in LISTEN on ``port``, from /proc/net/tcp{,6}.
    Each address there is hex of 32-bit words in the host's (little-endian) byte order."""
    found = set()
    for table, family in (("tcp", socket.AF_INET), ("tcp6", socket.AF_INET6)):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            local, _, state = line.split()[1:4]
            addr, hex_port = local.split(":")
            if state != "0A" or int(hex_port, 16) != port:
                continue
            words = [int(addr[i : i + 8], 16) for i in range(0, len(addr), 8)]
            found.add(socket.inet_ntop(family, struct.pack(f"<{len(words)}I", *words)))
    return found


def test_greeting_is_lcm_tcpq_magic_and_version(any_hub):
    c = RawClient(any_hub)
    assert c.greeting == SERVER_GREETING
    c.close()


def test_scripted_session_gets_what_lcm_java_hub_gives(any_hub):
    # One connection, so both hubs see every step in order; expected by hand from
    # TCPService.java: whole-name regex match, one copy however many subscriptions match,
    # unsubscribe removes the first subscription with that very text, the sender hears itself.
    c = RawClient(any_hub)
    c.subscribe("A.*")
    c.subscribe("B")
    c.subscribe("A1")
    for channel, data in [("A1", b"1"), ("B", b"2"), ("BX", b"3"), ("C", b"4"), ("a1", b"5")]:
        c.publish(channel, data)
    c.unsubscribe("A.*")
    c.publish("A1", b"6")
    c.publish("A2", b"7")
    c.unsubscribe("NOT_SUBSCRIBED")
    c.unsubscribe("A1")
    c.publish("A1", b"8")
    c.subscribe("END|B")
    c.publish("END", b"")
    got = [c.receive() for _ in range(4)]
    assert got == [("A1", b"1"), ("B", b"2"), ("A1", b"6"), ("END", b"")]
    c.close()


def test_frames_of_every_size_split_anywhere_arrive_whole(any_hub):
    # Sizes around the hub's read buffer (256 KiB; frames over half of it are read into
    # their own buffer) and past its first big-frame buffer (16 MiB), the stream cut at
    # seeded random points.
    rng = np.random.default_rng(2026)
    sizes = [0, 1, 100, 131_000, 131_060, 131_072, 200_000, 262_144, 300_000, 20 << 20]
    sizes += rng.integers(0, 400_000, 20).tolist()
    sent = [(f"CH{i}_{int(rng.integers(1000))}", rng.bytes(n)) for i, n in enumerate(sizes)]
    sub = RawClient(any_hub)
    sub.subscribe("CH.*|SYNC")
    sub.publish("SYNC", b"")
    assert sub.receive() == ("SYNC", b"")  # the hub has the subscription
    stream = bytearray()
    for channel, data in sent:
        name = channel.encode()
        stream += struct.pack(">II", 1, len(name)) + name + struct.pack(">I", len(data)) + data
    got: list[tuple[str, bytes]] = []
    reader = threading.Thread(target=lambda: got.extend(sub.receive() for _ in sent))
    reader.start()
    pub = RawClient(any_hub)
    pub.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    pos = 0
    while pos < len(stream):
        step = int(rng.integers(1, 300_000))
        pub.sock.sendall(stream[pos : pos + step])
        pos += step
    reader.join(timeout=60)
    assert not reader.is_alive()
    assert [c for c, _ in got] == [c for c, _ in sent]
    assert all(g == s for (_, g), (_, s) in zip(got, sent, strict=True))
    pub.close()
    sub.close()


def _wait_subscribed(lc: lcm.LCM, name: str) -> None:
    """Publish to ourselves until it comes back: then the hub has our subscriptions (one
    connection is handled in order)."""
    back = []
    sub = lc.subscribe(f"PING_{name}", lambda c, d: back.append(d))
    deadline = time.monotonic() + 20
    lc.publish(f"PING_{name}", b"")
    while not back:
        assert time.monotonic() < deadline, "the hub never echoed our own message"
        lc.handle_timeout(50)
    lc.unsubscribe(sub)


def _drain(lc: lcm.LCM, got: list, n: int, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < deadline:
        lc.handle_timeout(50)


def test_lcm_clients_through_hub_regex_large_message_two_subscribers(any_hub):
    url = f"tcpq://127.0.0.1:{any_hub}"
    big = np.random.default_rng(8).bytes(1 << 20)
    pub, cell, watch = lcm.LCM(url), lcm.LCM(url), lcm.LCM(url)
    got_cell, got_watch = [], []
    cell.subscribe("HRC_.*", lambda c, d: got_cell.append((c, d)))
    watch.subscribe("HRC_SKELETON", lambda c, d: got_watch.append((c, d)))
    watch.subscribe("OTHER|BIG", lambda c, d: got_watch.append((c, d)))
    _wait_subscribed(cell, "cell")
    _wait_subscribed(watch, "watch")
    sent = [
        ("HRC_ROBOT_CMD", b"\x01cmd"),
        ("HRC_SKELETON", b"skel" * 100),
        ("OTHER", b"other"),
        ("HRC_SKELETONS", b"not the skeleton channel"),
        ("BIG", big),
        ("HRC_BIG", big[::-1]),
        ("XHRC_ROBOT_CMD", b"no"),
    ]
    for channel, data in sent:
        pub.publish(channel, data)
    _drain(cell, got_cell, 4)
    _drain(watch, got_watch, 3)
    cell.handle_timeout(100)  # nothing more may come
    watch.handle_timeout(100)
    assert got_cell == [sent[0], sent[1], sent[3], sent[5]]
    assert got_watch == [sent[1], sent[2], sent[4]]


JAVA_CLIENT = """
import lcm.lcm.*;
import java.util.*;
public class HubClient {
  public static void main(String[] args) throws Exception {
    LCM lc = new LCM(args[0]);
    List<String> got = Collections.synchronizedList(new ArrayList<>());
    lc.subscribe("J.*", (l, ch, ins) -> got.add(ch));
    long end = System.currentTimeMillis() + 20000;
    while (got.isEmpty() && System.currentTimeMillis() < end) {  // until subscribed
      lc.publish("JSYNC", new byte[0], 0, 0);
      Thread.sleep(50);
    }
    got.clear();
    lc.publish("NOT_J", new byte[] {1}, 0, 1);
    lc.publish("JX", new byte[] {1, 2, 3}, 0, 3);
    while (got.isEmpty() && System.currentTimeMillis() < end) Thread.sleep(10);
    Thread.sleep(200);
    System.out.println(got);
    System.exit(0);
  }
}
"""


def test_java_lcm_client_through_hub(hub, tmp_path):
    # lcm-java's TCPProvider (the client lcm-spy uses): its greeting, its subscriptions.
    src = tmp_path / "HubClient.java"
    src.write_text(JAVA_CLIENT)
    url = f"tcpq://127.0.0.1:{hub.port}"
    r = subprocess.run(
        ["java", "-cp", str(LCM_JAR), str(src), url], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[JX]"


def test_hub_listens_on_loopback_only_and_picks_a_free_port(hub, tmp_path):
    assert hub.ready == f"hrc hub: listening on 127.0.0.1:{hub.port}"
    assert listening_addresses(hub.port) == {"127.0.0.1"}
    # The same reading of /proc/net shows the Java hub on every interface, as issue 8 says.
    port = free_port()
    java = start_hub("java", port)
    try:
        assert not {ipaddr for ipaddr in listening_addresses(port)} <= {"127.0.0.1", "::1"}
    finally:
        java.terminate()
        java.wait(timeout=10)
    other = HrcHub(tmp_path, "--bind", "127.0.0.2")  # all of 127/8 is loopback
    try:
        assert listening_addresses(other.port) == {"127.0.0.2"}
    finally:
        other.kill()


@pytest.mark.parametrize("address", ["0.0.0.0", "::", "192.0.2.7", "10.1.2.3"])
def test_non_loopback_bind_refused_without_allow_remote(address):
    r = subprocess.run(
        hub_command("hrc", 0, "--bind", address), capture_output=True, text=True, timeout=30
    )
    assert r.returncode == 1
    assert r.stdout == ""  # no ready line: it never listened
    assert f"--bind {address} is not a loopback address" in r.stderr
    assert "--allow-remote" in r.stderr and "Traceback" not in r.stderr


def test_remote_addresses_known_answers():
    for loopback in ("127.0.0.1", "127.255.0.9", "::1", "localhost"):
        assert remote_addresses(loopback, allow_remote=False) == []
    assert remote_addresses("0.0.0.0", allow_remote=True) == ["0.0.0.0"]
    assert remote_addresses("10.0.0.1", allow_remote=True) == ["10.0.0.1"]
    with pytest.raises(InputError, match="192.0.2.1"):
        remote_addresses("192.0.2.1", allow_remote=False)


def test_allow_remote_binds_with_a_warning_in_a_private_network_namespace(tmp_path):
    # unshare -n: a network namespace of its own with only a loopback that is down, so the
    # wildcard bind reaches nothing beyond this test.
    h = HrcHub(tmp_path, "--bind", "0.0.0.0", "--allow-remote", prefix=("unshare", "-n"))
    try:
        assert h.ready == f"hrc hub: listening on 0.0.0.0:{h.port}"
        err = h.stop()
    finally:
        h.kill()
    assert "warning" in err and "reachable from the network" in err


def test_bad_port_and_unknown_host_say_what_to_do():
    r = subprocess.run(hub_command("hrc", 70000), capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "--port 70000" in r.stderr
    r = subprocess.run(
        hub_command("hrc", 0, "--bind", "no-such-host.invalid"),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 1 and "give an IP address" in r.stderr


def test_clients_killed_mid_message_and_garbage_leave_the_hub_serving(hub):
    url = f"tcpq://127.0.0.1:{hub.port}"
    watch = lcm.LCM(url)
    got = []
    watch.subscribe(".*", lambda c, d: got.append((c, d)))
    _wait_subscribed(watch, "watch")

    # A raw client announces 1 MB, sends 300 kB and is reset (SO_LINGER 0).
    raw = RawClient(hub.port)
    raw.sock.sendall(struct.pack(">II", 1, 3) + b"BIG" + struct.pack(">I", 1 << 20))
    raw.sock.sendall(bytes(300_000))
    raw.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    raw.close()
    # A liblcm publisher of 1 MB messages (every 5 ms) SIGKILLed while it sends.
    code = (
        "import lcm, time\n"
        f"lc = lcm.LCM('{url}'); data = bytes(1 << 20)\n"
        "print('up', flush=True)\n"
        "while True: lc.publish('BIG', data); time.sleep(0.005)\n"
    )
    killed = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert killed.stdout.readline() == "up\n"
    _drain(watch, got, 11)  # our ping and 10 of its messages
    killed.kill()
    killed.wait()
    killed.stdout.close()
    while watch.handle_timeout(300) > 0:  # what the hub had queued for us
        pass
    # Protocol breakers: an HTTP request, a message over LCM's size limit, an unknown type.
    http = RawClient(hub.port, greet=False)
    http.sock.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
    huge = RawClient(hub.port)
    huge.sock.sendall(struct.pack(">II", 1, 1) + b"X" + struct.pack(">I", (1 << 28) + 1))
    odd = RawClient(hub.port)
    odd.sock.sendall(struct.pack(">II", 7, 0))
    for c in (http, huge, odd):
        assert c.closed_by_peer()
        c.close()

    pub = lcm.LCM(url)
    pub.publish("AFTER", b"still here")
    deadline = time.monotonic() + 10
    while ("AFTER", b"still here") not in got:
        assert time.monotonic() < deadline, "the hub stopped relaying"
        watch.handle_timeout(50)
    bigs = [d for c, d in got if c == "BIG"]
    assert len(bigs) >= 10 and all(d == bytes(1 << 20) for d in bigs)  # only whole messages
    del pub, watch
    err = hub.stop()
    assert "3 connections refused" in err
    assert "is not LCM's tcpq greeting" in err and "unknown message type 7" in err
    assert "Traceback" not in err


def test_a_client_that_stops_reading_loses_messages_not_the_others(hub):
    url = f"tcpq://127.0.0.1:{hub.port}"
    stuck = RawClient(hub.port)
    stuck.subscribe("BIG")
    stuck.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    watch, pub = lcm.LCM(url), lcm.LCM(url)
    got = []
    watch.subscribe("BIG", lambda c, d: got.append(d))
    _wait_subscribed(watch, "watch")
    n, data = 100, bytes(1 << 20)
    for _ in range(n):
        pub.publish("BIG", data)
        watch.handle_timeout(1)
    _drain(watch, got, n)
    assert len(got) == n
    stuck.close()
    del watch, pub
    err = hub.stop()
    assert "not reading; dropping messages to it" in err
    dropped = int(err.split(" dropped for slow clients")[0].rsplit(" ", 1)[1])
    assert 0 < dropped < n  # 64 MiB queued for it first


def test_many_clients_each_get_one_copy_and_leave(hub):
    clients = [RawClient(hub.port) for _ in range(60)]
    for i, c in enumerate(clients):
        c.subscribe("HRC_ROBOT_CMD|ALL" if i % 2 else f"C{i}|ALL|C{i}")
        c.subscribe(f"SYNC{i}")
    for i, c in enumerate(clients):
        c.publish(f"SYNC{i}", b"")  # one stream is handled in order: subscribed before this
        assert c.receive() == (f"SYNC{i}", b"")
    clients[0].publish("ALL", b"a")
    clients[1].publish("HRC_ROBOT_CMD", b"b")
    clients[2].publish("C4", b"c")
    clients[2].publish("ALL", b"end")
    for i, c in enumerate(clients):
        want = [("ALL", b"a")] + [("HRC_ROBOT_CMD", b"b")] * (i % 2) + [("C4", b"c")] * (i == 4)
        assert [c.receive() for _ in range(len(want) + 1)] == [*want, ("ALL", b"end")], i
    for c in clients[::2]:
        c.close()
    clients[1].publish("ALL", b"after")
    for c in clients[1::2]:
        assert c.receive() == ("ALL", b"after")
        c.close()
    err = hub.stop()
    assert "(0 clients)" in err.splitlines()[-2]  # the last one's disconnect
    assert "hrc hub: stopped; 60 clients, " in err


def test_bad_regex_is_ignored_and_the_client_served(hub):
    c = RawClient(hub.port)
    c.subscribe("(")
    c.subscribe("OK")
    c.publish("(", b"no")
    c.publish("OK", b"yes")
    assert c.receive() == ("OK", b"yes")
    c.close()
    err = hub.stop()
    assert "subscription '(' ignored" in err and "0 connections refused" in err


def test_ctrl_c_stops_cleanly_and_counts(hub):
    url = f"tcpq://127.0.0.1:{hub.port}"
    a, b = lcm.LCM(url), lcm.LCM(url)
    got = []
    b.subscribe("HRC_.*", lambda c, d: got.append(c))
    _wait_subscribed(b, "b")
    for _ in range(5):
        a.publish("HRC_X", bytes(10))
    a.publish("NOBODY", bytes(10))
    _drain(b, got, 5)
    assert got == ["HRC_X"] * 5
    err = hub.stop()  # while both clients are still connected
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    # 2 clients; in: 1 ping + 6 (frames of 4+4+len(channel)+4+len(data) bytes); out: ping + 5
    ping, x, nobody = 4 * 3 + len("PING_b"), 4 * 3 + 5 + 10, 4 * 3 + 6 + 10
    summary = err.strip().splitlines()[-1]
    assert summary.startswith(
        f"hrc hub: stopped; 2 clients, 7 messages in ({ping + 5 * x + nobody} bytes), "
        f"6 out ({ping + 5 * x} bytes), 0 dropped for slow clients, 0 connections refused"
    )
