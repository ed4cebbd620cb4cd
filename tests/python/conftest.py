"""Shared fixtures: seeded synthetic wrist trajectories with known work areas, data paths,
and the rule that a test never skips for something the set-up provides."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

REPO = Path(__file__).resolve().parents[2]
TEST_DATA = REPO / "tests" / "data"
LCM_JAR = Path("/usr/share/java/lcm.jar")
#: scripts/test.sh sets HRC_CI=1: there every skip is a failure, the recorded data included.
CI = os.environ.get("HRC_CI") == "1"

# Where a CI variable is set, hypothesis loads its own "ci" profile (derandomize=True), which
# makes scripts/test.sh's --hypothesis-seed=0 a warning and so an error. The suite loads its
# own: the seed given on the command line; under HRC_CI, no example database, so a run
# repeats the last one exactly; elsewhere a fresh search that remembers what failed.
settings.register_profile(
    "hrc",
    settings.get_profile("default"),
    derandomize=False,
    **({"database": None, "print_blob": True} if CI else {}),
)
settings.load_profile("hrc")


def require(ok: bool, missing: str, fix: str) -> None:
    """Fails the calling test (or module) when something scripts/setup.sh --tests provides is
    missing, naming it and the set-up step: such a test never skips."""
    if not ok:
        pytest.fail(f"missing {missing}: {fix}", pytrace=False)


def require_lcm_tools() -> None:
    """Java with LCM's jar (the TCP hub) and Debian's lcm-logger."""
    gone = [
        name
        for name, ok in [
            ("java", shutil.which("java") is not None),
            (str(LCM_JAR), LCM_JAR.exists()),
            ("lcm-logger", shutil.which("lcm-logger") is not None),
        ]
        if not ok
    ]
    require(
        not gone,
        ", ".join(gone),
        "scripts/setup.sh --tests installs default-jdk-headless, liblcm-java and liblcm-bin",
    )


def require_shared_data() -> Path:
    """The recorded human-assembly data; missing, it fails under CI and skips elsewhere."""
    d = shared_data_dir()
    if d is None:
        message = (
            "the recorded human-assembly data (human_assembly/**/trial*.txt) is missing: it "
            f"ships in {REPO / 'data'}; or set HRC_SHARED_DATA"
        )
        if CI:
            pytest.fail(message, pytrace=False)
        pytest.skip(message, allow_module_level=True)
    return d


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under CI a skipped test fails: everything the suite needs is set up there."""
    report = (yield).get_result()
    if CI and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"skipped under HRC_CI=1, where nothing may be missing: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """Under CI a module that skips itself fails too."""
    report = (yield).get_result()
    if CI and report.skipped:
        report.outcome = "failed"


#: Work areas of the synthetic cell [m]: four table spots 12-25 cm apart.
CENTRES = np.array(
    [[-0.20, 0.10, 0.80], [0.00, -0.05, 0.80], [0.20, 0.10, 0.80], [0.05, 0.20, 0.85]]
)


def synth_wrist(
    centres: np.ndarray,
    order: list[int],
    seed: int,
    fps: float = 30.0,
    dwell_s: tuple[float, float] = (1.5, 3.0),
    noise_m: float = 0.003,
    speed_mps: float = 0.6,
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, float, float]]]:
    """A wrist that dwells at ``centres[order[i]]`` in turn and moves between them.

    Returns times (N,) [s], positions (N, 3) [m] and the true stays (area, start, end) [s].
    Moves follow a minimum-jerk profile; dwell jitter is Gaussian (seeded).
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / fps
    pts: list[np.ndarray] = []
    stays = []
    t = 0.0
    for i, k in enumerate(order):
        n = int(rng.uniform(*dwell_s) * fps)
        spot = centres[k] + 0.004 * rng.standard_normal(3)
        pts.append(spot + noise_m * rng.standard_normal((n, 3)))
        stays.append((k, t, t + n * dt))
        t += n * dt
        if i + 1 < len(order):
            a, b = spot, centres[order[i + 1]]
            m = max(int(np.linalg.norm(b - a) / speed_mps * fps), 3)
            s = np.linspace(0, 1, m + 2)[1:-1]
            s = 10 * s**3 - 15 * s**4 + 6 * s**5
            pts.append(a + s[:, None] * (b - a) + 0.001 * rng.standard_normal((m, 3)))
            t += m * dt
    xyz = np.concatenate(pts)
    return np.arange(xyz.shape[0]) * dt, xyz, stays


@pytest.fixture
def synth():
    """The synthetic trajectory generator (see :func:`synth_wrist`)."""
    return synth_wrist


@pytest.fixture
def centres() -> np.ndarray:
    return CENTRES.copy()


def task_order(rng: np.random.Generator, n_cycles: int) -> list[int]:
    """Visit order of a repeated task: 0 -> 1 -> (2 or 3) -> 1 -> ...; both 2 and 3 occur."""
    order = []
    first = int(rng.integers(2, 4))
    for c in range(n_cycles):
        pick = first if c == 0 else 5 - first if c == 1 else int(rng.integers(2, 4))
        order += [0, 1, pick, 1]
    return order


@pytest.fixture
def demo_trajectories():
    """Three seeded demonstrations of a 4-area task as hrc_cpp.recordings.io.Trajectory."""
    from hrc_cpp.recordings.io import ReadReport, Trajectory

    out = []
    for seed in range(3):
        rng = np.random.default_rng(100 + seed)
        t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 4), seed=seed)
        out.append(
            Trajectory(t, xyz, source=f"synthetic-{seed}", report=ReadReport(frames_read=len(t)))
        )
    return out


def shared_data_dir() -> Path | None:
    """The recorded human-assembly data: $HRC_SHARED_DATA, or the copy in the repository's
    data/ (MIT licence, data/human_assembly/LICENSE)."""
    env = os.environ.get("HRC_SHARED_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(REPO / "data")
    for c in candidates:
        d = c / "human_assembly" if (c / "human_assembly").is_dir() else c
        if any(d.rglob("trial*.txt")):
            return d
    return None
