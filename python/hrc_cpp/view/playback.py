"""A recorded task in the 3D view: the log sampled at a fixed frame rate into a meshcat
Animation, played with the time slider of meshcat's "Animations" panel."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from hrc_cpp import InputError
from hrc_cpp._repr import short_repr
from hrc_cpp.analysis import logs, timeline
from hrc_cpp.view._meshcat import meshcat
from hrc_cpp.view.scene import CellScene

Animation: Any = meshcat.animation.Animation


@dataclass
class Replay:
    """What was put into the view."""

    __repr__ = short_repr

    frames: int
    fps: float
    duration_s: float  # message time from the log's first to its last message [s]
    shown_at_s: float  # the state drawn before the animation is played [s]
    animation: Any  # the meshcat Animation sent (keyframes equal to both neighbours
    # dropped); None when only the state at shown_at_s was drawn


class _Latest:
    """The latest message on a channel at or before a message time."""

    def __init__(self, log: logs.Log, channel: str):
        c = log.channels.get(channel)
        self.messages = c.messages if c else []
        self.t = timeline.message_utime(c) if c else np.zeros(0, dtype=np.int64)

    def at(self, utime: int):
        i = int(np.searchsorted(self.t, utime, side="right")) - 1
        return self.messages[i] if i >= 0 else None


def _compact(anim: Any) -> None:
    """Drop keyframes equal to both neighbours (exact for step and linear tracks)."""
    for clip in anim.clips.values():
        for track in clip.tracks.values():
            f, v = track.frames, track.values
            keep = [0] + [i for i in range(1, len(v) - 1) if not (v[i] == v[i - 1] == v[i + 1])]
            if len(v) > 1:
                keep.append(len(v) - 1)
            track.frames = [f[i] for i in keep]
            track.values = [v[i] for i in keep]


class _State:
    def __init__(self, log: logs.Log):
        self.robot = _Latest(log, logs.ROBOT_STATE)
        self.skeleton = _Latest(log, logs.SKELETON)
        self.cell = _Latest(log, logs.CELL)
        self.estimate = _Latest(log, logs.TASK_ESTIMATE)
        self.intervals = timeline.access_intervals(log)
        self.end = timeline.time_span(log)[1]  # accesses still open close here

    def draw(self, scene: CellScene, target, utime: int) -> None:
        r = self.robot.at(utime)
        if r is not None:
            scene.show_robot(target, r.q, r.task, r.holding)
        s = self.skeleton.at(utime)
        if s is not None:
            scene.show_skeleton(target, s.position, s.confidence)
        e = self.estimate.at(utime)
        accessed = {k for k, a, b in self.intervals if a <= utime and (utime < b or b == self.end)}
        scene.show_access(target, accessed, e.estimated_next_skt if e is not None else -1)
        c = self.cell.at(utime)
        if c is not None:
            scene.show_cell(target, c)


def replay(
    vis,
    scene: CellScene,
    log: logs.Log | str | os.PathLike,
    fps: float = 10.0,
    at_s: float | None = None,
    animate: bool = True,
) -> Replay:
    """Build the scene and load the log into it as an animation (not playing).

    Parameters
    ----------
    vis : meshcat.Visualizer
    scene : CellScene
    log : Log or path-like
    fps : float
        Frames per second of message time sampled into the animation.
    at_s : float, optional
        Message time [s from the first message] whose state is drawn until the animation
        is played or scrubbed; the start by default.
    animate : bool
        Send the animation; without it only the state at ``at_s`` is drawn (for a
        screenshot: a long log's animation takes the browser longer to load than a
        headless screenshot waits).
    """
    if fps <= 0:
        raise InputError(f"fps must be positive, got {fps}")
    if not isinstance(log, logs.Log):
        log = logs.read(log)
    t0, t1 = timeline.time_span(log)
    if not (log.messages(logs.ROBOT_STATE) or log.messages(logs.SKELETON)):
        raise InputError(f"{log.path}: no {logs.ROBOT_STATE} or {logs.SKELETON} messages to replay")
    duration = (t1 - t0) * 1e-6
    at = 0.0 if at_s is None else float(at_s)
    if not 0.0 <= at <= duration:
        raise InputError(f"--at {at} s is outside the log's 0 to {duration:.3f} s")
    state = _State(log)
    scene.build(vis)
    n = int(np.floor(duration * fps)) + 1
    anim = Animation(default_framerate=fps) if animate else None
    if anim is not None:
        for i in range(n):
            with anim.at_frame(vis, i) as frame:
                state.draw(scene, frame, t0 + round(i / fps * 1e6))
    state.draw(scene, vis, t0 + round(at * 1e6))
    if anim is not None:
        _compact(anim)
        vis.set_animation(anim, play=False)
    return Replay(n, fps, duration, at, anim)
