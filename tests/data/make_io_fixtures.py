"""Regenerates the small reader fixtures (seeded): python tests/data/make_io_fixtures.py

wrist_small.txt      40 human-assembly rows (18 numbers): row 10 NaN, row 20 repeats row 19,
                     row 30 a 0.3 m dropout spike.
wrist_small.csv      t,x,y,z, 30 rows at 25 Hz; row 5 has an empty x cell.
skeleton_small.lcmlog  30 skeleton_t on HRC_SKELETON at 30 Hz (message 7: wrist confidence
                     0.1; message 12: NaN wrist), 1 undecodable message on HRC_SKELETON,
                     3 messages on another channel.
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def main() -> None:
    rng = np.random.default_rng(7)
    base = np.array([-0.1, 0.05, 0.7])
    rows = np.tile(np.concatenate([base + 0.05, base, base + 0.1, base - 0.1, base, base]), (40, 1))
    rows += 0.002 * rng.standard_normal(rows.shape)
    rows[10, 3:6] = np.nan
    rows[20] = rows[19]
    rows[30, 3:6] += [0.0, 0.0, 0.3]
    with open(HERE / "wrist_small.txt", "w") as f:
        for r in rows:
            f.write(" ".join(f"{v:.18e}" for v in r) + "\n")

    with open(HERE / "wrist_small.csv", "w") as f:
        f.write("t,x,y,z\n")
        for i in range(30):
            p = base + 0.002 * rng.standard_normal(3)
            x = "" if i == 5 else repr(float(p[0]))
            f.write(f"{i / 25.0!r},{x},{float(p[1])!r},{float(p[2])!r}\n")

    import lcm
    from hrc_cpp.msg import skeleton_t

    log = lcm.EventLog(str(HERE / "skeleton_small.lcmlog"), "w", overwrite=True)
    for i in range(30):
        m = skeleton_t()
        m.utime = 1_000_000 + round(i * 1e6 / 30)
        m.frame = i
        m.person_id = 0
        m.num_joints = 18
        m.position = [list(base + 0.01 * j + 0.002 * rng.standard_normal(3)) for j in range(18)]
        m.confidence = [0.9] * 18
        if i == 7:
            m.confidence[4] = 0.1
        if i == 12:
            m.position[4] = [float("nan")] * 3
        log.write_event(m.utime, "HRC_SKELETON", m.encode())
        if i == 15:
            log.write_event(m.utime + 1, "HRC_SKELETON", b"\x00\x01not a skeleton")
        if i % 10 == 0:
            log.write_event(m.utime + 2, "HRC_OTHER", b"ignored")
    log.close()


if __name__ == "__main__":
    main()
