"""Free-flying truss assembly (paper 001 §II–III): the dual-arm space robot on its
frictionless plane reaches for the worksite (the base recoils), berths with the right hand,
and installs a member into a node's notch with the left under position/force control.

``hrc truss --out DIR`` writes DIR/truss.csv (every 10 ms: base pose and velocity, centre of
mass, both tools and references, joints, member pose and wrench), DIR/truss.lcmlog (each
arm as robot_state_t, tool pose in the world frame, on HRC_SPACE_RIGHT_ARM and
HRC_SPACE_LEFT_ARM) and DIR/truss.png. ``gymnasium.make("hrc/FreeFlyingTruss-v0")``: the
berthing as an environment (registered on import of hrc_cpp.space).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import gymnasium
import lcm
import numpy as np

from hrc_cpp import InputError
from hrc_cpp._core import space as _space
from hrc_cpp.msg import robot_state_t

PHASES = ("reach", "berthed", "carry", "insert", "latched")
CHANNELS = {"right": "HRC_SPACE_RIGHT_ARM", "left": "HRC_SPACE_LEFT_ARM"}


def run_truss(out: Path, press_force_n: float = 10.0) -> dict[str, Any]:
    """Run the assembly (C++) and write its CSV, LCM log and picture into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    r = _space.run_truss_assembly(press_force_n)
    write_csv(out / "truss.csv", r["samples"])
    write_lcm(out / "truss.lcmlog", r["samples"])
    plot(out / "truss.png", r)
    return r


def write_csv(path: Path, s: dict[str, np.ndarray]) -> None:
    """One row per sample; vectors spread over columns name_0, name_1, ..."""
    names = [k for k in s if k not in ("t", "phase")]
    header = ["t", "phase"] + [f"{k}_{i}" for k in names for i in range(s[k].shape[1])]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for i in range(len(s["t"])):
            row = [f"{s['t'][i]:.3f}", PHASES[int(s["phase"][i])]]
            row += [f"{v:.6g}" for k in names for v in s[k][i]]
            w.writerow(row)


def write_lcm(path: Path, s: dict[str, np.ndarray]) -> int:
    """Both arms as robot_state_t (y: tool pose in the world frame; wrench: the member's
    contact wrench on the left arm). Returns the number of messages."""
    log = lcm.EventLog(str(path), "w", overwrite=True)
    n = 0
    for i in range(len(s["t"])):
        utime = int(round(s["t"][i] * 1e6))
        for arm in ("right", "left"):
            m = robot_state_t()
            m.utime = utime
            m.num_joints = 3
            m.q = [float(v) for v in s[f"q_{arm}"][i]]
            m.qd = [0.0, 0.0, 0.0]
            m.tau = [0.0, 0.0, 0.0]
            m.y = [float(v) for v in s[f"tool_{arm}"][i]]
            m.y_ref = [float(v) for v in s[f"ref_{arm}"][i]]
            wrench = s["member_wrench"][i] if arm == "left" else np.zeros(3)
            m.wrench = [float(v) for v in wrench]
            m.task = 0
            m.motion = int(s["phase"][i])
            m.holding = arm == "left" and PHASES[int(s["phase"][i])] != "latched"
            m.speed_scale = 1.0
            m.separation_m = float("inf")
            log.write_event(utime, CHANNELS[arm], m.encode())
            n += 1
    log.close()
    return n


def plot(path: Path, r: dict[str, Any]) -> None:
    """Top view of the assembly at its phase changes, and the base's reaction."""
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

    s = r["samples"]
    links = np.asarray(r["arm_link_length"])
    half = np.asarray(r["base_half_extents"])
    mounts = [np.asarray(m) for m in r["mounts"]]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5))
    for cx, cy, hx, hy in r["boxes"]:
        ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.6"))
    phase = s["phase"]
    picks = [0] + [int(i) for i in np.flatnonzero(np.diff(phase)) + 1] + [len(phase) - 1]
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(picks)))
    for k, c in zip(picks, colors, strict=True):
        bxy, psi = s["base"][k, :2], s["base"][k, 2]
        rot = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
        corners = [
            bxy + rot @ (half[:2] * np.array(v)) for v in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ]
        ax.add_patch(Polygon(corners, fill=False, color=c, lw=1))
        for arm, mount in zip(("right", "left"), mounts, strict=True):
            q = s[f"q_{arm}"][k]
            p = bxy + rot @ mount
            pts = [p]
            ang = psi
            for i in range(3):
                ang += q[i]
                p = p + links[i] * np.array([np.cos(ang), np.sin(ang)])
                pts.append(p)
            xy = np.array(pts)
            ax.plot(xy[:, 0], xy[:, 1], "-o", color=c, ms=2, lw=1.5)
        mx, my, myaw = s["member"][k]
        hl, hw = r["member_half_extents"]
        u, n = np.array([np.cos(myaw), np.sin(myaw)]), np.array([-np.sin(myaw), np.cos(myaw)])
        m = np.array([mx, my])
        ax.add_patch(
            Polygon(
                [
                    m + hl * u + hw * n,
                    m - hl * u + hw * n,
                    m - hl * u - hw * n,
                    m + hl * u - hw * n,
                ],
                color=c,
                alpha=0.5,
            )
        )
        ax.plot([], [], color=c, label=f"{PHASES[int(phase[k])]} (t = {s['t'][k]:.1f} s)")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Berthing and member installation (top view)", fontsize=10)
    t = s["t"]
    bx.plot(t, 1000 * (s["base"][:, 0] - s["base"][0, 0]), label="base x [mm]")
    bx.plot(t, 1000 * (s["base"][:, 1] - s["base"][0, 1]), label="base y [mm]")
    bx.plot(t, np.degrees(s["base"][:, 2]), label="base ψ [°]")
    bx.plot(t, 1000 * (s["com"][:, 0] - s["com"][0, 0]), "k:", label="centre of mass x [mm]")
    bx.plot(t, np.clip(s["member_wrench"][:, 0], -30, 30), label="member $f_x$ [N] (clipped)")
    for k in picks[1:-1]:
        bx.axvline(t[k], color="0.7", lw=0.8)
    bx.set_xlabel("time [s]")
    bx.legend(fontsize=8)
    bx.set_title(
        f"press {r['press_force_n']:.2f} N (K_P(y−y_r) = {r['press_force_expected_n']:.2f} N)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hrc truss`` to the ``hrc`` parser."""
    p = sub.add_parser(
        "truss",
        help="paper 001 §II–III: the free-flying robot berths and installs a truss member",
        description="Run the free-flying truss assembly and write truss.csv, truss.lcmlog "
        "and truss.png.",
    )
    p.add_argument("--out", type=Path, default=Path("out/truss"), help="output directory")
    p.add_argument(
        "--press-force", type=float, default=10.0, metavar="F", help="insertion force [N]"
    )
    p.set_defaults(func=cmd_truss)


def cmd_truss(args: argparse.Namespace) -> int:
    r = run_truss(args.out, args.press_force)
    print(
        f"berthed: {r['berthed']}, installed: {r['installed']}, base drift while "
        f"free-floating: {1000 * r['base_drift_m']:.1f} mm (centre of mass "
        f"{1e6 * r['com_drift_m']:.1f} um), press {r['press_force_n']:.2f} N "
        f"(K_P (y - y_r) = {r['press_force_expected_n']:.2f} N)"
    )
    print(f"wrote {args.out}/truss.csv, truss.lcmlog, truss.png")
    return 0


# --- Gymnasium -----------------------------------------------------------------------

#: Bounds of the observation: base pose, base velocity, right tool, left tool.
TRUSS_OBS_HIGH = np.array([5.0, 5.0, 4 * np.pi, 5.0, 5.0, 20.0] + [5.0, 5.0, 4 * np.pi] * 2)


class FreeFlyingTrussEnv(gymnasium.Env):
    """``hrc/FreeFlyingTruss-v0``: berthing by the free-floating robot (paper 001 §III,
    Fig. 3 scene i) as a Gymnasium environment.

    The base floats; the right hand's reference moves by δy_r (Discrete(6): ±1 cm in x,
    ±1 cm in y, ±5° in α, world frame) and controller (2) runs for ``sampling_s``; the left
    arm holds its pose. Observation (Box of 12 float64): base pose and velocity, both tool
    poses. The episode ends with reward 10 when the hand is at the handle's face (within
    ``berth_tol_m``, |α| < 5°) with the base nearly at rest, and the robot berths.
    """

    metadata = {"render_modes": []}
    STEPS = np.array(
        [[0.01, 0, 0], [-0.01, 0, 0], [0, 0.01, 0], [0, -0.01, 0]]
        + [[0, 0, np.radians(5)], [0, 0, -np.radians(5)]]
    )

    def __init__(self, sampling_s: float = 0.5, berth_tol_m: float = 0.005) -> None:
        self.sampling_s = float(sampling_s)
        self.berth_tol_m = float(berth_tol_m)
        self.layout = _space.TrussLayout()
        self.observation_space = gymnasium.spaces.Box(
            -TRUSS_OBS_HIGH, TRUSS_OBS_HIGH, dtype=np.float64
        )
        self.action_space = gymnasium.spaces.Discrete(6)
        self._robot: Any = None

    def _obs(self) -> np.ndarray:
        r = self._robot
        s = np.concatenate([r.base_pose(), r.base_velocity(), r.tool_pose(0), r.tool_pose(1)])
        return np.clip(s.astype(np.float64), -TRUSS_OBS_HIGH, TRUSS_OBS_HIGH)

    def _target(self) -> np.ndarray:
        c, h = np.asarray(self.layout.handle_center), np.asarray(self.layout.handle_half)
        return np.array([c[0] - h[0], c[1]])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._robot = _space.FreeFlyingRobot.assembly_start()
        self._handle = self._robot.add_static_box(
            self.layout.handle_center, self.layout.handle_half
        )
        return self._obs(), {"berthed": False}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._robot is None:
            raise InputError("call reset() before step()")
        if not self.action_space.contains(action):
            raise InputError(f"action {action!r} is not one of 0..5 (+x, -x, +y, -y, +a, -a)")
        r = self._robot
        r.set_reference(0, np.asarray(r.reference(0)) + self.STEPS[int(action)])
        r.step(int(round(self.sampling_s / 1e-3)))
        tool = np.asarray(r.tool_pose(0))
        done = (
            np.linalg.norm(tool[:2] - self._target()) < self.berth_tol_m
            and abs(tool[2]) < np.radians(5)
            and np.linalg.norm(np.asarray(r.base_velocity())[:2]) < 0.01
        )
        if done:
            r.berth(0, self._handle)
        return self._obs(), 10.0 if done else 0.0, bool(done), False, {"berthed": bool(done)}
