"""The suite runs alike on any machine: a CI variable in the environment changes nothing."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import REPO


def test_a_ci_variable_leaves_the_fixed_seed_in_force():
    # Seen: where CI was set, hypothesis's own "ci" profile (derandomize=True) made
    # scripts/test.sh's --hypothesis-seed=0 an error in every property test.
    env = {**os.environ, "CI": "true", "GITHUB_ACTIONS": "true"}
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "--hypothesis-seed=0",
            "tests/python/test_hmm.py::test_posterior_rows_sum_to_one",
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "1 passed" in run.stdout
