"""``hrc fit`` / ``hrc show`` / ``hrc worklog`` end to end on synthetic recordings."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import CENTRES, synth_wrist, task_order
from hrc_cpp.bundle.model import CellModel
from hrc_cpp.cli.main import main


def write_csv(path, t, xyz):
    with open(path, "w") as f:
        f.write("t,x,y,z\n")
        for ti, p in zip(t, xyz, strict=True):
            f.write(",".join(repr(float(v)) for v in (ti, *p)) + "\n")


@pytest.fixture
def recordings(tmp_path):
    paths, stays = [], []
    for seed in range(2):
        t, xyz, s = synth_wrist(CENTRES, task_order(np.random.default_rng(seed), 3), seed=seed)
        xyz[40] = np.nan  # a camera gap
        p = tmp_path / f"demo{seed}.csv"
        write_csv(p, t, xyz)
        paths.append(p)
        stays.append(s)
    return paths, stays


def test_fit_show_worklog(tmp_path, recordings, capsys):
    paths, stays = recordings
    out = tmp_path / "model"
    assert main(["fit", *map(str, paths), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "4 SKTs" in text and "skipped 2" in text
    assert (out / "cell_model.json").is_file() and (out / "arrays.npz").is_file()
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    model = CellModel.load(out)
    assert model.num_skts == 4
    assert model.source["frames_skipped"] == 2

    assert main(["show", str(out)]) == 0
    shown = capsys.readouterr().out
    rows = [ln for ln in shown.splitlines() if ln.strip()[:1].isdigit()]
    assert len(rows) == 4
    for k, row in enumerate(rows):
        assert row.split()[0] == str(k)
        assert f"{model.skts[k].access_radius:.2f}" in row

    log_csv = tmp_path / "logs" / "demo0.csv"
    assert main(["worklog", "--model", str(out), str(paths[0]), "--out", str(log_csv)]) == 0
    with open(log_csv) as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["skt", "start_s", "end_s", "duration_s"]
    assert (tmp_path / "logs" / "demo0.png").read_bytes()[:4] == b"\x89PNG"
    # every true stay is covered by accesses of the SKT at its area, and every access
    # lies within a stay of that area (jitter may split a stay into several accesses)
    centres = np.array([s.mean for s in model.skts])
    area_of = {
        k: int(np.argmin(np.linalg.norm(CENTRES - c, axis=1))) for k, c in enumerate(centres)
    }
    assert sorted(area_of.values()) == [0, 1, 2, 3]
    acc = [(area_of[int(r["skt"])], float(r["start_s"]), float(r["end_s"])) for r in rows]
    for r, (_, s, e) in zip(rows, acc, strict=True):
        assert float(r["duration_s"]) == pytest.approx(e - s)
    for area, start, end in stays[0]:
        covered = sum(
            min(e, end) - max(s, start) for a, s, e in acc if a == area and s < end and e > start
        )
        assert covered >= 0.7 * (end - start)
    for a, s, e in acc:
        assert any(
            a == area and s >= start - 0.3 and e <= end + 0.3 for area, start, end in stays[0]
        )
