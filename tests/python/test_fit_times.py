"""SktFitter's frame times: an array of wrist positions fits as its trajectory only with the
trajectory's times; without times it is taken as evenly spaced, and says so."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from conftest import require_shared_data
from hrc_cpp import InputError
from hrc_cpp.fitting.fit import DEFAULT_FPS, SktFitter
from hrc_cpp.recordings import io
from hrc_cpp.recordings.io import Trajectory


@pytest.fixture(scope="module")
def trial():
    """Human1's first trial: the reader dropped 14 of its 925 frames (12 repeats, 2 dropouts)."""
    tr = io.read_human_assembly(require_shared_data() / "Task1" / "Human1" / "trial1.txt")
    assert tr.report.repeated + tr.report.dropouts > 0  # its times have gaps
    return tr


def _warnings(caplog):
    return [r for r in caplog.records if r.levelno == logging.WARNING and "SktFitter" in r.message]


def test_an_array_with_the_trajectorys_times_fits_as_the_trajectory(trial, caplog):
    a = SktFitter().fit(trial)
    b = SktFitter().fit(trial.wrist, t=trial.t)
    np.testing.assert_array_equal(a.means_, b.means_)
    np.testing.assert_array_equal(a.predict(trial), b.predict(trial.wrist, t=trial.t))
    assert not _warnings(caplog)


def test_an_array_without_times_is_taken_as_evenly_spaced_and_says_so(trial, caplog):
    caplog.set_level(logging.WARNING, logger="hrc_cpp.fitting.fit")
    guessed = SktFitter().fit(trial.wrist)
    (w,) = _warnings(caplog)
    # What was assumed, why it matters and what to pass instead.
    assert f"{len(trial)} wrist positions without frame times" in w.message
    assert f"evenly spaced at {DEFAULT_FPS:g} fps" in w.message
    assert "t=traj.t" in w.message and "fps=" in w.message
    # It is the fit of evenly spaced frames, not the recording's: the dropped frames' gaps
    # are gone, and with them the recording's fit (5 SKTs; 7 here).
    even = SktFitter().fit(Trajectory(t=np.arange(len(trial)) / DEFAULT_FPS, wrist=trial.wrist))
    np.testing.assert_array_equal(guessed.means_, even.means_)
    assert guessed.means_.shape != SktFitter().fit(trial).means_.shape


def test_fps_gives_evenly_spaced_frames_without_a_warning(trial, caplog):
    caplog.set_level(logging.WARNING, logger="hrc_cpp.fitting.fit")
    f = SktFitter().fit(trial.wrist, fps=15.0)
    even = SktFitter().fit(Trajectory(t=np.arange(len(trial)) / 15.0, wrist=trial.wrist))
    np.testing.assert_array_equal(f.means_, even.means_)
    t = np.arange(len(trial)) / 15.0
    np.testing.assert_array_equal(f.predict(trial.wrist, fps=15.0), even.predict(trial.wrist, t=t))
    assert f.score(trial.wrist, fps=15.0) == even.score(trial.wrist, t=t)
    assert not _warnings(caplog)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"t": "same", "fps": 30.0}, "give the frame times t or the frame rate fps of X, not both"),
        ({"t": "short"}, r"t must hold one frame time \[s\] per row of X: shape \(911,\)"),
        ({"fps": 0.0}, "fps must be a positive frame rate in Hz, got 0.0"),
        ({"fps": "30"}, "fps must be a positive frame rate in Hz, got '30'"),
    ],
)
def test_bad_times_of_an_array_are_refused(trial, kw, message):
    kw = dict(kw)
    if "t" in kw:
        kw["t"] = trial.t if kw["t"] == "same" else trial.t[:-1]
    with pytest.raises(InputError, match=message):
        SktFitter().fit(trial.wrist, **kw)


@pytest.mark.parametrize("kw", [{"t": "same"}, {"fps": 30.0}])
def test_times_given_with_a_trajectory_are_refused_not_ignored(trial, kw):
    kw = {k: (trial.t if v == "same" else v) for k, v in kw.items()}
    (name,) = kw
    with pytest.raises(InputError, match=f"^{name} given with Trajectory input: a Trajectory "):
        SktFitter().fit(trial, **kw)
    with pytest.raises(InputError, match=f"^{name} given with Trajectory input"):
        SktFitter().fit([trial], **kw)
