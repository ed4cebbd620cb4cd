"""The cell in the 3D view live from the LCM bus: handlers keep the latest message of each
channel, the loop draws what changed at most ``max_rate_hz`` times a second."""

from __future__ import annotations

import time
from typing import Any

import lcm

from hrc_cpp import InputError
from hrc_cpp.analysis import logs
from hrc_cpp.view.scene import CellScene

CHANNELS = (
    logs.SKELETON,
    logs.ROBOT_STATE,
    logs.ACCESS,
    logs.CELL,
    logs.DECISION,
    logs.TASK_ESTIMATE,
)


class LiveView:
    """Subscribes to the cell's channels and draws them into a built scene.

    Parameters
    ----------
    vis : meshcat.Visualizer
    scene : CellScene
    lcm_url : str
        e.g. ``tcpq://127.0.0.1:7700`` or ``udpm://239.255.76.67:7667?ttl=0``.
    """

    def __init__(self, vis, scene: CellScene, lcm_url: str):
        try:
            self._lc = lcm.LCM(lcm_url)
        except Exception as e:  # lcm raises a bare RuntimeError for a bad URL
            raise InputError(f"cannot open LCM URL {lcm_url!r}: {e}") from e
        self.vis, self.scene = vis, scene
        self._types = logs.message_types()
        self._latest: dict[str, Any] = {}
        self._changed: set[str] = set()
        self.accessed: set[int] = set()
        self.decision: Any = None  # the latest selection_decision_t
        self.received = dict.fromkeys(CHANNELS, 0)
        self.decode_errors = 0
        for c in CHANNELS:
            self._lc.subscribe(c, self._on_message)
        scene.build(vis)

    def _on_message(self, channel: str, data: bytes) -> None:
        try:
            m = logs.decode(data, channel, self._types)
        except InputError:
            self.decode_errors += 1
            return
        self.received[channel] += 1
        if channel == logs.ACCESS:  # events, not states: keep the set they describe
            if m.kind == 1:
                self.accessed.add(m.skt)
            elif m.kind == 2:
                self.accessed.discard(m.skt)
        self._latest[channel] = m
        self._changed.add(channel)

    def draw(self) -> None:
        """Draw what changed since the last draw."""
        changed, self._changed = self._changed, set()
        latest = self._latest
        if logs.ROBOT_STATE in changed:
            r = latest[logs.ROBOT_STATE]
            self.scene.show_robot(self.vis, r.q, r.task, r.holding)
        if logs.SKELETON in changed:
            s = latest[logs.SKELETON]
            self.scene.show_skeleton(self.vis, s.position, s.confidence)
        if changed & {logs.ACCESS, logs.TASK_ESTIMATE}:
            e = latest.get(logs.TASK_ESTIMATE)
            self.scene.show_access(
                self.vis, self.accessed, e.estimated_next_skt if e is not None else -1
            )
        if logs.CELL in changed:
            self.scene.show_cell(self.vis, latest[logs.CELL])
        if logs.DECISION in changed:
            self.decision = latest[logs.DECISION]
            if logs.ROBOT_STATE not in latest:  # no arm on the bus: show what was chosen
                self.scene.show_task(self.vis, self.decision.task)

    def run(self, duration_s: float | None = None, max_rate_hz: float = 30.0) -> None:
        """Handle messages and draw until ``duration_s`` has passed (forever if None)."""
        end = None if duration_s is None else time.monotonic() + duration_s
        period = 1.0 / max_rate_hz
        next_draw = time.monotonic()
        while end is None or time.monotonic() < end:
            self._lc.handle_timeout(max(1, round(1e3 * period)))
            if self._changed and time.monotonic() >= next_draw:
                self.draw()
                next_draw = time.monotonic() + period
