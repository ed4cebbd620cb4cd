"""Simulated-worker profiles (paper 000 §VI.A, §VI.B) as a typed view over the C++ ones.

A profile says how fast, how reproducibly and how carefully a simulated worker does the
assembly task. The shipped ones are ``skilled``, ``average``, ``slow``, and the three
failure causes of §VI.B: ``small_skt`` (cause 1), ``close_skts`` (cause 2), ``late_error``
(cause 3), plus ``careless`` (rarely notices a wrong robot action).

Examples
--------
>>> from hrc_cpp.runs import profiles
>>> p = profiles.load({"base": "slow", "name": "subject_3", "hand_speed": 0.5})
>>> (p.name, p.hand_speed)
('subject_3', 0.5)
>>> "late_error" in profiles.names()
True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hrc_cpp import InputError
from hrc_cpp._core import sim
from hrc_cpp.runs.config import name_problem

__all__ = ["WorkerProfile", "get", "load", "names", "table"]

WorkerProfile = sim.WorkerProfile


def names() -> list[str]:
    """Names of the shipped profiles, sorted."""
    return sorted(sim.profiles())


def get(name: str) -> Any:
    """A copy of shipped profile ``name``; raises ``hrc_cpp.InputError`` listing the names."""
    return sim.profile(name)


def load(table: Mapping[str, Any]) -> Any:
    """A profile from a TOML-style table.

    Parameters
    ----------
    table : mapping of str to str or number
        ``base`` names the shipped profile to start from (default ``average``), ``name``
        renames it, every other key is a numeric field (``hand_speed``,
        ``dwell_ws2_large.median``, ...) in the field's unit.

    Raises
    ------
    hrc_cpp.InputError
        An unknown key, a value that is not a number, or a ``name`` that is not a plain
        folder name (see hrc_cpp.runs.config.name_problem); the message names the key.
    hrc_cpp.ModelError
        A value out of range; the message names the field and the allowed range.
    """
    name = table.get("name")
    if name is not None and (problem := name_problem(str(name))):
        raise InputError(f"profile name: {problem}")
    return sim.parse_profile(
        {str(k): v if isinstance(v, float) else str(v) for k, v in table.items()}
    )


def table(profile: Any) -> dict[str, Any]:
    """The table :func:`load` turns back into ``profile`` (its name and every field)."""
    out: dict[str, Any] = {"base": "average", "name": profile.name}
    out.update(profile.to_map())
    return out
