"""The cell as a meshcat scene: table, stations, SCARA arm, worker skeleton, SKT ellipsoids,
inventory and the robot's task, and how each message moves it.

Every ``show_*`` method takes a *target*: the live ``meshcat.Visualizer`` or one frame of a
``meshcat.animation.Animation`` (``anim.at_frame(vis, i)``), so that live view and replay
draw the same thing from the same code.
"""

from __future__ import annotations

import io as _io
from collections.abc import Iterable, Sequence

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hrc_cpp._core import robot as _robot
from hrc_cpp._core import sim as _sim
from hrc_cpp.analysis.timeline import TASK_NAMES
from hrc_cpp.view._meshcat import meshcat

g = meshcat.geometry
tf = meshcat.transformations

# Materials: hues that differ from each other by more than 20 degrees, on a white background
# (white and grey keep a colour's hue, so a screenshot can be checked by hue).
ARM_COLOR = 0xF0C000  # gold, hue 48
SKT_FREE_COLOR = 0x2CA02C  # green, hue 120: no wrist in it
SKT_ACCESS_COLOR = 0xD62728  # red, hue 359: the worker's wrist is in it (HRC_ACCESS)
SKELETON_COLOR = 0x1F77B4  # blue, hue 205
TASK_COLORS = (0x808080, 0x1B9E77, 0xD95F02, 0x7570B3, 0xE7298A)  # wait, tasks 1..4
SKT_OPACITY = 0.45

STATION_NAMES = ("WS1", "WS2", "WS3", "WS4", "Storage")
_INVENTORY = (  # cell_state_t field, station index, object size [m], colour
    ("blocks_ws1", 0, 0.03, 0xA0A0A0),
    ("containers_ws1", 0, 0.06, 0xE0E0E0),
    ("products_ws3", 2, 0.07, 0x505050),
    ("products_ws4", 3, 0.09, 0x505050),
    ("stored", 4, 0.08, 0x505050),
)
MAX_SHOWN = 8  # objects drawn per inventory field
JOINT_RADIUS = 0.025  # [m]
BONE_RADIUS = 0.012  # [m]


def _hex(c: int) -> str:
    return f"#{c:06x}"


def text_texture(text: str, color: int, width_px: int = 512, height_px: int = 128) -> bytes:
    """A PNG of ``text`` in white on ``color`` (meshcat has no text geometry)."""
    fig = Figure(figsize=(width_px / 100, height_px / 100), dpi=100)
    FigureCanvasAgg(fig)
    fig.patch.set_facecolor(_hex(color))
    fig.text(0.5, 0.5, text, ha="center", va="center", color="white", fontsize=26, weight="bold")
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", facecolor=fig.get_facecolor())
    return buf.getvalue()


def _set_visible(node, visible: bool) -> None:
    if isinstance(node, meshcat.Visualizer):
        node.set_property("visible", bool(visible))
    else:  # a frame of an Animation
        node.set_property("visible", "boolean", bool(visible))


def _set_pose(node, matrix: np.ndarray) -> None:
    """Position, rotation and scale of a node (scale as its own animation track)."""
    if isinstance(node, meshcat.Visualizer):
        node.set_transform(matrix)
        return
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    rigid = matrix.copy()
    rigid[:3, :3] /= scale
    node.set_transform(rigid)
    node.set_property("scale", "vector3", [float(s) for s in scale])


def _yaw_pose(center: np.ndarray, yaw: float) -> np.ndarray:
    m = tf.rotation_matrix(yaw, [0, 0, 1])
    m[:3, 3] = center
    return m


def bone_pose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose of a unit-height y-axis cylinder stretched from a to b [m]."""
    d = b - a
    length = float(np.linalg.norm(d))
    m = np.eye(4)
    if length > 1e-9:
        y = d / length
        ref = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
        x = np.cross(y, ref)
        x /= np.linalg.norm(x)
        z = np.cross(x, y)
        m[:3, :3] = np.column_stack([x, y * length, z])
    else:
        m[:3, :3] = np.diag([1.0, 1e-6, 1.0])
    m[:3, 3] = (a + b) / 2
    return m


class CellScene:
    """The meshcat objects of the cell, built once; ``show_*`` moves them.

    Parameters
    ----------
    model : hrc_cpp.bundle.model.CellModel or None
        Its SKTs are drawn as ellipsoids (mean, covariance, access radius: the surface
        where the Mahalanobis distance equals the access radius, paper 000 §III.B).
    arm : hrc_cpp._core.robot.ScaraParams, optional
        The SCARA arm (defaults: the runtime's arm).
    """

    def __init__(self, model=None, arm=None):
        self.model = model
        self.arm = arm if arm is not None else _robot.ScaraParams()
        layout = _robot.cell_layout()
        self.stations = np.asarray(layout["stations"])
        self.robot_base = np.asarray(layout["robot_base"])
        self.table_height = float(layout["table_height"])
        self.bones = [tuple(b) for b in _sim.BONES]
        self.num_joints = int(_sim.NUM_JOINTS)
        self.num_skts = model.num_skts if model is not None else 0

    # -- static scene --------------------------------------------------------------

    @staticmethod
    def set_camera(vis, centre: Sequence[float], offset: Sequence[float]) -> None:
        """Look at ``centre`` from ``offset`` [m] (cell frame) away.

        meshcat's orbit controls turn the camera towards the world origin, so the cell is
        shifted to put ``centre`` there; the camera's position is given in three.js's y-up
        frame.
        """
        vis.set_transform(tf.translation_matrix(-np.asarray(centre, dtype=float)))
        vis["/Cameras/default"].set_transform(np.eye(4))
        x, y, z = offset
        vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])

    def build(self, vis: meshcat.Visualizer) -> None:
        """Create every object and set the camera on a white background."""
        vis.delete()
        vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        vis["/Background"].set_property("bottom_color", [1.0, 1.0, 1.0])
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        self.set_camera(vis, [0.0, 0.2, self.table_height - 0.05], [1.15, -1.15, 0.6])

        th = self.table_height
        vis["cell/table"].set_object(g.Box([1.4, 1.4, 0.04]), g.MeshLambertMaterial(color=0xD8D8D8))
        vis["cell/table"].set_transform(tf.translation_matrix([0.0, 0.45, th - 0.02]))
        for s, (name, p) in enumerate(zip(STATION_NAMES, self.stations, strict=True)):
            vis[f"cell/station/{name}"].set_object(
                g.Box([0.18, 0.18, 0.006]), g.MeshLambertMaterial(color=0x909090)
            )
            vis[f"cell/station/{name}"].set_transform(tf.translation_matrix(p + [0, 0, 0.003]))
            label = g.MeshBasicMaterial(
                map=g.ImageTexture(g.PngImage(text_texture(name, 0x606060, 256, 96)))
            )
            vis[f"cell/label/{name}"].set_object(g.Box([0.16, 0.001, 0.06]), label)
            vis[f"cell/label/{name}"].set_transform(
                tf.translation_matrix(p + [0.0, -0.1 if s != 4 else 0.1, 0.04])
            )

        base_h = float(self.arm.base_position[2]) - th
        vis["robot/base"].set_object(
            g.Cylinder(base_h, 0.06), g.MeshLambertMaterial(color=0x707070)
        )
        m = tf.rotation_matrix(np.pi / 2, [1, 0, 0])
        m[:3, 3] = [*self.arm.base_position[:2], th + base_h / 2]
        vis["robot/base"].set_transform(m)
        arm_mat = g.MeshLambertMaterial(color=ARM_COLOR)
        for i, length in enumerate(self.arm.link_length):
            vis[f"robot/link{i + 1}"].set_object(
                g.Box([float(length), self.arm.link_width, self.arm.link_height]), arm_mat
            )
        vis["robot/held"].set_object(
            g.Box([0.06, 0.06, 0.06]), g.MeshLambertMaterial(color=0x505050)
        )
        for k, name in enumerate(TASK_NAMES):
            tex = g.ImageTexture(g.PngImage(text_texture(f"robot: {k} {name}", TASK_COLORS[k])))
            vis[f"robot/task/{k}"].set_object(
                g.Box([0.48, 0.001, 0.12]), g.MeshBasicMaterial(map=tex)
            )
            vis[f"robot/task/{k}"].set_transform(
                tf.translation_matrix([0.0, 1.05, self.arm.base_position[2] + 0.35])
            )

        joint_mat = g.MeshLambertMaterial(color=SKELETON_COLOR)
        for j in range(self.num_joints):
            vis[f"worker/joint/{j}"].set_object(g.Sphere(JOINT_RADIUS), joint_mat)
        for a, b in self.bones:
            vis[f"worker/bone/{a}_{b}"].set_object(g.Cylinder(1.0, BONE_RADIUS), joint_mat)

        if self.model is not None:
            for k, s in enumerate(self.model.skts):
                w, v = np.linalg.eigh(np.asarray(s.covariance))
                radii = s.access_radius * np.sqrt(np.maximum(w, 1e-12))
                pose = np.eye(4)
                pose[:3, :3] = v * np.sign(np.linalg.det(v))
                pose[:3, 3] = s.mean
                for state, color in (("free", SKT_FREE_COLOR), ("access", SKT_ACCESS_COLOR)):
                    mat = g.MeshLambertMaterial(color=color, opacity=SKT_OPACITY)
                    vis[f"skt/{k}/{state}"].set_object(g.Ellipsoid(list(radii)), mat)
                vis[f"skt/{k}/next"].set_object(
                    g.Ellipsoid(list(radii * 1.02)),
                    g.MeshBasicMaterial(color=0x000000, wireframe=True, opacity=0.35),
                )
                vis[f"skt/{k}"].set_transform(pose)

        for field, s, size, color in _INVENTORY:
            mat = g.MeshLambertMaterial(color=color)
            for i in range(MAX_SHOWN):
                vis[f"cell/objects/{field}/{i}"].set_object(g.Box([size] * 3), mat)
                col, row = i % 4, i // 4
                p = self.stations[s] + [
                    (col - 1.5) * (size + 0.01),
                    (row - 0.5) * (size + 0.01),
                    size / 2 + 0.006,
                ]
                vis[f"cell/objects/{field}/{i}"].set_transform(tf.translation_matrix(p))

        self.show_nothing_seen(vis)

    def show_nothing_seen(self, target) -> None:
        """The state before any message: arm at home, no worker, no inventory, SKTs free."""
        self.show_robot(target, _robot.home_joint_angles(self.arm), 0, False)
        nan = np.full((self.num_joints, 3), np.nan)
        self.show_skeleton(target, nan, np.zeros(self.num_joints))
        self.show_access(target, ())
        for field, _, _, _ in _INVENTORY:
            for i in range(MAX_SHOWN):
                _set_visible(target[f"cell/objects/{field}/{i}"], False)

    # -- state ---------------------------------------------------------------------

    def link_poses(self, q: npt.ArrayLike) -> list[np.ndarray]:
        """Pose of each link box [m] from the arm's forward kinematics (paper 001 §V.B)."""
        p = np.asarray(_robot.joint_points(self.arm, np.asarray(q, dtype=float)))
        out = []
        for i in range(len(p) - 1):
            d = p[i + 1] - p[i]
            out.append(_yaw_pose((p[i] + p[i + 1]) / 2, float(np.arctan2(d[1], d[0]))))
        return out

    def show_robot(self, target, q: npt.ArrayLike, task: int, holding: bool) -> None:
        """Arm links at q [rad], the task's label, the held object at the tool."""
        poses = self.link_poses(q)
        for i, m in enumerate(poses):
            _set_pose(target[f"robot/link{i + 1}"], m)
        tool = np.asarray(_robot.joint_points(self.arm, np.asarray(q, dtype=float)))[-1]
        _set_pose(target["robot/held"], tf.translation_matrix(tool - [0, 0, 0.06]))
        _set_visible(target["robot/held"], holding)
        self.show_task(target, task)

    def show_task(self, target, task: int) -> None:
        task = max(int(task), 0)  # -T marks a failed task T once
        for k in range(len(TASK_NAMES)):
            _set_visible(target[f"robot/task/{k}"], k == task)

    def show_skeleton(
        self, target, position: np.ndarray, confidence: np.ndarray | Sequence[float]
    ) -> None:
        """Joints and bones; a joint not seen (NaN or confidence 0) is hidden with its bones."""
        position = np.asarray(position, dtype=float).reshape(-1, 3)
        seen = np.isfinite(position).all(axis=1) & (np.asarray(confidence) > 0)
        for j in range(self.num_joints):
            ok = j < len(position) and bool(seen[j])
            if ok:
                _set_pose(target[f"worker/joint/{j}"], tf.translation_matrix(position[j]))
            _set_visible(target[f"worker/joint/{j}"], ok)
        for a, b in self.bones:
            ok = max(a, b) < len(position) and bool(seen[a] and seen[b])
            if ok:
                _set_pose(target[f"worker/bone/{a}_{b}"], bone_pose(position[a], position[b]))
            _set_visible(target[f"worker/bone/{a}_{b}"], ok)

    def show_access(self, target, accessed: Iterable[int], next_skt: int = -1) -> None:
        """SKTs with the wrist in them red, the others green; the estimated next outlined."""
        accessed = set(accessed)
        for k in range(self.num_skts):
            _set_visible(target[f"skt/{k}/access"], k in accessed)
            _set_visible(target[f"skt/{k}/free"], k not in accessed)
            _set_visible(target[f"skt/{k}/next"], k == next_skt)

    def show_cell(self, target, cell) -> None:
        """Inventory counts of a cell_state_t as objects at their stations."""
        for field, _, _, _ in _INVENTORY:
            n = int(getattr(cell, field))
            for i in range(MAX_SHOWN):
                _set_visible(target[f"cell/objects/{field}/{i}"], i < n)
