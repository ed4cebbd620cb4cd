"""The OpenPose bridge on JSON files written here: transform against hand-computed points,
BODY_25 to COCO-18, unseen joints, frame timing on the bus (memq and tcpq through LCM's
hub), following a folder while it is written, and the errors for bad input."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import threading
import time
from pathlib import Path

import lcm
import numpy as np
import pytest
from hrc_cpp import InputError
from hrc_cpp._core import sim
from hrc_cpp.bridges.openpose import (
    KEYPOINT_ORDER,
    Calibration,
    OpenPoseBridge,
    read_frame,
)
from hrc_cpp.cli import main as cli
from hrc_cpp.msg import skeleton_t
from hrc_cpp.recordings.io import RIGHT_WRIST
from lcm_hub import free_port, wait_port

LCM_JAR = Path("/usr/share/java/lcm.jar")
BODY25 = [
    "nose",
    "neck",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "mid_hip",
    "right_hip",
    "right_knee",
    "right_ankle",
    "left_hip",
    "left_knee",
    "left_ankle",
    "right_eye",
    "left_eye",
    "right_ear",
    "left_ear",
    "left_big_toe",
    "left_small_toe",
    "left_heel",
    "right_big_toe",
    "right_small_toe",
    "right_heel",
]  # fmt: skip  (OpenPose doc/02_output.md, BODY_25)
COCO18 = [n for n in BODY25 if n != "mid_hip"][:18]  # OpenPose's COCO model: the same less MidHip


def openpose_name(joint):
    """skeleton_t's joint name (r_wrist) as OpenPose's documentation writes it (RWrist)."""
    return joint.replace("r_", "right_").replace("l_", "left_")


# Camera 1.6 m above the table's edge looking along +y of the cell, tilted down by 90°:
# camera x = cell x, camera y (image down) = cell -z, camera z (depth) = cell +y.
CAMERA_TOML = """
units = "mm"
translation = [0.1, -0.9, 1.6]
rotation = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
"""


def keypoints(n: int, seed: int, dims: int = 3, low: tuple[int, ...] = ()) -> list[float]:
    """n keypoints [mm] (x, y, z, c) with confidence 0.9, except `low` at 0.05."""
    rng = np.random.default_rng(seed)
    out = []
    for j in range(n):
        p = rng.uniform(-500, 500, dims).round(3).tolist()
        out += [*p, 0.05 if j in low else 0.9]
    return out


def write_frame(d: Path, k: int, people: list[list[float]], key="pose_keypoints_3d") -> Path:
    p = d / f"cam_{k:012d}_keypoints.json"
    p.write_text(json.dumps({"version": 1.3, "people": [{key: v} for v in people]}))
    return p


def test_calibration_transform_known_answer(tmp_path):
    f = tmp_path / "cam.toml"
    f.write_text(CAMERA_TOML)
    cal = Calibration.load(f)
    # 2 m in front of the camera, 0.5 m right and 0.3 m below its axis:
    got = cal.apply(np.array([[500.0, 300.0, 2000.0]]))
    assert got[0] == pytest.approx([0.1 + 0.5, -0.9 + 2.0, 1.6 - 0.3])
    # the same rotation as a quaternion (90° about x: w = x = cos 45°), in JSON
    g = tmp_path / "cam.json"
    c = math.cos(math.pi / 4)
    g.write_text(json.dumps({"units": "mm", "translation": [0.1, -0.9, 1.6],
                             "quaternion": [c, -c, 0, 0]}))  # fmt: skip
    assert Calibration.load(g).rotation == pytest.approx(cal.rotation, abs=1e-12)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('units = "mm"\ntranslation = [0, 0, 0]', "exactly one of rotation"),
        ('units = "inch"\ntranslation = [0,0,0]\nquaternion = [1,0,0,0]', "units 'inch'"),
        ("translation = [0, 0]\nquaternion = [1, 0, 0, 0]", "translation must be a list of 3"),
        ("translation = [0,0,0]\nrotation = [[1,0,0],[0,1,0],[0,0,-1]]", "det = -1"),
        ("translation = [0,0,0]\nrotation = [[1,0.1,0],[0,1,0],[0,0,1]]", "not a proper rotation"),
        ("translation = [0,0,0]\nquaternion = [2,0,0,0]", "norm 2.0000"),
        ("translation = [0,0,0]\nquaternion = [1,0,0,0]\nscale = -1", "scale must be a positive"),
        (
            "translation = [0,0,0]\nquaternion = [1,0,0,0]\nshift = 1",
            r"unknown key\(s\) \['shift'\]",
        ),
        ("translation = [0,0,0\n", "not valid"),
    ],
)
def test_calibration_errors_say_what_to_fix(tmp_path, text, match):
    f = tmp_path / "cam.toml"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        Calibration.load(f)


def test_body25_maps_to_coco18_and_unseen_joints_are_nan(tmp_path):
    cal = Calibration.identity()
    pts = keypoints(25, seed=1, low=(3, 19))  # right elbow and a toe low
    p = write_frame(tmp_path, 7, [keypoints(25, seed=2, low=tuple(range(25))), pts])
    f = read_frame(p, cal, min_confidence=0.1)
    assert (f.number, f.layout, f.people) == (7, "BODY_25", 2)  # the confident person kept
    a = np.array(pts).reshape(25, 4)
    for j, joint in enumerate(sim.JOINT_NAMES):
        b = BODY25.index(openpose_name(joint))  # mapping by name, from OpenPose's documentation
        assert KEYPOINT_ORDER["BODY_25"][j] == b
        assert KEYPOINT_ORDER["COCO-18"][j] == COCO18.index(openpose_name(joint))
        if b == 3:
            assert np.isnan(f.position[j]).all() and f.confidence[j] == 0.0
        else:
            assert f.position[j] == pytest.approx(a[b, :3]) and f.confidence[j] == pytest.approx(
                0.9
            )
    assert f.position[RIGHT_WRIST] == pytest.approx(a[BODY25.index("right_wrist"), :3])


def test_coco18_2d_keypoints_with_pixel_scale(tmp_path):
    cal = Calibration.from_dict(
        {
            "scale": 0.002,
            "translation": [-0.64, 0.48, 0.8],
            "rotation": [[1, 0, 0], [0, -1, 0], [0, 0, -1]],
        }
    )  # fmt: skip  (a camera looking down on the table, 2 mm per pixel, image y = -cell y)
    vals = keypoints(18, seed=4, dims=2)
    p = write_frame(tmp_path, 0, [vals], key="pose_keypoints_2d")
    f = read_frame(p, cal)
    a = np.array(vals).reshape(18, 3)
    want = np.column_stack([-0.64 + 0.002 * a[:, 0], 0.48 - 0.002 * a[:, 1], np.full(18, 0.8)])
    assert f.layout == "COCO-18" and f.position == pytest.approx(want)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ('{"people": [{"pose_keypoints_3d": [1, 2', "malformed JSON"),
        ('{"version": 1.3}', 'no "people" list'),
        ('{"people": [{"pose_keypoints_2d": [1, 2, 3, 4]}]}', "has 4 values; want 18 or 25"),
        ('{"people": [{"pose_keypoints_2d": []}]}', "no pose_keypoints_2d or _3d"),
        ('{"people": [{"pose_keypoints_2d": ' + json.dumps(["a"] * 54) + "}]}", "not numbers"),
        ('{"people": [7]}', r"people\[0\] is not an object"),
    ],
)
def test_malformed_files_are_named_with_the_problem(tmp_path, content, match):
    p = tmp_path / "x_000000000001_keypoints.json"
    p.write_text(content)
    with pytest.raises(InputError, match=match) as e:
        read_frame(p, Calibration.identity())
    assert str(p) in str(e.value)


def collect(lc: lcm.LCM, out: list, stop: threading.Event) -> None:
    def on(channel, data):
        out.append((time.time(), skeleton_t.decode(data)))

    lc.subscribe("HRC_SKELETON", on)
    while not stop.is_set():
        lc.handle_timeout(20)


def test_replay_on_memq_keeps_the_frame_rate_and_gaps(tmp_path):
    frames = [0, 1, 2, 3, 5, 6, 7, 8, 9, 10]  # frame 4 dropped by the camera
    for k in frames:
        write_frame(tmp_path, k, [keypoints(18, seed=k)])
    write_frame(tmp_path, 11, [])  # nobody in view: nothing published
    lc = lcm.LCM("memq://")
    got = []
    lc.subscribe("HRC_SKELETON", lambda ch, data: got.append(skeleton_t.decode(data)))
    t0 = time.time()
    stats = OpenPoseBridge(tmp_path, Calibration.identity(), lc, fps=20.0).run()
    while lc.handle_timeout(0) > 0:
        pass
    assert (stats.files, stats.published, stats.empty) == (11, 10, 1)
    assert [m.frame for m in got] == frames
    t = np.array([m.utime for m in got]) * 1e-6
    assert t[0] == pytest.approx(t0, abs=0.5)  # wall clock
    # frame k is published k / fps after the first; the dropped frame keeps its gap
    assert t - t[0] == pytest.approx(np.array(frames) / 20.0, abs=0.03)
    m = got[3]
    assert (m.num_joints, len(m.position), m.person_id) == (18, 18, 0)
    assert m.position[0] == pytest.approx(np.array(keypoints(18, seed=3)[:3]))


@pytest.mark.slow
def test_cli_live_folder_over_tcpq(tmp_path):
    """`hrc bridge openpose DIR --live` through LCM's TCP hub while a writer adds frames,
    one of them written in two halves (a file being written is retried, not an error)."""
    has_java = LCM_JAR.exists() and shutil.which("java")
    assert has_java, "scripts/setup.sh --tests installs liblcm-java"
    cal = tmp_path / "cam.toml"
    cal.write_text(CAMERA_TOML)
    d = tmp_path / "json"
    d.mkdir()
    port = free_port()
    url = f"tcpq://127.0.0.1:{port}"
    hub = subprocess.Popen(
        ["java", "-cp", str(LCM_JAR), "lcm.lcm.TCPService", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    got: list = []
    stop = threading.Event()
    try:
        wait_port(port)
        sub = threading.Thread(target=collect, args=(lcm.LCM(url), got, stop), daemon=True)
        sub.start()

        def writer() -> None:
            time.sleep(0.3)
            for k in range(6):
                vals = keypoints(25, seed=10 + k)
                if k == 2:  # half a file, the rest 0.1 s later
                    text = json.dumps({"people": [{"pose_keypoints_3d": vals}]})
                    p = d / f"cam_{k:012d}_keypoints.json"
                    p.write_text(text[: len(text) // 2])
                    time.sleep(0.1)
                    p.write_text(text)
                else:
                    write_frame(d, k, [vals])
                time.sleep(0.1)

        w = threading.Thread(target=writer)
        w.start()
        rc = cli.main(["bridge", "openpose", str(d), "--lcm-url", url, "--fps", "30",
                       "--calibration", str(cal), "--live", "--idle-timeout", "1.0"])  # fmt: skip
        w.join()
        time.sleep(0.2)
    finally:
        stop.set()
        hub.terminate()
        hub.wait(timeout=10)
    assert rc == 0
    assert [m.frame for _, m in got] == list(range(6))
    cam = Calibration.load(cal)
    for _, m in got:
        a = np.array(keypoints(25, seed=10 + m.frame)).reshape(25, 4)
        assert m.position[RIGHT_WRIST] == pytest.approx(cam.apply(a[4:5, :3])[0])
    # each frame published within a poll of being written, on the wall clock
    for t_recv, m in got:
        assert abs(t_recv - m.utime * 1e-6) < 0.1


def test_cli_errors(tmp_path, capsys):
    assert cli.main(["bridge", "openpose", str(tmp_path / "none"), "--lcm-url", "memq://"]) == 1
    assert "no folder" in capsys.readouterr().err
    assert cli.main(["bridge", "openpose", str(tmp_path), "--lcm-url", "memq://"]) == 1
    assert "no .json files" in capsys.readouterr().err
    (tmp_path / "a_000000000000_keypoints.json").write_text("{")
    assert cli.main(["bridge", "openpose", str(tmp_path), "--lcm-url", "memq://"]) == 1
    assert "malformed JSON" in capsys.readouterr().err
