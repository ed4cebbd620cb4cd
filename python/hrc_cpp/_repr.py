"""Short reprs for the package's dataclasses: arrays by shape, long lists by count.

A class uses it as ``__repr__ = short_repr`` (a dataclass keeps a ``__repr__`` of its own).

>>> short_repr(Trajectory(t=np.zeros(9000), wrist=np.zeros((9000, 3))))  # doctest: +SKIP
"Trajectory(t=array(shape=(9000,), dtype=float64), wrist=array(shape=(9000, 3), ...), ...)"
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np

#: Longest sequence or mapping shown item by item; longer ones are counted.
MAX_ITEMS = 4
#: Longest text shown whole [characters].
MAX_TEXT = 60


def short_repr(obj: Any) -> str:
    """``Name(field=value, ...)`` of a dataclass instance with every value shortened."""
    parts = [f"{f.name}={short(getattr(obj, f.name))}" for f in dataclasses.fields(obj) if f.repr]
    return f"{type(obj).__name__}({', '.join(parts)})"


def short(v: Any) -> str:
    """One value in a few characters: numbers to 4 digits, arrays of more than 3 numbers
    by shape, sequences and mappings of more than MAX_ITEMS items by count."""
    if isinstance(v, (bool, np.bool_)) or v is None:
        return repr(v)
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, np.ndarray):
        if v.size <= 3:
            return "[" + ", ".join(short(x) for x in v.ravel()) + "]"
        return f"array(shape={v.shape}, dtype={v.dtype})"
    if isinstance(v, (list, tuple)):
        if len(v) > MAX_ITEMS or any(not _scalar(x) for x in v):
            kinds = sorted({type(x).__name__ for x in v})
            return f"[{len(v)} {'/'.join(kinds)}]" if v else "[]"
        text = ", ".join(short(x) for x in v)
        return f"({text})" if isinstance(v, tuple) else f"[{text}]"
    if isinstance(v, dict):
        if len(v) > MAX_ITEMS or any(not _scalar(x) for x in v.values()):
            keys = ", ".join(map(str, list(v)[:MAX_ITEMS]))
            return f"{{{len(v)} keys: {keys}{', ...' if len(v) > MAX_ITEMS else ''}}}"
        return "{" + ", ".join(f"{k!r}: {short(x)}" for k, x in v.items()) + "}"
    if isinstance(v, os.PathLike):
        return repr(os.fspath(v))
    text = repr(v)
    return text if len(text) <= MAX_TEXT else text[: MAX_TEXT - 4] + "...>"


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str, np.generic)) and len(str(v)) < 30
