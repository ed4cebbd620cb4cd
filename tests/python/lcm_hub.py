"""Loopback helpers for tests that start a TCP hub for ``tcpq://127.0.0.1:PORT``: LCM's own
(``java -cp /usr/share/java/lcm.jar lcm.lcm.TCPService PORT``) or ours (``hrc hub``)."""

from __future__ import annotations

import select
import socket
import subprocess
import sys
import time
from pathlib import Path

LCM_JAR = Path("/usr/share/java/lcm.jar")
HUBS = ("java", "hrc")  # start_hub's kinds


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_port(port: int, timeout_s: float = 10.0) -> None:
    """Waits until something listens on 127.0.0.1:``port``; TimeoutError after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise TimeoutError(f"LCM TCP hub did not listen on {port}")


def hub_command(kind: str | list[str], port: int, *extra: str) -> list[str]:
    """The command line of a hub of ``kind`` ("java" or "hrc", or the command of a hub that
    takes ``--port`` and prints hrc hub's ready line) on ``port``."""
    if isinstance(kind, list):
        return [*kind, "--port", str(port), *extra]
    if kind == "java":
        return ["java", "-cp", str(LCM_JAR), "lcm.lcm.TCPService", str(port)]
    if kind == "hrc":
        return [sys.executable, "-m", "hrc_cpp.runs.hub", "--port", str(port), *extra]
    raise ValueError(f"hub kind {kind!r}: give one of {HUBS}")


def read_ready_line(proc: subprocess.Popen, timeout_s: float = 10.0) -> str:
    """The first stdout line of ``hrc hub`` ("hrc hub: listening on ADDR:PORT")."""
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    if not ready:
        raise TimeoutError(f"hrc hub printed no ready line in {timeout_s} s")
    line = proc.stdout.readline()
    if not line.startswith("hrc hub: listening on "):
        raise RuntimeError(f"hrc hub did not start: {line!r} (exit {proc.poll()})")
    return line.strip()


def start_hub(kind: str | list[str], port: int, stderr=subprocess.DEVNULL) -> subprocess.Popen:
    """Starts a hub of ``kind`` on 127.0.0.1:``port`` and returns once it listens. ``stderr``
    takes a file for ``hrc hub``'s log (a pipe nobody reads would stall it)."""
    if kind == "java":
        proc = subprocess.Popen(
            hub_command(kind, port), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        wait_port(port)
        return proc
    proc = subprocess.Popen(
        hub_command(kind, port), stdout=subprocess.PIPE, stderr=stderr, text=True
    )
    try:
        read_ready_line(proc)
    finally:
        proc.stdout.close()  # the hub prints nothing more there
    return proc
