"""Read one task's LCM log: the lcm-spy view, per-channel DataFrames, CSV export, a timeline.

python examples/analyse_log.py out/tiny/skilled/evaluation/task_00.lcmlog out/analysis
python examples/analyse_log.py tests/data/cell_small.lcmlog /tmp/analysis
"""

from __future__ import annotations

import sys
from pathlib import Path

from hrc_cpp.analysis import logs, timeline


def main(log_path: str, out_dir: str) -> int:
    print(logs.format_summary(logs.summary(log_path)))
    log = logs.read(log_path)
    frames = log.frames()
    if logs.CELL in frames:
        rate = frames[logs.CELL]["achievement_rate"]
        print(f"achievement rate: {rate.iloc[-1]:.3f} at the end (max {rate.max():.3f})")
    decisions = log.messages(logs.DECISION)
    waits = sum(d.human_error for d in decisions)
    print(f"{len(decisions)} decisions, {waits} waited for a human error")
    for f in logs.export(log_path, Path(out_dir) / "csv", "csv"):
        print("wrote", f)
    print("wrote", timeline.save(timeline.task_figure(log), Path(out_dir) / "timeline.png"))
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
