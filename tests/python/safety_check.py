"""The worker's safety (paper 000 §IV) checked on the LCM log of an embedded run, with its own
geometry: the arm's links and the worker's hand and forearm are sampled densely and every
pair compared (brute force, independent of the C++ monitor's closest-point code), speeds come
from finite differences of the arm's forward kinematics, and S_p and the PFL limit are
computed here from ISO/TS 15066's formulas (docs/safety.md). Used by tests/python/test_safety.py
and scripts/safety_sweep.py.

The claim, per HRC_ROBOT_STATE (50 Hz), with the skeleton frame the robot had then:
  * seen (a confident, finite frame in the cell, at most T_r old): the arm is at least S_p
    from the hand and forearm, or no point of it approaches them faster than the PFL limit;
  * unseen: a protective stop (speed scale 0), and after T_s the arm stands still;
and per run: no Bullet contact with the hand above the transient limit, and no decision
runs a task at the worker's current or estimated-next SKT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import lcm
import numpy as np
from hrc_cpp._core import robot, sim
from hrc_cpp.msg import robot_state_t, selection_decision_t, skeleton_t

TASK_STATION = {1: "WS1", 2: "WS1", 3: "WS3", 4: "WS4"}  # hrc::task_station
SKT_STATION = ["WS1", "WS2", "WS3", "WS4"]  # station_model: SKT k sits at the k-th station
WRIST, ELBOW = 4, 3  # COCO-18 joints
ARM_SAMPLES = 40  # points per link
FOREARM_SAMPLES = 30
STILL_MPS = 0.02  # the arm stands still below this point speed [m/s]
TOWARD_TOLERANCE = 1.02  # the monitor samples 9 points per link, this check 40


@dataclass
class Limits:
    """The claim's numbers, from the monitor's parameters and the run's timing."""

    arm: robot.ScaraParams
    p: robot.SafetyParams
    t_r: float  # reaction time [s]
    v_pfl: float  # PFL speed limit toward the hand [m/s]

    @classmethod
    def for_run(cls, tick_us: int, skeleton_rate_hz: float, control_rate_hz: float) -> Limits:
        arm, p = robot.ScaraParams(), robot.SafetyParams()
        t_r = 1.0 / skeleton_rate_hz + 1e-6 * tick_us + 1.0 / control_rate_hz
        k = p.hand_stiffness_n_per_m
        m_r = 0.5 * float(np.sum(arm.link_mass)) + p.payload_kg  # ISO/TS 15066 A.3
        mu = 1.0 / (1.0 / p.hand_mass_kg + 1.0 / m_r)
        v_pfl = min(
            p.hand_quasi_static_force_n / math.sqrt(mu * k),
            p.hand_transient_force_n / math.sqrt(m_r * k),
        )
        return cls(arm, p, t_r, v_pfl)

    def s_p(self, v_r: float) -> float:
        """ISO/TS 15066 §5.5.4: S_h + S_r + S_s + C + Z_d + Z_r [m]."""
        p = self.p
        t = self.t_r + p.stopping_time_s
        return (
            p.human_speed_mps * t
            + v_r * t
            + p.separation_m
            + p.human_uncertainty_m
            + p.robot_uncertainty_m
        )


def arm_points(arm: robot.ScaraParams, q: np.ndarray) -> np.ndarray:
    """Sampled centre lines of the links at q, (3 * ARM_SAMPLES + 1, 3) [m]."""
    base = np.asarray(arm.base_position, dtype=float)
    angles = np.cumsum(q)
    joints = [base]
    for length, a in zip(arm.link_length, angles, strict=True):
        joints.append(joints[-1] + length * np.array([math.cos(a), math.sin(a), 0.0]))
    t = np.linspace(0.0, 1.0, ARM_SAMPLES, endpoint=False)[:, None]
    pts = [joints[i] + t * (joints[i + 1] - joints[i]) for i in range(3)]
    return np.vstack([*pts, joints[3][None, :]])


@dataclass
class Geometry:
    separation: float  # surface to surface [m], conservative for the sampling
    toward: float  # fastest approach of any arm point toward its nearest human point [m/s]
    v_r: float  # fastest arm point [m/s]


def geometry(lim: Limits, q, qd, holding: bool, wrist, elbow) -> Geometry:
    p = lim.p
    a = arm_points(lim.arm, q)
    h = 1e-6
    v = (arm_points(lim.arm, q + h * qd) - a) / h
    radius = np.full(len(a), p.link_radius_m)
    if holding:
        radius[-1] += p.held_object_radius_m
    s = np.linspace(0.0, 1.0, FOREARM_SAMPLES)[:, None]
    body = np.vstack([elbow + s * (wrist - elbow), wrist[None, :]])
    body_r = np.full(len(body), p.forearm_radius_m)
    body_r[-1] = p.hand_radius_m
    gap = body[None, :, :] - a[:, None, :]
    dist = np.linalg.norm(gap, axis=2)
    surface = dist - radius[:, None] - body_r[None, :]
    # Half the sample spacings bound how much closer the true surfaces can be.
    spacing = 0.5 * math.hypot(
        max(lim.arm.link_length) / ARM_SAMPLES,
        np.linalg.norm(wrist - elbow) / (FOREARM_SAMPLES - 1),
    )
    on_forearm = dist[:, :-1]
    nearest = np.argmin(on_forearm, axis=1)
    to = gap[np.arange(len(a)), nearest]
    n = to / np.maximum(np.linalg.norm(to, axis=1, keepdims=True), 1e-9)
    toward = float(np.max(np.sum(v * n, axis=1)))
    v_r = float(np.max(np.linalg.norm(v, axis=1)))
    return Geometry(float(surface.min()) - spacing, toward, v_r)


@dataclass
class Report:
    """What one run showed."""

    violations: list[str] = field(default_factory=list)
    states: int = 0
    moving_inside_sp: int = 0  # states moving while closer than S_p (PFL in charge)
    unseen_states: int = 0
    min_separation_moving: float = math.inf  # [m]
    max_toward_inside_sp: float = 0.0  # [m/s]
    decisions_run: int = 0


def _seen(lim: Limits, f: skeleton_t) -> tuple[np.ndarray, np.ndarray] | None:
    wrist = np.asarray(f.position[WRIST], dtype=float)
    elbow = np.asarray(f.position[ELBOW], dtype=float)
    lo, hi = np.asarray(lim.p.cell_min), np.asarray(lim.p.cell_max)
    for x in (wrist, elbow):
        if not (np.all(np.isfinite(x)) and np.all(x >= lo) and np.all(x <= hi)):
            return None
    if min(f.confidence[WRIST], f.confidence[ELBOW]) < lim.p.min_confidence:
        return None
    return wrist, elbow


def check_log(path: str, lim: Limits, tick_us: int, label: str) -> Report:
    """Checks the claim over the run logged at `path`; `label` names the run in messages."""
    rep = Report()
    frames: list[skeleton_t] = []
    fi = 0  # frames delivered so far
    seen_until = -math.inf  # last utime with a current view [s]
    states = []
    for ev in lcm.EventLog(path, "r"):
        if ev.channel == "HRC_SKELETON":
            frames.append(skeleton_t.decode(ev.data))
        elif ev.channel == "HRC_ROBOT_STATE":
            states.append(robot_state_t.decode(ev.data))
        elif ev.channel == "HRC_DECISION":
            d = selection_decision_t.decode(ev.data)
            if d.task == 0:
                continue
            rep.decisions_run += 1
            where = TASK_STATION[d.task]
            for skt in (d.current_skt, d.estimated_next_skt):
                if skt >= 0 and SKT_STATION[skt] == where:
                    rep.violations.append(
                        f"{label}: decision {d.decision_id} runs task {d.task} at {where} with "
                        f"the worker at or next at SKT {skt}: {d.reason}"
                    )
    frames.sort(key=lambda f: f.utime)
    for s in states:
        rep.states += 1
        # A frame is published in the first tick at or after its capture and delivered
        # before the next tick: the robot had every frame published before this tick.
        while fi < len(frames) and -(-frames[fi].utime // tick_us) * tick_us < s.utime:
            fi += 1
        t = 1e-6 * s.utime
        q, qd = np.asarray(s.q), np.asarray(s.qd)
        view = None
        if fi > 0 and t - 1e-6 * frames[fi - 1].utime <= lim.t_r + 1e-9:
            view = _seen(lim, frames[fi - 1])
        where = f"{label} t={t:.3f} s"
        if view is None:
            rep.unseen_states += 1
            if s.speed_scale != 0.0:
                rep.violations.append(f"{where}: worker unseen but speed scale {s.speed_scale}")
            far = np.array([0.0, -1.4, 1.0])
            v_r = geometry(lim, q, qd, s.holding, far, far).v_r
            if t - seen_until > lim.p.stopping_time_s and v_r > STILL_MPS:
                rep.violations.append(
                    f"{where}: unseen for {t - seen_until:.3f} s > T_s and the arm moves at "
                    f"{v_r:.3f} m/s"
                )
            continue
        seen_until = t
        g = geometry(lim, q, qd, s.holding, *view)
        if g.v_r > STILL_MPS:
            rep.min_separation_moving = min(rep.min_separation_moving, g.separation)
        s_p = lim.s_p(g.v_r)
        if g.separation >= s_p:
            continue
        if g.v_r > STILL_MPS:
            rep.moving_inside_sp += 1
        rep.max_toward_inside_sp = max(rep.max_toward_inside_sp, g.toward)
        if g.toward > TOWARD_TOLERANCE * lim.v_pfl:
            rep.violations.append(
                f"{where}: separation {g.separation:.3f} m < S_p {s_p:.3f} m and the arm "
                f"approaches the hand at {g.toward:.3f} m/s > {lim.v_pfl:.3f} m/s"
            )
    return rep


def peak_wrist_speed(profile: str, seeds, dt: float, task_index: int = 9) -> float:
    """Fastest true wrist speed of the simulated worker sampled every dt [s] [m/s]."""
    peak = 0.0
    for seed in seeds:
        w = sim.SimulatedWorker(sim.profile(profile), seed)
        cell = sim.Inventory(sim.InventoryParams(), 0)
        w.begin_task(task_index, cell, 0)
        prev = np.array(w.wrist)
        for _ in range(int(120.0 / dt)):
            w.step(dt, cell)
            cur = np.array(w.wrist)
            peak = max(peak, float(np.linalg.norm(cur - prev)) / dt)
            prev = cur
            if w.done():
                break
    return peak
