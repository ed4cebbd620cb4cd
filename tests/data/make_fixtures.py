"""Write the small LCM log fixtures the Python tests read (deterministic; run again to remake).

    PYTHONPATH=build/NAME/stage .venv/bin/python tests/data/make_fixtures.py

cell_small.lcmlog: every hrc_cpp.msg channel with known counts and rates, one foreign
message (a fingerprint no hrc type has) and one truncated cell_state_t payload.

============== ============================ ===== ========= ======
channel        type                         count rate [Hz] errors
============== ============================ ===== ========= ======
HRC_SKELETON   skeleton_t                      30     25.0     0
HRC_ROBOT_STATE robot_state_t                  20    100.0     0
HRC_CELL       cell_state_t (+1 truncated)      6      1.0     1
HRC_ACCESS     access_event_t                   4      3.33     0
HRC_TASK_ESTIMATE task_estimate_t               3      2.0     0
HRC_DECISION   selection_decision_t             2      0.5      0
HRC_ROBOT_CMD  robot_cmd_t                      2      0.5      0
HRC_FEEDBACK   feedback_t                       1      0.0     0
FOREIGN_PING   (unknown)                        1      0.0     1
============== ============================ ===== ========= ======
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import lcm
import numpy as np
from hrc_cpp import msg

HERE = Path(__file__).resolve().parent
T0 = 1_000_000  # [us]
RIGHT_WRIST = 4  # COCO-18


def cell_small(path: Path) -> None:
    rng = np.random.default_rng(20260101)
    events: list[tuple[int, str, bytes]] = []

    ws2 = np.array([0.00, -0.10, 0.90])
    ws1 = np.array([-0.40, 0.20, 0.90])
    for i in range(30):
        s = msg.skeleton_t()
        s.utime = T0 + i * 40_000
        s.frame = 100 + i
        s.person_id = 0
        s.num_joints = 18
        wrist = ws2 + (ws1 - ws2) * (i / 29) + rng.normal(0.0, 0.005, 3)
        body = [list(np.array([0.0, -0.45, 1.2]) + rng.normal(0.0, 0.01, 3)) for _ in range(18)]
        body[RIGHT_WRIST] = list(wrist)
        body[17] = [math.nan, math.nan, math.nan]  # left ear not seen
        s.position = body
        s.confidence = [0.9] * 17 + [0.0]
        events.append((s.utime, "HRC_SKELETON", s.encode()))

    for i in range(20):
        r = msg.robot_state_t()
        r.utime = T0 + i * 10_000
        r.num_joints = 3
        r.q = [0.1 * i, -0.05 * i, 0.0]
        r.qd = [1.0, -0.5, 0.0]
        r.tau = [0.2, 0.1, 0.0]
        r.y = [0.3, 0.4, 0.0]
        r.y_ref = [0.3, 0.45, 0.0]
        r.wrench = [0.0, 0.0, 0.0]
        r.task = 1 if i >= 10 else 0
        r.motion = 0 if i >= 10 else -1
        r.holding = i >= 15
        r.speed_scale = 1.0
        r.separation_m = 0.6
        events.append((r.utime, "HRC_ROBOT_STATE", r.encode()))

    for i in range(5):
        c = msg.cell_state_t()
        c.utime = T0 + i * 1_000_000
        c.blocks_ws1 = 20 - 3 * i
        c.containers_ws1 = 2
        c.products_ws3 = 1 if i >= 3 else 0
        c.products_ws4 = 0
        c.stored = 1 if i >= 4 else 0
        c.assemblies_made = i // 2
        c.assemblies_total = 4
        c.achievement_rate = (c.assemblies_made + c.stored) / 8.0
        c.finished = False
        events.append((c.utime, "HRC_CELL", c.encode()))
    good = events[-1][2]
    events.append((T0 + 5_000_000, "HRC_CELL", good[: len(good) - 7]))  # truncated payload

    for i, (kind, skt) in enumerate([(1, 1), (2, 1), (1, 0), (2, 0)]):
        a = msg.access_event_t()
        a.utime = T0 + 200_000 + i * 300_000
        a.skt = skt
        a.kind = kind
        a.duration_s = 0.3 if kind == 2 else 0.0
        a.position = [0.0, -0.1, 0.9]
        a.mahalanobis = 1.5
        events.append((a.utime, "HRC_ACCESS", a.encode()))

    for i in range(3):
        e = msg.task_estimate_t()
        e.utime = T0 + i * 500_000
        e.current_skt = 1
        e.previous_skt = 0
        e.work_time_class = 1
        e.elapsed_s = 0.5 * i
        e.expected_work_time_s = 2.0
        e.human_error = False
        e.estimated_next_skt = 0
        e.num_skts = 4
        e.next_skt_prob = [0.7, 0.1, 0.1, 0.1]
        e.completed_accesses = [i, 0, 0, 0]
        events.append((e.utime, "HRC_TASK_ESTIMATE", e.encode()))

    for i, task in enumerate([1, 3]):
        d = msg.selection_decision_t()
        d.utime = T0 + 300_000 + i * 2_000_000
        d.decision_id = i + 1
        d.mode = msg.selection_decision_t.RULE_BASED
        d.task = task
        d.current_skt = 1
        d.estimated_next_skt = 0
        d.human_error = i == 1
        d.num_tasks = 4
        d.executable = [True, True, i == 1, False]
        d.priority = [1.0, 0.5, 0.25, 0.0]
        d.reason = f"fixture decision {i + 1}"
        events.append((d.utime, "HRC_DECISION", d.encode()))
        c = msg.robot_cmd_t()
        c.utime = d.utime + 1_000
        c.decision_id = d.decision_id
        c.task = task
        events.append((c.utime, "HRC_ROBOT_CMD", c.encode()))

    f = msg.feedback_t()
    f.utime = T0 + 2_500_000
    f.decision_id = 2
    f.robot_task = 3
    f.correct_task = 4
    events.append((f.utime, "HRC_FEEDBACK", f.encode()))

    events.append((T0 + 1_234_567, "FOREIGN_PING", bytes.fromhex("0123456789abcdef") + b"ping"))

    events.sort(key=lambda e: e[0])
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for ts, ch, data in events:
        log.write_event(ts, ch, data)
    log.close()


def main() -> int:
    cell_small(HERE / "cell_small.lcmlog")
    return 0


if __name__ == "__main__":
    sys.exit(main())
