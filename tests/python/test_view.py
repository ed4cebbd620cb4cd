"""The 3D view: arm poses against the runtime's own tool pose, replay tracks against the log,
and what a real headless Chromium draws from meshcat's page, replayed and live over tcpq."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import threading
import time
from pathlib import Path

import lcm
import numpy as np
import pytest
from hrc_cpp import InputError, msg
from hrc_cpp._core import robot, runtime
from hrc_cpp.analysis import logs
from hrc_cpp.bundle.model import CellModel, SktParams
from hrc_cpp.cli import main as cli
from hrc_cpp.view import CellScene, LiveView, Viewer, replay, screenshot
from hrc_cpp.view import scene as sc
from hrc_cpp.view.server import page_dom
from lcm_hub import free_port, wait_port
from matplotlib.colors import rgb_to_hsv
from matplotlib.image import imread

LCM_JAR = Path("/usr/share/java/lcm.jar")
STATIONS = ("WS1", "WS2", "WS3", "WS4")


def station_cell_model(path: Path, sd: float = 0.05, radius: float = 3.0) -> Path:
    """A bundle with one SKT per work station at the default cell layout."""
    k, c = 4, 2
    counts = np.array(
        [
            [
                [[0 if n in (cur, prev) else 1 for n in range(k)] for _ in range(c)]
                for cur in range(k)
            ]
            for prev in range(k + 1)
        ],
        dtype=float,
    )
    stations = robot.cell_layout()["stations"]
    CellModel(
        skts=[
            SktParams(np.array(stations[i]), np.eye(3) * sd**2, radius, name, 0.25)
            for i, name in enumerate(STATIONS)
        ],
        tracker={"hysteresis": 0.15, "min_dwell_s": 0.2, "max_gap_s": 0.5},
        work_time_edges=[[1.0], [5.0], [0.8], [0.8]],
        work_time_hmm=[None] * 4,
        markov_counts=counts,
    ).save(path)
    return path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 20 s embedded run of the rule-based cell (sim time) and its model."""
    d = tmp_path_factory.mktemp("view")
    model = station_cell_model(d / "model")
    cfg = runtime.RunConfig()
    cfg.mode, cfg.model_dir, cfg.seed, cfg.duration_s = "rule_based", str(model), 5, 20.0
    cfg.stop_when_finished = False
    cfg.profile = {"base": "average", "name": "average"}
    cfg.log_path = str(d / "task.lcmlog")
    runtime.EmbeddedRun(cfg).run()
    return d / "task.lcmlog", model


def hue_pixels(png: Path, color: int, tol_deg: float = 6.0) -> np.ndarray:
    """Mask of pixels whose hue is within tol of the colour's (saturated ones only). White
    and grey mixed into a colour (light, translucency on white) keep its hue."""
    hsv = rgb_to_hsv(imread(png)[..., :3])
    want = rgb_to_hsv(np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255]) / 255)
    d = np.abs((360 * (hsv[..., 0] - want[0]) + 180) % 360 - 180)
    chroma = hsv[..., 1] * hsv[..., 2]
    return (chroma > 0.15) & (d < tol_deg)


def test_link_poses_known_answers():
    arm = robot.ScaraParams()
    dut = CellScene(None, arm)
    l1, l2, l3 = arm.link_length
    base = np.asarray(arm.base_position)
    poses = dut.link_poses([0.0, 0.0, 0.0])  # straight along +x
    assert poses[0][:3, 3] == pytest.approx(base + [l1 / 2, 0, 0])
    assert poses[2][:3, 3] == pytest.approx(base + [l1 + l2 + l3 / 2, 0, 0])
    assert poses[1][:3, :3] == pytest.approx(np.eye(3))
    poses = dut.link_poses([math.pi / 2, -math.pi / 2, math.pi / 2])  # up, right, up
    assert poses[0][:3, 3] == pytest.approx(base + [0, l1 / 2, 0], abs=1e-12)
    assert poses[1][:3, 3] == pytest.approx(base + [l2 / 2, l1, 0], abs=1e-12)
    assert poses[2][:3, 3] == pytest.approx(base + [l2, l1 + l3 / 2, 0], abs=1e-12)
    assert poses[2][:3, 0] == pytest.approx([0, 1, 0], abs=1e-12)  # link 3 points along +y


def test_bone_pose_stretches_unit_cylinder_between_joints():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        m = sc.bone_pose(a, b)
        # three.js cylinders run along y from -h/2 to h/2 (h = 1 here)
        assert (m @ [0, 0.5, 0, 1])[:3] == pytest.approx(b)
        assert (m @ [0, -0.5, 0, 1])[:3] == pytest.approx(a)
        assert np.linalg.norm(m[:3, 0]) == pytest.approx(1.0)  # radius kept
        assert np.linalg.norm(m[:3, 2]) == pytest.approx(1.0)


def _track(anim, path: str, prop: str):
    clip = next(c for p, c in anim.clips.items() if p.lower() == path)
    t = clip.tracks[prop]
    return t.frames, t.values


def test_replay_tracks_follow_the_log(recorded):
    log_path, model_dir = recorded
    with Viewer() as v:
        assert v.url.startswith("http://127.0.0.1:")
        r = replay(v.vis, CellScene(CellModel.load(model_dir)), log_path, fps=5.0)
    assert (r.frames, r.duration_s) == (101, pytest.approx(20.0, abs=0.02))
    anim = r.animation
    log = logs.read(log_path)
    states = log.messages(logs.ROBOT_STATE)
    t = np.array([s.utime for s in states])
    t0 = min(c for ch in log.channels.values() for c in [m.utime for m in ch.messages[:1]])
    arm = robot.ScaraParams()
    frames, pos = _track(anim, "/meshcat/robot/link3", "position")
    _, quat = _track(anim, "/meshcat/robot/link3", "quaternion")
    checked = 0
    for f, p, q in zip(frames, pos, quat, strict=True):
        s = states[int(np.searchsorted(t, t0 + f * 200_000, side="right")) - 1]
        yaw = 2 * math.atan2(q[2], q[3])  # rotation about z only
        tool = np.array(p[:2]) + arm.link_length[2] / 2 * np.array([math.cos(yaw), math.sin(yaw)])
        # the runtime's own tool pose y = (x, y, alpha) (C++ forward kinematics)
        assert tool == pytest.approx(s.y[:2], abs=1e-9)
        assert math.remainder(yaw - s.y[2], 2 * math.pi) == pytest.approx(0, abs=1e-9)
        checked += 1
    assert checked > 3
    # an SKT is drawn red exactly while an ENTER has no EXIT yet
    events = [e for e in log.messages(logs.ACCESS)]
    assert events, "the run should have accesses"
    for k in range(4):
        try:
            frames, vis = _track(anim, f"/meshcat/skt/{k}/access", "visible")
        except StopIteration:
            continue
        for f in range(r.frames):
            i = int(np.searchsorted(frames, f, side="right")) - 1
            now = t0 + f * 200_000
            inside = False
            for e in events:
                if e.skt == k and e.utime <= now:
                    inside = e.kind == msg.access_event_t.ENTER
            assert vis[i] == inside, (k, f)


@pytest.mark.slow
def test_replay_gives_the_page_a_time_slider(recorded):
    log_path, model_dir = recorded
    with Viewer() as v:
        empty = page_dom(v.url)
        replay(v.vis, CellScene(CellModel.load(model_dir)), log_path, fps=5.0)
        dom = page_dom(v.url)
    slider = re.compile(r'<li class="cr number has-slider">.*?property-name">time<')
    folder = dom[dom.index('<li class="title">Animations</li>') :]
    assert slider.search(folder) and "play" in folder and "timeScale" in folder
    assert not slider.search(empty)  # no animation, no slider


def test_replay_says_what_is_wrong(tmp_path, recorded):
    log_path, _ = recorded
    with Viewer() as v:
        with pytest.raises(InputError, match="outside the log"):
            replay(v.vis, CellScene(None), log_path, at_s=99.0)
        p = tmp_path / "foreign.lcmlog"
        w = lcm.EventLog(str(p), "w")
        w.write_event(1, "OTHER", b"01234567xx")
        w.close()
        with pytest.raises(InputError, match="no HRC_ROBOT_STATE or HRC_SKELETON"):
            replay(v.vis, CellScene(None), p)
    assert cli.main(["view"]) == 1  # neither a log nor a URL


@pytest.mark.slow
def test_chromium_screenshot_of_replay_shows_arm_and_ellipsoids(recorded, tmp_path):
    assert shutil.which("chromium"), "scripts/setup.sh --tests installs Debian's chromium"
    log_path, model_dir = recorded
    png = tmp_path / "replay.png"
    assert cli.main(["view", str(log_path), "--model", str(model_dir), "--at", "12",
                     "--screenshot", str(png), "--size", "960x600"]) == 0  # fmt: skip
    arm = hue_pixels(png, sc.ARM_COLOR)
    skt = hue_pixels(png, sc.SKT_FREE_COLOR) | hue_pixels(png, sc.SKT_ACCESS_COLOR)
    skeleton = hue_pixels(png, sc.SKELETON_COLOR)
    assert arm.sum() > 300 and skt.sum() > 1000 and skeleton.sum() > 300, (arm.sum(), skt.sum())
    # the arm lies beyond the work stations from the camera: its pixels sit higher up
    assert np.nonzero(arm)[0].mean() < np.nonzero(skt)[0].mean()
    # the robot's task at 12 s, from the log, is the one label drawn
    states = logs.read(log_path).messages(logs.ROBOT_STATE)
    task = max(next(s for s in reversed(states) if s.utime <= states[0].utime + 12e6).task, 0)
    label = {k: hue_pixels(png, c).sum() for k, c in enumerate(sc.TASK_COLORS[1:], start=1)}
    assert task > 0, "seed 5 has the robot on a task at 12 s"
    assert label[task] > 500
    assert all(n < label[task] / 10 for k, n in label.items() if k != task), label  # edges


def test_screenshot_is_taken_before_any_animation_is_sent(recorded, tmp_path, monkeypatch):
    """A 300 s task at 10 fps is 3000 frames, which take the browser longer to load than a
    headless screenshot waits (the shot showed a bare table): --screenshot draws the state
    at --at, takes the shot, and only then (when serving) sends the animation."""
    from hrc_cpp import view

    log_path, model_dir = recorded
    events = []
    real_replay = view.replay

    def spy_replay(*args, **kw):
        r = real_replay(*args, **kw)
        events.append(("replay", r.animation is not None))
        return r

    monkeypatch.setattr(view, "replay", spy_replay)
    monkeypatch.setattr(view, "screenshot", lambda url, png, size: events.append(("shot",)))
    argv = ["view", str(log_path), "--model", str(model_dir), "--at", "12", "--screenshot",
            str(tmp_path / "x.png")]  # fmt: skip
    assert cli.main(argv) == 0
    assert events == [("replay", False), ("shot",)]  # screenshot only: no animation at all
    events.clear()
    assert cli.main([*argv, "--duration", "0.1"]) == 0  # then served: the animation after
    assert events == [("replay", False), ("shot",), ("replay", True)]


def test_replay_without_animation_draws_only_the_state(recorded):
    log_path, model_dir = recorded
    with Viewer() as v:
        r = replay(v.vis, CellScene(CellModel.load(model_dir)), log_path, fps=10.0, at_s=12.0,
                   animate=False)  # fmt: skip
    assert r.animation is None and r.shown_at_s == 12.0 and r.frames == int(r.duration_s * 10) + 1


@pytest.mark.slow
def test_live_view_over_tcpq_draws_what_the_bus_says(tmp_path, recorded):
    has_java = LCM_JAR.exists() and shutil.which("java")
    assert has_java, "scripts/setup.sh --tests installs liblcm-java"
    worker = logs.read(recorded[0]).messages(logs.SKELETON)[300]  # the simulated worker
    model = CellModel.load(station_cell_model(tmp_path / "m"))
    port = free_port()
    url = f"tcpq://127.0.0.1:{port}"
    hub = subprocess.Popen(
        ["java", "-cp", str(LCM_JAR), "lcm.lcm.TCPService", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_port(port)
        with Viewer() as v:
            live = LiveView(v.vis, CellScene(model), url)
            stop = threading.Event()

            def publish() -> None:
                lc = lcm.LCM(url)
                arm = robot.ScaraParams()
                r = msg.robot_state_t()
                r.num_joints, r.q = 3, [0.3, 0.8, -0.4]
                r.qd = r.tau = [0.0] * 3
                r.y = list(robot.forward_kinematics(arm, np.array(r.q)))
                r.y_ref, r.wrench, r.task, r.motion, r.holding = r.y, [0.0] * 3, 3, 0, True
                e = msg.access_event_t()
                e.skt, e.kind, e.position = 2, msg.access_event_t.ENTER, [0.4, 0.2, 0.8]
                while not stop.is_set():
                    r.utime = e.utime = int(time.time() * 1e6)
                    lc.publish(logs.ROBOT_STATE, r.encode())
                    lc.publish(logs.ACCESS, e.encode())
                    lc.publish(logs.SKELETON, worker.encode())
                    time.sleep(0.05)

            th = threading.Thread(target=publish, daemon=True)
            th.start()
            live.run(duration_s=2.0)
            stop.set()
            th.join(timeout=5)
            assert live.received[logs.ROBOT_STATE] > 5 and live.accessed == {2}
            assert live.received[logs.SKELETON] > 5
            assert live.decode_errors == 0
            png = screenshot(v.url, tmp_path / "live.png", (960, 600))
    finally:
        hub.terminate()
        hub.wait(timeout=10)
    assert hue_pixels(png, sc.ARM_COLOR).sum() > 300
    assert hue_pixels(png, sc.SKT_ACCESS_COLOR).sum() > 200  # WS3's SKT accessed: red
    assert hue_pixels(png, sc.TASK_COLORS[3]).sum() > 200  # the label of task 3
    assert hue_pixels(png, sc.SKELETON_COLOR).sum() > 300
