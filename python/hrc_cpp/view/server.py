"""A meshcat server on the loopback interface, and screenshots of it by headless Chromium."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

from hrc_cpp import InputError
from hrc_cpp.view._meshcat import meshcat

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Window(meshcat.visualizer.ViewerWindow):
    """meshcat's window on a server we started: one ZMQ socket (meshcat's own opens two and
    leaves the first unclosed), no printing."""

    def __init__(self, zmq_url: str, web_url: str) -> None:
        self.server_proc = None
        self.zmq_url, self.web_url = zmq_url, web_url
        self.connect_zmq()


class Viewer:
    """meshcat's ZMQ + web server as a child process, bound to 127.0.0.1 only, and a
    Visualizer connected to it. Use as a context manager, or call close().

    Attributes
    ----------
    vis : meshcat.Visualizer
    url : str
        The page to open in a browser (http://127.0.0.1:PORT/static/).
    """

    def __init__(self) -> None:
        # meshcat's web server listens on 127.0.0.1 by default; the ZMQ socket is given here.
        self._proc, zmq_url, web_url = meshcat.servers.zmqserver.start_zmq_server_as_subprocess(
            zmq_url=f"tcp://127.0.0.1:{_free_port()}"
        )
        if not web_url.startswith("http://127.0.0.1:"):
            self.close()
            raise RuntimeError(f"meshcat served on {web_url}, not on the loopback interface")
        self.url = web_url
        self.vis = meshcat.Visualizer(window=_Window(zmq_url, web_url))

    def close(self) -> None:
        if hasattr(self, "vis"):
            self.vis.window.zmq_socket.close(linger=0)
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        for pipe in (self._proc.stdout, self._proc.stderr):
            if pipe is not None:
                pipe.close()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def chromium() -> str:
    """Path of a Chromium executable (Debian package chromium)."""
    for name in CHROMIUM_NAMES:
        p = shutil.which(name)
        if p:
            return p
    raise InputError("no chromium found: apt-get install chromium (scripts/setup.sh installs it)")


def _headless(url: str, args: list[str], wait_ms: int, timeout_s: float) -> str:
    """Run headless Chromium (software WebGL) on ``url`` with ``args``; returns stdout."""
    with tempfile.TemporaryDirectory(prefix="hrc-chromium-") as profile:
        cmd = [
            chromium(),
            "--headless",
            "--no-sandbox",  # needed as root; the page is our own, on loopback
            "--disable-gpu-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            f"--virtual-time-budget={wait_ms}",
            *args,
            url,
        ]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if r.returncode != 0:
        raise RuntimeError(f"chromium on {url} failed ({r.returncode}): {r.stderr[-800:]}")
    return r.stdout


def screenshot(
    url: str,
    png: str | os.PathLike,
    size: tuple[int, int] = (1280, 800),
    wait_ms: int = 6000,
    timeout_s: float = 120.0,
) -> Path:
    """Render ``url`` in headless Chromium and write a PNG.

    ``wait_ms`` is Chromium's virtual-time budget: how long the page may load and draw.
    """
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    _headless(
        url, [f"--window-size={size[0]},{size[1]}", f"--screenshot={png}"], wait_ms, timeout_s
    )
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot of {url} to {png}")
    return png


def page_dom(url: str, wait_ms: int = 3000, timeout_s: float = 120.0) -> str:
    """The page's DOM after ``wait_ms`` in headless Chromium (e.g. to find its controls)."""
    return _headless(url, ["--dump-dom"], wait_ms, timeout_s)
