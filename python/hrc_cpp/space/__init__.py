"""The learning space robot (paper 001): re-planning by Q-learning, cases 1-3 (§IV.B), the
peg-into-corner cognitive action (§V) and the free-flying truss (§II-III).

:func:`run_case` learns one re-planning case and returns its Table 1 row; :func:`write_outputs`
also writes the LCM log and picture of the learned motion; ``hrc replan`` drives both.
Importing this package registers the Gymnasium environments ``hrc/ReplanCase1-v0`` ...
``-v0`` and ``hrc/PegInCorner-v0`` (cognitive).
"""

import gymnasium

from hrc_cpp.space import cognitive  # noqa: F401  (registers hrc/PegInCorner-v0)
from hrc_cpp.space.replan import (
    CASES,
    PAPER_PARAMS,
    CaseResult,
    run_case,
    write_outputs,
)

__all__ = ["CASES", "PAPER_PARAMS", "CaseResult", "run_case", "write_outputs"]


def _register_environments() -> None:
    for case in CASES:
        env_id = f"hrc/ReplanCase{case}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="hrc_cpp.space.envs:ReplanEnv",
                kwargs={"case": case},
                max_episode_steps=1000,
            )


_register_environments()
