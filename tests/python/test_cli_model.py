"""``hrc fit`` / ``hrc show`` / ``hrc worklog`` end to end on synthetic recordings."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import CENTRES, TEST_DATA, synth_wrist, task_order

from hrc_cpp.cli import main
from hrc_cpp.model import CellModel


def write_csv(path, t, xyz):
    with open(path, "w") as f:
        f.write("t,x,y,z\n")
        for ti, p in zip(t, xyz):
            f.write(f"{ti!r},{p[0]!r},{p[1]!r},{p[2]!r}\n")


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
    # one access per true stay, in order, each overlapping its stay
    assert len(rows) == len(stays[0])
    centres = np.array([s.mean for s in model.skts])
    for row, (area, start, end) in zip(rows, stays[0]):
        k = int(row["skt"])
        assert np.linalg.norm(centres[k] - CENTRES[area]) < 0.02
        s, e = float(row["start_s"]), float(row["end_s"])
        assert float(row["duration_s"]) == pytest.approx(e - s)
        assert s < end and e > start


def test_fit_real_format_fixture_is_a_clear_error(tmp_path, capsys):
    # 40 frames of a still wrist: too little to find two work areas
    rc = main(["fit", str(TEST_DATA / "wrist_small.txt"), "--out", str(tmp_path / "m"), "--quiet"])
    assert rc == 1
    err = capsys.readouterr().err
    assert err.startswith("hrc fit: error:") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["show", "{tmp}/missing"], "no cell_model.json"),
        (["fit", "{tmp}/nope.csv", "--out", "{tmp}/m"], "No such file"),
        (["fit", "{tmp}/x.parquet", "--out", "{tmp}/m"], "unknown input type"),
        (["worklog", "--model", "{tmp}/missing", "{tmp}/a.csv", "--out", "{tmp}/l.csv"],
         "no cell_model.json"),
    ],
)
def test_errors_are_one_line(tmp_path, capsys, argv, match):
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err


def test_show_rejects_a_corrupt_bundle(tmp_path, capsys):
    d = tmp_path / "m"
    d.mkdir()
    (d / "cell_model.json").write_text("{not json")
    assert main(["show", str(d)]) == 1
    assert "corrupt JSON" in capsys.readouterr().err
