"""A meshcat server on the loopback interface, and screenshots of it by headless Chromium."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import hrc_cpp
from hrc_cpp import InputError
from hrc_cpp.view._meshcat import meshcat
from hrc_cpp.view._meshcat_server import DEFAULT_PORT as DEFAULT_PORT  # the first web port

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")


class _Window(meshcat.visualizer.ViewerWindow):
    """meshcat's window on a server we started: one ZMQ socket (meshcat's own opens two and
    leaves the first unclosed), no printing."""

    def __init__(self, zmq_url: str, web_url: str) -> None:
        self.server_proc = None
        self.zmq_url, self.web_url = zmq_url, web_url
        self.connect_zmq()


def _server_env() -> dict[str, str]:
    """The environment of the server child: this hrc_cpp first on its path, wherever it was
    imported from (an installed package, a work tree on PYTHONPATH)."""
    env = dict(os.environ)
    root = str(Path(hrc_cpp.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


class Viewer:
    """meshcat's ZMQ + web server as a child process, every socket of it on 127.0.0.1 only
    (:mod:`hrc_cpp.view._meshcat_server`), and a Visualizer connected to it. Use as a
    context manager, or call close().

    The server ends when :meth:`close` closes the pipe to its stdin, or when this process
    ends in any way (even by SIGKILL), so it never outlives the view holding its port.

    Attributes
    ----------
    vis : meshcat.Visualizer
    url : str
        The page to open in a browser (http://127.0.0.1:PORT/static/): PORT is
        ``DEFAULT_PORT`` (7000), or the next free one above it when that is taken.
    port : int
        PORT of ``url``.
    """

    def __init__(self) -> None:
        self._proc = subprocess.Popen(
            # -P: not the working directory first on the path (a source tree's hrc_cpp
            # has no built _core)
            [sys.executable, "-P", "-m", "hrc_cpp.view._meshcat_server"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=_server_env(),
            start_new_session=True,  # a Ctrl-C in the terminal is ours to handle, not its
        )
        try:
            zmq_url, web_url = self._read_urls()
            m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/static/", web_url)
            if m is None:
                raise RuntimeError(f"meshcat served on {web_url}, not on the loopback interface")
            self.url, self.port = web_url, int(m[1])
            self.vis = meshcat.Visualizer(window=_Window(zmq_url, web_url))
        except BaseException:
            self.close()
            raise

    def _read_urls(self) -> tuple[str, str]:
        urls: dict[str, str] = {}
        assert self._proc.stdout is not None
        while len(urls) < 2:
            line = self._proc.stdout.readline()
            if not line:  # end of file: the server did not start
                assert self._proc.stderr is not None
                err = self._proc.stderr.read().decode(errors="replace").strip()
                raise RuntimeError(
                    f"the meshcat server exited before serving (exit {self._proc.wait()}): "
                    f"{err[-800:]}"
                )
            key, _, value = line.decode(errors="replace").strip().partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        return urls["zmq_url"], urls["web_url"]

    def close(self) -> None:
        """Stop the server and wait for it: its ports are free when this returns."""
        if hasattr(self, "vis"):
            self.vis.window.zmq_socket.close(linger=0)
        if self._proc.stdin is not None:
            self._proc.stdin.close()  # end of file: the server stops
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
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
