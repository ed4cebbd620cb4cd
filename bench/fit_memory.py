"""Peak memory and time of ``hrc fit`` on a long recording (docs/files.md).

Writes a CSV recording of ROWS frames (a wrist visiting four work areas, seeded camera
noise), then measures with ``/usr/bin/time -v``:

- ``hrc fit REC --out DIR``: the whole fit (read, SKTs, work logs, HMMs, bundle, picture);
- reading only, ``hrc_cpp.recordings.io.read_csv`` against ``pandas.read_csv`` of the whole file
  (what one would write without hrc), and prints the ratio of their peaks.

    PYTHONPATH=build/dev/stage .venv/bin/python bench/fit_memory.py --rows 10000000
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "python"))
from conftest import CENTRES, synth_wrist, task_order  # noqa: E402

READ_OURS = "import sys; from hrc_cpp.recordings import io; print(len(io.read_csv(sys.argv[1])))"
READ_PANDAS = (
    "import sys, pandas as pd; d = pd.read_csv(sys.argv[1]); "
    "print(len(d[['t', 'x', 'y', 'z']].to_numpy()))"
)


def write_recording(path: Path, rows: int, seed: int = 0) -> None:
    """ROWS frames at 30 Hz: one demonstration of 4 task cycles, repeated with fresh noise."""
    t0, base, _ = synth_wrist(CENTRES, task_order(np.random.default_rng(seed), 4), seed=seed)
    rng = np.random.default_rng(seed + 1)
    dt = t0[1] - t0[0]
    with open(path, "w") as f:
        f.write("t,x,y,z\n")
        done = 0
        while done < rows:
            n = min(len(base), rows - done)
            t = (done + np.arange(n)) * dt
            xyz = base[:n] + rng.normal(0.0, 0.002, (n, 3))
            np.savetxt(
                f, np.column_stack([t, xyz]), fmt=["%.5f", "%.5f", "%.5f", "%.5f"], delimiter=","
            )
            done += n


def measured(cmd: list[str]) -> tuple[float, float, str]:
    """(peak RSS [MB], wall [s], stderr) of ``cmd`` under /usr/bin/time -v."""
    t0 = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{p.stderr[-3000:]}")
    kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1))
    return kb / 1024, wall, p.stderr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=10_000_000)
    ap.add_argument("--dir", type=Path, default=None, help="work folder (default: a temp one)")
    args = ap.parse_args()
    work = args.dir or Path(tempfile.mkdtemp(prefix="hrc-fit-memory-"))
    work.mkdir(parents=True, exist_ok=True)
    rec = work / "recording.csv"
    t0 = time.perf_counter()
    write_recording(rec, args.rows)
    print(
        f"{rec}: {args.rows} rows, {rec.stat().st_size / 1e6:.0f} MB, written in "
        f"{time.perf_counter() - t0:.0f} s",
        flush=True,
    )
    py = sys.executable
    ours, ours_s, _ = measured([py, "-c", READ_OURS, str(rec)])
    peer, peer_s, _ = measured([py, "-c", READ_PANDAS, str(rec)])
    print(
        f"read only: hrc_cpp.recordings.io.read_csv {ours:.0f} MB peak, {ours_s:.0f} s; "
        f"pandas.read_csv {peer:.0f} MB peak, {peer_s:.0f} s; ratio {ours / peer:.2f}",
        flush=True,
    )
    cmd = [py, "-m", "hrc_cpp.cli.main", "fit", str(rec), "--out", str(work / "model")]
    peak, wall, err = measured(cmd)
    stages = [ln for ln in err.splitlines() if ln.startswith("hrc fit: [")]
    print("\n".join(stages))
    print(
        f"hrc fit on {args.rows} rows: {peak:.0f} MB peak RSS, {wall:.0f} s wall "
        f"(command: /usr/bin/time -v {' '.join(cmd)})"
    )


if __name__ == "__main__":
    main()
