"""Safety first (paper 000 §IV), as a property of whole runs over random workers and seeds:
no decision runs a task at the worker's current or estimated-next SKT, and within the
separation distance of the worker's wrist the arm is stopped or stopping: its reference is
frozen (speed scale 0) and only the PD settling of the last few centimetres remains. A
simulated wrist can reach into the arm faster than the monitor's human-speed bound v_h, so
"never closer while moving" holds for the arm's own motion, not for a hand that comes to it."""

from __future__ import annotations

import math

import lcm
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

runtime = pytest.importorskip("hrc_cpp._core").runtime
if not hasattr(runtime, "EmbeddedRun"):
    pytest.skip("runtime binding not in this build", allow_module_level=True)

from hrc_cpp import profiles  # noqa: E402
from hrc_cpp.msg import robot_state_t, selection_decision_t  # noqa: E402
from test_runtime import STATIONS, station_model  # noqa: E402

SEPARATION_M = 0.05  # hrc::robot::SafetyParams::separation_m, the C of ISO/TS 15066
SETTLING_RAD_S = 0.1  # a frozen reference leaves the arm settling below this [rad/s];
# a driven transfer runs at about 1 rad/s
NO_WRIST_SEEN = -1.0  # robot_state_t.separation_m before the first skeleton arrives
TASK_STATION = {1: "WS1", 2: "WS1", 3: "WS3", 4: "WS4"}  # hrc::task_station
SKT_STATION = list(STATIONS)  # station_model: SKT k sits at the k-th station


@settings(
    max_examples=8,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    profile=st.sampled_from(sorted(profiles.names())),
    seed=st.integers(min_value=1, max_value=2**31),
    task_index=st.integers(min_value=0, max_value=20),
)
def test_no_unsafe_decision_and_no_motion_within_separation(tmp_path, profile, seed, task_index):
    log = tmp_path / f"{profile}_{seed}.lcmlog"
    cfg = runtime.RunConfig()
    cfg.mode = "rule_based"
    cfg.model_dir = str(station_model(tmp_path / "model"))
    cfg.profile = {"base": profile, "name": profile}
    cfg.seed = seed
    cfg.task_index = task_index
    cfg.duration_s = 150.0
    cfg.log_path = str(log)
    runtime.EmbeddedRun(cfg).run()

    tasks_run = states = 0
    for ev in lcm.EventLog(str(log), "r"):
        if ev.channel == "HRC_DECISION":
            d = selection_decision_t.decode(ev.data)
            if d.task == 0:
                continue
            tasks_run += 1
            where = TASK_STATION[d.task]
            for skt in (d.current_skt, d.estimated_next_skt):
                assert skt < 0 or SKT_STATION[skt] != where, (
                    f"decision {d.decision_id} runs task {d.task} at {where} with the worker "
                    f"at or next at SKT {skt}: {d.reason}"
                )
        elif ev.channel == "HRC_ROBOT_STATE":
            s = robot_state_t.decode(ev.data)
            states += 1
            seen = s.separation_m != NO_WRIST_SEEN
            if seen and math.isfinite(s.separation_m) and s.separation_m < SEPARATION_M:
                where = f"{s.separation_m:.3f} m from the wrist at t={s.utime / 1e6:.2f} s"
                assert s.speed_scale == 0.0, f"reference not frozen {where}"
                assert np.max(np.abs(s.qd)) < SETTLING_RAD_S, (
                    f"arm driven (qd={list(s.qd)}) {where}"
                )
    assert states > 0
    assert tasks_run > 0  # the property is about runs where the robot does act
