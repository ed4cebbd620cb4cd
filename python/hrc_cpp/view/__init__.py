"""The cell in 3D in a web browser (meshcat): live from the LCM bus or replayed from a log.

>>> from hrc_cpp.view import CellScene, Viewer, replay  # doctest: +SKIP
>>> with Viewer() as v:  # doctest: +SKIP
...     replay(v.vis, CellScene(model), "task_00.lcmlog")
...     print(v.url)
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "CellScene": "scene",
    "LiveView": "live",
    "Replay": "playback",
    "replay": "playback",
    "Viewer": "server",
    "screenshot": "server",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    # Imported on first use, so that `hrc --help` does not load meshcat.
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"hrc_cpp.view.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'hrc_cpp.view' has no attribute {name!r}")
