"""The progress bar of the long ``hrc`` commands (``hrc fit``, ``hrc run``), moved by the
hrc_cpp log records that carry their progress."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm


class _BarHandler(logging.Handler):
    """Moves a progress bar by the records logged with ``extra={"progress": (done, total)}``."""

    def __init__(self, bar: Any) -> None:
        super().__init__()
        self.bar = bar

    def emit(self, record: logging.LogRecord) -> None:
        done_total = getattr(record, "progress", None)
        if done_total is not None:
            self.bar.total = done_total[1]
            self.bar.n = done_total[0]
            self.bar.refresh()


@contextlib.contextmanager
def progress_bar(quiet: int = 0, **tqdm_args: Any) -> Iterator[Any]:
    """A tqdm progress bar with ETA on stderr, on a terminal only and not with ``-q``; the
    hrc_cpp log lines are printed above it, and those logged with ``extra={"progress":
    (done, total)}`` (hrc_cpp.fitting.fit.Progress) move it. Yields the bar."""
    log = logging.getLogger("hrc_cpp")
    with tqdm(disable=True if quiet else None, **tqdm_args) as bar, logging_redirect_tqdm([log]):
        mover = _BarHandler(bar)
        log.addHandler(mover)
        try:
            yield bar
            bar.n = bar.total or bar.n  # the last stage is done too
        finally:
            log.removeHandler(mover)
