"""``hrc hub``: an LCM TCP hub that listens on one address, loopback unless told otherwise.

It speaks the tcpq protocol of liblcm's ``tcpq://HOST:PORT`` provider (lcm/lcm_tcpq.c) and of
lcm-java's hub (lcm-java/lcm/lcm/TCPService.java, constants in TCPProvider.java), so liblcm,
lcm-java and lcm-python clients, lcm-logger and lcm-spy connect to it unchanged. Unlike
TCPService, which binds every interface, it refuses a non-loopback address unless
``--allow-remote`` is given: LCM has no authentication, so whoever reaches the port can
publish ``HRC_ROBOT_CMD``. See docs/hub.md.
"""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import re
import signal
import socket
import struct
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from hrc_cpp import InputError

# The protocol, all words unsigned 32-bit big-endian (htonl in lcm_tcpq.c, writeInt in Java).
MAGIC_SERVER = 0x287617FA  # first word the hub sends
MAGIC_CLIENT = 0x287617FB  # first word a client sends
PROTOCOL_VERSION = 0x0100  # second word of either greeting
PUBLISH, SUBSCRIBE, UNSUBSCRIBE = 1, 2, 3
GREETING = struct.pack(">II", MAGIC_SERVER, PROTOCOL_VERSION)

MAX_MESSAGE_BYTES = 1 << 28  # LCM_MAX_MESSAGE_SIZE, lcm/lcm.h
MAX_NAME_BYTES = 4096  # a channel or a subscription regex; LCM's channel limit is 63 bytes
READ_BYTES = 256 << 10  # the read buffer; a frame of more than half of it gets its own
FIRST_FRAME_BYTES = 16 << 20  # a big frame's buffer at first, grown as its bytes arrive
MAX_QUEUED_BYTES = 64 << 20  # a client this far behind loses messages instead of stalling all
MAX_CHANNELS_COUNTED = 1000  # distinct channel names tallied for the exit line


def _text(raw: bytes) -> str:
    return raw.decode("utf-8", "surrogateescape")


@dataclass
class HubStats:
    """What the hub did, for the line it prints on exit."""

    clients: int = 0  # connections accepted
    refused: int = 0  # connections closed for breaking the protocol
    messages: int = 0  # PUBLISH frames received
    deliveries: int = 0  # PUBLISH frames sent to subscribers
    bytes_in: int = 0
    bytes_out: int = 0
    dropped: int = 0  # frames not sent to a client whose queue was full
    channels: Counter[str] = field(default_factory=Counter)

    def summary(self) -> str:
        top = ", ".join(f"{c} {n}" for c, n in self.channels.most_common(8))
        return (
            f"{self.clients} clients, {self.messages} messages in ({self.bytes_in} bytes), "
            f"{self.deliveries} out ({self.bytes_out} bytes), {self.dropped} dropped for slow "
            f"clients, {self.refused} connections refused" + (f"; {top}" if top else "")
        )


class ClientConnection(asyncio.BufferedProtocol):
    """One client: reads its frames, relays its publishes, sends it what it subscribed to.

    Frames are read into a fixed buffer; a PUBLISH frame too big for it is read straight
    into a buffer of its own, which is what the subscribers are sent (no copy per client).
    """

    def __init__(self, hub: Hub) -> None:
        self._hub = hub
        self._buf = bytearray(READ_BYTES)
        self._len = 0  # bytes of _buf received and not yet parsed
        self._frame: bytearray | None = None  # a big PUBLISH frame being received
        self._frame_got = 0
        self._frame_size = 0
        self._channel = ""  # of that frame
        self._greeted = False
        self._patterns: list[tuple[str, re.Pattern[str]]] = []
        self._wants: dict[str, bool] = {}  # channel -> matches a subscription, until they change
        self._dropping = False
        self.transport: asyncio.Transport | None = None
        self.peer = "?"

    # asyncio.BufferedProtocol
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        self._sock = transport.get_extra_info("socket")
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        transport.write(GREETING)  # TCPService greets at once, before the client's greeting
        self._hub.joined(self)

    def connection_lost(self, exc: Exception | None) -> None:
        self._hub.left(self)  # a half-received frame is simply forgotten

    def get_buffer(self, sizehint: int) -> memoryview:
        if self._frame is None:
            return memoryview(self._buf)[self._len :]
        if self._frame_got == len(self._frame):  # grown as it arrives, not as announced
            self._frame.extend(bytes(min(len(self._frame), self._frame_size - self._frame_got)))
        return memoryview(self._frame)[self._frame_got :]

    def buffer_updated(self, nbytes: int) -> None:
        if self._frame is None:
            self._quick_ack()
            self._len += nbytes
            self._parse()
            return
        self._frame_got += nbytes  # within a big frame, the ACKs of a full stream are prompt
        if self._frame_got == self._frame_size:
            self._quick_ack()
            frame, self._frame = self._frame, None
            self._hub.relay(self._channel, frame)

    def _quick_ack(self) -> None:
        # LCM's clients do not set TCP_NODELAY: an ACK held back 40 ms by delayed ACK would
        # stall their next small write behind Nagle's algorithm (README, lockstep tick).
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)

    # frames
    def _parse(self) -> None:
        buf, pos, end_of_data = self._buf, 0, self._len
        while self.open:
            left = end_of_data - pos
            if not self._greeted:
                if left < 8:
                    break
                magic, _version = struct.unpack_from(">II", buf, pos)
                if magic != MAGIC_CLIENT:
                    return self._refuse(f"first word 0x{magic:08x} is not LCM's tcpq greeting")
                self._greeted, pos = True, pos + 8
                continue
            if left < 8:
                break
            kind, name_len = struct.unpack_from(">II", buf, pos)
            if kind not in (PUBLISH, SUBSCRIBE, UNSUBSCRIBE):
                return self._refuse(f"unknown message type {kind}")
            if name_len > MAX_NAME_BYTES:
                return self._refuse(f"a channel of {name_len} bytes (at most {MAX_NAME_BYTES})")
            name_end = pos + 8 + name_len
            if kind != PUBLISH:
                if end_of_data < name_end:
                    break
                self._subscription(kind, _text(bytes(buf[pos + 8 : name_end])))
                pos = name_end
                continue
            if end_of_data < name_end + 4:
                break
            (size,) = struct.unpack_from(">I", buf, name_end)
            if size > MAX_MESSAGE_BYTES:
                return self._refuse(f"a message of {size} bytes (at most {MAX_MESSAGE_BYTES})")
            end = name_end + 4 + size
            channel = _text(bytes(buf[pos + 8 : name_end]))
            if end <= end_of_data:  # a client's PUBLISH frame is the frame the hub sends on
                self._hub.relay(channel, bytes(buf[pos:end]))
                pos = end
                continue
            if end - pos > len(buf) // 2:  # read the rest of it into a buffer of its own
                self._frame_size, self._channel = end - pos, channel
                self._frame = bytearray(min(self._frame_size, FIRST_FRAME_BYTES))
                self._frame_got = end_of_data - pos
                self._frame[: self._frame_got] = buf[pos:end_of_data]
                pos = end_of_data
            break
        if pos:  # keep the start of the next frame, which fits in _buf
            buf[: end_of_data - pos] = buf[pos:end_of_data]
            self._len = end_of_data - pos

    def _subscription(self, kind: int, regex: str) -> None:
        if kind == SUBSCRIBE:
            try:
                # TCPService matches with Pattern.matcher(channel).matches(): the whole name.
                self._patterns.append((regex, re.compile(regex)))
            except re.error as e:
                self._hub.log(f"{self.peer}: subscription {regex!r} ignored: {e}")
        else:  # the first subscription with this very regex goes, as in TCPService
            for i, (r, _) in enumerate(self._patterns):
                if r == regex:
                    del self._patterns[i]
                    break
        self._wants.clear()

    def _refuse(self, why: str) -> None:
        self._hub.stats.refused += 1
        self._hub.log(f"{self.peer}: {why}; connection closed")
        assert self.transport is not None
        self.transport.abort()

    def wants(self, channel: str) -> bool:
        """Whether a subscription of this client matches all of ``channel``."""
        hit = self._wants.get(channel)
        if hit is None:
            hit = any(p.fullmatch(channel) for _, p in self._patterns)
            if len(self._wants) >= MAX_CHANNELS_COUNTED:
                self._wants.clear()
            self._wants[channel] = hit
        return hit

    @property
    def open(self) -> bool:
        return self.transport is not None and not self.transport.is_closing()

    def send(self, frame: bytes | bytearray) -> bool:
        """Queue ``frame``; False (and the frame dropped) while the client is too far behind."""
        t = self.transport
        assert t is not None
        if t.get_write_buffer_size() + len(frame) > MAX_QUEUED_BYTES:
            if not self._dropping:
                self._hub.log(f"{self.peer}: not reading; dropping messages to it")
            self._dropping = True
            return False
        self._dropping = False
        t.write(frame)
        return True


class Hub:
    """The relay: every PUBLISH goes, once, to every client with a matching subscription,
    the publisher included (as TCPService does)."""

    def __init__(self, log: Callable[[str], None] | None = None) -> None:
        self.clients: set[ClientConnection] = set()
        self.stats = HubStats()
        self._log = log or (lambda line: print(f"hrc hub: {line}", file=sys.stderr, flush=True))

    def log(self, line: str) -> None:
        self._log(line)

    def joined(self, c: ClientConnection) -> None:
        self.clients.add(c)
        self.stats.clients += 1
        self.log(f"{c.peer} connected ({len(self.clients)} clients)")

    def left(self, c: ClientConnection) -> None:
        self.clients.discard(c)
        self.log(f"{c.peer} disconnected ({len(self.clients)} clients)")

    def relay(self, channel: str, frame: bytes | bytearray) -> None:
        s = self.stats
        s.messages += 1
        s.bytes_in += len(frame)
        if channel in s.channels or len(s.channels) < MAX_CHANNELS_COUNTED:
            s.channels[channel] += 1
        for c in tuple(self.clients):
            if c.open and c.wants(channel):
                if c.send(frame):
                    s.deliveries += 1
                    s.bytes_out += len(frame)
                else:
                    s.dropped += 1


def remote_addresses(address: str, allow_remote: bool) -> list[str]:
    """The addresses ``address`` resolves to that are not loopback; an InputError if there
    are any and ``allow_remote`` is false."""
    try:
        infos = socket.getaddrinfo(address, None, type=socket.SOCK_STREAM)
    except socket.gaierror as e:
        raise InputError(f"--bind {address}: {e.strerror}; give an IP address") from e
    ips = sorted({str(i[4][0]) for i in infos})
    remote = [ip for ip in ips if not ipaddress.ip_address(ip.split("%")[0]).is_loopback]
    if remote and not allow_remote:
        raise InputError(
            f"--bind {address} is not a loopback address ({', '.join(remote)}): anyone who "
            "can reach it could publish HRC_ROBOT_CMD (LCM has no authentication); bind "
            "127.0.0.1, or give --allow-remote on an isolated robot network"
        )
    return remote


def _where(sock: socket.socket) -> str:
    host, port = sock.getsockname()[:2]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


async def serve(
    bind: str,
    port: int,
    ready: Callable[[list[str]], None] | None = None,
    stop: asyncio.Event | None = None,
) -> Hub:
    """Run a hub on ``bind``:``port`` until ``stop`` is set (or SIGINT/SIGTERM arrive);
    ``ready(addresses)`` is called once it listens. Returns the hub, for its stats."""
    loop = asyncio.get_running_loop()
    hub = Hub()
    stop = stop or asyncio.Event()
    server = await loop.create_server(lambda: ClientConnection(hub), bind, port)
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        if ready:
            ready([_where(s) for s in server.sockets])
        await stop.wait()
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
        server.close()
        for c in tuple(hub.clients):
            if c.transport:
                c.transport.abort()
        await asyncio.sleep(0)  # their connection_lost runs
        await server.wait_closed()
    return hub


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hrc hub`` to the ``hrc`` parser."""
    p = sub.add_parser(
        "hub",
        help="an LCM TCP hub (tcpq://) that listens on loopback only",
        description="Relay LCM messages between tcpq:// clients, as LCM's Java TCPService "
        "does, but listening on one address (127.0.0.1 by default). Prints 'hrc hub: "
        "listening on ADDR:PORT' once ready and its counts when stopped (Ctrl-C).",
    )
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS", help="address to listen on")
    p.add_argument(
        "--port", type=int, default=7700, help="TCP port; 0 picks a free one and prints it"
    )
    p.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow a non-loopback --bind: anyone who reaches it can command the robot",
    )
    p.set_defaults(func=cmd_hub)


def cmd_hub(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise InputError(f"--port {args.port}: give 0 (any free port) to 65535")
    remote = remote_addresses(args.bind, args.allow_remote)

    def ready(addresses: list[str]) -> None:
        for a in addresses:
            print(f"hrc hub: listening on {a}", flush=True)
        if remote:
            print(
                f"hrc hub: warning: {', '.join(addresses)} is reachable from the network; "
                "LCM has no authentication, so anyone who reaches it can publish HRC_ROBOT_CMD",
                file=sys.stderr,
                flush=True,
            )

    hub = asyncio.run(serve(args.bind, args.port, ready))
    print(f"hrc hub: stopped; {hub.stats.summary()}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":  # python -m hrc_cpp.runs.hub ARGS is hrc hub ARGS
    from hrc_cpp.cli.main import main  # Lazy: hrc_cpp.cli.main imports this module.

    sys.exit(main(["hub", *sys.argv[1:]]))
