"""OpenPose keypoints to HRC_SKELETON: a folder of per-frame JSON files, replayed at its frame
rate or followed while OpenPose writes it (``--write_json``), in wall-clock time.

OpenPose writes one file per frame, ``{"people": [{"pose_keypoints_2d": [x, y, c, ...]}]}``
(or ``pose_keypoints_3d``: ``[x, y, z, c, ...]``) with 18 keypoints (COCO model) or 25
(BODY_25). Both are mapped by name onto skeleton_t's joints (``sim.JOINT_NAMES``, COCO-18
order, right wrist = joint 4, paper 000 §III.A) in :data:`OPENPOSE_INDEX`; BODY_25's mid-hip
and feet are dropped. Points go from the camera frame to
the cell frame by a calibration file (see :class:`Calibration`). A joint below the
confidence threshold is not seen: position NaN, confidence 0.

>>> cal = Calibration.load("camera.toml")  # doctest: +SKIP
>>> OpenPoseBridge("json/", cal, lcm.LCM("tcpq://127.0.0.1:7700"), fps=30).run()  # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomllib

from hrc_cpp import InputError
from hrc_cpp._core import runtime as _runtime
from hrc_cpp._core import sim
from hrc_cpp._repr import short_repr
from hrc_cpp.msg import skeleton_t

CHANNEL = _runtime.CHANNEL_SKELETON
NUM_JOINTS = sim.NUM_JOINTS  # 18
#: OpenPose's keypoint index (COCO-18, BODY_25) of each skeleton_t joint, by the joint names
#: of cpp/sim/skeleton.h; OpenPose's doc/02_output.md gives its orders. BODY_25 adds MidHip
#: (8) and the feet (19-24), which skeleton_t has no joints for.
OPENPOSE_INDEX: dict[str, tuple[int, int]] = {
    "nose": (0, 0), "neck": (1, 1),
    "r_shoulder": (2, 2), "r_elbow": (3, 3), "r_wrist": (4, 4),
    "l_shoulder": (5, 5), "l_elbow": (6, 6), "l_wrist": (7, 7),
    "r_hip": (8, 9), "r_knee": (9, 10), "r_ankle": (10, 11),
    "l_hip": (11, 12), "l_knee": (12, 13), "l_ankle": (13, 14),
    "r_eye": (14, 15), "l_eye": (15, 16), "r_ear": (16, 17), "l_ear": (17, 18),
}  # fmt: skip
LAYOUTS = {18: "COCO-18", 25: "BODY_25"}
#: Per layout, the keypoint index of skeleton_t joint j (in sim.JOINT_NAMES order).
KEYPOINT_ORDER: dict[str, tuple[int, ...]] = {
    layout: tuple(OPENPOSE_INDEX[name][k] for name in sim.JOINT_NAMES)
    for k, layout in enumerate(LAYOUTS.values())
}
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
WRITE_SETTLE_S = 1.0  # live: a malformed file unchanged this long is an error [s]


# -- calibration -------------------------------------------------------------------------


@dataclass(frozen=True)
class Calibration:
    """Camera to cell: ``p_cell = rotation @ (scale * p_camera) + translation``.

    The file (TOML, or JSON with the same keys)::

        units = "mm"                        # of the keypoints: m, cm, mm; or
        # scale = 0.0012                    # metres per keypoint unit (e.g. per pixel)
        translation = [0.0, -0.9, 1.6]      # camera origin in the cell frame [m]
        rotation = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]   # camera axes in the cell frame, or
        # quaternion = [w, x, y, z]         # the same rotation as a unit quaternion

    2D keypoints (pixels) get z = 0 in the camera frame: a camera looking straight down on
    the table, with ``scale`` its metres per pixel, puts them on a plane of the cell.

    Attributes
    ----------
    rotation : ndarray (3, 3)
        Proper rotation, camera to cell.
    translation : ndarray (3,)
        [m]
    scale : float
        Metres per keypoint unit.
    """

    __repr__ = short_repr

    rotation: np.ndarray
    translation: np.ndarray
    scale: float = 1.0

    @staticmethod
    def identity() -> Calibration:
        return Calibration(np.eye(3), np.zeros(3), 1.0)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Calibration:
        """Read and validate a TOML (.toml) or JSON (.json) calibration file."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"no calibration file at {path}: give a .toml or .json file")
        text = path.read_text()
        try:
            doc = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
            raise InputError(f"calibration {path}: not valid {path.suffix or 'TOML'}: {e}") from e
        return cls.from_dict(doc, str(path))

    @classmethod
    def from_dict(cls, doc: dict, where: str = "calibration") -> Calibration:
        """Validate the keys of a calibration file; errors say which key and what to fix."""
        known = {"units", "scale", "translation", "rotation", "quaternion"}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise InputError(f"{where}: unknown key(s) {unknown}; use {sorted(known)}")
        if "units" in doc and "scale" in doc:
            raise InputError(f"{where}: give units or scale, not both")
        scale = 1.0
        if "units" in doc:
            if doc["units"] not in UNITS_M:
                raise InputError(
                    f"{where}: units {doc['units']!r} is not one of {list(UNITS_M)}; for "
                    "other units (pixels) give scale = metres per unit"
                )
            scale = UNITS_M[doc["units"]]
        elif "scale" in doc:
            scale = doc["scale"]
            if not _number(scale) or not scale > 0:
                raise InputError(f"{where}: scale must be a positive number [m per unit]")
        t = _vector(doc.get("translation"), 3, f"{where}: translation")
        if ("rotation" in doc) == ("quaternion" in doc):
            raise InputError(f"{where}: give exactly one of rotation (3x3) or quaternion")
        if "rotation" in doc:
            rows = doc["rotation"]
            if not isinstance(rows, list) or len(rows) != 3:
                raise InputError(f"{where}: rotation must be 3 rows of 3 numbers")
            r = np.array([_vector(row, 3, f"{where}: rotation row") for row in rows])
            err = np.abs(r @ r.T - np.eye(3)).max()
            if err > 1e-6 or np.linalg.det(r) < 0:
                raise InputError(
                    f"{where}: rotation is not a proper rotation (|R Rᵀ - I| = {err:.2g}, "
                    f"det = {np.linalg.det(r):.3f}); give orthonormal rows with det +1"
                )
        else:
            q = _vector(doc["quaternion"], 4, f"{where}: quaternion [w, x, y, z]")
            n = np.linalg.norm(q)
            if abs(n - 1) > 1e-3:
                raise InputError(f"{where}: quaternion has norm {n:.4f}; give a unit quaternion")
            r = _quaternion_matrix(q / n)
        return cls(r, t, float(scale))

    def apply(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame keypoints to the cell frame [m]."""
        return (self.scale * np.asarray(points, dtype=float)) @ self.rotation.T + self.translation


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _vector(v, n: int, what: str) -> np.ndarray:
    if not isinstance(v, list) or len(v) != n or not all(_number(x) for x in v):
        raise InputError(f"{what} must be a list of {n} finite numbers, got {v!r}")
    return np.array(v, dtype=float)


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# -- one frame ---------------------------------------------------------------------------


@dataclass
class Frame:
    """One OpenPose frame as COCO-18 joints in the cell frame."""

    __repr__ = short_repr

    number: int  # from the file name (OpenPose's 12-digit counter), else the file's index
    position: np.ndarray  # (18, 3) [m]; NaN where not seen
    confidence: np.ndarray  # (18,) in [0, 1]; 0 where not seen
    layout: str  # "COCO-18" or "BODY_25"
    people: int  # people in the file; the most confident one is kept


def parse_keypoints(doc, where: str) -> tuple[np.ndarray, np.ndarray, str, int]:
    """The most confident person of an OpenPose JSON document.

    Returns camera-frame points (J, 3) (z = 0 for 2D keypoints), confidences (J,), the
    layout name and the number of people; J = 0 when nobody is in the frame.
    """
    if not isinstance(doc, dict) or not isinstance(doc.get("people"), list):
        raise InputError(f'{where}: not an OpenPose keypoint file: no "people" list')
    best = None
    for i, person in enumerate(doc["people"]):
        if not isinstance(person, dict):
            raise InputError(f"{where}: people[{i}] is not an object")
        key = "pose_keypoints_3d" if person.get("pose_keypoints_3d") else "pose_keypoints_2d"
        values = person.get(key)
        if not isinstance(values, list) or not values:
            raise InputError(f"{where}: people[{i}] has no pose_keypoints_2d or _3d values")
        if not all(_number(v) for v in values):
            raise InputError(f"{where}: people[{i}].{key} holds values that are not numbers")
        stride = 4 if key.endswith("3d") else 3
        n = len(values) // stride
        if len(values) % stride or n not in LAYOUTS:
            raise InputError(
                f"{where}: people[{i}].{key} has {len(values)} values; want 18 or 25 "
                f"keypoints (COCO-18, BODY_25) of {stride} numbers each "
                f"({'x, y, z, c' if stride == 4 else 'x, y, c'})"
            )
        a = np.array(values, dtype=float).reshape(n, stride)
        pts = np.zeros((n, 3))
        pts[:, : stride - 1] = a[:, : stride - 1]
        conf = a[:, -1]
        if best is None or conf.mean() > best[1].mean():
            best = (pts, conf, LAYOUTS[n])
    if best is None:
        return np.zeros((0, 3)), np.zeros(0), "", 0
    return (*best, len(doc["people"]))


def to_skeleton(
    points: np.ndarray, confidence: np.ndarray, layout: str
) -> tuple[np.ndarray, np.ndarray]:
    """skeleton_t's joints (sim.JOINT_NAMES order) from COCO-18 or BODY_25 keypoints."""
    idx = list(KEYPOINT_ORDER[layout])
    return points[idx], confidence[idx]


def read_frame(
    path: str | os.PathLike,
    calibration: Calibration,
    min_confidence: float = 0.1,
    number: int | None = None,
) -> Frame:
    """Read one OpenPose JSON file into cell-frame COCO-18 joints.

    Raises
    ------
    InputError
        The file is not JSON, or not OpenPose keypoints (the message names the file and the
        field).
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: malformed JSON ({e}); is the file complete?") from e
    pts, conf, layout, people = parse_keypoints(doc, str(path))
    position = np.full((NUM_JOINTS, 3), np.nan)
    confidence = np.zeros(NUM_JOINTS)
    if people:
        pts, conf = to_skeleton(pts, conf, layout)
        seen = conf >= min_confidence
        position[seen] = calibration.apply(pts[seen])
        confidence[seen] = np.clip(conf[seen], 0.0, 1.0)
    if number is None:
        number = frame_number(path)
    return Frame(number if number is not None else 0, position, confidence, layout, people)


def frame_number(path: Path) -> int | None:
    """OpenPose's frame counter in a file name (``video_000000000012_keypoints.json``)."""
    digits = re.findall(r"\d+", path.stem)
    return int(digits[-1]) if digits else None


def skeleton_message(frame: Frame, utime: int, person_id: int = 0):
    """skeleton_t of a frame at ``utime`` [us]."""
    m = skeleton_t()
    m.utime, m.frame, m.person_id = int(utime), int(frame.number), int(person_id)
    m.num_joints = NUM_JOINTS
    m.position = [[float(v) for v in p] for p in frame.position]
    m.confidence = [float(c) for c in frame.confidence]
    return m


# -- the bridge --------------------------------------------------------------------------


@dataclass
class BridgeStats:
    files: int = 0  # files read
    published: int = 0  # skeleton_t messages published
    empty: int = 0  # files without a person (nothing published)
    layouts: dict[str, int] = field(default_factory=dict)


class OpenPoseBridge:
    """Publishes a folder of OpenPose JSON files on HRC_SKELETON.

    Parameters
    ----------
    directory : path-like
        Where OpenPose writes ``*.json`` (``--write_json DIR``).
    calibration : Calibration
    lc : lcm.LCM
        The bus to publish on.
    fps : float
        Replay: frame k is published ``k / fps`` seconds after the first (k from the file
        names' frame counters, so dropped frames keep their gap). Live: the polling rate
        is twice this.
    live : bool
        Follow the folder while it is written: publish each new file when it appears.
    min_confidence : float
        Keypoints below it are not seen (NaN, confidence 0).
    """

    def __init__(
        self,
        directory: str | os.PathLike,
        calibration: Calibration,
        lc,
        fps: float = 30.0,
        live: bool = False,
        min_confidence: float = 0.1,
        person_id: int = 0,
        channel: str = CHANNEL,
    ):
        self.directory = Path(directory)
        if not self.directory.is_dir():
            raise InputError(f"no folder {self.directory}: give OpenPose's --write_json folder")
        if not (fps > 0 and math.isfinite(fps)):
            raise InputError(f"fps must be a positive number, got {fps}")
        if not 0.0 <= min_confidence <= 1.0:
            raise InputError(f"min_confidence must lie in [0, 1], got {min_confidence}")
        self.calibration, self.lc, self.fps, self.live = calibration, lc, fps, live
        self.min_confidence, self.person_id, self.channel = min_confidence, person_id, channel
        self.stats = BridgeStats()

    def _files(self) -> list[Path]:
        files = [p for p in self.directory.iterdir() if p.suffix == ".json" and p.is_file()]
        return sorted(files, key=lambda p: (frame_number(p) or 0, p.name))

    def _publish(self, frame: Frame) -> None:
        self.stats.files += 1
        if not frame.people:
            self.stats.empty += 1
            return
        self.stats.layouts[frame.layout] = self.stats.layouts.get(frame.layout, 0) + 1
        msg = skeleton_message(frame, round(time.time() * 1e6), self.person_id)
        self.lc.publish(self.channel, msg.encode())
        self.stats.published += 1

    def run(self, idle_timeout_s: float | None = None) -> BridgeStats:
        """Replay the folder, or (live) follow it until no new file came for
        ``idle_timeout_s`` seconds (forever if None)."""
        return self._follow(idle_timeout_s) if self.live else self._replay()

    def _replay(self) -> BridgeStats:
        files = self._files()
        if not files:
            raise InputError(f"no .json files in {self.directory}")
        named = [frame_number(p) for p in files]
        numbers = [n for n in named if n is not None]
        if len(set(numbers)) != len(files):
            numbers = list(range(len(files)))  # no counters in the names: one per file
        start = time.monotonic()
        for p, n in zip(files, numbers, strict=True):
            frame = read_frame(p, self.calibration, self.min_confidence, number=n)
            delay = start + (n - numbers[0]) / self.fps - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self._publish(frame)
        return self.stats

    def _follow(self, idle_timeout_s: float | None) -> BridgeStats:
        done: set[str] = set()
        last_new = time.monotonic()
        period = 0.5 / self.fps
        while idle_timeout_s is None or time.monotonic() - last_new < idle_timeout_s:
            for p in self._new_files(done):
                try:
                    n = frame_number(p)
                    frame = read_frame(p, self.calibration, self.min_confidence, n or len(done))
                except InputError:
                    # OpenPose may be writing it still: an error once unchanged for a while.
                    if time.time() - p.stat().st_mtime < WRITE_SETTLE_S:
                        break
                    raise
                done.add(p.name)
                last_new = time.monotonic()
                self._publish(frame)
            time.sleep(period)
        return self.stats

    def _new_files(self, done: set[str]) -> Iterator[Path]:
        return (p for p in self._files() if p.name not in done)
